"""``reach tokens`` on the tiny twin (oracle 2D keypoints, untrained backbones) and its pieces."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import torch

from reach.body.coco import HAND_CENTRE_RATIO, hand_centres
from reach.io.capture import CaptureError, load_capture
from reach.io.shards import read_arrays
from reach.params import ParamsError, SplitParams, TokensParams, parse_params
from reach.perception import body_model as bm
from reach.perception import hand_regressor as hr
from reach.perception.features import ReachBodyFeatures
from reach.stages.tokens import tokenise_takes
from reach.synth.truth import interp_at
from reach.tokens.build import person_height_px, roi_align
from reach.tokens.dataset import WindowSampler, load_tokens, take_batch


def test_roi_align_matches_a_naive_bilinear_loop():
    g = torch.Generator().manual_seed(0)
    feats = torch.randn(2, 3, 6, 5, generator=g)
    xy = torch.tensor([[[10.0, 20.0], [0.0, 0.0], [70.0, 30.0]], [[33.3, 41.7], [5.5, 90.0], [-30.0, 10.0]]])
    out = roi_align(feats, xy, stride=16)

    def bilinear(fm, x, y):  # fm (C, h, w); x, y in cells with centres at integers; zeros outside
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        v = torch.zeros(fm.shape[0])
        for yy, wy in ((y0, 1 - (y - y0)), (y0 + 1, y - y0)):
            for xx, wx in ((x0, 1 - (x - x0)), (x0 + 1, x - x0)):
                if 0 <= yy < fm.shape[1] and 0 <= xx < fm.shape[2]:
                    v += wx * wy * fm[:, yy, xx]
        return v

    for b in range(2):
        for k in range(3):
            cx, cy = (xy[b, k, 0] + 0.5) / 16 - 0.5, (xy[b, k, 1] + 0.5) / 16 - 0.5
            ref = (
                sum(bilinear(feats[b], float(cx + dx), float(cy + dy)) for dx in (-0.25, 0.25) for dy in (-0.25, 0.25))
                / 4
            )
            assert torch.allclose(out[b, k], ref, atol=1e-5), (b, k)


def test_person_height_and_hand_centres():
    kp = np.zeros((2, 17, 3))
    kp[..., 0] = np.arange(17)
    kp[..., 1] = np.linspace(100, 300, 17)
    kp[..., 2] = 1.0
    kp[1, :14, 2] = 0.0  # only three confident keypoints: no height
    h = person_height_px(kp, 0.3)
    assert h[0] == pytest.approx(200) and np.isnan(h[1])
    c = hand_centres(kp)
    # left: elbow 7, wrist 9; right: elbow 8, wrist 10
    assert np.allclose(c[0, 0], kp[0, 9, :2] + HAND_CENTRE_RATIO * (kp[0, 9, :2] - kp[0, 7, :2]))
    assert np.allclose(c[0, 1], kp[0, 10, :2] + HAND_CENTRE_RATIO * (kp[0, 10, :2] - kp[0, 8, :2]))


def test_one_row_per_reference_frame_and_camera_split_by_subject(tokenised):
    root, tmp, out, manifest, _ = tokenised
    assert manifest["splits"] == {"s01": "train", "s02": "val", "s03": "test"}
    assert json.loads((out / "manifest.json").read_text()) == manifest
    for take in ("take_s00_00", "take_s01_00", "take_s02_00"):
        sync = read_arrays(tmp / "sync" / take / "frames")
        cap = load_capture(root / "captures" / take)
        n_ref = int(
            (sync["camera"] == json.loads((tmp / "sync" / take / "time_model.json").read_text())["reference"]).sum()
        )
        split = manifest["splits"][cap.take.subject_id]
        rows = read_arrays(out / split / cap.take.room_id)
        mine = rows["take"] == take
        assert mine.sum() == n_ref * len(cap.room_camera_ids)
        assert set(rows["split"][mine]) == {split}


def test_rays_point_at_the_hand_crop_centres(tokenised):
    root, _, out, _, _ = tokenised
    rows = read_arrays(out / "train" / load_capture(root / "captures" / "take_s00_00").take.room_id)
    cap = load_capture(root / "captures" / "take_s00_00")
    ok = rows["view_ok"]
    assert ok.mean() > 0.5
    for i in np.flatnonzero(ok)[::7]:
        cam = cap.room_camera(str(rows["camera"][i]))
        for h in range(2):
            ray = rows["ray"][i, h]
            assert np.linalg.norm(ray) == pytest.approx(1.0)
            uv = cam.project(cam.center + 3.0 * ray)
            assert np.allclose(uv, rows["hand_center_px"][i, h], atol=0.05), (i, h)
        # the crop's side is half the person's height; its angle is what that side subtends at a
        # hand's crop centre (OpenCV's undistortion as the reference; one angle per view, of
        # either hand's crop)
        half_side = rows["crop_side_px"][i] / 2
        angles = []
        for h in range(2):
            cx, cy = rows["hand_center_px"][i, h]
            pts = np.array([[[cx, cy]], [[cx - half_side, cy]], [[cx + half_side, cy]]])
            xy = cv2.undistortPoints(pts, np.asarray(cam.K), np.asarray(cam.dist)).reshape(-1, 2)
            r = np.c_[xy, np.ones(3)] / np.linalg.norm(np.c_[xy, np.ones(3)], axis=1, keepdims=True)
            angles.append(2 * max(np.arccos(np.clip(r[0] @ r[1], -1, 1)), np.arccos(np.clip(r[0] @ r[2], -1, 1))))
        assert min(angles) * (1 - 1e-3) <= rows["crop_angle"][i] <= max(angles) * (1 + 1e-3)


def test_truth_labels_and_distances(tokenised):
    root, tmp, out, _, _ = tokenised
    takes = load_tokens(out, ("train", "val", "test"))
    assert sorted(t.take for t in takes) == ["take_s00_00", "take_s01_00", "take_s02_00"]
    t = next(t for t in takes if t.take == "take_s00_00")
    model = json.loads((tmp / "sync" / t.take / "time_model.json").read_text())
    clocks = json.loads((root / "truth" / t.take / "clocks.json").read_text())["cameras"][model["reference"]]
    t_true = clocks["start_s"] + (1 + clocks["drift_ppm"] * 1e-6) * t.time_ref
    hands = read_arrays(root / "truth" / t.take / "hands")
    wrist = interp_at(hands["time"], hands["right_joints"], t_true)[:, 0]
    assert torch.allclose(t.labels["label_joints"][:, 1, 0], torch.as_tensor(wrist, dtype=torch.float32), atol=1e-5)
    cap = load_capture(root / "captures" / t.take)
    c0 = cap.room_camera(t.cameras[0]).center
    d = np.linalg.norm(wrist - c0, axis=-1)
    assert np.allclose(t.views["distance_m"][:, 0, 1].numpy(), d, atol=1e-4)
    assert t.views["body_roi"].shape[1:] == (len(t.cameras), 17, 12)
    assert t.views["hand_feat"].shape[1:] == (len(t.cameras), 2, 6)


def test_window_sampler_is_seeded_and_shaped(tokenised):
    _, _, out, _, _ = tokenised
    takes = load_tokens(out, ("train",))
    a = WindowSampler(takes, 3, 2, torch.Generator().manual_seed(5))(4)
    b = WindowSampler(takes, 3, 2, torch.Generator().manual_seed(5))(4)
    assert a["body_roi"].shape == (4, 3, 2, 17, 12) and a["label_joints"].shape == (4, 3, 2, 21, 3)
    for k in a:
        assert torch.equal(a[k], b[k])
    with pytest.raises(ValueError, match="fewer than N"):
        WindowSampler(takes, 3, 9, torch.Generator())
    one = take_batch(takes[0], np.arange(2), np.array([1, 0]))
    assert torch.equal(one["cam_R"][0, :, 0], takes[0].views["cam_R"][:2, 1])


def test_missing_annotations_fail_cleanly_and_write_nothing(tokenised, tmp_path):
    root, tmp, _, _, body2d = tokenised
    caps = sorted((root / "captures").iterdir())
    body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12)).eval()
    reg = hr.HandRegressor(hr.HandRegressorConfig(input_size=16, patch=8, dim=16, depth=1, heads=2, feature_dim=6))
    with pytest.raises(CaptureError, match="hands"):
        tokenise_takes(
            caps,
            tmp / "sync",
            body2d,
            tmp_path / "no_annotations",
            tmp_path / "tok",
            ReachBodyFeatures(body),
            reg,
            TokensParams(labels="annotations"),
            SplitParams(n_val=1, n_test=1, method="last"),
            seed=0,
        )
    assert not (tmp_path / "tok").exists()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(CaptureError, match="no tokens"):
        load_tokens(tmp_path, ("train",))
    with pytest.raises(ParamsError, match=r"tokens\.labels"):
        parse_params({"tokens": {"labels": "oracle"}})


def test_hand_crops_are_the_virtual_views_of_the_frames(tokenised):
    """The stored crops equal an independent resampling of the video frame at the stored crop
    centre and side (through ``virtual.crop``); views without a person store black crops."""
    import cv2

    from reach.geometry.virtual import crop
    from reach.io.video import read_frames
    from reach.perception.crops import room_hand_view

    root, _, out, _, _ = tokenised
    cap = load_capture(root / "captures" / "take_s00_00")
    rows = read_arrays(out / "train" / cap.take.room_id)
    mine = rows["take"] == "take_s00_00"
    ok = rows["view_ok"] & mine
    S = rows["hand_crop"].shape[-2]
    assert rows["hand_crop"].shape[1:] == (2, S, S, 3) and rows["hand_crop"].dtype == np.uint8
    assert not rows["hand_crop"][mine & ~rows["view_ok"]].any()
    for i in np.flatnonzero(ok)[::11]:
        cam = cap.room_camera(str(rows["camera"][i]))
        frame = read_frames(cap.room_videos[str(rows["camera"][i])], np.array([rows["frame"][i]]))[0]
        for h in range(2):
            view = room_hand_view(cam, rows["hand_center_px"][i, h], rows["crop_side_px"][i], 16)  # the regressor input
            ref = cv2.resize(crop(frame, cam, view), (S, S), interpolation=cv2.INTER_AREA)
            assert np.abs(ref.astype(int) - rows["hand_crop"][i, h]).mean() < 1.0, (i, h)


def test_given_hand_boxes_need_no_person(tokenised):
    """``hand_boxes`` (datasets with their own boxes): the crops follow them, the view is usable
    without a person, and the body inputs are zeros."""
    from reach.tokens.build import view_inputs

    root, _, _, _, _ = tokenised
    cap = load_capture(root / "captures" / "take_s00_00")
    cam = cap.room_camera(cap.room_camera_ids[0])
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (2, cam.height, cam.width, 3), dtype=np.uint8)
    kp = np.full((2, 17, 3), np.nan)
    kp[..., 2] = 0.0
    boxes = np.array([[[40.0, 50.0, 30.0], [80.0, 60.0, 20.0]], [[np.nan, 50.0, 30.0], [80.0, 60.0, 20.0]]])
    body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12)).eval()
    reg = hr.HandRegressor(hr.HandRegressorConfig(input_size=16, patch=4, dim=8, depth=1, heads=2, feature_dim=6))
    v = view_inputs(
        frames, kp, np.full((2, 4), np.nan), cam, ReachBodyFeatures(body), reg, 0.3, crop_px=8, hand_boxes=boxes
    )
    assert v["view_ok"].tolist() == [True, False]
    assert not v["body_roi"].any() and not v["body_kp"].any()
    assert np.allclose(v["hand_center_px"][0], boxes[0, :, :2]) and v["crop_side_px"][0] == 30.0  # the larger side
    assert v["hand_crop"][0].any() and not v["hand_crop"][1].any()
    with pytest.raises(ValueError, match="hand_boxes"):
        view_inputs(
            frames, kp, np.full((2, 4), np.nan), cam, ReachBodyFeatures(body), reg, 0.3, hand_boxes=boxes[:, :1]
        )


def test_window_sampler_draws_only_windows_with_a_label():
    from reach.tokens.dataset import dense_take
    from tests.fake_tokens import take_rows

    part = take_rows("part", n_frames=20, seed=1)
    part["label_valid"][:] = False
    part["label_valid"][part["ref_frame"] == 9, 1] = True  # one labelled frame: windows starting at 6…9
    none = take_rows("none", n_frames=20, seed=2)
    none["label_valid"][:] = False
    takes = [dense_take(part, "part"), dense_take(none, "none")]
    sampler = WindowSampler(takes, 4, 2, torch.Generator().manual_seed(0))
    assert [t.take for t in sampler.takes] == ["part"]
    assert sampler.starts[0].tolist() == [6, 7, 8, 9]
    for _ in range(20):
        b = sampler(3)
        assert b["label_valid"].any(-1).any(-1).all()  # every sequence holds the label
    everything = WindowSampler(takes, 4, 2, torch.Generator().manual_seed(0), labelled=False)
    assert [len(s) for s in everything.starts] == [17, 17]
    with pytest.raises(ValueError, match="with a label"):
        WindowSampler(takes[1:], 4, 2, torch.Generator())
