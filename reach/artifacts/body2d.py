"""``pipeline/body2d/``, written by ``reach body2d``: the ``body`` backend's output, one row per
(take, camera, frame)::

    take, camera (str); frame (int64)
    keypoints (17, 3) float32       COCO-17 (x px, y px, confidence in [0, 1]); NaN x/y: no person
    person_box (4,) float64         xyxy px (NaN: no person); person_score float32
    region (4,) float64             the crop the segmentation covers, xyxy image px
    seg (h, w) uint8                classes 0 background, 1 body, 2 left hand, 3 right hand over
                                    `region` (h, w = crop / 2; see reach.perception.body_model)
    left_hand_box, right_hand_box (4,) float64   the hand class's extent, image px (NaN: none)
    left_hand_px, right_hand_px float32          its area (image px²)
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reach.io.errors import CaptureError
from reach.io.shards import ShardWriter, read_arrays

#: the segmentation classes of ``seg`` (:data:`reach.perception.body_model.SEG_CLASSES`)
SEG_CLASSES = ("background", "body", "left_hand", "right_hand")


def body2d_writer(out: Path, frame_stride: int) -> ShardWriter:
    """The shard writer of ``out`` (a context manager; rows are written take by take)."""
    return ShardWriter(
        out, metadata={"frame_stride": frame_stride, "keypoints": "COCO-17", "seg_classes": list(SEG_CLASSES)}
    )


def read_body2d(body2d_dir: Path, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """Every row of ``pipeline/body2d`` (all columns, or ``columns``; see the module docstring)."""
    return read_arrays(body2d_dir, columns=columns)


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
