"""A ``hand_detector`` variant trained as ``reach pretrain`` trains the shipped one, scored on the
twin's held-out chest frames: which network size and input the chest hand detector needs.

The variant is the shipped :class:`reach.perception.detector.CenterDetector` config
(``params.yaml: pretrain``, :func:`reach.perception.run.pretrain_settings`) with ``--widths``
(encoder channels at strides 2, 4, 8, 16) and ``--input`` (square input px), trained for
``--steps`` on the chest frames of the corpus's training people (``--corpus``: a ``reach
pretrain-corpus`` output; its people by ``pretrain.n_val``) with the pretraining's samples,
batch, rate, seed and augmentation. The weights directory ``--weights-out`` is the shipped
models with this ``hand_detector.pt`` (and without the shipped one's model card); ``bench/hand_detectors.py --detectors reach`` then
scores it on the twin's validation and test people (their chest frames at ``--frame-stride``).

    python bench/hand_detector_variants.py --widths 16,32,48,64 --input 192 --steps 2000 \\
        --weights-out /tmp/hd_wide192 --out bench/results/hand_detector_wide192.json

Writes the scores to ``--out`` (with the variant's settings and training time) and a Markdown
table beside it (``.md``). A variant is shipped by setting ``pretrain.hand_detector_widths`` and
``pretrain.hand_detector_input`` and rerunning the pretraining (``reach pretrain`` retrains only
the models whose settings changed).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

from reach import paths
from reach.io.capture import load_capture
from reach.params import load_params
from reach.perception import body_data as bd
from reach.perception import run as pr
from reach.perception.backends import CHECKPOINTS
from reach.perception.checkpoint import save_checkpoint

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hand_detectors


def train_variant(corpus: Path, params: Path, widths, size: int, steps: int, threads: int, out: Path) -> dict:
    """Train the variant on ``corpus``'s training people; write the weights directory ``out``."""
    cfg = pr.pretrain_settings(load_params(params))
    hcfg = dataclasses.replace(cfg.hand_detector, widths=tuple(widths), input_hw=(size, size))
    cfg = dataclasses.replace(cfg, hand_detector=hcfg, hand_detector_steps=steps, threads=threads)
    dirs, _, splits, train, _ = pr.corpus_split(corpus / "captures", corpus / "truth", cfg)
    t0 = time.perf_counter()
    chest = bd.chest_samples(train, splits, ("train",), hcfg, stride=cfg.sample_stride, min_hand_px=cfg.min_hand_px)
    model = pr.train_hand_detector(chest, load_capture(dirs[0]).calibration.chest_cameras["left"], cfg)
    seconds = time.perf_counter() - t0
    shutil.copytree(paths.PERCEPTION, out, dirs_exist_ok=True)
    (out / "hand_detector.card.json").unlink()  # the shipped detector's card: not this one's
    meta = {"steps": steps, "train_samples": len(chest.frames), "seconds": seconds}
    save_checkpoint(out / CHECKPOINTS["hand_detector"], "hand_detector", hcfg, model.state_dict(), meta)
    return {
        "widths": list(widths),
        "input": size,
        "steps": steps,
        "parameters": sum(p.numel() for p in model.parameters()),
        "train_samples": len(chest.frames),
        "train_seconds": seconds,
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--corpus", type=Path, default=Path("pretrain/corpus"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--widths", default="8,16,24,32", help="encoder channels at strides 2, 4, 8, 16")
    ap.add_argument("--input", type=int, default=192, help="square input px")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frame-stride", type=int, default=2)
    ap.add_argument("--weights-out", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    widths = [int(w) for w in a.widths.split(",")]
    if len(widths) != 4:
        ap.error("--widths: four channel counts")
    variant = train_variant(a.corpus, a.params, widths, a.input, a.steps, a.threads, a.weights_out)
    scores = hand_detectors.main(
        [
            "--weights",
            str(a.weights_out),
            "--detectors",
            "reach",
            "--frame-stride",
            str(a.frame_stride),
            "--params",
            str(a.params),
            "--out",
            str(a.out.with_name(a.out.stem + "_scores.json")),
        ]
    )
    res = {**variant, **{k: v for k, v in scores.items() if k.startswith("reach_") or k in ("takes", "frames")}}
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    return res


if __name__ == "__main__":
    main()
