"""The COCO-17 body keypoints that the ``body`` backend outputs and the triangulation writes: their
names, in index order, and the indices the pipeline uses by side."""

from __future__ import annotations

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
