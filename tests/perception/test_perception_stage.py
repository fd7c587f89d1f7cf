"""pretrain, perception-eval and body2d on a tiny twin: the split guard, the outputs, the model
cards, resuming, and their consistency."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from reach.annotate.body2d import hand_boxes
from reach.io.shards import read_arrays
from reach.perception import backends
from reach.perception import body_data as bd
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception import run as prun
from reach.perception.run import PretrainSettings, evaluate_perception, pretrain
from reach.split import SplitError, assign_splits
from reach.stages.body2d import body2d_takes


def _pairs(root):
    return [(d, root / "truth" / d.name) for d in sorted((root / "captures").iterdir())]


def test_split_assignment_and_guard():
    s = assign_splits(["s03", "s01", "s02", "s04", "s05"], n_val=1, n_test=2)
    assert s == {"s01": "train", "s02": "train", "s03": "val", "s04": "test", "s05": "test"}
    with pytest.raises(SplitError, match="leave one to train"):
        assign_splits(["s01", "s02"], n_val=1, n_test=1)


def test_samples_refuse_test_subjects(tiny_twin):
    root, _ = tiny_twin
    splits = assign_splits([f"s0{i}" for i in range(1, 4)], 1, 1)
    with pytest.raises(SplitError, match="s03 is in the test split"):
        bd.room_samples(
            _pairs(root)[-1:],
            splits,
            ("train",),
            bm.BodyNetConfig(),
            det.DetectorConfig(),
            stride=2,
            seed=0,
            jitter=False,
        )


def test_room_samples_put_keypoints_where_the_camera_projects_them(tiny_twin):
    root, _ = tiny_twin
    splits = assign_splits([f"s0{i}" for i in range(1, 4)], 1, 1)
    pairs = [p for p in _pairs(root) if p[0].name.startswith("take_s00")]
    cfg = bm.BodyNetConfig()
    s = bd.room_samples(pairs, splits, ("train",), cfg, det.DetectorConfig(), stride=3, seed=0, jitter=False)
    assert len(s.crops) > 0 and s.crops.shape[1:] == (*cfg.crop_hw, 3) and s.seg.shape[1:] == (48, 36)
    # crop px → image px is the inverse of the affine the crop was sampled with
    back = np.stack([bm.crop_to_image(r, cfg.crop_hw, k) for r, k in zip(s.crop_regions, s.keypoints)])
    ok = np.isfinite(back).all(-1)
    np.testing.assert_allclose(back[ok], s.keypoints_image[ok], atol=1e-6)
    # the person's label pixels lie inside the person box
    assert (s.seg > 0).any() and set(np.unique(s.seg)) <= {0, 1, 2, 3}


def test_the_person_box_is_what_the_camera_sees_of_the_person():
    """The box of the body and hand label pixels (pixel edges), not of a held object's or the
    room's; NaN where no person pixel shows."""
    label = np.zeros((40, 60), np.uint8)
    label[5:30, 10:20] = 1  # body
    label[12:14, 20:24] = 3  # right hand
    label[30:38, 40:50] = 4  # a held object beyond the person
    np.testing.assert_array_equal(bd.visible_person_box(label), [9.5, 4.5, 23.5, 29.5])
    assert np.isnan(bd.visible_person_box(np.where(label == 4, 4, 0).astype(np.uint8))).all()


def test_room_samples_box_the_visible_person(tiny_twin):
    """Each sample's person box is the extent of the person's label pixels in its frame: the
    crop's label map (at the crop's scale) holds person pixels near all four box edges."""
    root, _ = tiny_twin
    caps = sorted((root / "captures").iterdir())
    pairs = [(d, root / "truth" / d.name) for d in caps[:1]]
    splits = {s: "train" for s in prun._subjects(caps).values()}
    cfg = bm.BodyNetConfig(crop_hw=(96, 72))
    s = bd.room_samples(pairs, splits, ("train",), cfg, det.DetectorConfig(), stride=4, seed=0, jitter=False)
    assert len(s.crops)
    for region, box, seg in zip(s.crop_regions, s.crop_person_box, s.seg):
        ys, xs = np.nonzero(seg > 0)
        # seg cells (stride 2 of the crop) → image px of their centres
        centres = bm.crop_to_image(region, cfg.crop_hw, np.stack([2 * xs + 0.5, 2 * ys + 0.5], -1))
        cell = 2 * (region[2] - region[0]) / cfg.crop_hw[1]  # one seg cell, image px
        lo, hi = centres.min(0), centres.max(0)
        np.testing.assert_allclose(lo, box[:2], atol=cell)
        np.testing.assert_allclose(hi, box[2:], atol=cell)


