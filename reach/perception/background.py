"""Empty-room backgrounds of the fixed room cameras, and a frame's difference from its background.

The room cameras are fixed to the room's corners, so what is not the person changes little
between the takes a camera records. The person detector gets, besides the frame, its
per-pixel difference from the camera's background (:func:`foreground`): a cue that does not
depend on what the person wears or how they pose, which a detector trained on a few subjects'
appearance does not have (measured on the demo twin: recall at IoU 0.5 on the unseen subjects
0.00–0.13 per take from the frames alone, 0.72–0.88 with the difference).

A camera's background (:func:`room_backgrounds`) is the per-pixel median of frames sampled
evenly through every take recorded by that camera — the same camera id with the same
calibration (:func:`camera_key`): the person stands somewhere else in each take, so the median
over several takes is the empty room. A camera seen in one take only gets the median of that
take's frames (parts of the person that never move stay in that background). Only images are
used, never labels, so the backgrounds may be built from every take, test takes included, as a
fixed installation would from its recordings.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from reach.io.capture import RoomCameraCalib, load_capture
from reach.io.video import probe_video, read_frames

__all__ = ["FRAMES_PER_TAKE", "camera_key", "median_background", "room_backgrounds", "foreground"]

#: frames sampled per take and camera for the median
FRAMES_PER_TAKE = 8


def camera_key(calib: RoomCameraCalib) -> str:
    """Identity of a physical room camera: its id, image size and calibration (rounded to 1e-6)."""
    parts = [calib.camera_id, f"{calib.width}x{calib.height}"]
    parts += [
        np.array2string(np.round(a, 6).ravel(), precision=6, separator=",")
        for a in (calib.K, calib.dist, calib.R, calib.t)
    ]
    return hashlib.sha1("|".join(parts).encode()).hexdigest()


def median_background(frames: np.ndarray) -> np.ndarray:
    """Per-pixel median ``(H, W, 3)`` uint8 of ``frames (N, H, W, 3)`` uint8 (N >= 1)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"frames: expected uint8 (N >= 1, H, W, 3), got {frames.dtype} {frames.shape}")
    return np.median(frames, axis=0).round().astype(np.uint8)


def room_backgrounds(
    captures: Sequence[str | PathLike[str]], frames_per_take: int = FRAMES_PER_TAKE
) -> dict[tuple[str, str], np.ndarray]:
    """``{(take_id, camera_id): background (H, W, 3) uint8}`` for every room camera of ``captures``
    (take directories), each the median over all takes that share the camera (:func:`camera_key`).

    Raises:
        CaptureError: a capture or video that cannot be read (from :func:`reach.io.capture.load_capture`
            and :func:`reach.io.video.read_frames`, naming the file).
    """
    if frames_per_take < 1:
        raise ValueError(f"frames_per_take: expected >= 1, got {frames_per_take}")
    samples: dict[str, list[np.ndarray]] = {}
    owners: dict[tuple[str, str], str] = {}
    for d in captures:
        cap = load_capture(Path(d), check_videos=False)
        for cam_id in cap.room_camera_ids:
            video = cap.room_videos[cam_id]
            n = probe_video(video).frame_count
            idx = np.unique(np.linspace(0, n - 1, frames_per_take + 2)[1:-1].round().astype(int))
            key = camera_key(cap.calibration.room_cameras[cam_id])
            samples.setdefault(key, []).append(read_frames(video, idx))
            owners[(cap.take.take_id, cam_id)] = key
    medians = {k: median_background(np.concatenate(v)) for k, v in samples.items()}
    return {tc: medians[k] for tc, k in owners.items()}


def foreground(images: np.ndarray, background: np.ndarray) -> np.ndarray:
    """``(B, H, W)`` uint8: per pixel the largest absolute colour difference of ``images
    (B, H, W, 3)`` uint8 from ``background (H, W, 3)`` uint8."""
    images, background = np.asarray(images), np.asarray(background)
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images: expected uint8 (B, H, W, 3), got {images.dtype} {images.shape}")
    if background.shape != images.shape[1:] or background.dtype != np.uint8:
        raise ValueError(
            f"background: expected uint8 {images.shape[1:]} like the frames, got {background.dtype} {background.shape}"
        )
    return np.abs(images.astype(np.int16) - background.astype(np.int16)).max(-1).astype(np.uint8)
