"""The COCO-17 body keypoints that the ``body`` backend outputs and the triangulation writes: their
names, in index order, the indices the pipeline uses by side, and where each hand lies from them."""

from __future__ import annotations

import numpy as np

NAMES = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
#: index of each side's elbow and wrist
ELBOW = {side: NAMES.index(f"{side}_elbow") for side in ("left", "right")}
WRIST = {side: NAMES.index(f"{side}_wrist") for side in ("left", "right")}

#: the hand's centre lies this share of the forearm beyond the wrist keypoint
HAND_CENTRE_RATIO = 0.3


def hand_centres(keypoints: np.ndarray) -> np.ndarray:
    """``(B, 2, 2)`` hand centres (left, right) px from keypoints ``(B, 17, 3)``: ``wrist +
    HAND_CENTRE_RATIO (wrist - elbow)`` (NaN where an elbow or wrist is missing). The tokens'
    hand crops and the ``mediapipe`` segmentation's hand discs are centred there."""
    out = np.full((len(keypoints), 2, 2), np.nan)
    for h, s in enumerate(("left", "right")):
        e, w = keypoints[:, ELBOW[s], :2], keypoints[:, WRIST[s], :2]
        out[:, h] = w + HAND_CENTRE_RATIO * (w - e)
    return out


#: each keypoint's other-side twin (itself for the nose): the labels of a mirrored detection
MIRROR = tuple(
    NAMES.index(n.replace("left_", "right_") if n.startswith("left_") else n.replace("right_", "left_")) for n in NAMES
)


def left_axis(joints: np.ndarray) -> np.ndarray:
    """``(Q, 3)`` the direction from a person's right to their left side that 3D keypoints
    ``(Q, 17, 3)`` name: the sum of ``left - right`` over the shoulders, hips and ears that are
    both present (NaN where none is). A skeleton whose labels are swapped points it the other way."""
    pairs = [(NAMES.index(f"left_{p}"), NAMES.index(f"right_{p}")) for p in ("shoulder", "hip", "ear")]
    diff = np.stack([joints[:, left] - joints[:, right] for left, right in pairs])  # (3, Q, 3)
    present = np.isfinite(diff).all(-1, keepdims=True)
    return np.where(present.any(0), np.where(present, diff, 0.0).sum(0), np.nan)


def facing_left(joints: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``(Q, 3)`` unit direction to a person's left from the way their head faces, read from
    midline points only, so it holds whatever sides the labels name: forward is the horizontal
    part (orthogonal to ``up (3,)``) of the front of the head (the nose, or the eyes' midpoint)
    minus its back (the ears' midpoint, else the shoulders'), and left is ``up × forward``.
    ``joints (Q, 17, 3)``; NaN where a front or a back is missing or forward is shorter than 1 mm.
    :func:`left_axis` of the same skeleton points the same way unless its labels are swapped."""
    up = np.asarray(up, float) / np.linalg.norm(up)

    def mid(part: str) -> np.ndarray:
        return 0.5 * (joints[:, NAMES.index(f"left_{part}")] + joints[:, NAMES.index(f"right_{part}")])

    nose = joints[:, NAMES.index("nose")]
    front = np.where(np.isfinite(nose).all(1, keepdims=True), nose, mid("eye"))
    ears = mid("ear")
    back = np.where(np.isfinite(ears).all(1, keepdims=True), ears, mid("shoulder"))
    forward = front - back
    forward = forward - (forward @ up)[:, None] * up
    norm = np.linalg.norm(forward, axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        left = np.cross(up, forward) / norm
    return np.where(norm > 1e-3, left, np.nan)