def test_half_body_training_crops_leave_the_legs_out(tiny_twin, monkeypatch):
    """With every training crop a half-body one, the ankles fall outside most crops and the
    wrists stay inside; with none, the ankles are inside as often as the wrists."""
    root, _ = tiny_twin
    caps = sorted((root / "captures").iterdir())
    pairs = [(d, root / "truth" / d.name) for d in caps[:1]]
    splits = {s: "train" for s in prun._subjects(caps).values()}
    cfg = bm.BodyNetConfig(crop_hw=(96, 72))
    inside = {}
    for share in (0.0, 1.0):
        monkeypatch.setattr(bd, "UPPER_BODY_SHARE", share)
        s = bd.room_samples(pairs, splits, ("train",), cfg, det.DetectorConfig(), stride=4, seed=0, jitter=True)
        seen = np.isfinite(s.keypoints).all(-1)
        inside[share] = (seen[:, [15, 16]].mean(), seen[:, [9, 10]].mean())
    assert inside[0.0][0] > 0.8 and inside[1.0][0] < 0.5
    assert inside[1.0][1] > 0.8


def test_pretrain_writes_weights_cards_and_curves_resumes_and_the_weights_run(tiny_twin, tmp_path, monkeypatch):
    root, _ = tiny_twin
    cfg = PretrainSettings(
        n_val=1,
        sample_stride=2,
        val_stride=2,
        person_detector_steps=3,
        body_steps=3,
        hand_detector_steps=3,
        hand_regressor_steps=2,
        hand_regressor_batch=4,
        batch=4,
        threads=1,
        body=bm.BodyNetConfig(crop_hw=(48, 36), widths=(8, 8, 16, 16), feature_channels=16),
    )
    out, curves, metrics, work = (tmp_path / n for n in ("weights", "curves", "metrics.json", "work"))
    res = pretrain(root / "captures", root / "truth", out, curves, metrics, work, cfg)
    assert json.loads(metrics.read_text()) == pytest.approx(res)
    assert {"body_keypoint_pck10", "person_detector_recall_iou50", "hand_detector_recall_iou50"} <= set(res)
    for name, file in backends.CHECKPOINTS.items():
        card = json.loads((out / f"{name}.card.json").read_text())
        assert card["sha256"] == prun.sha256_of(out / file) and card["steps"] == getattr(cfg, f"{name}_steps")
        assert card["corpus"]["held_out_people"] == 1 and card["corpus"]["train_people"] == 2
        assert card["held_out"] and card["command"] == prun.PRETRAIN_COMMAND
    assert "| body |" in (out / "README.md").read_text()
    assert (curves / "body" / "plots" / "metrics" / "loss.tsv").is_file()
    # a rerun with the same settings and corpus trains nothing: every model comes from work/
    real_detector = prun.train_detector
    monkeypatch.setattr(prun, "train_body", lambda *a, **k: pytest.fail("body retrained"))
    monkeypatch.setattr(prun, "train_detector", lambda *a, **k: pytest.fail("detector retrained"))
    monkeypatch.setattr(prun.hr, "train_hand_regressor", lambda *a, **k: pytest.fail("regressor retrained"))
    again = pretrain(
        root / "captures", root / "truth", tmp_path / "w2", tmp_path / "c2", tmp_path / "m2.json", work, cfg
    )
    assert again == pytest.approx(res)
    assert (tmp_path / "c2" / "body" / "plots" / "metrics" / "loss.tsv").is_file()
    # a new person detector input retrains the person detector alone: the body learns from the
    # person crops, not from the detector's input
    trained = []
    monkeypatch.setattr(prun, "train_detector", lambda *a, **k: trained.append(a[2]) or real_detector(*a, **k))
    wider = replace(cfg, person_detector=replace(cfg.person_detector, input_hw=(60, 80)))
    pretrain(root / "captures", root / "truth", tmp_path / "w3", tmp_path / "c3", tmp_path / "m3.json", work, wider)
    assert [c.input_hw for c in trained] == [(60, 80)]
    for file in backends.CHECKPOINTS.values():
        assert prun.sha256_of(tmp_path / "w2" / file) == prun.sha256_of(out / file)
    # a fresh clone: an empty work/ takes each shipped checkpoint trained with these settings on
    # this corpus, with its curves; a model whose settings changed is the only one retrained
    shipped = {file: prun.sha256_of(out / file) for file in backends.CHECKPOINTS.values()}
    fresh = pretrain(root / "captures", root / "truth", out, curves, metrics, tmp_path / "work2", cfg)
    assert fresh == pytest.approx(res) and (curves / "body" / "plots" / "metrics" / "loss.tsv").is_file()
    assert {file: prun.sha256_of(out / file) for file in shipped} == shipped

    class BodyRetrained(Exception):
        pass

    def retrain_body(*a, **k):
        raise BodyRetrained

    monkeypatch.setattr(prun, "train_body", retrain_body)
    with pytest.raises(BodyRetrained):  # the person detector before it is adopted, not retrained
        pretrain(root / "captures", root / "truth", out, curves, metrics, tmp_path / "w3", replace(cfg, body_steps=4))
    # the frozen weights on the twin's held-out people, and in body2d
    splits = assign_splits(["s01", "s02", "s03"], 1, 1)
    ev = evaluate_perception(out, root / "captures", root / "truth", splits, ("val", "test"), tmp_path / "p.json")
    assert ev["n_subjects"] == 2 and json.loads((tmp_path / "p.json").read_text()) == pytest.approx(ev)
    assert {"body_keypoint_pck10", "hand_regressor_pa_mpjpe_chest_mm"} <= set(ev)
    backend = backends.load_backend("body", "reach", out, score_min=0.0)
    takes = sorted((root / "captures").iterdir())[:1]
    summary = body2d_takes(takes, backend, tmp_path / "body2d", 4)
    rows = read_arrays(tmp_path / "body2d")
    assert summary["frames"] == len(rows["frame"]) > 0
    assert rows["keypoints"].shape[1:] == (17, 3) and rows["seg"].shape[1:] == (24, 18)
    assert set(rows["camera"]) == {"cam00", "cam01", "cam02"} and (rows["frame"] % 4 == 0).all()


