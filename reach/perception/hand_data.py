"""Training and validation samples for the hand regressor, cut from the twin (captures + truth).

For each take (a capture directory and its truth directory):

* chest views — every ``chest_stride``-th recorded frame of both chest fisheyes; per hand, the true
  joints at the frame's true content time (``truth/frames`` ``time``; hands interpolated on the
  truth's fine grid with :func:`reach.synth.truth.interp_at`; the chest pose is ``truth/frames``
  ``cam_from_world``) are projected into the fisheye; hands with a joint outside the lens or the
  image, or with fewer than ``chest_min_visible_px`` visible pixels (``truth/frames``
  ``{side}_visible_px``, the count of that hand's label in the rendered frame), are skipped. Truth
  written before chest visibility was recorded (chest ``{side}_distance_m`` NaN) has no pixel
  count; there only the lens/image test applies. The box is the joints' extent grown by
  ``box_margin`` of its longer side per edge, then jittered (centre ± ``jitter_center`` × side,
  size × exp(±``jitter_scale``), uniform, seeded) as a detector's boxes would be, and cropped with
  :func:`reach.perception.crops.chest_hand_view` (FoV × ``view_scale``).
* room views — every ``room_stride``-th frame of every room camera; the crop is a square of side
  half the person's projected size (the larger side of the box around the projected COCO-17 body
  joints) around the projected hand centre (mean of the 21 joints), jittered the same way, cut
  with :func:`reach.perception.crops.room_hand_view`. Room hands are 6–16 px wide; hands whose
  centre is outside the image or with fewer than ``room_min_visible_px`` visible pixels are skipped.

Frames a camera dropped (``clocks.json`` ``dropped``: the video repeats the previous image there) and
frames a strobe flash touches (``flash_frames``: saturated) are skipped.
Targets are in the crop's virtual camera frame: ``O_crop = R_virtual · R_cam_from_world · O_world``,
θ (flat-hand-mean, the hand's own side), β, the 21 joints relative to the wrist, the
weak-perspective camera and the joints' crop-normalised projections. Left hands are stored as seen
(not mirrored) with ``is_left``; :func:`reach.perception.hand_regressor.mirror_targets` mirrors them
exactly as :func:`reach.perception.hand_regressor.predict` does.
"""

from __future__ import annotations

import json
import logging
import time
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from os import PathLike
from pathlib import Path

import numpy as np
from tqdm import tqdm

from reach.geometry.rotations import axis_angle_to_matrix
from reach.io.capture import SUBJECT_FILE, SubjectInfo, load_capture
from reach.io.errors import CaptureError
from reach.io.shards import read_arrays
from reach.io.video import iter_frames
from reach.perception.crops import camera_to_crop_rotation, chest_hand_view, make_crops, room_hand_view
from reach.perception.hand_regressor import SOURCES
from reach.split import require_split
from reach.synth.truth import interp_at

__all__ = [
    "SOURCES",
    "HandDataConfig",
    "HandSamples",
    "build_hand_samples",
    "hand_box",
    "jitter_box",
    "weak_perspective_cam",
]

log = logging.getLogger(__name__)

_SIDES = ("left", "right")
_N_COCO = 17


@dataclass(frozen=True)
class HandDataConfig:
    """How samples are cut (module docstring). Sizes in pixels, fractions of the box side."""

    crop_size: int = 64
    chest_stride: int = 1
    room_stride: int = 3
    box_margin: float = 0.1
    view_scale: float = 1.25
    jitter_center: float = 0.1
    jitter_scale: float = 0.15
    chest_min_visible_px: int = 150
    room_min_visible_px: int = 5
    include_room: bool = True

    def __post_init__(self) -> None:
        for name in ("crop_size", "chest_stride", "room_stride"):
            if getattr(self, name) < 1:
                raise ValueError(f"HandDataConfig.{name}: expected >= 1, got {getattr(self, name)}")
        for name in ("box_margin", "jitter_center", "jitter_scale", "chest_min_visible_px", "room_min_visible_px"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"HandDataConfig.{name}: expected >= 0, got {getattr(self, name)}")
        if not self.view_scale > 0:
            raise ValueError(f"HandDataConfig.view_scale: expected > 0, got {self.view_scale}")


