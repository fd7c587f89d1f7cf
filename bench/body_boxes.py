"""Where the body model's room-view wrists go wrong: the box it is cropped at.

Usage: python bench/body_boxes.py [--captures pipeline/captures] [--truth pipeline/truth]
       [--weights models/perception] [--splits val,test] [--stride 2] [--out F.json]

The frozen body model (``perception.weights``) on the room views of the twin's held-out people,
every ``stride``-th frame where the person is in view and the person detector fires, cropped at
each of these boxes:

* ``truth``: the true person box (:func:`reach.perception.body_data.visible_person_box`, what the
  body model is trained on), the bound of any box rule;
* ``detector``: the person detector's box, the body backend's (``reach.perception.backends.ReachBody``);
* ``keypoints``: a second pass at the box of the first pass's keypoints
  (``reach.perception.backends.box_from_keypoints``), the body backend's before the visible-box rule;
* ``segmentation``: a second pass at the box of the first pass's segmentation
  (:func:`segmentation_box`).

Per rule: the share of boxes at IoU ≥ 0.5 with the true box, PCK@0.1 over the 17 keypoints and
the wrists' error, median and 75th percentile, in ‰ of the longer side of the box around the
person's projected joints (so that the twin's 2080 px and a 640 px corpus compare).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from reach.body.coco import WRIST
from reach.io.capture import find_captures, load_capture
from reach.io.video import read_frames
from reach.params import load_params
from reach.perception import body_data as bd
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception.backends import box_from_keypoints
from reach.perception.background import room_backgrounds
from reach.perception.run import load_models
from reach.split import assign_splits

RULES = ("truth", "detector", "keypoints", "segmentation")
SCORE_MIN = 0.3  # body2d.person_score_min


def segmentation_box(seg: np.ndarray, regions: np.ndarray, crop_hw: tuple[int, int]) -> np.ndarray:
    """Person box ``(B, 4)`` xyxy image px around the person pixels (any class but background) of
    the body model's segmentation ``seg (B, Hc/2, Wc/2)`` over its crop ``regions (B, 4)`` (a
    segmentation cell spans ``SEG_STRIDE`` crop px); NaN where fewer than 4 cells show the person."""
    out = np.full((len(seg), 4), np.nan)
    s = bm.SEG_STRIDE
    for i, (cells, region) in enumerate(zip(seg, regions)):
        ys, xs = np.nonzero(cells > 0)
        if len(xs) < 4:
            continue
        lo = np.array([s * xs.min() - 0.5, s * ys.min() - 0.5])
        hi = np.array([s * (xs.max() + 1) - 0.5, s * (ys.max() + 1) - 0.5])
        out[i] = np.concatenate([bm.crop_to_image(region, crop_hw, lo), bm.crop_to_image(region, crop_hw, hi)])
    return out


def _fill(box: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(box).all(1, keepdims=True), box, fallback)


@torch.no_grad()
def take_errors(models: dict, cap_dir: Path, truth_dir: Path, background: dict, stride: int) -> dict:
    """One take's per-rule ``keypoint`` errors ``(n, 17)`` and ``iou (n,)``, and ``scale (n,)``."""
    detector, body = models["person_detector"][0], models["body"][0]
    cap = load_capture(cap_dir)
    labels = bd.room_labels(truth_dir, stride)
    out: dict = {r: {"err": [], "iou": []} for r in RULES}
    out["scale"] = []
    for cam_id, cam, truth in bd.camera_truths(cap, truth_dir, stride):
        uv, joint_box = truth.uv, truth.joint_box
        true = np.array([bd.true_person_box(labels[(cam_id, int(f))], j) for j, f in zip(joint_box, truth.frames)])
        images = read_frames(cap.room_videos[cam_id], truth.frames)
        box, score = det.detect(detector, images, background[(cap.take.take_id, cam_id)])
        keep = np.isfinite(true).all(1) & (score[:, 0] >= SCORE_MIN)
        if not keep.any():
            continue
        images, true, box, joint_box = images[keep], true[keep], box[keep, 0], joint_box[keep]
        first = bm.predict_frames(body, images, box)
        boxes = {
            "truth": true,
            "detector": box,
            "keypoints": _fill(box_from_keypoints(first.keypoints, SCORE_MIN, cam.width, cam.height), box),
            "segmentation": _fill(segmentation_box(first.seg, first.regions, body.cfg.crop_hw), box),
        }
        for rule, b in boxes.items():
            kp = first.keypoints if rule == "detector" else bm.predict_frames(body, images, b).keypoints
            out[rule]["err"].append(np.linalg.norm(kp[..., :2] - uv[keep, : bm.N_KEYPOINTS], axis=-1))
            out[rule]["iou"].append(det.box_iou(b, true))
        out["scale"].append((joint_box[:, 2:] - joint_box[:, :2]).max(1))
    return out


def summarise(parts: list[dict]) -> dict:
    """Per rule: ``n``, ``iou50``, ``pck10``, ``wrist_median_permille``, ``wrist_p75_permille``."""
    scale = np.concatenate([s for p in parts for s in p["scale"]])
    result = {}
    for rule in RULES:
        err = np.concatenate([e for p in parts for e in p[rule]["err"]]) / scale[:, None]
        iou = np.concatenate([i for p in parts for i in p[rule]["iou"]])
        wrist = 1000 * err[:, [WRIST["left"], WRIST["right"]]]
        result[rule] = {
            "n": int(len(err)),
            "iou50": float(np.mean(iou >= 0.5)),
            "pck10": float(np.mean(np.where(np.isfinite(err), err < 0.1, False))),
            "wrist_median_permille": float(np.nanmedian(wrist)),
            "wrist_p75_permille": float(np.nanpercentile(wrist, 75)),
        }
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--weights", type=Path, default=Path("models/perception"))
    ap.add_argument("--splits", default="val,test")
    ap.add_argument("--params", type=Path, default=Path("params.yaml"), help="the split is params.yaml's")
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("bench/results/body_boxes.json"))
    args = ap.parse_args()
    dirs = find_captures(args.captures)
    subjects = {d.name: load_capture(d).subject.subject_id for d in dirs}
    cfg = load_params(args.params)
    s = cfg.split
    splits = assign_splits(list(subjects.values()), s.n_val, s.n_test, method=s.method, seed=cfg.base.seed)
    wanted = set(args.splits.split(","))
    pairs = [(d, args.truth / d.name) for d in dirs if splits[subjects[d.name]] in wanted]
    models = load_models(args.weights)
    background = room_backgrounds(dirs)  # every take's frames, as body2d builds them
    result = summarise([take_errors(models, d, t, background, args.stride) for d, t in pairs])
    print("| box | n | IoU ≥ 0.5 | PCK@0.1 | wrist median (‰) | wrist p75 (‰) |\n|---|---:|---:|---:|---:|---:|")
    for rule, r in result.items():
        print(
            f"| {rule} | {r['n']} | {r['iou50']:.3f} | {r['pck10']:.3f} | "
            f"{r['wrist_median_permille']:.1f} | {r['wrist_p75_permille']:.1f} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"splits": sorted(wanted), "stride": args.stride, "rules": result}, indent=2) + "\n")


if __name__ == "__main__":
    main()