def test_hand_boxes_map_segmentation_cells_back_to_image_pixels():
    cfg_hw = (8, 6)
    seg = np.zeros((1, 4, 3), np.uint8)
    seg[0, 1, 2] = 2  # one cell = crop px x 4..5, y 2..3 → with a 2x region scale: image x 8..12
    region = np.array([[-0.5, -0.5, 11.5, 15.5]])  # 12 × 16 image px → 6 × 8 crop: scale 2
    box, area = hand_boxes(seg, region, cfg_hw, 2)
    np.testing.assert_allclose(box[0], [7.5, 3.5, 11.5, 7.5])
    assert area[0] == pytest.approx(16.0)
    assert np.isnan(hand_boxes(seg, region, cfg_hw, 3)[0]).all()


def _chest_camera():
    from reach.geometry.cameras import FisheyeCamera

    K = np.array([[110.0, 0.0, 191.5], [0.0, 110.0, 191.5], [0.0, 0.0, 1.0]])
    return FisheyeCamera(384, 384, K, np.array([0.03, -0.006, 0.0015, -0.0002]), max_theta=np.radians(87.5))


def test_fisheye_tiles_see_every_ray_of_the_lens():
    views = backends.fisheye_tiles()
    rng = np.random.default_rng(0)
    theta, phi = np.radians(87.5) * np.sqrt(rng.random(4000)), 2 * np.pi * rng.random(4000)
    rays = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    seen = np.zeros(len(rays), bool)
    for v in views:
        uv = v.project_cam(rays)
        seen |= np.isfinite(uv).all(1) & (uv >= 8).all(1) & (uv <= v.size - 9).all(1)  # 8 px inside a tile
    assert seen.all() and len(views) == 7


def test_mediapipe_hands_on_virtual_views_map_back_to_the_fisheye_frame(monkeypatch):
    """MediaPipe Hands runs on perspective tiles of the fisheye frame: a hand it finds in a tile
    comes back as a box about that hand in the fisheye frame (placed there with OpenCV's fisheye
    projection), and its "Left" (a selfie convention) is the wearer's right hand."""
    import sys
    import types

    import cv2

    cam = _chest_camera()
    a, phi = np.radians(40.0), np.radians(100.0)  # between the ring's tiles
    X = 0.5 * np.array([np.sin(a) * np.cos(phi), np.sin(a) * np.sin(phi), np.cos(a)])
    ref = cv2.fisheye.projectPoints(X[None, None], np.zeros(3), np.zeros(3), cam.K, cam.D)[0][0, 0]
    frame = np.zeros((384, 384, 3), np.uint8)
    cv2.circle(frame, (int(round(ref[0])), int(round(ref[1]))), 5, (255, 255, 255), -1)
    calls = []

    class P:
        def __init__(self, x, y):
            self.x, self.y = x, y

    class Hands:
        """Finds the white disk in a tile; 21 landmarks on a 6-px circle about its centroid."""

        def __init__(self, **kw):
            pass

        def process(self, rgb):
            S = rgb.shape[0]
            ys, xs = np.nonzero(rgb.sum(-1) > 600)
            calls.append(len(xs))
            if len(xs) < 30 or xs.min() == 0 or ys.min() == 0 or xs.max() == S - 1 or ys.max() == S - 1:
                return types.SimpleNamespace(multi_hand_landmarks=None, multi_handedness=None)
            c, t = np.array([xs.mean(), ys.mean()]), np.linspace(0, 2 * np.pi, 21)
            pts = c + 6 * np.stack([np.cos(t), np.sin(t)], -1)
            lm = types.SimpleNamespace(landmark=[P((x + 0.5) / S, (y + 0.5) / S) for x, y in pts])
            hd = types.SimpleNamespace(classification=[types.SimpleNamespace(label="Left", score=0.9)])
            return types.SimpleNamespace(multi_hand_landmarks=[lm], multi_handedness=[hd])

    fake = types.SimpleNamespace(solutions=types.SimpleNamespace(hands=types.SimpleNamespace(Hands=Hands)))
    monkeypatch.setitem(sys.modules, "mediapipe", fake)
    detector = backends.load_backend("hand_detector", "mediapipe", ".")
    assert isinstance(detector, backends.HandDetectorBackend)
    boxes, scores = detector(frame[None], cam)
    assert len(calls) == 7 and max(calls) > 0  # every tile looked at, the disk seen in one or more
    assert scores[0].tolist() == [0.0, 0.9] and np.isnan(boxes[0, 0]).all()
    centre = 0.5 * (boxes[0, 1, :2] + boxes[0, 1, 2:])
    np.testing.assert_allclose(centre, ref, atol=1.0)
    assert 4 < boxes[0, 1, 2] - boxes[0, 1, 0] < 20  # the 6-px circle in a tile, grown 20 %, back in the fisheye
    with pytest.raises(ValueError, match="needs the chest camera"):
        detector(frame[None])


