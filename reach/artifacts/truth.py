"""``pipeline/truth/<take>/``, written by ``reach synth``: the twin's ground truth, for evaluation
only — ``clocks.json`` (each camera's true clock), ``frames/`` (per camera frame: its true
``cam_from_world``), ``hands/`` (on the motion grid ``time``: each side's MANO parameters and
joints, the body joints) and ``labels/`` (the perception stand-ins' training crops).

Which modules may read it is fixed (``tests/test_architecture.py``): the twin itself, the
evaluation and the annotation-accuracy stages, and, until pretrained perception replaces them,
the stand-ins' training and the ``tokens.labels: truth`` study."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np

from reach.io.capture import read_json
from reach.io.errors import CaptureError
from reach.io.shards import read_arrays


def _take_dir(truth_dir: Path, take_id: str) -> Path:
    path = Path(truth_dir) / take_id
    if not path.is_dir():
        raise CaptureError(path, "no truth for this take (the twin's truth is written by reach synth)")
    return path


def read_truth_clocks(truth_dir: Path, take_id: str) -> dict[str, Any]:
    """``clocks.json`` of one take."""
    # reach synth writes it as a JSON object
    return cast(dict[str, Any], read_json(_take_dir(truth_dir, take_id) / "clocks.json"))


def read_truth_frames(truth_dir: Path, take_id: str) -> dict[str, np.ndarray]:
    """``frames/`` of one take."""
    return read_arrays(_take_dir(truth_dir, take_id) / "frames")


def read_truth_hands(truth_dir: Path, take_id: str, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """``hands/`` of one take (all columns, or ``columns``)."""
    return read_arrays(_take_dir(truth_dir, take_id) / "hands", columns=columns)
