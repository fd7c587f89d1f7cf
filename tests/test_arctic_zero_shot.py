"""``reach arctic``: REACH-Net's zero-shot evaluation on a tiny ARCTIC-layout twin, end to end
through the CLI with tiny randomly initialised perception backbones and REACH-Net, and on the
layout of ARCTIC's documentation (tests/arctic_docs.py: processed masks, cropped images)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from arctic_docs import SEQS, SUBJECT, file_joints, naive_bounds_valid, naive_masks, write_documented_arctic
from arctic_docs import T as DOC_T
from fake_tokens import write_tokens
from typer.testing import CliRunner

from reach.arctic import reader as A
from reach.arctic import zero_shot as R
from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.cli import app
from reach.geometry.rotations import matrix_to_axis_angle
from reach.io.errors import CheckpointError
from reach.models.reach_net import MODEL_NAME, ReachNet, ReachNetConfig
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception import hand_regressor as hr
from reach.perception.backends import CHECKPOINTS, load_backend
from reach.perception.checkpoint import save_checkpoint
from reach.prediction import mean_pose_model, predict_reach_net
from reach.synth.arctic import write_arctic_twin
from reach.tokens.dataset import load_tokens
from reach.training import MODEL_FILE, load_reach_net

VIEWS = (1, 5)
N_FRAMES = 24  # ARCTIC's protocol drops the images < 10 and >= 14: 4 frames of each sequence are evaluated
OFFSET = 1  # the twin's ioi_offset with seed 1
PROTOCOL = [9, 10, 11, 12]  # images 10..13 - ioi_offset
KEYS = {
    "mpjpe_ra_mm",
    "mpjpe_ra_mm_std",
    "pa_mpjpe_mm",
    "mean_pose_mpjpe_ra_mm",
    "n_frames",
    "n_sequences",
    "n_views",
    "person_share",
}


def _net(path: Path, body_dim: int, hand_dim: int) -> Path:
    torch.manual_seed(1)
    cfg = ReachNetConfig(
        body_dim=body_dim, hand_dim=hand_dim, pose_dim=16, pose_layers=1, pose_heads=2, dim=32, layers=1, heads=4
    )
    net = ReachNet(cfg)
    with torch.no_grad():  # the heads start at zero: make the untrained model's outputs depend on its inputs
        for head in (net.hand_head, net.view_head):
            head[-1].weight.normal_(0, 0.05)
    return save_checkpoint(path, MODEL_NAME, cfg, net.state_dict(), {})


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("arctic_eval")
    root = tmp / "arctic"
    write_arctic_twin(root, n_subjects=1, seqs_per_subject=2, n_frames=N_FRAMES, width=96, height=72, seed=1)
    perception = tmp / "perception"
    perception.mkdir()
    torch.manual_seed(0)
    detector = det.CenterDetector(det.DetectorConfig(widths=(4, 4, 8, 8)))
    with torch.no_grad():
        detector.heat.bias.fill_(6.0)  # a "person" in every frame: the body branch runs too
    body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12))
    reg = hr.HandRegressor(hr.HandRegressorConfig(input_size=16, patch=8, dim=16, depth=1, heads=2, feature_dim=6))
    for name, model in (("person_detector", detector), ("body", body), ("hand_regressor", reg)):
        save_checkpoint(perception / CHECKPOINTS[name], name, model.cfg, model.state_dict(), {})
    ckpt = _net(tmp / "net" / MODEL_FILE, 12, 6)
    tokens = write_tokens(
        tmp / "tokens", {"t0": ("train", "room_a"), "t1": ("train", "room_b"), "t2": ("test", "room_a")}
    )
    params = tmp / "params.yaml"
    params.write_text(yaml.safe_dump({"arctic": {"root": str(root), "views": list(VIEWS)}}))
    args = [
        "arctic",
        "--params",
        str(params),
        "--checkpoint",
        str(ckpt),
        "--perception",
        str(perception),
        "--tokens",
        str(tokens),
        "--out",
        str(tmp / "out"),
        "--metrics",
        str(tmp / "metrics.json"),
    ]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output + repr(res.exception)
    return tmp, root, perception, ckpt, tokens, res


def _twin_valid(root, seq):
    """(T, 2) ARCTIC's hand rule against the full images of VIEWS (the twin has no processed_seqs/)."""
    misc = json.loads((root / "meta" / "misc.json").read_text())["s01"]
    J = A.gt_joints(A.read_mano(root, "s01", seq), A.hand_models())
    out = np.zeros(J.shape[:2], bool)
    for v in VIEWS:
        out |= naive_bounds_valid(J, np.array(misc["world2cam"][v - 1]), np.array(misc["intris_mat"][v - 1]), 96, 72)
    return out


