"""Fixtures for reach.body tests (helpers live in mano_fixture.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mano_fixture import make_mano_arrays, naive_lbs, write_mano_pkl


@pytest.fixture
def mano_arrays() -> dict[str, np.ndarray]:
    return make_mano_arrays(np.random.default_rng(7))


@pytest.fixture
def mano_pkl(tmp_path: Path, mano_arrays: dict[str, np.ndarray]) -> Path:
    return write_mano_pkl(tmp_path / "MANO_RIGHT.pkl", mano_arrays)


@pytest.fixture
def lbs_reference() -> Callable:
    return naive_lbs
