"""How often REACH-Net's room views put a hand on the person's other side, before and after
``tokens.sides: room`` (:func:`reach.tokens.build.view_sides`), against the twin's truth.

Usage: python bench/view_sides.py [--tokens pipeline/tokens] [--captures pipeline/captures]
       [--truth pipeline/truth] [--body2d pipeline/body2d] [--out F.json]

Per split, over the (reference frame, room camera) pairs of the tokens whose two true wrists
project more than 30 px apart: the share whose detected wrist keypoints are nearer the true
wrists of their own side than of the other (``detected``), the same after the labels that
:func:`view_sides` trades (``room``), and the best any choice between a frame's two agreed
labellings could do (``agreed_bound``: what is left is the agreement across views, which wrong
keypoints defeat, not the choice of the person's side).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from reach.artifacts.body2d import read_body2d
from reach.artifacts.truth import read_truth_frames, read_truth_hands
from reach.body.coco import WRIST
from reach.io.capture import load_capture
from reach.synth.truth import interp_at
from reach.tokens.build import view_sides
from reach.tokens.dataset import load_tokens

APART_PX = 30.0
CONF_MIN = 0.3  # tokens.conf_min


def take_counts(take, captures: Path, truth: Path, body2d: dict) -> dict[str, int]:
    """Counts of one take's decided view-frames: ``n``, ``detected``, ``room``, ``agreed_bound``."""
    cap = load_capture(captures / take.take)
    frames, hands = read_truth_frames(truth, take.take), read_truth_hands(truth, take.take)
    cams = [cap.room_camera(c) for c in take.cameras]
    kps = []
    for c, cam_id in enumerate(take.cameras):
        sel = np.flatnonzero((body2d["take"] == take.take) & (body2d["camera"] == cam_id))
        row = dict(zip(body2d["frame"][sel].tolist(), sel.tolist()))
        kp = np.full((take.n_frames, 17, 3), np.nan)
        kp[..., 2] = 0.0
        for i, f in enumerate(take.frames[:, c]):
            if int(f) in row:
                kp[i] = body2d["keypoints"][row[int(f)]]
        kps.append(kp)
    trade = view_sides(cams, kps, CONF_MIN)
    right = np.zeros((take.n_frames, len(cams)), bool)
    decided = np.zeros_like(right)
    for c, (cam_id, cam) in enumerate(zip(take.cameras, cams)):
        sel = frames["camera"] == cam_id
        t_of = dict(zip(frames["frame"][sel].tolist(), frames["time"][sel]))
        t = np.array([t_of.get(int(f), np.nan) for f in take.frames[:, c]])
        have = np.isfinite(t)
        true = [
            cam.project(interp_at(hands["time"], hands[f"{s}_joints"], np.nan_to_num(t))[:, 0])
            for s in ("left", "right")
        ]
        wl, wr = kps[c][:, WRIST["left"], :2], kps[c][:, WRIST["right"], :2]
        keep = np.linalg.norm(wl - true[0], axis=1) + np.linalg.norm(wr - true[1], axis=1)
        swap = np.linalg.norm(wl - true[1], axis=1) + np.linalg.norm(wr - true[0], axis=1)
        decided[:, c] = have & np.isfinite(keep) & (np.linalg.norm(true[0] - true[1], axis=1) > APART_PX)
        right[:, c] = keep < swap
    n = decided.sum(1)
    room_right = (right ^ trade) & decided
    flipped = (~right ^ trade) & decided  # every view of the frame traded the other way
    return {
        "n": int(n.sum()),
        "detected": int((right & decided).sum()),
        "room": int(room_right.sum()),
        "agreed_bound": int(np.maximum(room_right.sum(1), flipped.sum(1)).sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tokens", type=Path, default=Path("pipeline/tokens"))
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--body2d", type=Path, default=Path("pipeline/body2d"))
    ap.add_argument("--out", type=Path, default=Path("bench/results/view_sides.json"))
    a = ap.parse_args()
    body2d = read_body2d(a.body2d, columns=["take", "camera", "frame", "keypoints"])
    result = {}
    for split in ("train", "val", "test"):
        counts = [take_counts(t, a.captures, a.truth, body2d) for t in load_tokens(a.tokens, (split,))]
        total = {k: sum(c[k] for c in counts) for k in counts[0]}
        result[split] = {"view_frames": total["n"]} | {
            f"right_side_{k}": total[k] / max(total["n"], 1) for k in ("detected", "room", "agreed_bound")
        }
        print(split, json.dumps(result[split]), flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
