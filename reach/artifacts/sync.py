"""``pipeline/sync/<take>/``, written by ``reach sync``: ``time_model.json`` (each camera's clock
on the reference camera's: ``t_ref = A · k / fps + B``) and ``frames/``, every camera's frames on
the reference camera's frame grid: ``ref_frame``, ``time_ref`` (s), ``camera``, ``frame``,
``dt_s`` (s)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Any, cast

import numpy as np

from reach.io.atomic import write_json_atomic
from reach.io.capture import read_json
from reach.io.errors import CaptureError
from reach.io.shards import ShardWriter, read_arrays

#: columns of ``frames/``
FRAME_SCHEMA = {
    "ref_frame": ("int64", ()),
    "time_ref": ("float64", ()),
    "camera": ("str", ()),
    "frame": ("int64", ()),
    "dt_s": ("float64", ()),
}


def camera_frames(table: Mapping[str, np.ndarray], camera: str, ref_frames: np.ndarray) -> np.ndarray:
    """The frame of ``camera`` at each reference frame ``ref_frames (Q,)`` → ``(Q,)`` int64, −1 where
    the camera has none."""
    sel = table["camera"] == camera
    lookup = dict(zip(table["ref_frame"][sel].tolist(), table["frame"][sel].tolist()))
    return np.array([lookup.get(int(k), -1) for k in ref_frames], np.int64)


def read_time_model(sync_dir: str | PathLike[str], take_id: str) -> dict[str, Any]:
    """The ``time_model.json`` of one take written by ``reach sync`` (``CaptureError`` naming the
    file when it is missing or not valid JSON: run ``reach sync`` first)."""
    path = Path(sync_dir) / take_id / "time_model.json"
    if not path.is_file():
        raise CaptureError(path, "missing: run reach sync first")
    return cast(dict[str, Any], read_json(path))  # an object: write_sync writes a mapping


def frame_times_ref(model: Mapping[str, Any], camera: str, frames: np.ndarray | Sequence[int]) -> np.ndarray:
    """Reference-clock start time (s) of ``frames`` (N,) of ``camera``: ``A · k / fps + B``, (N,).

    Raises:
        ValueError: unknown camera, a failed camera (with its reason), or frames not 1-D.
    """
    cams = model["cameras"]
    if camera not in cams:
        raise ValueError(f"camera: {camera!r} is not in the time model (have {sorted(cams)})")
    entry = cams[camera]
    if entry["status"] != "ok":
        raise ValueError(f"camera {camera!r} was not synchronised: {entry['reason']}")
    k = np.asarray(frames, dtype=np.float64)
    if k.ndim != 1:
        raise ValueError(f"frames: expected shape (N,), got {k.shape}")
    t_ref: np.ndarray = entry["A"] * k / entry["fps"] + entry["B"]
    return t_ref


def read_frame_table(sync_dir: Path, take_id: str) -> dict[str, np.ndarray]:
    """The ``frames/`` columns of one take (see the module docstring)."""
    return read_arrays(Path(sync_dir) / take_id / "frames")


def write_sync(take_out: Path, time_model: Mapping[str, Any], frames: Mapping[str, np.ndarray]) -> None:
    """Write ``time_model.json`` and ``frames/`` of one take into ``take_out`` (created)."""
    take_out = Path(take_out)
    take_out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(take_out / "time_model.json", time_model)
    with ShardWriter(
        take_out / "frames",
        schema=FRAME_SCHEMA,
        metadata={"reference": time_model["reference"], "fps": time_model["fps"]},
    ) as w:
        w.write(frames)
