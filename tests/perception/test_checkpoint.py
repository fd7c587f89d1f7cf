"""Checkpoints are checked whole before a model is allocated: crafted, mismatched and malformed
files fail with one line naming the file."""

from __future__ import annotations

import dataclasses
import time

import pytest
import torch

from reach.io.errors import CheckpointError
from reach.models.reach_net import MODEL_NAME, ReachNet, ReachNetConfig
from reach.perception import hand_regressor as hr
from reach.perception.checkpoint import MAX_PARAMETERS, build_from_checkpoint, save_checkpoint

SMALL = hr.HandRegressorConfig(input_size=16, patch=8, dim=16, depth=1, heads=2, feature_dim=8)


def _save(path, cfg, state, model=hr.MODEL_NAME):
    save_checkpoint(path, model, cfg, state)
    return path


def test_a_round_trip_builds_the_same_model(tmp_path):
    net = hr.HandRegressor(SMALL)
    model, cfg, _ = build_from_checkpoint(
        _save(tmp_path / "ok.pt", SMALL, net.state_dict()), hr.MODEL_NAME, hr.HandRegressor, hr.HandRegressorConfig
    )
    assert cfg == SMALL and not model.training
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), net.state_dict().values()))


def test_a_small_file_cannot_ask_for_a_huge_model(tmp_path):
    """1 KB of config asking for ~10^12 values fails before anything is allocated (meta device)."""
    huge = dataclasses.replace(SMALL, dim=1 << 16, depth=48, heads=2, feature_dim=8)
    path = _save(tmp_path / "huge.pt", huge, {"patch_embed.weight": torch.zeros(1)})
    t0 = time.perf_counter()
    with pytest.raises(CheckpointError, match=r"huge\.pt: its config asks for a model of [\d,]+ values, more than"):
        build_from_checkpoint(path, hr.MODEL_NAME, hr.HandRegressor, hr.HandRegressorConfig)
    assert time.perf_counter() - t0 < 30 and MAX_PARAMETERS < 10**12


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.pop("head.bias"), r"missing head\.bias"),
        (lambda s: s.update(extra=torch.zeros(2)), r"unexpected extra"),
        (lambda s: s.update({"head.bias": torch.zeros(3)}), r"wrong shape head\.bias"),
    ],
)
def test_weights_that_do_not_fit_the_config_are_named(tmp_path, edit, message):
    state = hr.HandRegressor(SMALL).state_dict()
    edit(state)
    with pytest.raises(CheckpointError, match=rf"bad\.pt: weights do not fit the stored config: {message}") as err:
        build_from_checkpoint(
            _save(tmp_path / "bad.pt", SMALL, state), hr.MODEL_NAME, hr.HandRegressor, hr.HandRegressorConfig
        )
    assert "\n" not in str(err.value)


def test_a_config_that_does_not_validate_is_refused(tmp_path):
    path = tmp_path / "cfg.pt"
    torch.save(
        {
            "format": "reach-checkpoint",
            "version": 1,
            "model": hr.MODEL_NAME,
            "config": {**dataclasses.asdict(SMALL), "patch": 5},
            "state_dict": {},
            "meta": {},
        },
        path,
    )
    with pytest.raises(CheckpointError, match=r"cfg\.pt: config does not match HandRegressorConfig: .*divisible"):
        build_from_checkpoint(path, hr.MODEL_NAME, hr.HandRegressor, hr.HandRegressorConfig)


@pytest.mark.parametrize(
    "payload", [{"state_dict": [1, 2]}, {"state_dict": {"w": [1.0]}}, {"config": "dim=16"}, {"meta": 3}]
)
def test_a_malformed_payload_is_refused(tmp_path, payload):
    path = tmp_path / "malformed.pt"
    torch.save(
        {
            "format": "reach-checkpoint",
            "version": 1,
            "model": hr.MODEL_NAME,
            "config": dataclasses.asdict(SMALL),
            "state_dict": {},
            "meta": {},
            **payload,
        },
        path,
    )
    with pytest.raises(CheckpointError, match=r"malformed\.pt: malformed checkpoint"):
        build_from_checkpoint(path, hr.MODEL_NAME, hr.HandRegressor, hr.HandRegressorConfig)


def test_a_crafted_reach_net_checkpoint_is_refused_by_the_model_registry(tmp_path):
    """What `reach evaluate`, `infer`, `arctic` and stage 2's --init load, and what the CLI turns
    into one line on stderr (a FileFieldError)."""
    from reach.io.errors import FileFieldError
    from reach.models.registry import load_model

    huge = ReachNetConfig(dim=1 << 14, layers=48, heads=4, pose_dim=16, pose_heads=2)
    path = _save(tmp_path / "model.pt", huge, {"x": torch.zeros(1)}, model=MODEL_NAME)
    with pytest.raises(CheckpointError, match=r"model\.pt: its config asks for a model of") as err:
        load_model(path)
    assert isinstance(err.value, FileFieldError)


def test_reach_net_builds_on_the_meta_device():
    with torch.device("meta"):
        state = ReachNet(ReachNetConfig()).state_dict()
    assert state and all(t.device.type == "meta" for t in state.values())
