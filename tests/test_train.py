"""``reach train``: learning, checkpoints, bit-for-bit resume, stage 2 from stage 1, DDP on gloo."""

from __future__ import annotations

import json
import os
import socket
from dataclasses import replace

import numpy as np
import pytest
import torch
import torch.multiprocessing as mp
from fake_tokens import write_tokens

from reach.io.errors import CheckpointError
from reach.models.reach_net import ReachNetConfig
from reach.params import Params
from reach.training import MODEL_FILE, load_reach_net, stage_settings, train

CFG = ReachNetConfig(pose_dim=16, pose_layers=1, pose_heads=2, dim=32, layers=1, heads=4)
TAKES = {"a": ("train", "room_a"), "b": ("train", "room_b"), "c": ("train", "room_a"), "v": ("val", "room_a")}


def _settings(**kw):
    """Stage 1's settings at the default params, shrunk for the tests."""
    base = dict(steps=6, sequences=4, frames=3, cameras=3, lr=3e-3, threads=1, val_every=3, ckpt_every=3, log_every=1)
    return replace(stage_settings(Params(), kw.pop("stage", 1)), **{**base, **kw})


@pytest.fixture(scope="module")
def tokens(tmp_path_factory):
    return write_tokens(tmp_path_factory.mktemp("tokens"), TAKES)


@pytest.fixture(scope="module")
def tokens_all_ok(tmp_path_factory):
    return write_tokens(tmp_path_factory.mktemp("tokens_ok"), TAKES, all_views_ok=True)


def _weights(path):
    return load_reach_net(path)[0].state_dict()


def test_training_learns_and_writes_its_outputs(tokens, tmp_path):
    s = train(tokens, tmp_path / "s1", tmp_path / "curves", CFG, _settings(steps=40, val_every=20), progress=False)
    lines = (tmp_path / "curves" / "plots" / "metrics" / "loss_total.tsv").read_text().splitlines()
    assert lines[0] == "step\tloss_total" and len(lines) == 41
    first = sum(float(x.split("\t")[1]) for x in lines[1:6]) / 5
    last = sum(float(x.split("\t")[1]) for x in lines[-5:]) / 5
    assert last < 0.7 * first
    assert {"val_loss", "val_pa_mpjpe_mm", "val_joint_angle_deg"} <= set(s)
    model, meta = load_reach_net(tmp_path / "s1" / MODEL_FILE)
    assert model.cfg.body_dim == 16 and model.cfg.hand_dim == 8  # input widths from the tokens
    assert meta["stage"] == 1 and meta["train_subjects"] == ["s00", "s01", "s02"]
    assert json.loads((tmp_path / "s1" / "summary.json").read_text())["steps"] == 40
    assert set(json.loads((tmp_path / "curves" / "metrics.json").read_text())) >= {"loss_total", "val_loss"}


def test_resume_continues_bit_for_bit(tokens, tmp_path):
    train(tokens, tmp_path / "full", tmp_path / "c1", CFG, _settings(steps=6), progress=False)
    train(tokens, tmp_path / "part", tmp_path / "c2", CFG, _settings(steps=3), progress=False)
    train(tokens, tmp_path / "part", tmp_path / "c2", CFG, _settings(steps=6), resume=True, progress=False)
    a, b = _weights(tmp_path / "full" / MODEL_FILE), _weights(tmp_path / "part" / MODEL_FILE)
    for k in a:
        assert torch.equal(a[k], b[k]), k
    curve = (tmp_path / "c2" / "plots" / "metrics" / "loss_total.tsv").read_text().splitlines()
    assert [ln.split("\t")[0] for ln in curve[1:]] == [str(i) for i in range(1, 7)]
    with pytest.raises(CheckpointError, match="no training state"):
        train(tokens, tmp_path / "nothing", tmp_path / "c3", CFG, _settings(), resume=True, progress=False)


def test_stage_two_starts_from_stage_one(tokens, tmp_path):
    train(tokens, tmp_path / "s1", tmp_path / "c1", CFG, _settings(steps=3), progress=False)
    other = ReachNetConfig(dim=64, heads=4)  # ignored: stage 2 keeps stage 1's architecture
    s = train(
        tokens,
        tmp_path / "s2",
        tmp_path / "c2",
        other,
        _settings(stage=2, steps=2, cameras=2),
        init=tmp_path / "s1" / MODEL_FILE,
        progress=False,
    )
    model, meta = load_reach_net(tmp_path / "s2" / MODEL_FILE)
    assert model.cfg.dim == 32 and meta["stage"] == 2 and s["stage"] == 2
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="bad.pt"):
        train(
            tokens, tmp_path / "s2b", tmp_path / "c3", CFG, _settings(stage=2), init=tmp_path / "bad.pt", progress=False
        )


def _ddp_worker(rank, world, port, tokens, out):
    os.environ.update(
        {
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
            "RANK": str(rank),
            "WORLD_SIZE": str(world),
            "LOCAL_RANK": str(rank),
        }
    )
    try:
        train(tokens, out, out.parent / "ddp_curves", CFG, _settings(steps=3, val_every=100), progress=False)
    finally:
        torch.distributed.destroy_process_group()


