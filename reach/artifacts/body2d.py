"""``pipeline/body2d``: the ``body`` backend's output per room-camera frame (``reach body2d``):
``take``, ``camera``, ``frame``, ``keypoints (17, 3)`` (x, y px, confidence), ``region (4,)``
the person crop (image px), ``seg (h, w)`` its classes (:data:`reach.perception.body_model.SEG_CLASSES`)
and the hand boxes."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reach.io.errors import CaptureError


def rows_by_camera(body2d: Mapping[str, np.ndarray], take_id: str) -> dict[str, dict[str, np.ndarray]]:
    """One take's rows of the body2d columns, per camera id and sorted by frame (the ``take`` and
    ``camera`` columns dropped). Raises :class:`CaptureError` when the take has no rows."""
    sel = np.flatnonzero(body2d["take"] == take_id)
    if len(sel) == 0:
        raise CaptureError(Path("body2d"), f"no rows for take {take_id} (re-run reach body2d)")
    out = {}
    for cam in np.unique(body2d["camera"][sel]):
        rows = sel[body2d["camera"][sel] == cam]
        rows = rows[np.argsort(body2d["frame"][rows], kind="stable")]
        out[str(cam)] = {k: v[rows] for k, v in body2d.items() if k not in ("take", "camera")}
    return out
