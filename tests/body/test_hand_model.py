"""The hand model of the annotation's θ/β: the built-in hand at the subject's size, or MANO from a
directory, and which one the params' hand regressor implies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from mano_fixture import write_mano_dir

from reach.body.hand_mesh import build_reach_hand
from reach.body.hand_model import DEFAULT_HAND_SIZE, MANO_REGRESSORS, HandModel, labels_hand_model
from reach.body.mano import load_mano
from reach.io.errors import CaptureError
from reach.params import PerceptionParams
from reach.perception.backends import backend_spec

FIELDS = ("v_template", "faces", "joint_regressor", "weights", "posedirs", "shapedirs", "hands_mean", "joint_template")


def _same(a, b) -> bool:
    return a.side == b.side and all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)


def test_the_reach_hand_is_the_built_in_hand_at_the_subjects_size():
    m = HandModel()
    assert m.name == "reach" and m.sized_by_subject
    for side in ("left", "right"):
        assert _same(m.data(side, (0.2, 0.09)), build_reach_hand(side, 0.2, 0.09))
        assert _same(m.data(side), build_reach_hand(side, *DEFAULT_HAND_SIZE))
    assert not _same(m.data("right", (0.2, 0.09)), m.data("right"))


def test_mano_is_read_from_the_directory_for_both_sides_and_ignores_the_subjects_size(tmp_path):
    d = write_mano_dir(tmp_path / "mano")
    m = HandModel(d)
    assert m.name == "mano" and not m.sized_by_subject
    for side in ("left", "right"):
        ref = load_mano(d / f"MANO_{side.upper()}.pkl", side=side, tips="smplx")
        assert _same(m.data(side), ref) and _same(m.data(side, (0.2, 0.09)), ref)
    layers = m.layers((0.2, 0.09), dtype=torch.float64)
    assert set(layers) == {"left", "right"}
    for side, layer in layers.items():
        assert layer.side == side and layer.flat_hand_mean and layer.v_template.dtype == torch.float64
        assert np.allclose(layer.v_template.numpy(), m.data(side).v_template)


def test_a_missing_or_corrupt_mano_file_is_named(tmp_path):
    d = write_mano_dir(tmp_path / "mano")
    (d / "MANO_LEFT.pkl").unlink()
    with pytest.raises(CaptureError, match="MANO_LEFT.pkl: MANO model file missing"):
        HandModel(d).models()
    (d / "MANO_LEFT.pkl").write_bytes(b"not a pickle")
    with pytest.raises(CaptureError) as err:
        HandModel(d).layers()
    assert str(d / "MANO_LEFT.pkl") in str(err.value)


def test_the_hand_regressor_decides_the_labels_hand_model():
    assert labels_hand_model(PerceptionParams()) == HandModel()
    hamer = PerceptionParams(hand_regressor="hamer", external="/data/weights")
    assert labels_hand_model(hamer) == HandModel(Path("/data/weights/hamer"))
    assert hash(labels_hand_model(hamer)) == hash(HandModel(Path("/data/weights/hamer")))  # a cache key


def test_a_mano_regressor_backend_requires_the_mano_files_its_labels_are_posed_with():
    for name, sub in MANO_REGRESSORS.items():
        files = backend_spec("hand_regressor", name).files
        assert {f"{sub}/MANO_LEFT.pkl", f"{sub}/MANO_RIGHT.pkl"} <= set(files), name
