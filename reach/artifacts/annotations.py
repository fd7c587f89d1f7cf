"""``pipeline/annotations/``, written by ``reach annotate-hands``: per take ``<take>/hands/``, the
labels REACH-Net trains on, one row per reference frame::

    ref_frame int64, time_ref float64
    {side}_valid bool, {side}_reason str (ok | no_hand_keypoint | not_detected | no_chest_pose)
    {side}_global_orient (3,) axis-angle world; {side}_hand_pose (45,) flat-hand-mean axis-angle
    {side}_betas (10,); {side}_transl (3,) wrist (m, world); {side}_joints (21, 3) (m, world)
    {side}_hand_keypoint (3,) (m, world; NaN where the elbow or wrist was not triangulated)
    {side}_views int64 (chest estimates fused); {side}_score float64 (their mean detector score)

(metadata: ``flat_hand_mean: true``, ``joint_order: canonical21``), and ``hand_ratio.json``: the
chosen hand-keypoint ratio, every candidate's mean IoU, and the same per take and hand."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reach.io.atomic import write_json_atomic
from reach.io.errors import CaptureError
from reach.io.shards import ShardWriter, read_arrays

RATIO_FILE = "hand_ratio.json"


def write_hand_labels(take_out: Path, columns: Mapping[str, np.ndarray]) -> None:
    """Write one take's ``hands/`` into ``take_out`` (the stage's temporary folder)."""
    meta = {"flat_hand_mean": True, "joint_order": "canonical21", "frame": "world"}
    with ShardWriter(take_out / "hands", metadata=meta) as w:
        w.write(dict(columns))


def write_hand_ratio(out: Path, chosen: Mapping[str, Any]) -> None:
    """Write ``hand_ratio.json`` into ``out`` (the stage's temporary folder)."""
    write_json_atomic(out / RATIO_FILE, dict(chosen))


def read_hand_labels(ann_dir: Path, take_id: str, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """One take's ``hands/`` columns (all, or ``columns``); :class:`CaptureError` naming the folder
    when the take has none."""
    path = Path(ann_dir) / take_id / "hands"
    if not path.is_dir():
        raise CaptureError(path, "no annotations for this take: run reach annotate-hands first")
    return read_arrays(path, columns=columns)
