"""How often the body keypoints name left and right the other way round, against the twin's truth.

Usage: python bench/body_sides.py [--captures pipeline/captures] [--truth pipeline/truth]
       [--body2d pipeline/body2d] [--out F.json]

Per room camera frame with the shoulders and hips detected (confidence >= 0.3) and told apart
(the nearer labelling's pixel error under 0.6 of the other's), a detection is *mirrored* when
trading every left and right keypoint brings the shoulders and hips nearer the truth's
projected body joints. Reported overall and binned by where the camera stands relative to the
person's front (the truth's ``(left - right) x up``, horizontal angle to the camera), which
shows whether the detector takes a person seen from the front for one seen from behind. What
the triangulation makes of it (wrists nearer the other side's true wrist) is
``wrist_wrong_side_share`` of ``reports/metrics/annotation.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from reach.artifacts.body2d import read_body2d, rows_by_camera
from reach.artifacts.truth import read_truth_frames, read_truth_hands
from reach.body.coco import MIRROR, NAMES, left_axis
from reach.io.capture import find_captures, load_capture
from reach.synth.truth import interp_at

TORSO = [NAMES.index(f"{s}_{p}") for p in ("shoulder", "hip") for s in ("left", "right")]
FACING_BINS = ((0, 45), (45, 90), (90, 135), (135, 180.001))  # degrees between front and camera


def view_rows(captures: Path, truth: Path, body2d: dict) -> np.ndarray:
    """``(N, 2)``: per decided room camera frame, the camera's angle from the person's front
    (degrees) and whether the detection is mirrored (0 / 1)."""
    rows = []
    for take_dir in find_captures(captures):
        cap = load_capture(take_dir)
        take = cap.take.take_id
        frames, hands = read_truth_frames(truth, take), read_truth_hands(truth, take)
        by_cam = rows_by_camera(body2d, take)
        for cam_id in cap.room_camera_ids:
            cam, det = cap.room_camera(cam_id), by_cam.get(cam_id)
            if det is None:
                continue
            sel = frames["camera"] == cam_id
            t_of = dict(zip(frames["frame"][sel].tolist(), frames["time"][sel]))
            keep = [i for i, f in enumerate(det["frame"]) if int(f) in t_of]
            if not keep:
                continue
            t = np.array([t_of[int(det["frame"][i])] for i in keep])
            joints = interp_at(hands["time"], hands["body_joints"], t)[:, :17]
            uv = cam.project(joints.reshape(-1, 3)).reshape(len(t), 17, 2)
            kp = det["keypoints"][keep].astype(float)
            seen = (kp[:, TORSO, 2] >= 0.3).all(1)
            as_is = np.linalg.norm(kp[:, TORSO, :2] - uv[:, TORSO], axis=-1).sum(1)
            traded = np.linalg.norm(kp[:, MIRROR][:, TORSO, :2] - uv[:, TORSO], axis=-1).sum(1)
            decided = seen & (np.minimum(as_is, traded) < 0.6 * np.maximum(as_is, traded))
            forward = np.cross(left_axis(joints), [0.0, 0.0, 1.0])[:, :2]
            to_cam = cam.center[None, :2] - joints[:, TORSO[:2]].mean(1)[:, :2]
            cos = np.sum(forward * to_cam, 1) / (np.linalg.norm(forward, axis=1) * np.linalg.norm(to_cam, axis=1))
            angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
            rows += list(zip(angle[decided], (traded < as_is)[decided].astype(float)))
    return np.array(rows, float).reshape(-1, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--body2d", type=Path, default=Path("pipeline/body2d"))
    ap.add_argument("--out", type=Path, default=Path("bench/results/body_sides.json"))
    args = ap.parse_args()
    rows = view_rows(args.captures, args.truth, read_body2d(args.body2d))
    res: dict = {"frames": len(rows), "mirrored_share": float(rows[:, 1].mean()) if len(rows) else float("nan")}
    for lo, hi in FACING_BINS:
        m = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        res[f"mirrored_share_camera_{lo}_{int(hi)}_deg_from_front"] = float(rows[m, 1].mean()) if m.any() else None
        res[f"frames_camera_{lo}_{int(hi)}_deg_from_front"] = int(m.sum())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