@dataclass(frozen=True, eq=False)
class HandSamples:
    """N hand crops with their targets (numpy; metres, radians; crop camera frame, OpenCV axes).

    Attributes:
        crops: ``(N, S, S, 3)`` uint8 BGR, as seen (left hands not mirrored).
        is_left: ``(N,)`` bool. source: ``(N,)`` uint8 index into :data:`SOURCES`.
        global_orient: ``(N, 3, 3)`` hand model → crop camera rotation.
        hand_pose: ``(N, 45)`` flat-hand-mean axis-angle of the hand's own side. betas: ``(N, 10)``.
        joints: ``(N, 21, 3)`` canonical joints relative to the wrist, crop frame [m].
        cam: ``(N, 3)`` weak-perspective ``(s, tx, ty)``. keypoints_2d: ``(N, 21, 2)`` true joint
            projections, crop-normalised ``(uv - c) / (S/2)``.
        hand_length_m, hand_width_m: ``(N,)`` the subject's measured hand (subject.json).
        subject, take, camera: ``(N,)`` str. frame: ``(N,)`` int64 frame index in that video.
    """

    crops: np.ndarray
    is_left: np.ndarray
    source: np.ndarray
    global_orient: np.ndarray
    hand_pose: np.ndarray
    betas: np.ndarray
    joints: np.ndarray
    cam: np.ndarray
    keypoints_2d: np.ndarray
    hand_length_m: np.ndarray
    hand_width_m: np.ndarray
    subject: np.ndarray
    take: np.ndarray
    camera: np.ndarray
    frame: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.crops)
        for f in fields(self):
            if len(getattr(self, f.name)) != n:
                raise ValueError(
                    f"HandSamples.{f.name}: expected {n} rows like crops, got {len(getattr(self, f.name))}"
                )

    def __len__(self) -> int:
        return len(self.crops)

    def subset(self, index) -> HandSamples:
        """The samples at ``index`` (bool mask or integer indices)."""
        return HandSamples(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @staticmethod
    def concat(parts: Sequence[HandSamples], crop_size: int) -> HandSamples:
        """Concatenate ``parts`` (an empty set of ``crop_size`` crops if there are none)."""
        if parts:
            return HandSamples(
                **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(HandSamples)}
            )
        return _from_rows([], crop_size)


def weak_perspective_cam(wrist: np.ndarray, focal_px: np.ndarray, size: int) -> np.ndarray:
    """Weak-perspective camera ``(N, 3)`` ``(s, tx, ty)`` of a hand whose wrist is at ``wrist (N, 3)``
    [m] in the crop camera frame, for crops of ``size`` px with focal ``focal_px (N,)``:
    ``s = 2f / (S · Z)`` [1/m], ``(tx, ty) = (X, Y)`` [m] (the convention of :mod:`reach.perception.hand_regressor`)."""
    w = np.asarray(wrist, float)
    f = np.asarray(focal_px, float)
    if w.ndim != 2 or w.shape[1] != 3 or f.shape != (w.shape[0],):
        raise ValueError(f"wrist, focal_px: expected (N, 3) and (N,), got {w.shape} and {f.shape}")
    if np.any(w[:, 2] <= 0):
        raise ValueError("wrist: every wrist must be in front of the crop camera (Z > 0)")
    return np.stack([2 * f / (size * w[:, 2]), w[:, 0], w[:, 1]], axis=1)


def hand_box(uv: np.ndarray, margin: float) -> np.ndarray:
    """Box ``(x0, y0, x1, y1)`` around pixels ``uv (J, 2)``, each edge pushed out by ``margin`` ×
    the box's longer side."""
    uv = np.asarray(uv, float)
    if uv.ndim != 2 or uv.shape[1] != 2 or not np.all(np.isfinite(uv)):
        raise ValueError(f"uv: expected finite (J, 2) pixels, got shape {uv.shape}")
    lo, hi = uv.min(0), uv.max(0)
    pad = margin * max(float(np.max(hi - lo)), 1.0)
    return np.r_[lo - pad, hi + pad]


def jitter_box(box: np.ndarray, rng: np.random.Generator, center: float, scale: float) -> np.ndarray:
    """Shift the box centre by up to ``center`` × its longer side (uniform per axis) and scale its
    size by ``exp(U(-scale, scale))``."""
    b = np.asarray(box, float)
    c, half = (b[:2] + b[2:]) / 2, (b[2:] - b[:2]) / 2
    side = 2 * float(half.max())
    c = c + rng.uniform(-center, center, 2) * side
    half = half * np.exp(rng.uniform(-scale, scale))
    return np.r_[c - half, c + half]


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation nearest (Frobenius) to a (3, 3) matrix."""
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


class _Take:
    """One take's truth and capture, with what samples need at a camera frame."""

    def __init__(self, capture_dir: Path, truth_dir: Path):
        self.cap = load_capture(capture_dir, check_videos=False)
        self.frames = read_arrays(truth_dir / "frames")
        self.hands = read_arrays(truth_dir / "hands")
        clocks_path = truth_dir / "clocks.json"
        try:
            clocks = json.loads(clocks_path.read_text())["cameras"]
        except (OSError, ValueError, KeyError) as err:
            raise CaptureError(clocks_path, f"cannot read the camera clocks ({type(err).__name__}: {err})") from None
        self.skip = {name: set(c.get("dropped", [])) | set(c.get("flash_frames", [])) for name, c in clocks.items()}
        self.orient = {side: np.asarray(axis_angle_to_matrix(self.hands[f"{side}_global_orient"])) for side in _SIDES}

    def rows(self, camera: str, stride: int) -> np.ndarray:
        """Row indices of ``camera``'s recorded frames at ``stride``, by frame index, without the
        dropped frames and those a strobe flash touches."""
        idx = np.flatnonzero(self.frames["camera"] == camera)
        idx = idx[np.argsort(self.frames["frame"][idx], kind="stable")][::stride]
        drop = self.skip.get(camera, set())
        return np.array([i for i in idx if int(self.frames["frame"][i]) not in drop], dtype=np.int64)

    def hand_at(self, side: str, time_s: float) -> dict:
        h, g = self.hands, self.hands["time"]
        return {
            "joints": interp_at(g, h[f"{side}_joints"], time_s),
            "orient": _nearest_rotation(interp_at(g, self.orient[side], time_s)),
            "pose": interp_at(g, h[f"{side}_hand_pose"], time_s),
            "betas": interp_at(g, h[f"{side}_betas"], time_s),
        }


