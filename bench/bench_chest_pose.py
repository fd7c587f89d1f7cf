"""Benchmark of `reach chest-pose`: frames/s of the marker and SfM steps per chest video, the
time for all chest videos of the demo twin, and the accuracy against the twin's truth.

Runs :func:`reach.annotate.chest_pose.estimate_chest_trajectory` on every chest video of the
takes under ``--captures`` (default ``pipeline/captures``), one after the other in this process
with one OpenCV/torch/COLMAP thread (as each chest-pose worker runs); the time of the stage with
``W`` workers is estimated as the sum over videos divided by ``W``. With ``--truth`` (default: the
``truth`` folder beside the captures, if there) it also reports ATE / rotation error per video.

Usage: python bench/bench_chest_pose.py [--captures DIR] [--truth DIR] [--takes N] [--no-track] [--write]
       (--no-track: interpolate between keyframes, ``track_frames=False``;
        --write: also write bench/results/chest_pose.json)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.annotate.chest_pose import estimate_chest_trajectory, trajectory_errors
from reach.io.capture import CHEST_SIDES, find_captures, load_capture
from reach.io.shards import read_arrays
from reach.params import ChestPoseParams

WORKERS = 2  # the demo machine's cores


def truth_poses(truth: Path, take_id: str, side: str, n: int) -> np.ndarray:
    fr = read_arrays(truth / take_id / "frames", ["camera", "frame", "cam_from_world"])
    sel = fr["camera"] == f"chest_{side}"
    T = np.full((n, 4, 4), np.nan)
    T[fr["frame"][sel]] = fr["cam_from_world"][sel]
    return T


def main(captures: Path, truth: Path | None, takes: int | None, write: bool, track: bool = True) -> dict:
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    opts = ChestPoseParams(workers=1, track_frames=track)
    dirs = find_captures(captures)[:takes]
    per_video, frames, t_markers, t_sfm, t_total, t_cpu = [], 0, 0.0, 0.0, 0.0, 0.0
    for d in dirs:
        cap = load_capture(d)
        for side in CHEST_SIDES:
            t0 = time.perf_counter()
            tr = estimate_chest_trajectory(
                cap.chest_videos[side],
                cap.calibration.chest_cameras[side],
                cap.calibration.markers,
                None,
                cap.take.nominal_chest_fps,
                opts,
            )
            dt = time.perf_counter() - t0
            n = len(tr.source)
            row = {
                "take": cap.take.take_id,
                "camera": side,
                "frames": n,
                "seconds": round(dt, 2),
                "cpu_seconds": round(tr.summary["seconds"]["cpu"], 2),
                "sources": tr.summary["sources"],
                "sfm_models": len(tr.summary["sfm"]["models"]),
            }
            if truth is not None:
                e = trajectory_errors(tr.cam_from_world, truth_poses(truth, cap.take.take_id, side, n))
                row.update(
                    ate_mm=round(e["ate_mm"], 1),
                    rot_deg_median=round(e["rot_deg_median"], 2),
                    rot_deg_mean=round(e["rot_deg_mean"], 2),
                    posed_frac=round(e["n"] / n, 3),
                )
            per_video.append(row)
            print(json.dumps(row), flush=True)
            frames += n
            t_markers += tr.summary["seconds"]["markers"]
            t_sfm += tr.summary["seconds"]["sfm"]
            t_total += dt
            t_cpu += tr.summary["seconds"]["cpu"]
    result = {
        "videos": len(per_video),
        "frames": frames,
        "frames_per_s": frames / t_total,
        "marker_frames_per_s": frames / t_markers,
        "sfm_frames_per_s": frames / t_sfm,
        "seconds_total_1_worker": round(t_total, 1),
        f"estimated_stage_seconds_{WORKERS}_workers": round(t_total / WORKERS, 1),
        "cpu_seconds_total": round(t_cpu, 1),
        f"estimated_stage_seconds_{WORKERS}_idle_cores": round(t_cpu / WORKERS, 1),
        "options": dataclasses.asdict(opts),
        "timing": "one pass, one thread per video, on a shared machine: wall times are noisy; the CPU time "
        "of the single-threaded work is what an idle core would take",
        "per_video": per_video,
    }
    if truth is not None:
        ok = [r for r in per_video if np.isfinite(r["ate_mm"])]
        result["ate_mm_max"] = max(r["ate_mm"] for r in ok)
        result["rot_deg_median_max"] = max(r["rot_deg_median"] for r in ok)
        result["posed_frac_min"] = min(r["posed_frac"] for r in per_video)
    summary = {k: v for k, v in result.items() if k != "per_video"}
    print(json.dumps(summary, indent=2))
    if write:
        out = Path("bench/results/chest_pose.json")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=None)
    ap.add_argument("--takes", type=int, default=None)
    ap.add_argument("--no-track", action="store_true", help="interpolate between keyframes (track_frames=False)")
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    truth = args.truth
    if truth is None and (args.captures.parent / "truth").is_dir():
        truth = args.captures.parent / "truth"
    main(args.captures, truth, args.takes, args.write, track=not args.no_track)
