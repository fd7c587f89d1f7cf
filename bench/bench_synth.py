"""Benchmark of `reach synth`: the first takes of one room at the params.yaml scale (or at
other camera resolutions) as one synth worker renders them (one torch thread; the room
cameras' static layers are rendered for the first take and reused), frames/s and pixels/s per
camera and per camera type, seconds per take and peak memory (ru_maxrss); and the motion
simulation of a 60 s take alone (target: under 2 s).

Usage: python bench/bench_synth.py [--room WxH] [--chest N] [--takes N] [--out out.json]
       (default: params.yaml's resolutions, bench/results/synth.json)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from reach.params import load_params
from reach.synth.activities import ACTIVITIES, simulate_take
from reach.synth.people import make_subjects
from reach.synth.rooms import make_room
from reach.synth.twin import _rooms, plan_takes, write_take


def main(out: Path, room_size: tuple[int, int] | None = None, chest_size: int | None = None, n_takes: int = 2) -> dict:
    torch.set_num_threads(1)
    params = load_params("params.yaml")
    cfg = params.synth
    if room_size is not None:
        cfg = dataclasses.replace(cfg, room_width=room_size[0], room_height=room_size[1])
    if chest_size is not None:
        cfg = dataclasses.replace(cfg, chest_size=chest_size)
    plans = plan_takes(cfg, params.base.seed)
    plans = [p for p in plans if p.room_index == plans[0].room_index][:n_takes]  # one room: as a worker sees them
    rooms = _rooms(cfg, params.base.seed)
    subjects = make_subjects(cfg.n_subjects, params.base.seed)
    take_seconds, timings = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for plan in plans:
            t0 = time.perf_counter()
            summary = write_take(
                plan, cfg, rooms[plan.room_index], subjects[plan.subject_index], Path(tmp) / "c", Path(tmp) / "t"
            )
            take_seconds.append(time.perf_counter() - t0)
            for cam, (frames, seconds) in summary["timings"].items():
                f0, s0 = timings.get(cam, (0, 0.0))
                timings[cam] = (f0 + frames, s0 + seconds)
    t0 = time.perf_counter()  # the motion alone: a 60 s take of every activity at 30 FPS (target: < 2 s)
    simulate_take(
        make_room(1, 0), make_subjects(2, 9)[0], list(ACTIVITIES), fps=30, duration_s=60.0, rng=np.random.default_rng(0)
    )
    simulate_60s = time.perf_counter() - t0
    cameras = {}
    for cam, (frames, seconds) in timings.items():
        w, h = (cfg.chest_size, cfg.chest_size) if cam.startswith("chest") else (cfg.room_width, cfg.room_height)
        cameras[cam] = {"frames": frames, "seconds": seconds, "frames_per_s": frames / seconds}
        cameras[cam]["pixels_per_s"] = w * h * cameras[cam]["frames_per_s"]
    kinds = {
        "room": [c for c in cameras if not c.startswith("chest")],
        "chest": [c for c in cameras if c.startswith("chest")],
    }
    per_kind = {}
    for kind, names in kinds.items():
        frames, seconds = sum(cameras[c]["frames"] for c in names), sum(cameras[c]["seconds"] for c in names)
        px = cfg.chest_size**2 if kind == "chest" else cfg.room_width * cfg.room_height
        per_kind[f"{kind}_frames_per_s"] = frames / seconds
        per_kind[f"{kind}_pixels_per_s"] = px * frames / seconds
    result = {
        "room_resolution": f"{cfg.room_width}x{cfg.room_height}",
        "chest_resolution": f"{cfg.chest_size}x{cfg.chest_size}",
        **per_kind,
        "cameras": cameras,
        "take_seconds": take_seconds,
        "simulate_60s_take_seconds": simulate_60s,
        "takes_in_params": cfg.n_subjects * cfg.takes_per_subject,
        "estimated_synth_seconds_2_workers": float(np.mean(take_seconds)) * cfg.n_subjects * cfg.takes_per_subject / 2,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return result


def _size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--room", type=_size, help="room camera resolution WxH (default: params.yaml)")
    ap.add_argument("--chest", type=int, help="chest camera size N (NxN; default: params.yaml)")
    ap.add_argument("--takes", type=int, default=2, help="takes of the first room to render (default 2)")
    ap.add_argument("--out", type=Path, default=Path("bench/results/synth.json"))
    args = ap.parse_args()
    main(args.out, args.room, args.chest, args.takes)
