"""Benchmark of REACH-Net's data path, training and inference on this machine.

Usage: python bench/bench_reach_net.py [--write] [--device cuda]   (results: bench/results/reach_net[_<device>].json)

* token shards → tensors: ``load_tokens`` rows/s on a demo-sized token set (10 takes × 91
  reference frames × 4 cameras, 256-d body and hand features) and window batches/s;
* training steps/s (forward + six losses + backward + AdamW) at the demo config with the demo
  batch (8 sequences × 4 frames, N = 4 and N = 2) and at the paper config (appendix D; N = 2);
* inference frames/s: one take of 64 frames run autoregressively, N = 2 (the paper: 16.3 FPS on
  an A6000 at its config).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fake_tokens import take_rows, write_tokens

from reach.body.hand_model import HandModel
from reach.models.losses import reach_losses
from reach.models.reach_net import ReachNet, ReachNetConfig
from reach.tokens.dataset import WindowSampler, dense_take, load_tokens, take_batch


def _to(batch: dict, device: str) -> dict:
    return {k: v.to(device) for k, v in batch.items()}


def train_rate(cfg: ReachNetConfig, takes, N: int, seqs: int, device: str, steps: int) -> float:
    torch.manual_seed(0)
    model = ReachNet(cfg).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-5, weight_decay=1e-4)
    layers = {k: v.to(device) for k, v in HandModel().layers().items()}
    sampler = WindowSampler(takes, 4, N, torch.Generator().manual_seed(0))

    def step():
        b = _to(sampler(seqs), device)
        loss = reach_losses(model(b)[0], b, layers)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    step()
    if device == "cuda":
        torch.cuda.synchronize()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    if device == "cuda":
        torch.cuda.synchronize()
    return steps / (time.perf_counter() - t)


@torch.no_grad()
def infer_rate(cfg: ReachNetConfig, take, device: str) -> float:
    torch.manual_seed(0)
    model = ReachNet(cfg).to(device).eval()
    b = _to(take_batch(take, np.arange(take.n_frames), np.arange(2)), device)
    model(b)
    if device == "cuda":
        torch.cuda.synchronize()
    t = time.perf_counter()
    model(b)
    if device == "cuda":
        torch.cuda.synchronize()
    return take.n_frames / (time.perf_counter() - t)


def main(device: str = "cpu") -> dict:
    torch.manual_seed(0)
    out: dict = {
        "device": torch.cuda.get_device_name() if device == "cuda" else "cpu",
        "threads": torch.get_num_threads(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        takes = {f"t{i}": ("train", "room_a" if i % 2 else "room_b") for i in range(10)}
        root = write_tokens(Path(tmp), takes, n_frames=91, body_dim=256, hand_dim=256)
        t = time.perf_counter()
        loaded = load_tokens(root, ("train",))
        dt = time.perf_counter() - t
        rows = sum(x.n_frames * len(x.cameras) for x in loaded)
        out["token_load_rows_per_s"] = rows / dt
        sampler = WindowSampler(loaded, 4, 4, torch.Generator().manual_seed(0))
        t = time.perf_counter()
        for _ in range(20):
            sampler(8)
        out["window_batches_per_s"] = 20 / (time.perf_counter() - t)
        demo = ReachNetConfig()
        out["train_demo_n4_steps_per_s"] = train_rate(demo, loaded, 4, 8, device, 10)
        out["train_demo_n2_steps_per_s"] = train_rate(demo, loaded, 2, 8, device, 10)
        seq = dense_take(take_rows("inf", n_frames=64, n_cams=2, body_dim=256, hand_dim=256), "inf")
        out["infer_demo_frames_per_s"] = infer_rate(demo, seq, device)
        paper = ReachNetConfig.paper()
        big = [
            dense_take(take_rows(f"p{i}", n_frames=8, n_cams=2, body_dim=256, hand_dim=1024, seed=i), f"p{i}")
            for i in range(2)
        ]
        out["train_paper_n2_steps_per_s"] = train_rate(paper, big, 2, 8, device, 2 if device == "cpu" else 10)
        seq_p = dense_take(take_rows("pinf", n_frames=64, n_cams=2, body_dim=256, hand_dim=1024), "pinf")
        out["infer_paper_frames_per_s"] = infer_rate(paper, seq_p, device)
    return {k: round(v, 2) if isinstance(v, float) else v for k, v in out.items()}


if __name__ == "__main__":
    dev = sys.argv[sys.argv.index("--device") + 1] if "--device" in sys.argv else "cpu"
    res = main(dev)
    print(json.dumps(res, indent=2))
    if "--write" in sys.argv:
        name = "reach_net.json" if dev == "cpu" else f"reach_net_{dev}.json"
        (Path(__file__).parent / "results" / name).write_text(json.dumps(res, indent=2) + "\n")
