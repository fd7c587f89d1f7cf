"""Benchmark of the perception stand-ins' inference (frames/s on this machine's CPU).

Usage: python bench/bench_perception.py [--write]   (results: bench/results/perception.json)

Models at their default (demo) configs with random weights — speed does not depend on the
weights: the person detector on 640x480 room frames, the body backend (detector + body model,
two passes) on room frames, the chest hand detector on 384² fisheye frames, and the hand
regressor on 64² crops (and its paper config on 256² crops).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception import hand_regressor as hr
from reach.perception.backends import ReachBody
from reach.perception.run import PretrainSettings


def rate(fn, n: int, repeats: int = 3) -> float:
    fn()  # warm-up
    best = min(_timed(fn) for _ in range(repeats))
    return n / best


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> dict:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    cfg = PretrainSettings()
    room = rng.integers(0, 255, (32, 480, 640, 3), np.uint8)
    chest = rng.integers(0, 255, (32, 384, 384, 3), np.uint8)
    person = det.CenterDetector(cfg.person_detector).eval()
    body = ReachBody(person, bm.BodyNet(cfg.body).eval(), score_min=0.0)
    hand_det = det.CenterDetector(cfg.hand_detector).eval()
    reg = hr.HandRegressor(cfg.hand_regressor).eval()
    crops = rng.integers(0, 255, (64, reg.cfg.input_size, reg.cfg.input_size, 3), np.uint8)
    paper = hr.HandRegressor(hr.HandRegressorConfig.paper()).eval()
    crops_paper = rng.integers(0, 255, (8, 256, 256, 3), np.uint8)
    left = np.zeros(64, bool)
    out = {
        "threads": torch.get_num_threads(),
        "person_detector_frames_per_s": rate(lambda: det.detect(person, room), len(room)),
        "body_backend_frames_per_s": rate(lambda: body(room), len(room)),
        "hand_detector_frames_per_s": rate(lambda: det.detect(hand_det, chest), len(chest)),
        "hand_regressor_crops_per_s": rate(lambda: hr.predict(reg, crops, left), len(crops)),
        "hand_regressor_paper_crops_per_s": rate(lambda: hr.predict(paper, crops_paper, left[:8]), 8, repeats=1),
    }
    return {k: round(v, 1) if isinstance(v, float) else v for k, v in out.items()}


if __name__ == "__main__":
    res = main()
    print(json.dumps(res, indent=2))
    if "--write" in sys.argv:
        path = Path(__file__).parent / "results" / "perception.json"
        path.write_text(json.dumps(res, indent=2) + "\n")
