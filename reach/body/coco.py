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
