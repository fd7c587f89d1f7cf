"""Benchmark of `reach synth`: one take at the params.yaml scale, frames/s per camera type and
peak memory (ru_maxrss), one torch thread (as each synth worker runs); and the motion simulation
of a 60 s take alone (target: under 2 s).

Usage: python bench/bench_synth.py [out.json]   (default bench/results/synth.json)
"""

from __future__ import annotations

import json
import resource
import sys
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


def main(out: Path) -> dict:
    torch.set_num_threads(1)
    params = load_params("params.yaml")
    cfg = params.synth
    plan = plan_takes(cfg, params.base.seed)[0]
    room = _rooms(cfg, params.base.seed)[plan.room_index]
    subject = make_subjects(cfg.n_subjects, params.base.seed)[plan.subject_index]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = write_take(plan, cfg, room, subject, Path(tmp) / "captures", Path(tmp) / "truth")
        total = time.perf_counter() - t0
    t0 = time.perf_counter()  # the motion alone: a 60 s take of every activity at 30 FPS (target: < 2 s)
    simulate_take(
        make_room(1, 0), make_subjects(2, 9)[0], list(ACTIVITIES), fps=30, duration_s=60.0, rng=np.random.default_rng(0)
    )
    simulate_60s = time.perf_counter() - t0
    room_f = sum(n for c, (n, _) in summary["timings"].items() if not c.startswith("chest"))
    room_s = sum(s for c, (_, s) in summary["timings"].items() if not c.startswith("chest"))
    chest_f = sum(n for c, (n, _) in summary["timings"].items() if c.startswith("chest"))
    chest_s = sum(s for c, (_, s) in summary["timings"].items() if c.startswith("chest"))
    result = {
        "room_resolution": f"{cfg.room_width}x{cfg.room_height}",
        "chest_resolution": f"{cfg.chest_size}x{cfg.chest_size}",
        "room_frames_per_s": room_f / room_s,
        "chest_frames_per_s": chest_f / chest_s,
        "take_seconds": total,
        "simulate_60s_take_seconds": simulate_60s,
        "takes_in_params": cfg.n_subjects * cfg.takes_per_subject,
        "estimated_synth_seconds_2_workers": total * cfg.n_subjects * cfg.takes_per_subject / 2,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("bench/results/synth.json"))
