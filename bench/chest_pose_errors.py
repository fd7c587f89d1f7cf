"""Chest-camera rotation error by pose source and per video, from a pipeline's outputs.

Reads ``<root>/chest_pose`` (``reach chest-pose``) and ``<root>/truth`` and prints, over every
posed frame of every chest video: the per-frame geodesic error against the truth grouped by the
pose's ``source`` (``sfm``, ``interp``, ``pnp``, ``rig``) and by ``marker_gap_s`` > 0.5 s, then
each video's median and the mean of those medians (``chest_rot_deg_all`` of
``reports/metrics/annotation.json``).

    python bench/chest_pose_errors.py [--root pipeline] [--worst 10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from reach.artifacts.chest_pose import read_chest_poses
from reach.artifacts.truth import read_truth_frames
from reach.geometry.rotations import geodesic_angle


def main(root: Path, worst: int) -> None:
    videos, by_group = [], {}
    for take_dir in sorted(p for p in (root / "chest_pose").iterdir() if p.is_dir()):
        take = take_dir.name
        truth, poses = read_truth_frames(root / "truth", take), read_chest_poses(root / "chest_pose", take)
        for side in ("left", "right"):
            st = truth["camera"] == f"chest_{side}"
            true = dict(zip(truth["frame"][st].tolist(), truth["cam_from_world"][st]))
            sel = poses["camera"] == side
            est, source, gap = poses["cam_from_world"][sel], poses["source"][sel], poses["marker_gap_s"][sel]
            ok = np.isfinite(est).all((1, 2)) & np.array([int(f) in true for f in poses["frame"][sel]])
            if not ok.any():
                continue
            T = np.stack([true[int(f)] for f in poses["frame"][sel][ok]])
            err = np.degrees(geodesic_angle(est[ok][:, :3, :3], T[:, :3, :3]))
            videos.append((take, side, float(np.median(err)), int(ok.sum())))
            for s in np.unique(source[ok]):
                by_group.setdefault(str(s), []).extend(err[source[ok] == s])
            by_group.setdefault("marker_gap_s > 0.5", []).extend(err[gap[ok] > 0.5])
    print("| frames | n | median (deg) | mean (deg) | p90 (deg) |\n|---|---:|---:|---:|---:|")
    for g, e in by_group.items():
        print(f"| {g} | {len(e)} | {np.median(e):.2f} | {np.mean(e):.2f} | {np.percentile(e, 90):.2f} |")
    print(f"\nmean of the {len(videos)} per-video medians: {np.mean([v[2] for v in videos]):.3f} deg; worst:")
    for take, side, med, n in sorted(videos, key=lambda v: -v[2])[:worst]:
        print(f"  {take} {side:5s} median {med:.2f} deg over {n} frames")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("pipeline"))
    ap.add_argument("--worst", type=int, default=10)
    a = ap.parse_args()
    main(a.root, a.worst)
