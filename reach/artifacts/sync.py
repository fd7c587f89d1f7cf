"""``pipeline/sync/<take>/frames``: every camera's frames on the reference camera's frame grid
(``reach sync``): ``camera``, ``frame``, ``ref_frame``, ``time_ref`` (s)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def camera_frames(table: Mapping[str, np.ndarray], camera: str, ref_frames: np.ndarray) -> np.ndarray:
    """The frame of ``camera`` at each reference frame ``ref_frames (Q,)`` → ``(Q,)`` int64, −1 where
    the camera has none."""
    sel = table["camera"] == camera
    lookup = dict(zip(table["ref_frame"][sel].tolist(), table["frame"][sel].tolist()))
    return np.array([lookup.get(int(k), -1) for k in ref_frames], np.int64)
