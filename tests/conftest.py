"""Shared fixtures: a tiny rendered twin (3 subjects, 0.8 s takes, small frames) for stage tests,
and one take of the default twin for the annotation stages' accuracy tests."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.io.capture import load_capture
from reach.io.shards import read_arrays
from reach.params import SplitParams, SyncParams, SynthParams, TokensParams, parse_params
from reach.perception import body_model as bm
from reach.perception import hand_regressor as hr
from reach.perception.backends import box_from_keypoints
from reach.perception.features import ReachBodyFeatures
from reach.stages.sync import sync_takes
from reach.stages.tokens import tokenise_takes
from reach.synth.truth import interp_at
from reach.synth.twin import synthesize

TINY_TWIN = {
    "n_subjects": 3,
    "activities_per_take": 1,
    "duration_s": 0.8,
    "fps": 10.0,
    "room_width": 192,
    "room_height": 144,
    "chest_size": 160,
    "strobe_lead_s": 0.5,
    "n_room_cameras": 3,
}


@pytest.fixture(scope="session")
def tiny_twin(tmp_path_factory):
    """``(root, cfg)``: ``root/captures/<take>`` and ``root/truth/<take>`` of a 3-take twin
    (subjects s01..s03; with ``assign_splits(n_val=1, n_test=1)``: s01 train, s02 val, s03 test)."""
    root = tmp_path_factory.mktemp("tiny_twin")
    cfg = parse_params({"synth": TINY_TWIN}).synth
    synthesize(cfg, 0, root / "captures", root / "truth", workers=2)
    return root, cfg


TWIN_TAKE = "take_s00_00"
"""The default twin's take rendered for the accuracy tests: its subject takes a book and reads
on the sofa; both chest cameras see ceiling markers on ~80 % of their ~60 frames."""


@pytest.fixture(scope="session")
def twin_take(tmp_path_factory):
    """``(take_dir, truth_dir)`` of :data:`TWIN_TAKE` as the package defaults render it
    (``SynthParams()``, seed 0: byte for byte ``dvc repro``'s ``pipeline/captures/take_s00_00``
    while params.yaml keeps the defaults); rendering it takes about two minutes (132–139 s measured beside other jobs)."""
    root = tmp_path_factory.mktemp("twin_take")
    synthesize(SynthParams(), 0, root / "captures", root / "truth", takes=[TWIN_TAKE])
    return root / "captures" / TWIN_TAKE, root / "truth" / TWIN_TAKE


@pytest.fixture(scope="session")
def tokenised(tiny_twin, tmp_path_factory):
    """The tiny twin synchronised, oracle body2d rows, tokens with truth labels."""
    root, _ = tiny_twin
    tmp = tmp_path_factory.mktemp("tokens")
    caps = sorted((root / "captures").iterdir())
    sync_takes(caps, tmp / "sync", SyncParams(workers=1))
    torch.manual_seed(0)
    body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12)).eval()
    reg = hr.HandRegressor(
        hr.HandRegressorConfig(input_size=16, patch=8, dim=16, depth=1, heads=2, feature_dim=6)
    ).eval()
    body2d = _oracle_body2d(root, caps, body.cfg)
    out = tmp / "tokens"
    manifest = tokenise_takes(
        caps,
        tmp / "sync",
        body2d,
        root / "truth",
        out,
        ReachBodyFeatures(body),
        reg,
        TokensParams(labels="truth"),
        SplitParams(n_val=1, n_test=1, method="last"),
        seed=0,
    )
    return root, tmp, out, manifest, body2d


def _oracle_body2d(root, caps, cfg):
    """body2d columns from the truth's projected COCO joints in every room frame."""
    cols = {k: [] for k in ("take", "camera", "frame", "keypoints", "region", "left_hand_px", "right_hand_px")}
    for cap_dir in caps:
        cap = load_capture(cap_dir)
        take = cap.take.take_id
        hands = read_arrays(root / "truth" / take / "hands", columns=["time", "body_joints"])
        frames = read_arrays(root / "truth" / take / "frames")
        for cam_id in cap.room_camera_ids:
            cam = cap.room_camera(cam_id)
            sel = np.flatnonzero(frames["camera"] == cam_id)
            J = interp_at(hands["time"], hands["body_joints"], frames["time"][sel])[:, :17]
            uv = cam.project(J.reshape(-1, 3)).reshape(len(sel), 17, 2)
            kp = np.concatenate([uv, np.ones((len(sel), 17, 1))], -1)
            box = box_from_keypoints(kp, 0.3, cam.width, cam.height)
            cols["take"] += [take] * len(sel)
            cols["camera"] += [cam_id] * len(sel)
            cols["frame"] += list(frames["frame"][sel])
            cols["keypoints"] += list(kp.astype(np.float32))
            cols["region"] += list(bm.crop_box(cfg, box))
            cols["left_hand_px"] += [10.0] * len(sel)
            cols["right_hand_px"] += [12.0] * len(sel)
    return {k: np.asarray(v) for k, v in cols.items()}
