"""ARCTIC's evaluation protocol (Fan et al. 2023), as its own code defines it.

Every rule here is read from ARCTIC's repository (``github.com/zc-alexfan/arctic``); the file each
comes from is named beside it. REACH's own code, not a copy:

* **Trimmed frames** (:func:`protocol_frames`): a split lists, per sequence, the images
  ``range(10, num_frames - 10)`` of each view, ``num_frames`` the MANO frames of the sequence
  ("ignore first 10 and last 10 frames as images may be entirely black";
  ``src/arctic/split.py::glob_fnames``); an image's annotation row is ``image - ioi_offset``
  (``src/datasets/arctic_dataset.py::getitem``). Only those frames are evaluated.
* **Valid masks**: ARCTIC scores a hand of an image only where ``left_valid`` / ``right_valid``
  × ``is_valid`` of that (frame, view) is 1 (``src/utils/eval_modules.py::eval_mpjpe_ra``; the
  dataset multiplies them the same way). They are not in the raw data: ARCTIC's preprocessing
  derives them (``src/arctic/processing.py::forward_valid``) from its crop box per (frame, view),
  which is built around the projected **object** vertices (``forward_define_bbox``, at least
  600 px, clamped to ``[1, W] × [1, H]``, ``fetch_bbox_stat``): a hand is valid where its root
  joint and at least 3 of its 21 joints project inside that box, the image where the object's
  centre does. REACH reads them from ARCTIC's processed sequence
  (``processed_seqs/<subject>/<seq>.npy``, :func:`reach.arctic.reader.read_processed`) when it
  is there. Without it (REACH has no object model), :func:`bounds_valid` applies the same hand
  rule to the largest box the clamp allows, the image ``[1, W] × [1, H]``, and counts every
  image valid: a superset of ARCTIC's masks (its box lies inside the image).
* **MPJPE.ra** (:func:`reach.metrics.arctic_mpjpe_ra`): per image, each valid hand's mean
  distance over its 21 joints after subtracting joint 0 (the wrist) from prediction and truth,
  then the mean over the image's valid hands (NaN where none); the reported number is the
  ``np.nanmean`` over all images of all sequences and views (``scripts_method/evaluate_metrics.py``).
  REACH-Net predicts one world pose per frame from ``arctic.views``; a root-aligned error does not
  depend on the camera it is expressed in, so a frame is one image here, and a hand is scored in a
  frame where ARCTIC would score it in at least one of those views (:func:`frame_valid`).
* **Cropped images** (:func:`crop_intrinsics`): ``cropped_images/`` hold, per allocentric
  (frame, view), the square of side ``1.5 × 200 × scale`` around the processed ``bbox``
  ``(cx, cy, scale)``, resized to 1000 × 1000 px (``scripts_data/crop_images.py``); ARCTIC maps
  full-image pixels into them with ``u' = (u - (cx - 1.5/2 · 200 · scale)) · 1000 / (1.5 · 200 ·
  scale)`` (``common/data_utils.py::transform_kp2d``), which are the intrinsics
  ``K' = A K`` here. (PIL rounds the crop box to whole pixels; ARCTIC's mapping, and this one,
  does not: ≤ 0.5 px of the full image.)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "TRIM_FRAMES",
    "CROP_PX",
    "CROP_LOOSE",
    "BOX_UNIT_PX",
    "MIN_VALID_JOINTS",
    "protocol_frames",
    "crop_intrinsics",
    "bounds_valid",
    "frame_valid",
]

TRIM_FRAMES = 10
"""images dropped at each end of a sequence (``src/arctic/split.py::glob_fnames``)."""
CROP_PX = 1000
"""side of an allocentric cropped image (``scripts_data/crop_images.py``, ``cap_dim``)."""
CROP_LOOSE = 1.5
"""the crop is this many times the processed box (``scripts_data/crop_images.py``)."""
BOX_UNIT_PX = 200.0
"""a box ``scale`` of 1 is 200 px (``common/data_utils.py``, ``transform_kp2d``)."""
MIN_VALID_JOINTS = 3
"""joints inside the box for a hand to count (``src/arctic/processing.py::forward_valid``)."""


def protocol_frames(n_frames: int, ioi_offset: int, trim: int = TRIM_FRAMES) -> np.ndarray:
    """The MANO frames ARCTIC evaluates of a sequence of ``n_frames``: images
    ``trim <= image < n_frames - trim``, frame = image - ``ioi_offset``, those in ``[0, n_frames)``
    (ARCTIC asserts the upper bound; a negative row would be a wrap-around there). Sorted int64."""
    if trim < 0:
        raise ValueError(f"trim: expected >= 0, got {trim}")
    frames = np.arange(trim, n_frames - trim, dtype=np.int64) - int(ioi_offset)
    return frames[(frames >= 0) & (frames < n_frames)]


def crop_intrinsics(K: np.ndarray, bbox: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` intrinsics of ARCTIC's cropped images from the full image's ``K (3, 3)``
    and the processed boxes ``bbox (..., 3)`` = ``(cx, cy, scale)`` (module docstring)."""
    b = np.asarray(bbox, np.float64)
    side = CROP_LOOSE * BOX_UNIT_PX * b[..., 2]  # the crop's side in the full image, px
    factor = CROP_PX / side
    A = np.zeros((*b.shape[:-1], 3, 3))
    A[..., 0, 0] = A[..., 1, 1] = factor
    A[..., 0, 2] = -factor * (b[..., 0] - side / 2)
    A[..., 1, 2] = -factor * (b[..., 1] - side / 2)
    A[..., 2, 2] = 1.0
    return A @ np.asarray(K, np.float64)


def bounds_valid(joints_world: np.ndarray, world2cam: np.ndarray, K: np.ndarray, size: Sequence[float]) -> np.ndarray:
    """``(T, 2)`` bool: ARCTIC's hand rule against the image box ``[1, W] × [1, H]`` of one view.

    ``joints_world (T, 2, 21, 3)`` (m), ``world2cam (4, 4)``, ``K (3, 3)``, ``size`` ``(W, H)``.
    A hand is valid where its root (joint 0) and at least :data:`MIN_VALID_JOINTS` joints project
    inside (points behind the camera are outside), as ``forward_valid`` does with its crop box
    (plain pinhole projection, as ARCTIC's ``project2d_batch``).
    """
    J = np.asarray(joints_world, np.float64)
    T = np.asarray(world2cam, np.float64)
    X = J @ T[:3, :3].T + T[:3, 3]
    z = X[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (X @ np.asarray(K, np.float64).T)[..., :2] / z[..., None]
    W, H = float(size[0]), float(size[1])
    inside = (z > 0) & (uv[..., 0] >= 1) & (uv[..., 0] <= W) & (uv[..., 1] >= 1) & (uv[..., 1] <= H)
    return np.asarray(inside[..., 0] & (inside.sum(-1) >= MIN_VALID_JOINTS))


def frame_valid(hand_valid: np.ndarray, is_valid: np.ndarray) -> np.ndarray:
    """``(T, 2)`` bool: a hand is scored in a frame where, in at least one view,
    ``hand_valid (T, V, 2)`` × ``is_valid (T, V)`` (ARCTIC's per-image masks of REACH-Net's views)."""
    hv = np.asarray(hand_valid, bool)
    iv = np.asarray(is_valid, bool)
    return np.asarray((hv & iv[..., None]).any(1))