def _target_row(hand: dict, cam, view, size: int) -> dict:
    """Targets of one hand in one view (camera ``cam`` with its world pose)."""
    J_cam = np.asarray(cam.world_to_cam(hand["joints"]), float)
    J_crop = J_cam @ view.R.T
    uv = view.project_cam(J_cam)
    c = (size - 1) / 2
    return {
        "global_orient": camera_to_crop_rotation(view, cam.R @ hand["orient"]),
        "hand_pose": hand["pose"],
        "betas": hand["betas"],
        "joints": J_crop - J_crop[0],
        "cam": weak_perspective_cam(J_crop[:1], np.array([view.K[0, 0]]), size)[0],
        "keypoints_2d": (uv - c) / (size / 2),
    }


def _chest_items(take: _Take, cfg: HandDataConfig, rng: np.random.Generator) -> list[tuple]:
    """(video path, frame, camera model, view, row dict) per accepted chest hand."""
    f, items = take.frames, []
    for cam_side in _SIDES:
        name = f"chest_{cam_side}"
        for i in take.rows(name, cfg.chest_stride):
            P = f["cam_from_world"][i]
            if not np.all(np.isfinite(P)):
                continue
            cam = take.cap.chest_camera(cam_side, P[:3, :3], P[:3, 3])
            for side in _SIDES:
                known = np.isfinite(f[f"{side}_distance_m"][i])
                if known and f[f"{side}_visible_px"][i] < cfg.chest_min_visible_px:
                    continue
                hand = take.hand_at(side, float(f["time"][i]))
                uv, valid = cam.project(hand["joints"], return_valid=True)
                if not (np.all(valid) and np.all(cam.in_image(uv))):
                    continue
                box = jitter_box(hand_box(uv, cfg.box_margin), rng, cfg.jitter_center, cfg.jitter_scale)
                try:
                    view = chest_hand_view(cam, box, cfg.crop_size, cfg.view_scale)
                except ValueError:  # the jittered box centre left the lens
                    continue
                items.append(
                    (
                        take.cap.chest_videos[cam_side],
                        int(f["frame"][i]),
                        cam,
                        view,
                        {
                            "is_left": side == "left",
                            "source": 0,
                            "camera": name,
                            "frame": int(f["frame"][i]),
                            **_target_row(hand, cam, view, cfg.crop_size),
                        },
                    )
                )
    return items


def _room_items(take: _Take, cfg: HandDataConfig, rng: np.random.Generator) -> list[tuple]:
    """(video path, frame, camera model, view, row dict) per accepted room-camera hand."""
    f, h, items = take.frames, take.hands, []
    for name in take.cap.room_camera_ids:
        cam = take.cap.room_camera(name)
        for i in take.rows(name, cfg.room_stride):
            t = float(f["time"][i])
            body_uv = cam.project(interp_at(h["time"], h["body_joints"], t)[:_N_COCO])
            body_uv = body_uv[np.all(np.isfinite(body_uv), axis=1)]
            if len(body_uv) < 2:
                continue
            side_px = 0.5 * float(np.max(np.ptp(body_uv, axis=0)))
            for side in _SIDES:
                if f[f"{side}_visible_px"][i] < cfg.room_min_visible_px:
                    continue
                hand = take.hand_at(side, t)
                centre = cam.project(hand["joints"].mean(0))
                if not (np.all(np.isfinite(centre)) and cam.in_image(centre[None])[0]):
                    continue
                h2 = side_px / 2
                box = jitter_box(np.r_[centre - h2, centre + h2], rng, cfg.jitter_center, cfg.jitter_scale)
                view = room_hand_view(cam, (box[:2] + box[2:]) / 2, float(box[2] - box[0]), cfg.crop_size)
                items.append(
                    (
                        take.cap.room_videos[name],
                        int(f["frame"][i]),
                        cam,
                        view,
                        {
                            "is_left": side == "left",
                            "source": 1,
                            "camera": name,
                            "frame": int(f["frame"][i]),
                            **_target_row(hand, cam, view, cfg.crop_size),
                        },
                    )
                )
    return items


