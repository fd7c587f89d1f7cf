"""``pipeline/triangulate/<take>/joints/``, written by ``reach triangulate``: one row per reference
frame (``pipeline/sync``)::

    ref_frame int64; time_ref float64 (s, reference clock)
    joints (17, 3), joints_paper (17, 3), joints_consensus (17, 3) float64 (m, world; NaN: failed)
    joint_ok (17,) bool; joint_error_m (17,) float64; joint_views (17,) int64
    mirrored_views int64 (views whose detector named left and right the other way round)

``joints`` are those of the params' ``triangulate.method``; keypoints in COCO-17 order."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reach.io.shards import ShardWriter, read_arrays


def write_joints(take_out: Path, columns: Mapping[str, np.ndarray], method: str) -> None:
    """Write one take's ``joints/`` into ``take_out`` (the stage's temporary folder)."""
    with ShardWriter(take_out / "joints", metadata={"method": method, "keypoints": "COCO-17"}) as w:
        w.write(dict(columns))


def read_joints(tri_dir: Path, take_id: str, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """One take's ``joints/`` columns (all, or ``columns``)."""
    return read_arrays(Path(tri_dir) / take_id / "joints", columns=columns)
