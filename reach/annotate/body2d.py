"""2D body keypoints, person boxes and hand silhouettes in the room views of a take: the ``body``
perception backend over every ``frame_stride``-th frame of every room video, as the rows of
:mod:`reach.artifacts.body2d`."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from reach.io.capture import Capture
from reach.io.video import iter_frames
from reach.perception import body_model as bm
from reach.perception.background import room_backgrounds

BATCH = 32


def hand_boxes(
    seg: np.ndarray, regions: np.ndarray, crop_hw: tuple[int, int], cls: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per crop, the image-px box ``(N, 4)`` and area ``(N,)`` of class ``cls`` in ``seg (N, h, w)``
    over ``regions (N, 4)`` (a seg cell is ``SEG_STRIDE`` crop px; NaN box where the class is absent)."""
    boxes, area = np.full((len(seg), 4), np.nan), np.zeros(len(seg))
    for i, (s, r) in enumerate(zip(seg, regions)):
        ys, xs = np.nonzero(s == cls)
        if len(xs) == 0 or not np.isfinite(r).all():
            continue
        k = bm.SEG_STRIDE
        lo = bm.crop_to_image(r, crop_hw, np.array([k * xs.min() - 0.5, k * ys.min() - 0.5]))
        hi = bm.crop_to_image(r, crop_hw, np.array([k * (xs.max() + 1) - 0.5, k * (ys.max() + 1) - 0.5]))
        boxes[i] = [*lo, *hi]
        px = (r[2] - r[0]) / crop_hw[1] * k
        area[i] = len(xs) * px * px
    return boxes, area


def body2d_take(
    cap: Capture,
    backend,
    frame_stride: int,
    cameras: list[str] | None = None,
    backgrounds: Mapping[tuple[str, str], np.ndarray] | None = None,
    segmentation=None,
) -> dict[str, np.ndarray]:
    """All rows of one loaded take (:mod:`reach.artifacts.body2d`), of ``cameras`` (default all).

    ``backend``: the ``body`` backend; ``segmentation``: the ``segmentation`` backend
    (:mod:`reach.perception.segmentation`; None: the body backend's own).
    ``backgrounds`` ``{(take_id, camera_id): (H, W, 3)}``: the cameras' empty rooms for a backend
    that :attr:`~reach.perception.backends.ReachBody.needs_background`; None: the medians of this
    take's own frames (:func:`reach.perception.background.room_backgrounds` of this take alone).
    """
    take_id = cap.take.take_id
    needs_background = getattr(backend, "needs_background", False)
    if needs_background and backgrounds is None:
        backgrounds = room_backgrounds([cap.root])
    cols: dict[str, list] = {}
    crop_hw = backend.body.cfg.crop_hw

    def flush(cam: str, idx: list[int], frames: list[np.ndarray]) -> None:
        extra = {"background": backgrounds[(take_id, cam)]} if needs_background else {}
        batch = np.stack(frames)
        res = backend(batch, **extra)
        seg = res.seg if segmentation is None else segmentation(batch, res)
        rows = {
            "take": [take_id] * len(idx),
            "camera": [cam] * len(idx),
            "frame": list(idx),
            "keypoints": res.keypoints.astype(np.float32),
            "person_box": res.person_box,
            "person_score": res.person_score.astype(np.float32),
            "region": res.regions,
            "seg": seg,
        }
        for side, cls in (("left", 2), ("right", 3)):
            b, a = hand_boxes(seg, res.regions, crop_hw, cls)
            rows[f"{side}_hand_box"], rows[f"{side}_hand_px"] = b, a.astype(np.float32)
        for k, v in rows.items():
            cols.setdefault(k, []).extend(list(v))

    for cam in cap.room_camera_ids if cameras is None else [c for c in cap.room_camera_ids if c in cameras]:
        idx: list[int] = []
        frames: list[np.ndarray] = []
        for i, frame in iter_frames(cap.room_videos[cam], stride=frame_stride):
            idx.append(i)
            frames.append(frame)
            if len(frames) == BATCH:
                flush(cam, idx, frames)
                idx, frames = [], []
        if frames:
            flush(cam, idx, frames)
    return {k: np.asarray(v) if not isinstance(v[0], np.ndarray) else np.stack(v) for k, v in cols.items()}
