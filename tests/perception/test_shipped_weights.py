"""The shipped pretrained weights (``models/perception``): each checkpoint is the file its model
card names (sha256), loads into its model, and was trained on the pretraining corpus, not the twin."""

from __future__ import annotations

import json

import pytest
import torch
from stage_closure import ROOT

from reach import paths
from reach.params import load_params
from reach.perception import backends
from reach.perception.run import PRETRAIN_COMMAND, load_models, sha256_of

WEIGHTS = ROOT / paths.PERCEPTION


@pytest.mark.parametrize("name", list(backends.CHECKPOINTS))
def test_each_checkpoint_is_the_file_its_card_names(name):
    card = json.loads((WEIGHTS / f"{name}.card.json").read_text())
    path = WEIGHTS / backends.CHECKPOINTS[name]
    assert card["file"] == path.name and card["sha256"] == sha256_of(path) and card["bytes"] == path.stat().st_size
    assert card["command"] == PRETRAIN_COMMAND and card["held_out"] and card["seconds"] > 0
    state = torch.load(path, weights_only=True)["state_dict"]
    assert card["parameters"] == sum(v.numel() for v in state.values())


def test_the_weights_load_fit_the_budget_and_come_from_the_corpus():
    params = load_params(ROOT / "params.yaml")
    assert ROOT / params.perception.weights == WEIGHTS
    models = load_models(WEIGHTS)
    assert set(models) == set(backends.CHECKPOINTS)
    assert sum(p.stat().st_size for p in WEIGHTS.iterdir()) <= 50e6
    cards = [json.loads((WEIGHTS / f"{n}.card.json").read_text()) for n in backends.CHECKPOINTS]
    assert {c["corpus"]["seed"] for c in cards} == {params.pretrain.seed} != {params.base.seed}
    assert cards[0]["corpus"]["people"] == params.pretrain.corpus.n_subjects
