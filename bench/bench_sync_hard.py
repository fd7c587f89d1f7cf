"""Strobe sync on harder twin captures than the default: clocks drifting up to ``--drift-ppm``
(200) and ``--drop-rate`` (3 %) of frames dropped, rendered by the twin itself (``reach synth``
at the repository's params with those two values, ``--takes`` takes at ``--width`` ×
``--height`` room frames and ``--chest``² chest frames, the defaults' sizes), then synchronised as ``reach sync`` does. Reports per take and camera
the worst frame's sync error (ms; the reference camera left out), the cameras that failed with
their reasons, and how the reported drift uncertainty compares with the drift's true error.

    python bench/bench_sync_hard.py --out bench/results/sync_hard.json [--takes 12]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from reach.annotate.accuracy import sync_errors_ms
from reach.artifacts.sync import read_time_model
from reach.artifacts.truth import read_truth_clocks
from reach.io.capture import find_captures
from reach.params import load_params
from reach.stages.sync import sync_takes
from reach.synth.twin import run_synth


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/sync_hard.json"))
    ap.add_argument("--takes", type=int, default=12)
    ap.add_argument("--drift-ppm", type=float, default=200.0)
    ap.add_argument("--drop-rate", type=float, default=0.03)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--chest", type=int, default=384)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--keep", type=Path, default=None, help="render into this directory and keep it (default: a temporary one)"
    )
    args = ap.parse_args(argv)
    cfg = load_params(Path("params.yaml"))
    synth = dataclasses.replace(
        cfg.synth,
        n_subjects=args.takes,
        takes_per_subject=1,
        max_drift_ppm=args.drift_ppm,
        drop_rate=args.drop_rate,
        room_width=args.width,
        room_height=args.height,
        chest_size=args.chest,
    )
    split = dataclasses.replace(cfg.split, n_val=1, n_test=1)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        if not (root / "captures").is_dir():  # a kept render is synchronised again as it is
            run_synth(
                synth,
                split,
                args.seed,
                captures=root / "captures",
                truth=root / "truth",
                stats=root / "stats.json",
                figure=root / "sheet.png",
                workers=cfg.sync.workers,
            )
        t_synth = time.perf_counter() - t0
        takes = find_captures(root / "captures")
        sync_takes(takes, root / "sync", cfg.sync)
        per_take, z, failed = {}, [], {}
        for take in takes:
            model = read_time_model(root / "sync", take.name)
            truth = read_truth_clocks(root / "truth", take.name)
            per_take[take.name] = {
                c: (None if not np.isfinite(v) else round(v, 4)) for c, v in sync_errors_ms(model, truth).items()
            }
            ref = truth["cameras"][model["reference"]]
            for cam, entry in model["cameras"].items():
                if entry["status"] != "ok":
                    failed[f"{take.name}/{cam}"] = entry["reason"]
                elif cam != model["reference"]:
                    true = 1e6 * ((1 + 1e-6 * truth["cameras"][cam]["drift_ppm"]) / (1 + 1e-6 * ref["drift_ppm"]) - 1)
                    z.append(abs(entry["drift_ppm"] - true) / entry["drift_sigma_ppm"])
    errors = [v for t in per_take.values() for v in t.values() if v is not None]
    result = {
        "command": " ".join(["python bench/bench_sync_hard.py", *(sys.argv[1:] if argv is None else argv)]),
        "takes": len(per_take),
        "cameras": len(errors) + len(failed),
        "max_drift_ppm": args.drift_ppm,
        "drop_rate": args.drop_rate,
        "worst_frame_error_ms_max": max(errors) if errors else None,
        "worst_frame_error_ms_median": float(np.median(errors)) if errors else None,
        "cameras_failed": failed,
        "drift_error_over_sigma_median": float(np.median(z)) if z else None,
        "drift_error_over_sigma_max": float(np.max(z)) if z else None,
        "synth_s": round(t_synth, 1),
        "per_take": per_take,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "per_take"}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