def test_outputs_and_metric_keys(setup):
    tmp, root, *_, res = setup
    m = json.loads((tmp / "metrics.json").read_text())
    assert set(m) == KEYS
    assert A.read_misc(root)["s01"].ioi_offset == OFFSET
    valid = {q: _twin_valid(root, q)[PROTOCOL] for q in ("box_grab_01", "box_grab_02")}
    scored = sum(int(v.any(1).sum()) for v in valid.values())
    assert m["n_sequences"] == 2 and m["n_views"] == 2 and m["n_frames"] == scored > 0
    assert m["person_share"] == 1.0  # the stand-in detector fires everywhere
    assert 0 < m["pa_mpjpe_mm"] < m["mpjpe_ra_mm"] < 500 and m["mean_pose_mpjpe_ra_mm"] > 0
    frames = pd.read_parquet(tmp / "out" / "per_frame.parquet")
    assert list(frames.columns) == [
        "subject",
        "sequence",
        "frame",
        "mpjpe_ra_mm",
        "pa_mpjpe_mm",
        "mean_pose_mpjpe_ra_mm",
        "views_ok",
        "person_views",
        "left_valid",
        "right_valid",
    ]
    assert len(frames) == 8 and set(frames["sequence"]) == {"box_grab_01", "box_grab_02"}
    for q, v in valid.items():  # only ARCTIC's frames, with its masks
        got = frames[frames["sequence"] == q]
        assert got["frame"].tolist() == PROTOCOL
        assert np.array_equal(got[["left_valid", "right_valid"]].to_numpy(), v)
    assert (frames["views_ok"] == 2).all()
    seqs = pd.read_parquet(tmp / "out" / "per_sequence.parquet")
    assert len(seqs) == 2 and (seqs["n_frames"] == 4).all()
    assert (seqs["images"] == "images").all() and (seqs["valid_source"] == "image_bounds").all()
    assert np.allclose(seqs["mpjpe_ra_mm"], frames.groupby("sequence")["mpjpe_ra_mm"].mean().to_numpy())
    assert "MPJPE.ra" in res.stdout


def _naive_ra(pred, hands_pose, betas, gt_world, frames, valid) -> np.ndarray:
    """Per protocol frame: mean over its valid hands of the mean wrist-aligned joint distance, mm
    (loops; NaN where no hand is valid). ``pred`` etc. are indexed by position in ``frames``,
    ``gt_world (T, 2, 21, 3)`` and ``valid (T, 2)`` by MANO frame."""
    out = []
    data = {side: build_reach_hand(side, 0.18, 0.085) for side in ("left", "right")}
    for i, k in enumerate(frames):
        errs = []
        for h, side in enumerate(("left", "right")):
            if not valid[k, h]:
                continue
            flat = HandLayer(data[side], flat_hand_mean=True, dtype=torch.float64)
            with torch.no_grad():
                p = (
                    flat(
                        matrix_to_axis_angle(torch.as_tensor(pred[i, h]))[None],
                        torch.as_tensor(hands_pose[i, h])[None],
                        torch.as_tensor(betas[i, h])[None],
                    )
                    .joints[0]
                    .numpy()
                )
            g = gt_world[k, h]
            p, g = p - p[0], g - g[0]
            errs.append(np.mean([np.linalg.norm(p[j] - g[j]) for j in range(21)]))
        out.append(1000 * sum(errs) / len(errs) if errs else np.nan)
    return np.array(out)


