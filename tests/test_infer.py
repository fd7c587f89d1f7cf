"""``reach infer`` on a take the model never saw, from 2 and from 3 cameras, without truth."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from reach.inference import InferOptions, infer_take
from reach.io.capture import CaptureError, load_capture
from reach.io.shards import read_arrays
from reach.io.video import probe_video
from reach.models.reach_net import ReachNetConfig
from reach.params import Params, SyncParams
from reach.perception import body_model as bm
from reach.perception import hand_regressor as hr
from reach.perception.features import ReachBodyFeatures
from reach.training import MODEL_FILE, load_reach_net, stage_settings, train


@pytest.fixture(scope="module")
def trained(tokenised, tmp_path_factory):
    """A tiny REACH-Net trained for a few steps on the tiny twin's training take."""
    _, _, tokens, manifest, body2d = tokenised
    out = tmp_path_factory.mktemp("net")
    cfg = ReachNetConfig(pose_dim=16, pose_layers=1, pose_heads=2, dim=32, layers=1, heads=4)
    train(
        tokens,
        out,
        out / "curves",
        cfg,
        replace(stage_settings(Params(), 1), steps=3, sequences=2, frames=2, cameras=2, threads=1),
        progress=False,
    )
    torch.manual_seed(0)  # the backbones the tokens were made with (same seed, same architecture)
    body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12)).eval()
    reg = hr.HandRegressor(
        hr.HandRegressorConfig(input_size=16, patch=8, dim=16, depth=1, heads=2, feature_dim=6)
    ).eval()
    return load_reach_net(out / MODEL_FILE)[0], ReachBodyFeatures(body), reg, body2d, manifest


@pytest.mark.parametrize("n_cameras", [2, 3])
def test_infer_on_an_unseen_take(tokenised, trained, tmp_path, n_cameras):
    root = tokenised[0]
    net, features, reg, body2d, manifest = trained
    take = next(
        t
        for t in sorted((root / "captures").iterdir())
        if manifest["splits"][load_capture(t).take.subject_id] == "test"
    )
    local = tmp_path / "captures" / take.name  # the capture alone: no truth, no annotations beside it
    shutil.copytree(take, local)
    cams = load_capture(local).room_camera_ids[:n_cameras]
    s = infer_take(
        local,
        net,
        None,  # body2d given: no body backend runs
        features,
        reg,
        tmp_path / "out",
        InferOptions(conf_min=0.3, sync=SyncParams(), cameras=tuple(cams)),
        body2d=body2d,
    )
    d = tmp_path / "out" / take.name
    assert s["cameras"] == sorted(cams) and json.loads((d / "summary.json").read_text())["frames"] == s["frames"]
    rows = read_arrays(d / "hands")
    assert len(rows["ref_frame"]) == s["frames"] and np.all(np.diff(rows["ref_frame"]) > 0)
    for side in ("left", "right"):
        J = rows[f"{side}_joints"]
        seen = rows["views"] > 0
        assert J.shape == (s["frames"], 21, 3) and seen.mean() > 0.5
        assert np.isfinite(J[seen]).all() and np.isnan(J[~seen]).all()
        assert np.allclose(J[seen, 0], rows[f"{side}_wrist"][seen], atol=1e-9)
        assert ((rows[f"{side}_confidence"] >= 0) & (rows[f"{side}_confidence"] <= 1)).all()
        bone = np.linalg.norm(J[seen, 9] - J[seen, 0], axis=-1)  # wrist → middle MCP: a hand-sized hand
        assert (bone > 0.05).all() and (bone < 0.15).all()
    assert rows["views"].max() <= n_cameras
    for c in cams:
        assert probe_video(d / f"overlay_{c}.mp4").frame_count == s["frames"]
    assert (d / "overlay.png").stat().st_size > 0 and (d / "sync" / take.name / "time_model.json").is_file()


def test_infer_rejects_an_unknown_camera(tokenised, trained, tmp_path):
    root = tokenised[0]
    net, features, reg, body2d, _ = trained
    take = sorted((root / "captures").iterdir())[0]
    with pytest.raises(CaptureError, match="cam_nope"):
        infer_take(
            take,
            net,
            None,
            features,
            reg,
            tmp_path / "out",
            InferOptions(conf_min=0.3, sync=SyncParams(), cameras=("cam_nope",)),
            body2d=body2d,
        )
    assert not (tmp_path / "out" / take.name).exists()


def test_body2d_of_the_selected_cameras_only(tiny_twin):
    """infer runs the body backend on the cameras it uses, not on every room camera."""
    from reach.annotate.body2d import body2d_take
    from reach.perception.backends import RoomBody

    class Stub:
        body = SimpleNamespace(cfg=bm.BodyNetConfig())

        def __call__(self, frames):
            B = len(frames)
            return RoomBody(
                person_box=np.full((B, 4), np.nan),
                person_score=np.zeros(B),
                keypoints=np.zeros((B, 17, 3)),
                seg=np.zeros((B, 48, 36), np.uint8),
                regions=np.full((B, 4), np.nan),
            )

    take = sorted((tiny_twin[0] / "captures").iterdir())[0]
    cams = load_capture(take).room_camera_ids
    rows = body2d_take(load_capture(take), Stub(), 1, cameras=[cams[1]])
    assert set(rows["camera"]) == {cams[1]}
    assert set(body2d_take(load_capture(take), Stub(), 1)["camera"]) == set(cams)
