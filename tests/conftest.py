"""Shared fixtures: a tiny rendered twin (4 subjects, 1 s takes, small frames) for stage tests."""

from __future__ import annotations

import pytest

from reach.params import parse_params
from reach.synth.twin import synthesize

TINY_TWIN = {"n_subjects": 3, "activities_per_take": 1, "duration_s": 0.8, "fps": 10.0, "room_width": 192,
             "room_height": 144, "chest_size": 160, "strobe_lead_s": 0.5, "n_room_cameras": 3}


@pytest.fixture(scope="session")
def tiny_twin(tmp_path_factory):
    """``(root, cfg)``: ``root/captures/<take>`` and ``root/truth/<take>`` of a 3-take twin
    (subjects s01..s03; with ``assign_splits(n_val=1, n_test=1)``: s01 train, s02 val, s03 test)."""
    root = tmp_path_factory.mktemp("tiny_twin")
    cfg = parse_params({"synth": TINY_TWIN}).synth
    synthesize(cfg, 0, root / "captures", root / "truth", workers=2)
    return root, cfg