def _twin_gt(root, seq):
    """GT world joints straight from the file: a hands-mean layer fed the file's θ (the smplx way)."""
    mano = np.load(A.mano_path(root, "s01", seq), allow_pickle=True).item()
    T = len(mano["left"]["rot"])
    out = np.zeros((T, 2, 21, 3))
    for h, side in enumerate(("left", "right")):
        layer = HandLayer(build_reach_hand(side, 0.18, 0.085), flat_hand_mean=False, dtype=torch.float64)
        d = {k: np.asarray(mano[side][k], np.float64) for k in ("rot", "pose", "shape", "trans")}
        d["shape"] = np.broadcast_to(d["shape"], (T, 10)).copy()
        with torch.no_grad():
            out[:, h] = layer(*(torch.as_tensor(d[x]) for x in ("rot", "pose", "shape", "trans"))).joints.numpy()
    return out


def test_the_metric_equals_a_naive_recomputation(setup):
    tmp, root, perception, ckpt, tokens, _ = setup
    frames = pd.read_parquet(tmp / "out" / "per_frame.parquet")
    net, _ = load_reach_net(ckpt)
    body = load_backend("body", "reach", perception, score_min=0.3)
    features = load_backend("body_features", "reach", perception)
    reg = load_backend("hand_regressor", "reach", perception)
    misc = A.read_misc(root)
    hands = A.hand_models()
    mean = mean_pose_model(load_tokens(tokens, ("train",)))
    for q in ("box_grab_01", "box_grab_02"):
        mano = A.read_mano(root, "s01", q)
        take, _ = R.sequence_tokens(
            root,
            "s01",
            q,
            misc["s01"],
            VIEWS,
            A.gt_labels(mano, hands),
            body,
            features,
            reg,
            conf_min=0.3,
            crop_px=32,
            frames=np.array(PROTOCOL),
        )
        assert take.ref_frame.tolist() == PROTOCOL and take.frames[:, 0].tolist() == [f + OFFSET for f in PROTOCOL]
        p = predict_reach_net(net, take, np.arange(2))
        got = frames[frames["sequence"] == q].sort_values("frame")
        gt, valid = _twin_gt(root, q), _twin_valid(root, q)
        assert np.allclose(
            got["mpjpe_ra_mm"],
            _naive_ra(p.O_world, p.hand_pose, p.betas, gt, PROTOCOL, valid),
            atol=1e-3,
            equal_nan=True,
        )
        F = len(got)
        mp = [np.repeat(mean[k][None], F, 0) for k in ("O_world", "hand_pose", "betas")]
        assert np.allclose(got["mean_pose_mpjpe_ra_mm"], _naive_ra(*mp, gt, PROTOCOL, valid), atol=1e-6, equal_nan=True)
    m = json.loads((tmp / "metrics.json").read_text())
    assert m["mpjpe_ra_mm"] == pytest.approx(frames["mpjpe_ra_mm"].mean(), abs=1e-9)
    assert m["mpjpe_ra_mm_std"] == pytest.approx(frames["mpjpe_ra_mm"].std(ddof=0), abs=1e-9)


