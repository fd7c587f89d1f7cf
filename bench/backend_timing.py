"""Per-crop inference time of each perception model at its released size, on the CPU and, where
present, a CUDA GPU.

Models are built at the sizes their official weights have, with random weights (the time does
not depend on the values; the official files are not on this machine):

- ``reach_hand_regressor``: the shipped hand regressor (``models/perception/hand_regressor.pt``), its 64² crops;
- ``hamer``: :class:`reach.perception.hamer.HaMeR` at HaMeR's release (ViT-H/16, 256×192 input,
  its MANO transformer head), 256² crops;
- ``reach_body``: the shipped body model on its person crops;
- ``vitpose_base`` / ``vitpose_huge`` (with the ``transformers`` extra): transformers'
  ``VitPoseForPoseEstimation`` at ViTPose-B and ViTPose-H sizes, 256×192 crops, simple decoder;
- ``resnet50_layer3`` (with the ``transformers`` extra): the ``body_features: resnet`` backbone at
  ResNet-50's size (transformers' ``ResNetBackbone`` up to stage 3,
  :func:`reach.perception.features.to_layer3`), 256×192 person crops;
- ``sam2_tiny`` / ``sam2_large`` (with the ``transformers`` extra): the ``segmentation: sam2``
  model, transformers' ``Sam2Model`` at SAM 2.1 Hiera-T and Hiera-L sizes, on its 1024² input
  with the three box prompts the backend gives each person (image encoder + one decoder pass);
  ``sam2_tiny_512`` at the backend's ``input_size: 512``.

Each model runs ``--warmup`` untimed then ``--repeats`` timed batches of ``--batch`` crops under
``torch.no_grad``; the result is the median seconds per crop. ``torch`` threads: all cores.

    python bench/backend_timing.py --out bench/results/backend_timing.json [--models hamer,reach_body]

Writes the numbers to ``--out`` and a Markdown table beside it (``.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from reach import paths


def _reach_hand_regressor() -> tuple[torch.nn.Module, tuple[int, ...]]:
    from reach.perception.backends import load_backend

    model = load_backend("hand_regressor", "reach", paths.PERCEPTION)
    return model, (3, model.cfg.input_size, model.cfg.input_size)


def _hamer() -> tuple[torch.nn.Module, tuple[int, ...]]:
    from reach.perception.hamer import HaMeR, HaMeRConfig

    return HaMeR(HaMeRConfig()), (3, 256, 256)


def _reach_body() -> tuple[torch.nn.Module, tuple[int, ...]]:
    from reach.perception.backends import load_backend

    body = load_backend("body", "reach", paths.PERCEPTION).body
    return body, (3, *body.cfg.crop_hw)


def _vitpose(hidden: int, layers: int, heads: int) -> Callable[[], tuple[torch.nn.Module, tuple[int, ...]]]:
    def build():
        import transformers as tf

        backbone = tf.VitPoseBackboneConfig(
            image_size=[256, 192], hidden_size=hidden, num_hidden_layers=layers, num_attention_heads=heads
        )
        model = tf.VitPoseForPoseEstimation(tf.VitPoseConfig(backbone_config=backbone, num_labels=17))
        return model, (3, 256, 192)

    return build


def _resnet50_layer3() -> tuple[torch.nn.Module, tuple[int, ...]]:
    import transformers as tf

    from reach.perception.features import to_layer3

    return to_layer3(tf.ResNetBackbone(tf.ResNetConfig(out_features=["stage3"]))), (3, 256, 192)


#: SAM 2.1's Hiera image encoders (the official configs' stage depths, widths, heads, windows)
SAM2_HIERA = {
    "tiny": {},  # transformers' defaults are Hiera-T's
    "large": {
        "hidden_size": 144,
        "num_attention_heads": 2,
        "blocks_per_stage": [2, 6, 36, 4],
        "embed_dim_per_stage": [144, 288, 576, 1152],
        "num_attention_heads_per_stage": [2, 4, 8, 16],
        "window_size_per_stage": [8, 4, 16, 8],
        "global_attention_blocks": [23, 33, 43],
    },
}


def _sam2(size: str, input_size: int = 1024) -> Callable[[], tuple[torch.nn.Module, tuple[int, ...]]]:
    def build():
        import transformers as tf

        from reach.perception.segmentation import sam2_input_size

        hiera = tf.Sam2HieraDetConfig(**SAM2_HIERA[size])
        vision = tf.Sam2VisionConfig(backbone_config=hiera, backbone_channel_list=hiera.embed_dim_per_stage[::-1])
        model = tf.Sam2Model(sam2_input_size(tf.Sam2Config(vision_config=vision), input_size))
        person_and_hands = [[0.3, 0.1, 0.7, 1.0], [0.25, 0.5, 0.35, 0.6], [0.65, 0.5, 0.75, 0.6]]
        boxes = torch.tensor([person_and_hands]) * input_size

        class PromptedSam2(torch.nn.Module):
            """The backend's call: an image and its person + two hand box prompts."""

            def __init__(self):
                super().__init__()
                self.sam2 = model

            def forward(self, x):
                return self.sam2(
                    pixel_values=x, input_boxes=boxes.to(x.device).expand(len(x), -1, -1), multimask_output=False
                )

        return PromptedSam2(), (3, input_size, input_size)

    return build


