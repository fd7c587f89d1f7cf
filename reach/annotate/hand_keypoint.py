"""The "hand keypoint": where on the forearm the annotated hand's wrist goes (paper, appendix
"Wrist Triangulation from Wall Cameras").

The hand keypoint is an interior point of the triangulated elbow → wrist segment,
``h = elbow + r · (wrist − elbow)`` (COCO-17 keypoints, metres, world). The division ratio ``r``
is the one whose **annotated hand meshes** — the MANO hand of the chest-view estimate (world
orientation, θ, β, at the subject's size) with its wrist at ``h`` — best match the hand
silhouettes of the room views: the paper renders the annotated mesh into the fixed cameras,
compares it with the hand region SAM2 segments, and keeps "the division ratio" that maximises
their intersection. Here the silhouette is the ``body`` backend's hand class on its person crop
(``pipeline/body2d``), the rendering the convex hull of the projected mesh on the same grid,
and the score the mean IoU over up to ``ratio_frames`` frames × views per take and hand,
pooled over every take and both hands: one ratio for the capture, as the paper names one.
The ratio is a property of the body keypoint model (where it puts "the wrist"), not of a
take, and a per-take choice from a handful of silhouettes was noise: on the demo twin one test
hand, scored in 2 views, took 0.6 and moved its keypoints 155 → 260 mm from the truth.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from reach.perception import body_model as bm

#: the body backend's segmentation class of each hand
SEG_CLASS = {"left": bm.SEG_CLASSES.index("left_hand"), "right": bm.SEG_CLASSES.index("right_hand")}


@dataclass(frozen=True)
class Silhouette:
    """One room view's hand silhouette: ``camera`` (projects world points to image px), ``mask``
    ``(h, w)`` bool on the segmentation grid of the person crop ``region`` (image px, x0 y0 x1 y1)
    of ``crop_hw`` px."""

    camera: object
    mask: np.ndarray
    region: np.ndarray
    crop_hw: tuple[int, int]


def silhouette_iou(vertices_world: np.ndarray, view: Silhouette) -> float:
    """IoU between the convex hull of ``vertices_world (V, 3)`` projected into ``view`` and its
    mask (NaN when the mesh does not project or both are empty)."""
    uv = view.camera.project(vertices_world)
    if not np.isfinite(uv).all():
        return np.nan
    crop = bm.image_to_crop(view.region, view.crop_hw, uv)
    cell = (crop + 0.5) / bm.SEG_STRIDE - 0.5
    hull = cv2.convexHull(np.round(cell * 16).astype(np.int32))
    rendered = np.zeros(view.mask.shape, np.uint8)
    cv2.fillConvexPoly(rendered, hull, 1, lineType=cv2.LINE_8, shift=4)
    rendered = rendered.astype(bool)
    union = (rendered | view.mask).sum()
    return float((rendered & view.mask).sum() / union) if union else np.nan


def silhouette_ious(
    elbow: np.ndarray,
    wrist: np.ndarray,
    meshes: np.ndarray,
    views: Sequence[Sequence[Silhouette]],
    ratios: Sequence[float],
) -> np.ndarray:
    """The IoU of every candidate ratio on every sampled frame × view of one hand.

    Args:
        elbow, wrist: ``(S, 3)`` triangulated keypoints of the ``S`` sampled frames (m, world).
        meshes: ``(S, V, 3)`` the annotated hand's vertices in the world's orientation with the
            wrist at the origin (m).
        views: per sampled frame, the room views' silhouettes of this hand.
        ratios: the ``R`` candidate ratios.

    Returns ``(R, M)`` IoUs over the ``M`` frame × view pairs (NaN where the mesh does not
    project).
    """
    if not (elbow.shape == wrist.shape == (len(meshes), 3) and meshes.ndim == 3 and len(views) == len(meshes)):
        raise ValueError(
            f"silhouette_ious: expected elbow, wrist (S, 3), meshes (S, V, 3) and S view lists, got "
            f"{elbow.shape}, {wrist.shape}, {meshes.shape}, {len(views)}"
        )
    pairs = [(k, v) for k in range(len(meshes)) for v in views[k]]
    ious = np.full((len(ratios), len(pairs)), np.nan)
    for r, ratio in enumerate(ratios):
        for p, (k, view) in enumerate(pairs):
            ious[r, p] = silhouette_iou(meshes[k] + elbow[k] + ratio * (wrist[k] - elbow[k]), view)
    return ious


def choose_ratio(ious: np.ndarray, ratios: Sequence[float]) -> dict:
    """The ratio of the highest mean IoU over the pairs ``ious (R, M)`` (:func:`silhouette_ious`,
    concatenated over hands and takes) that any candidate scored.

    Returns ``{"ratio", "ratios", "iou": mean IoU per candidate (None: no pair), "views": pairs
    scored}``; the ratio is 1.0, the wrist itself, when no silhouette was scored.
    """
    ious = np.asarray(ious, float).reshape(len(ratios), -1)
    scored = np.isfinite(ious).any(0)
    mean = np.array([np.nanmean(row[scored]) if scored.any() else np.nan for row in ious])
    ratio = float(ratios[int(np.nanargmax(mean))]) if np.isfinite(mean).any() else 1.0
    return {
        "ratio": ratio,
        "ratios": [float(r) for r in ratios],
        "iou": [None if not np.isfinite(m) else float(m) for m in mean],
        "views": int(scored.sum()),
    }


def room_silhouettes(
    side: str,
    cameras: Mapping[str, object],
    frames: Mapping[str, int],
    body2d: Mapping[str, Mapping[str, np.ndarray]],
    crop_hw: tuple[int, int],
) -> list[Silhouette]:
    """The silhouettes of one hand at one reference frame: for each room camera, its frame
    ``frames[camera]`` (−1: none) looked up in its body2d rows (``body2d[camera]``: sorted
    ``frame``, ``seg``, ``region``); views without a person crop or hand pixels are left out."""
    out = []
    for cam_id, cam in cameras.items():
        f, rows = frames.get(cam_id, -1), body2d.get(cam_id)
        if f < 0 or rows is None:
            continue
        i = int(np.searchsorted(rows["frame"], f))
        if i >= len(rows["frame"]) or rows["frame"][i] != f or not np.isfinite(rows["region"][i]).all():
            continue
        mask = rows["seg"][i] == SEG_CLASS[side]
        if mask.any():
            out.append(Silhouette(cam, mask, rows["region"][i], crop_hw))
    return out