def test_mediapipe_body_maps_pose_landmarks_to_coco_in_image_pixels(monkeypatch):
    """MediaPipeBody: the detector's box → a square crop 1.6× its longer side; Pose's normalised
    landmarks come back in image px (the crop's centre is the box's, its corner the square's),
    COCO-17 in POSE_TO_COCO's order with visibility as confidence; the person mask is body and
    the hull about each side's hand landmarks its hand class."""
    import sys
    import types

    H, W = 200, 300
    box = np.array([100.0, 50.0, 160.0, 170.0])  # centre (130, 110), longer side 120 → square side 192
    nxy = np.full((33, 2), 0.5)
    nxy[0] = 0.0  # the nose on the crop's top-left corner
    nxy[[15, 17, 19, 21]] = [0.3, 0.7]  # the left hand
    nxy[[16, 18, 20, 22]] = [0.7, 0.7]  # the right hand
    vis = np.linspace(0.0, 1.0, 33)

    class Pose:
        def __init__(self, **kw):
            assert kw["enable_segmentation"] and kw["model_complexity"] == 1

        def process(self, rgb):
            assert rgb.shape == (256, 256, 3)
            lm = [types.SimpleNamespace(x=x, y=y, visibility=v) for (x, y), v in zip(nxy, vis)]
            return types.SimpleNamespace(
                pose_landmarks=types.SimpleNamespace(landmark=lm), segmentation_mask=np.ones((256, 256), np.float32)
            )

    fake = types.SimpleNamespace(solutions=types.SimpleNamespace(pose=types.SimpleNamespace(Pose=Pose)))
    monkeypatch.setitem(sys.modules, "mediapipe", fake)
    monkeypatch.setattr(
        backends.det,
        "detect",
        lambda model, frames, bg=None: (np.tile(box, (len(frames), 1, 1)), np.ones((len(frames), 1))),
    )
    body = backends.load_backend("body", "mediapipe", "models/perception")
    out = body(np.zeros((1, H, W, 3), np.uint8), background=np.zeros((H, W, 3), np.uint8))
    kp = out.keypoints[0]
    np.testing.assert_allclose(kp[0, :2], [130 - 96, 110 - 96], atol=1e-6)  # nose: the square's corner
    np.testing.assert_allclose(kp[5, :2], [130, 110], atol=1e-6)  # left shoulder (landmark 11): the centre
    np.testing.assert_allclose(kp[:, 2], vis[backends.POSE_TO_COCO])
    np.testing.assert_allclose(kp[9, :2], [130 - 96 + 0.3 * 192, 110 - 96 + 0.7 * 192], atol=1e-6)  # left wrist
    classes = set(np.unique(out.seg[0]).tolist())
    assert classes == {1, 2, 3}  # the crop is all person; both hands found
    ys, xs = np.nonzero(out.seg[0] == 2)
    region = out.regions[0]
    sx = out.seg.shape[2] / (region[2] - region[0])
    u = region[0] + (xs.mean() + 0.5) / sx - 0.5  # the left-hand cells' centre, image px
    assert abs(u - (130 - 96 + 0.3 * 192)) < 3.0


def test_unknown_backend_names_are_refused():
    with pytest.raises(ValueError, match="unknown hand_detector backend 'yolo'"):
        backends.load_backend("hand_detector", "yolo", ".")