MODELS: dict[str, Callable[[], tuple[torch.nn.Module, tuple[int, ...]]]] = {
    "reach_hand_regressor": _reach_hand_regressor,
    "hamer": _hamer,
    "reach_body": _reach_body,
    "vitpose_base": _vitpose(768, 12, 12),
    "vitpose_huge": _vitpose(1280, 32, 16),
    "resnet50_layer3": _resnet50_layer3,
    "sam2_tiny": _sam2("tiny"),
    "sam2_tiny_512": _sam2("tiny", 512),
    "sam2_large": _sam2("large"),
}


def time_model(
    model: torch.nn.Module, shape: tuple[int, ...], device: str, batch: int, warmup: int, repeats: int
) -> dict:
    """Median seconds per crop of ``model`` on ``batch`` random inputs of ``shape`` on ``device``."""
    model = model.to(device).eval()
    x = torch.randn(batch, *shape, device=device)
    times = []
    with torch.no_grad():
        for i in range(warmup + repeats):
            if device == "cuda":
                torch.cuda.synchronize()
            t0 = time.perf_counter()
            model(x)
            if device == "cuda":
                torch.cuda.synchronize()
            if i >= warmup:
                times.append((time.perf_counter() - t0) / batch)
    params = sum(p.numel() for p in model.parameters())
    return {"s_per_crop": float(np.median(times)), "params_M": params / 1e6, "batch": batch, "input": list(shape)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/backend_timing.json"))
    ap.add_argument("--models", default=",".join(MODELS), help="comma-separated subset of " + ", ".join(MODELS))
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    torch.set_num_threads(os.cpu_count() or 1)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    results: dict[str, dict] = {}
    for name in args.models.split(","):
        try:
            model, shape = MODELS[name]()
        except ImportError as e:
            results[name] = {"skipped": f"{e}"}
            print(f"{name}: skipped ({e})", flush=True)
            continue
        for device in devices:
            r = time_model(model, shape, device, args.batch, args.warmup, args.repeats)
            results[f"{name}@{device}"] = r
            print(f"{name}@{device}: {r['s_per_crop'] * 1e3:.1f} ms/crop ({r['params_M']:.1f} M params)", flush=True)
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "torch": torch.__version__,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": machine, "results": results}, indent=2) + "\n")
    lines = [
        f"Per-crop inference (batch {args.batch}, median of {args.repeats}); CPU threads {machine['torch_threads']}"
        + (f", GPU {machine['cuda']}" if machine["cuda"] else ", no GPU"),
        "",
        "| model | device | input | params (M) | ms / crop |",
        "|---|---|---|---:|---:|",
    ]
    for key, r in results.items():
        name, _, device = key.partition("@")
        if "skipped" in r:
            lines.append(f"| {name} | – | – | – | skipped: {r['skipped']} |")
        else:
            inp = "×".join(map(str, r["input"][1:]))
            lines.append(f"| {name} | {device} | {inp} | {r['params_M']:.1f} | {r['s_per_crop'] * 1e3:.1f} |")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