def _crop_items(items: list[tuple]) -> list[np.ndarray]:
    """Decode each video once, up to its last needed frame, and cut every item's crop."""
    crops: list[np.ndarray | None] = [None] * len(items)
    by_video: dict[Path, dict[int, list[int]]] = {}
    for k, (path, frame, *_rest) in enumerate(items):
        by_video.setdefault(path, {}).setdefault(frame, []).append(k)
    for path, wanted in by_video.items():
        for i, image in iter_frames(path, 0, max(wanted) + 1):
            ks = wanted.get(i)
            if not ks:
                continue
            cam = items[ks[0]][2]
            # all items of one frame share the camera intrinsics; the pose does not enter the crop
            for k, c in zip(ks, make_crops(image, cam, [items[k][3] for k in ks])):
                crops[k] = c
    missing = [k for k, c in enumerate(crops) if c is None]
    if missing:
        path, frame = items[missing[0]][:2]
        raise CaptureError(path, f"frame {frame} is listed in the truth but the video ends before it")
    return crops


def _from_rows(rows: list[dict], crop_size: int) -> HandSamples:
    def col(name, dtype, shape=()):
        if not rows:
            return np.zeros((0, *shape), dtype)
        return np.asarray([r[name] for r in rows], dtype=dtype)

    s = crop_size
    return HandSamples(
        crops=col("crop", np.uint8, (s, s, 3)),
        is_left=col("is_left", bool),
        source=col("source", np.uint8),
        global_orient=col("global_orient", np.float32, (3, 3)),
        hand_pose=col("hand_pose", np.float32, (45,)),
        betas=col("betas", np.float32, (10,)),
        joints=col("joints", np.float32, (21, 3)),
        cam=col("cam", np.float32, (3,)),
        keypoints_2d=col("keypoints_2d", np.float32, (21, 2)),
        hand_length_m=col("hand_length_m", np.float32),
        hand_width_m=col("hand_width_m", np.float32),
        subject=col("subject", object),
        take=col("take", object),
        camera=col("camera", object),
        frame=col("frame", np.int64),
    )


def build_hand_samples(
    takes: Sequence[tuple[str | PathLike[str], str | PathLike[str]]],
    splits: Mapping[str, str],
    allowed: Sequence[str],
    cfg: HandDataConfig,
    seed: int,
    purpose: str = "hand regressor samples",
) -> HandSamples:
    """Samples of the takes ``[(capture_dir, truth_dir), ...]`` (module docstring).

    Every take's subject (subject.json) must be in one of the ``allowed`` splits of ``splits``
    (:func:`reach.split.require_split`; the training set passes ``("train",)``), checked for all
    takes before anything is read. The jitter of a take is seeded by ``(seed, take_id)``, so a
    take's samples do not depend on the other takes. Returns all samples, chest then room per take.
    """
    takes = [(Path(c), Path(t)) for c, t in takes]
    subjects = []
    for cap_dir, _ in takes:
        subject = SubjectInfo.from_json(cap_dir / SUBJECT_FILE)
        require_split(splits, subject.subject_id, allowed, purpose)
        subjects.append(subject)
    parts = []
    t0 = time.perf_counter()
    for (cap_dir, truth_dir), subject in tqdm(list(zip(takes, subjects)), desc=purpose, unit="take", leave=False):
        take = _Take(cap_dir, truth_dir)
        take_id = take.cap.take.take_id
        rng = np.random.default_rng([seed, zlib.crc32(take_id.encode())])
        items = _chest_items(take, cfg, rng)
        if cfg.include_room:
            items += _room_items(take, cfg, rng)
        rows = []
        for item, crop in zip(items, _crop_items(items)):
            rows.append(
                {
                    **item[4],
                    "crop": crop,
                    "subject": subject.subject_id,
                    "take": take_id,
                    "hand_length_m": subject.hand_length_m,
                    "hand_width_m": subject.hand_width_m,
                }
            )
        parts.append(_from_rows(rows, cfg.crop_size))
    out = HandSamples.concat(parts, cfg.crop_size)
    n_chest = int((out.source == 0).sum())
    log.info(
        "%s: %d chest + %d room crops from %d takes in %.1f s",
        purpose,
        n_chest,
        len(out) - n_chest,
        len(takes),
        time.perf_counter() - t0,
    )
    return out