def test_ddp_on_two_cpu_processes_matches_one_process(tokens_all_ok, tmp_path):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    mp.spawn(_ddp_worker, args=(2, port, tokens_all_ok, tmp_path / "ddp"), nprocs=2, join=True)
    single = train(
        tokens_all_ok, tmp_path / "one", tmp_path / "c1", CFG, _settings(steps=3, val_every=100), progress=False
    )
    ddp = json.loads((tmp_path / "ddp" / "summary.json").read_text())
    assert ddp["world_size"] == 2 and single["world_size"] == 1
    assert ddp["loss_total"] == pytest.approx(single["loss_total"], rel=1e-4)
    a, b = _weights(tmp_path / "ddp" / MODEL_FILE), _weights(tmp_path / "one" / MODEL_FILE)
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-5), k


def test_cli_errors_name_the_file(tokens, tmp_path):
    """`reach train` without tokens and `reach evaluate` with a checkpoint of other feature
    widths: one line naming the file, exit status 1."""
    from typer.testing import CliRunner

    from reach.cli import app

    runner = CliRunner()
    res = runner.invoke(
        app,
        ["train", "--tokens", str(tmp_path / "none"), "--out", str(tmp_path / "o"), "--curves", str(tmp_path / "c")],
    )
    assert res.exit_code == 1 and "no tokens" in res.output and str(tmp_path / "none") in res.output
    train(tokens, tmp_path / "s1", tmp_path / "c1", CFG, _settings(steps=1), progress=False)
    other = write_tokens(tmp_path / "wide", TAKES, body_dim=24)
    res = runner.invoke(
        app,
        ["evaluate", "x", "--checkpoint", str(tmp_path / "s1" / MODEL_FILE), "--tokens", str(other), "--split", "val"],
    )
    assert res.exit_code == 1 and "model.pt" in res.output and "body_dim 16 vs 24" in res.output


def test_ablations_and_baselines_are_set_up_from_params():
    from reach.params import Params
    from reach.training import ablation, baseline_setup, model_config, stage_settings

    p = Params()
    cfg, s = ablation(p, "no_body", model_config(p), stage_settings(p, 1))
    assert not cfg.use_body and cfg.autoregressive and s.cameras == p.train.s1.cameras
    cfg, s = ablation(p, "no_multiview", model_config(p), stage_settings(p, 2))
    assert cfg.use_body and s.cameras == 1
    assert ablation(p, None, CFG, _settings()) == (CFG, _settings())
    with pytest.raises(ValueError, match="not in params.ablations"):
        ablation(p, "no_such", model_config(p), stage_settings(p, 1))
    cfg, s = baseline_setup(p, "hamer")
    assert s.cameras == 1 and s.steps == p.train.s2.steps and s.lr == p.baselines.lr and s.weights.C == 0.0
    with pytest.raises(ValueError, match="expected one of"):
        baseline_setup(p, "no_such")


def test_cli_rejects_unknown_variants(tmp_path):
    from typer.testing import CliRunner

    from reach.cli import app

    runner = CliRunner()
    for args, says in (
        (["train", "--ablation", "no_such"], "ablations has no entry 'no_such'"),
        (["baseline", "no_such"], "not a baseline"),
        (["ablation", "no_such"], "ablations has no entry 'no_such'"),
    ):
        res = runner.invoke(app, [*args, "--tokens", str(tmp_path)])
        assert res.exit_code == 1 and says in res.output, (args, res.output)
        assert "Traceback" not in res.output


def test_the_losses_pose_joints_with_the_labels_hand_model(tokens, tmp_path):
    """With MANO as the labels' hand model, only the joint term L_J changes: the others compare
    parameters, not posed joints."""
    from body.mano_fixture import write_mano_dir

    from reach.body.hand_model import HandModel

    mano = HandModel(write_mano_dir(tmp_path / "mano"))
    first = {}
    for name, model in (("reach", HandModel()), ("mano", mano)):
        curves = tmp_path / f"curves_{name}"
        train(tokens, tmp_path / name, curves, CFG, _settings(steps=1), progress=False, hand_model=model)
        metrics = curves / "plots" / "metrics"
        first[name] = {f.stem: float(f.read_text().splitlines()[1].split("\t")[1]) for f in metrics.glob("loss_*.tsv")}
    assert first["reach"].keys() == first["mano"].keys() and "loss_J" in first["reach"]
    for term, value in first["reach"].items():
        if term in ("loss_J", "loss_total"):
            assert value != pytest.approx(first["mano"][term], rel=1e-3), term
        else:
            assert value == pytest.approx(first["mano"][term], rel=1e-6), term


def test_wilor_poses_its_first_estimate_with_the_labels_hand_model(tmp_path):
    from body.mano_fixture import write_mano_dir

    from reach.body.mano import load_mano
    from reach.models.baselines.wilor import Wilor
    from reach.params import PerceptionParams
    from reach.training import baseline_setup

    d = write_mano_dir(tmp_path / "hamer")
    p = Params(perception=PerceptionParams(hand_regressor="hamer", external=str(tmp_path)))
    for name in ("hamer", "wilor"):
        assert baseline_setup(p, name)[0].mano_dir == str(d)
        assert baseline_setup(Params(), name)[0].mano_dir is None
    right = load_mano(d / "MANO_RIGHT.pkl", side="right")
    layer = Wilor(baseline_setup(p, "wilor")[0]).right
    assert np.allclose(layer.v_template.numpy(), right.v_template, atol=1e-6)
    assert np.allclose(layer.shapedirs.numpy(), right.shapedirs, atol=1e-6)
