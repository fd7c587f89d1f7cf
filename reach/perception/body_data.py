"""Supervision for the room-view body model, the person detector and the chest hand detector,
drawn from the twin's training (or validation) subjects.

This is the stand-in of the public datasets the real models were trained on (COCO, SA-1B,
hand datasets): the twin's truth of the allowed subjects only, never of the test subjects
(:func:`reach.split.require_split`). Per frame:

* room views: the frame downscaled for the person detector with the person box: the box around
  the person's visible label pixels (body and hands; COCO's boxes are of what is visible too), in
  frames where the person is in view (half the projected body joints inside the image); a person
  crop around a jittered box (for training; a quarter of them around the upper body alone) with
  the projected COCO-17 keypoints (crop px) and the label map resampled to the segmentation grid. A box around the projected joints (grown by
  ``BOX_GROWTH``) would hold the legs behind a desk, which no detector sees: the detector then
  learns to box less than its target, and the body model, trained on such boxes, misplaces even
  the visible joints in the smaller boxes a detector gives (``docs/findings.md``);
* chest views: the frame downscaled for the hand detector with the box of each hand's visible
  label pixels (NaN where fewer than ``min_hand_px`` are visible).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from reach.geometry.cameras import PinholeCamera
from reach.io.capture import Capture, load_capture
from reach.io.shards import iter_shard_arrays, read_arrays
from reach.io.video import read_frames
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception.body_model import BOX_GROWTH
from reach.split import require_split
from reach.synth.truth import interp_at

SEG_FROM_LABEL = np.array([0, 1, 2, 3, 0], np.uint8)  # twin labels (bg, body, L, R, object) → seg classes
#: what the room samples' person box encloses (:func:`visible_person_box`); part of the person
#: detector's and body model's cache keys (``reach pretrain``), so a new rule retrains them
PERSON_BOX = "visible label pixels"


@dataclass
class RoomSamples:
    """``frames (N, h, w, 3 | 4)`` detector inputs (:func:`reach.perception.detector.prepare`) and
    ``person_box (N, 4)`` image px (NaN: no person); ``crops (M, Hc, Wc, 3)``, ``keypoints (M, 17, 2)`` crop px (NaN: outside the crop),
    ``seg (M, Hc/2, Wc/2)`` classes, ``crop_regions (M, 4)`` image px (jittered when training),
    ``crop_person_box (M, 4)`` the true (visible) person box, ``keypoints_image (M, 17, 2)`` image px, for
    the M frames with a person in view; ``subject (N,)`` and ``crop_subject (M,)``."""

    frames: np.ndarray
    person_box: np.ndarray
    subject: np.ndarray
    crops: np.ndarray
    keypoints: np.ndarray
    keypoints_image: np.ndarray
    seg: np.ndarray
    crop_regions: np.ndarray
    crop_person_box: np.ndarray
    crop_subject: np.ndarray


@dataclass
class ChestSamples:
    """``frames (N, h, w, 3)`` detector-size chest frames, ``boxes (N, 2, 4)`` (left, right) image
    px (NaN: hand not visible), ``visible_px (N, 2)``, ``subject (N,)``."""

    frames: np.ndarray
    boxes: np.ndarray
    visible_px: np.ndarray
    subject: np.ndarray


def person_box_from_joints(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Person box ``(4,)`` from projected joints ``(K, 2)`` (NaN rows ignored); NaN if fewer than
    half the joints fall inside the image."""
    ok = np.isfinite(uv).all(1)
    inside = ok & (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
    if inside.sum() < 0.5 * len(uv):
        return np.full(4, np.nan)
    lo, hi = uv[ok].min(0), uv[ok].max(0)
    g = BOX_GROWTH * (hi - lo).max()
    return np.array([max(lo[0] - g, 0), max(lo[1] - g, 0), min(hi[0] + g, width - 1), min(hi[1] + g, height - 1)])


@dataclass
class CameraTruth:
    """The twin's truth of one room camera at a frame stride: ``frames (n,)`` its video frame
    indices, ``uv (n, J, 2)`` the person's body joints projected into them (image px) and
    ``joint_box (n, 4)`` their box (:func:`person_box_from_joints`; NaN where the person is out
    of view: fewer than half the joints inside the image)."""

    frames: np.ndarray
    uv: np.ndarray
    joint_box: np.ndarray


def camera_truths(cap: Capture, truth_dir: Path, stride: int) -> Iterator[tuple[str, PinholeCamera, CameraTruth]]:
    """``(camera id, camera, truth)`` for each room camera of the capture ``cap`` (of
    :func:`reach.io.capture.load_capture`), from the take's truth directory ``truth_dir``, at
    every ``stride``-th video frame."""
    hands = read_arrays(truth_dir / "hands", columns=["time", "body_joints"])
    frames = read_arrays(truth_dir / "frames")
    for cam_id in cap.room_camera_ids:
        cam = cap.room_camera(cam_id)
        sel = np.flatnonzero(frames["camera"] == cam_id)
        sel = sel[frames["frame"][sel] % stride == 0]
        joints = interp_at(hands["time"], hands["body_joints"], frames["time"][sel])  # (n, J, 3)
        uv = cam.project(joints.reshape(-1, 3)).reshape(len(sel), -1, 2)
        joint_box = np.array([person_box_from_joints(u, cam.width, cam.height) for u in uv]).reshape(-1, 4)
        yield cam_id, cam, CameraTruth(frames["frame"][sel].astype(int), uv, joint_box)


def room_labels(truth_dir: Path, stride: int) -> dict[tuple[str, int], np.ndarray]:
    """The take's room label maps ``{(camera id, frame): (H, W) uint8}`` at every ``stride``-th frame."""
    out = {}
    for chunk in iter_shard_arrays(truth_dir / "labels" / "room"):
        for c, f, lab in zip(chunk["camera"], chunk["frame"], chunk["label"]):
            if int(f) % stride == 0:
                out[(str(c), int(f))] = lab
    return out


def true_person_box(label: np.ndarray, joint_box: np.ndarray) -> np.ndarray:
    """The person box ``(4,)`` the detector learns and the body model's crops are cut around: the
    :func:`visible_person_box` of the label map where the person is in view (``joint_box (4,)``
    finite, :class:`CameraTruth`), else NaN."""
    return visible_person_box(label) if np.isfinite(joint_box).all() else np.full(4, np.nan)


def visible_person_box(label: np.ndarray) -> np.ndarray:
    """Person box ``(4,)`` xyxy px around the pixels of a label map ``(H, W)`` (twin labels) that
    show the person (body or hands; pixel ``i`` spans ``i ± 0.5``); NaN if none does."""
    ys, xs = np.nonzero(SEG_FROM_LABEL[label] > 0)
    if not len(xs):
        return np.full(4, np.nan)
    return np.array([xs.min() - 0.5, ys.min() - 0.5, xs.max() + 0.5, ys.max() + 0.5])


#: share of the body model's training crops cut around the upper body alone (COCO nose to hips;
#: HRNet's half-body augmentation): a detector that loses a person's legs against the sofa or
#: behind a desk boxes the upper body, and a body model that has only seen whole people in its
#: crops misplaces even the wrists in such a box (``docs/findings.md``)
UPPER_BODY_SHARE = 0.25
UPPER_BODY = slice(0, 13)


def _training_box(box: np.ndarray, uv: np.ndarray, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """A training crop's person box: the true ``box (4,)`` or, for :data:`UPPER_BODY_SHARE` of
    the crops, the box around the projected upper-body keypoints (of ``uv (17, 2)`` image px;
    where half of them are in the image), jittered."""
    if rng.uniform() < UPPER_BODY_SHARE:
        upper = person_box_from_joints(uv[UPPER_BODY], width, height)
        if np.isfinite(upper).all():
            box = upper
    return _jitter(box, rng)


def _jitter(box: np.ndarray, rng: np.random.Generator, shift: float = 0.06, scale: float = 0.1) -> np.ndarray:
    c, wh = 0.5 * (box[:2] + box[2:]), box[2:] - box[:2]
    c = c + rng.uniform(-shift, shift, 2) * wh
    wh = wh * np.exp(rng.uniform(-scale, scale))
    return np.concatenate([c - wh / 2, c + wh / 2])


def room_samples(
    takes: list[tuple[Path, Path]],
    splits: dict,
    allowed: tuple[str, ...],
    body_cfg: bm.BodyNetConfig,
    det_cfg: det.DetectorConfig,
    *,
    stride: int,
    seed: int,
    jitter: bool,
    backgrounds: Mapping[tuple[str, str], np.ndarray] | None = None,
) -> RoomSamples:
    """Room-view samples of ``takes`` (``(capture_dir, truth_dir)`` pairs) at a frame ``stride``;
    ``backgrounds`` ``{(take_id, camera_id): (H, W, 3)}`` (:func:`reach.perception.background.room_backgrounds`)
    when the detector takes them (``det_cfg.background``): ``frames`` then hold the difference channel."""
    if det_cfg.background and backgrounds is None:
        raise ValueError("room_samples: the detector takes backgrounds (DetectorConfig.background); none given")
    rng = np.random.default_rng([seed, 11])
    cols: dict[str, list] = {
        k: []
        for k in (
            "frames",
            "person_box",
            "subject",
            "crops",
            "keypoints",
            "keypoints_image",
            "seg",
            "crop_regions",
            "crop_person_box",
            "crop_subject",
        )
    }
    seg_hw = (body_cfg.crop_hw[0] // bm.SEG_STRIDE, body_cfg.crop_hw[1] // bm.SEG_STRIDE)
    for cap_dir, truth_dir in takes:
        cap = load_capture(cap_dir)
        subject = cap.subject.subject_id
        require_split(splits, subject, allowed, f"perception samples ({cap_dir.name})")
        labels = room_labels(truth_dir, stride)
        for cam_id, cam, truth in camera_truths(cap, truth_dir, stride):
            images = read_frames(cap.room_videos[cam_id], truth.frames)
            uv = truth.uv
            bg = backgrounds[(cap.take.take_id, cam_id)] if det_cfg.background else None
            small, _ = det.prepare(det_cfg, images, bg)
            for k, (image, f) in enumerate(zip(images, truth.frames)):
                label = labels[(cam_id, int(f))]
                box = true_person_box(label, truth.joint_box[k])
                cols["frames"].append(small[k])
                cols["person_box"].append(box)
                cols["subject"].append(subject)
                if not np.isfinite(box).all():
                    continue
                crop = _training_box(box, uv[k, : bm.N_KEYPOINTS], cam.width, cam.height, rng) if jitter else box
                region = bm.crop_box(body_cfg, crop)
                kp = bm.image_to_crop(region, body_cfg.crop_hw, uv[k, : bm.N_KEYPOINTS])
                out = ~((kp >= -0.5) & (kp <= np.array(body_cfg.crop_hw[::-1]) - 0.5)).all(1)
                kp[out] = np.nan
                lab = SEG_FROM_LABEL[label]
                cols["crops"].append(bm.person_crops(image, region[None], body_cfg.crop_hw)[0])
                cols["seg"].append(bm.person_crops(lab, region[None], seg_hw, interpolation=cv2.INTER_NEAREST)[0])
                cols["keypoints"].append(kp)
                cols["keypoints_image"].append(uv[k, : bm.N_KEYPOINTS])
                cols["crop_regions"].append(region)
                cols["crop_person_box"].append(box)
                cols["crop_subject"].append(subject)
    return RoomSamples(**{k: np.stack(v) if v else np.zeros((0,)) for k, v in cols.items()})


def chest_samples(
    takes: list[tuple[Path, Path]],
    splits: dict,
    allowed: tuple[str, ...],
    det_cfg: det.DetectorConfig,
    *,
    stride: int,
    min_hand_px: int,
) -> ChestSamples:
    """Chest-view detector samples of ``takes`` at a frame ``stride``."""
    cols: dict[str, list] = {k: [] for k in ("frames", "boxes", "visible_px", "subject")}
    for cap_dir, truth_dir in takes:
        cap = load_capture(cap_dir)
        subject = cap.subject.subject_id
        require_split(splits, subject, allowed, f"perception samples ({cap_dir.name})")
        for side in ("left", "right"):
            boxes, vis, idx = [], [], []
            for chunk in iter_shard_arrays(truth_dir / "labels" / "chest"):
                for c, f, lab in zip(chunk["camera"], chunk["frame"], chunk["label"]):
                    if c != f"chest_{side}" or int(f) % stride:
                        continue
                    idx.append(int(f))
                    row_b, row_v = [], []
                    for cls in (2, 3):
                        ys, xs = np.nonzero(lab == cls)
                        row_v.append(len(xs))
                        row_b.append(
                            [xs.min() - 0.5, ys.min() - 0.5, xs.max() + 0.5, ys.max() + 0.5]
                            if len(xs) >= min_hand_px
                            else [np.nan] * 4
                        )
                    boxes.append(row_b)
                    vis.append(row_v)
            images = read_frames(cap.chest_videos[side], idx)
            cols["frames"].append(det.resize_for(det_cfg, images)[0])
            cols["boxes"].append(np.asarray(boxes, float))
            cols["visible_px"].append(np.asarray(vis, np.int64))
            cols["subject"].append(np.full(len(idx), subject))
    return ChestSamples(**{k: np.concatenate(v) for k, v in cols.items()})