def test_the_documented_layout_end_to_end(setup, tmp_path):
    """ARCTIC's documented layout (full and cropped images, processed masks, list and float
    variants) through run_arctic: ARCTIC's frames, its masks, and MPJPE.ra as loops compute it."""
    _, _, perception, ckpt, tokens, _ = setup
    root = tmp_path / "arctic_docs"
    written = write_documented_arctic(root)
    net, _ = load_reach_net(ckpt)
    body = load_backend("body", "reach", perception, score_min=0.3)
    features = load_backend("body_features", "reach", perception)
    reg = load_backend("hand_regressor", "reach", perception)
    mean = mean_pose_model(load_tokens(tokens, ("train",)))
    out, metrics = tmp_path / "out", tmp_path / "m.json"
    s = R.run_arctic(root, net, body, features, reg, mean, out, metrics, views=VIEWS, checkpoint=ckpt, progress=False)
    frames = pd.read_parquet(out / "per_frame.parquet")
    seqs = pd.read_parquet(out / "per_sequence.parquet").set_index("sequence")
    assert seqs["images"].to_dict() == {
        "box_grab_01": "images",
        "box_use_01": "cropped_images",
        "ketchup_grab_01": "images",
    }
    assert seqs["valid_source"].to_dict() == {
        "box_grab_01": "processed_seqs",
        "box_use_01": "processed_seqs",
        "ketchup_grab_01": "image_bounds",
    }
    misc = A.read_misc(root)[SUBJECT]
    hands = A.hand_models()
    n_scored = 0
    for q in SEQS:
        got = frames[frames["sequence"] == q].sort_values("frame")
        keep = [i - 2 for i in range(10, DOC_T - 10)]  # ioi_offset 2
        assert got["frame"].tolist() == keep
        gt = file_joints(root, q, hands)
        valid = naive_masks(root, q, written, gt)
        assert np.array_equal(got[["left_valid", "right_valid"]].to_numpy(), valid[keep])
        assert (got["views_ok"] == 2).all()  # the crops find both hands in both views, full or cropped
        _, proc, source = R.sequence_protocol(root, SUBJECT, q, misc, DOC_T, VIEWS)
        take, _ = R.sequence_tokens(
            root,
            SUBJECT,
            q,
            misc,
            VIEWS,
            A.gt_labels(A.read_mano(root, SUBJECT, q), hands),
            body,
            features,
            reg,
            conf_min=0.3,
            crop_px=32,
            frames=np.array(keep),
            source=source,
            processed=proc,
        )
        p = predict_reach_net(net, take, np.arange(2))
        ref = _naive_ra(p.O_world, p.hand_pose, p.betas, gt, keep, valid)
        assert np.allclose(got["mpjpe_ra_mm"], ref, atol=1e-3, equal_nan=True), q
        n_scored += int(np.isfinite(ref).sum())
    assert s["n_frames"] == n_scored < len(frames) == 12
    assert s["mpjpe_ra_mm"] == pytest.approx(np.nanmean(frames["mpjpe_ra_mm"]), abs=1e-9)


def test_the_mean_pose_reads_only_the_training_labels(setup):
    tokens = setup[4]
    a, b = R.training_mean_pose(tokens), mean_pose_model(load_tokens(tokens, ("train",)))
    for k in a:
        assert np.allclose(a[k], b[k], atol=1e-12)


def test_hand_boxes_follow_the_protocol(setup):
    root = setup[1]
    cam = A.arctic_cameras(A.read_misc(root)["s01"])[0]
    J = A.gt_joints(A.read_mano(root, "s01", "box_grab_01"), A.hand_models())
    b = R.hand_boxes(J, cam)
    assert np.allclose(b[..., :2], cam.project(J.mean(2)))
    z = (cam.R @ J[1, 0, 0] + cam.t)[2]
    assert b[1, 0, 2] == pytest.approx(cam.K[0, 0] * 0.85 / z)


def test_a_width_mismatched_checkpoint_is_refused(setup):
    tmp, root, perception, *_ = setup
    bad = _net(tmp / "bad" / MODEL_FILE, 16, 6)
    net, _ = load_reach_net(bad)
    body = load_backend("body", "reach", perception)
    features = load_backend("body_features", "reach", perception)
    reg = load_backend("hand_regressor", "reach", perception)
    with pytest.raises(CheckpointError, match=r"body_dim 16 vs 12") as err:
        R.run_arctic(root, net, body, features, reg, {}, tmp / "bad_out", tmp / "bad.json", checkpoint=bad)
    assert str(bad) in str(err.value)
    assert not (tmp / "bad_out").exists() and not (tmp / "bad.json").exists()


def test_cli_malformed_misc_is_one_line_exit_1(setup, tmp_path):
    import shutil

    root = tmp_path / "arctic"
    shutil.copytree(setup[1], root)
    (root / "meta" / "misc.json").write_text('{"s01": ')
    (tmp_path / "params.yaml").write_text("{}\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "reach.cli",
            "arctic",
            "--root",
            str(root),
            "--out",
            str(tmp_path / "out"),
            "--metrics",
            str(tmp_path / "m.json"),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0
    assert proc.stderr.startswith("reach arctic: error: ") and "misc.json: invalid JSON" in proc.stderr
    assert not (tmp_path / "out").exists()
