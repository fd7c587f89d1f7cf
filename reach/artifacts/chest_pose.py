"""``pipeline/chest_pose/<take>/``, written by ``reach chest-pose``: ``poses/`` (one row per frame of
both chest videos, columns :data:`POSE_COLUMNS`) and ``summary.json`` (the params it ran with and
each camera's status and statistics)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import CHEST_SIDES
from reach.io.shards import ShardWriter, read_arrays

POSE_COLUMNS = {
    "camera": ("str", ()),  # "left" / "right"
    "frame": ("int64", ()),  # index in the chest video
    "time": ("float64", ()),  # seconds: frame_times if given, else frame / chest_fps
    "cam_from_world": ("float64", (4, 4)),  # metres; NaN where source == "none"
    "source": ("str", ()),  # one of reach.annotate.chest_pose.SOURCES
    "sfm_model": ("int64", ()),  # index into summary sfm.models (-1: not from SfM)
    "n_markers": ("int64", ()),  # markers read in this frame
    "reproj_err_px": ("float64", ()),  # RMS corner error of the final pose vs this frame's reads (NaN: none)
    "marker_err_deg": ("float64", ()),  # the same as an angle between rays
    "marker_gap_s": (
        "float64",
        (),
    ),  # confidence: s to the nearest marker-posed frame (the rig's: the other camera's); inf: none
}


def write_chest_poses(
    out: Path, take_id: str, columns: Mapping[str, Mapping[str, np.ndarray]], summary: Mapping[str, Any]
) -> Path:
    """Write ``out/<take_id>/`` (replaced atomically): ``columns[side]`` holds each
    :data:`POSE_COLUMNS` column but ``camera`` for one chest camera; ``summary`` goes to
    ``summary.json``. Returns the take directory."""
    with atomic_dir(out / take_id) as tmp:
        meta = {"take_id": take_id, "frame": "cam_from_world", "units": "m"}
        with ShardWriter(tmp / "poses", schema=POSE_COLUMNS, metadata=meta) as w:
            for side in CHEST_SIDES:
                c = columns[side]
                w.write({"camera": np.full(len(c["frame"]), side, dtype=object), **c})
        write_json_atomic(tmp / "summary.json", summary)
    return out / take_id


def read_chest_poses(chest_dir: Path, take_id: str) -> dict[str, np.ndarray]:
    """The ``poses/`` columns of one take (both cameras; :data:`POSE_COLUMNS`)."""
    return read_arrays(Path(chest_dir) / take_id / "poses")
