"""Body model and centre-point detector: geometry of crops, learning, determinism, checkpoints."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception.checkpoint import load_checkpoint, save_checkpoint
from reach.perception.nets import heatmap_peaks, to_tensor
from reach.perception.training import train_body, train_detector

TINY_BODY = bm.BodyNetConfig(crop_hw=(64, 48), widths=(8, 16, 24, 32), feature_channels=32)
TINY_DET = det.DetectorConfig(classes=("a", "b"), input_hw=(48, 64), widths=(8, 12, 16, 24))


def test_crop_affine_matches_cv2_resize_of_the_region_and_round_trips():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (120, 160, 3), np.uint8)
    region = np.array([39.5, 19.5, 87.5, 83.5])  # pixel edges of columns 40..87, rows 20..83: a 1:1 copy
    crop = bm.person_crops(image, region[None], (64, 48), interpolation=cv2.INTER_NEAREST)[0]
    np.testing.assert_array_equal(crop, image[20:84, 40:88])
    xy = rng.uniform(0, 100, (10, 2))
    np.testing.assert_allclose(bm.crop_to_image(region, (32, 24), bm.image_to_crop(region, (32, 24), xy)), xy)
    # a half-size crop: crop pixel centres sit at the centres of 2×2 image blocks
    np.testing.assert_allclose(bm.image_to_crop(region, (32, 24), np.array([[40.5, 20.5]])), [[0.0, 0.0]])


def test_crop_box_has_the_crop_aspect_and_holds_the_grown_box():
    r = bm.crop_box(TINY_BODY, np.array([[10.0, 10.0, 30.0, 90.0], [0.0, 0.0, 100.0, 10.0]]))
    w, h = r[:, 2] - r[:, 0], r[:, 3] - r[:, 1]
    np.testing.assert_allclose(w / h, 48 / 64)
    assert (h[0] >= 80 * TINY_BODY.pad - 1e-9) and (w[1] >= 100 * TINY_BODY.pad - 1e-9)


def test_heatmap_peaks_find_a_gaussian_centre_to_a_tenth_of_a_cell():
    from reach.perception.nets import gaussian_heatmaps

    c = np.array([[[5.3, 7.8], [10.0, 2.45]]])
    xy, v = heatmap_peaks(torch.from_numpy(gaussian_heatmaps(c, (16, 16), 1.5)))
    np.testing.assert_allclose(xy.numpy(), c, atol=0.1)
    np.testing.assert_allclose(v.numpy(), 1.0, atol=0.1)


def _blob_images(n, rng, hw=(48, 64)):
    """Frames with a bright square (class a) and a dark disc (class b) at random places."""
    images = np.full((n, *hw, 3), 120, np.uint8)
    boxes = np.full((n, 2, 4), np.nan)
    for i in range(n):
        x, y, s = rng.integers(4, hw[1] - 20), rng.integers(4, hw[0] - 20), rng.integers(8, 14)
        images[i, y : y + s, x : x + s] = 250
        boxes[i, 0] = [x - 0.5, y - 0.5, x + s - 0.5, y + s - 0.5]
        if i % 2:
            cx, cy = rng.integers(10, hw[1] - 10), rng.integers(10, hw[0] - 10)
            cv2.circle(images[i], (int(cx), int(cy)), 5, (10, 10, 10), -1)
            boxes[i, 1] = [cx - 5.5, cy - 5.5, cx + 5.5, cy + 5.5]
    return images, boxes


def test_detector_overfits_a_handful_of_images_and_finds_the_boxes():
    images, boxes = _blob_images(8, np.random.default_rng(1))
    model, hist = train_detector(images, boxes, TINY_DET, steps=150, batch=8, lr=1e-2, seed=0, threads=1, augment=False)
    assert hist[-1]["loss"] < hist[0]["loss"] / 10
    pred, score = det.detect(model, images)
    present = np.isfinite(boxes).all(-1)
    iou = det.box_iou(pred, np.where(present[..., None], boxes, 0.0))
    assert (iou[present] > 0.5).mean() >= 0.9
    assert score[present].min() > score[~present].max()


def test_body_model_overfits_and_inference_is_deterministic_and_checkpoints_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    crops = rng.integers(0, 255, (6, 64, 48, 3), np.uint8)
    kp = rng.uniform(4, 44, (6, 17, 2))
    seg = rng.integers(0, 4, (6, 32, 24)).astype(np.uint8)
    seg[:, :8] = 0
    from reach.perception.body_data import RoomSamples

    s = RoomSamples(
        frames=np.zeros((0,)),
        person_box=np.zeros((0,)),
        subject=np.zeros((0,)),
        crops=crops,
        keypoints=kp,
        keypoints_image=kp,
        seg=seg,
        crop_regions=np.tile([[0.0, 0.0, 48.0, 64.0]], (6, 1)),
        crop_person_box=np.tile([[0.0, 0.0, 48.0, 64.0]], (6, 1)),
        crop_subject=np.array(["s"] * 6),
    )
    model, hist = train_body(s, TINY_BODY, steps=250, batch=6, lr=1e-2, seed=0, threads=1, augment=False)
    assert hist[-1]["loss"] < hist[0]["loss"] / 10
    image = rng.integers(0, 255, (80, 100, 3), np.uint8)
    box = np.array([[10.0, 5.0, 50.0, 75.0]])
    a, b = bm.predict(model, image, box, features=True), bm.predict(model, image, box, features=True)
    np.testing.assert_array_equal(a.keypoints, b.keypoints)
    assert a.features.shape == (1, 32, 4, 3) and a.seg.shape == (1, 32, 24)
    path = save_checkpoint(tmp_path / "body.pt", "reach-bodynet", TINY_BODY, model.state_dict(), {"steps": 250})
    cfg, state, meta = load_checkpoint(path, "reach-bodynet", bm.BodyNetConfig)
    assert cfg == TINY_BODY and meta == {"steps": 250}
    clone = bm.BodyNet(cfg)
    clone.load_state_dict(state)
    np.testing.assert_array_equal(bm.predict(clone, image, box).keypoints, a.keypoints)


def test_shift_moves_images_and_targets_together():
    from reach.perception.training import shift

    cfg = det.DetectorConfig(classes=("a",), input_hw=(32, 32), widths=(4, 4, 4, 4))
    boxes = np.array([[[10.0, 10.0, 14.0, 14.0]]])
    tgt = det.targets(cfg, boxes, np.ones(2))
    x = torch.zeros(1, 3, 32, 32)
    x[..., 10:14, 10:14] = 1
    rng = np.random.default_rng(0)
    xs, ts = shift(x, tgt, rng, max_cells=2)
    dy, dx = (np.argwhere(xs[0, 0].numpy() > 0).min(0) - 10) // 4
    assert (ts["cell"][0, 0] - tgt["cell"][0, 0]).tolist() == [dx, dy]
    peak = np.unravel_index(int(ts["heat"][0, 0].argmax()), ts["heat"].shape[-2:])
    assert list(peak) == [int(ts["cell"][0, 0, 1]), int(ts["cell"][0, 0, 0])]


def test_flipped_boxes_swap_classes_and_mirror_x():
    from reach.perception.training import flip_boxes

    b = np.array([[[1.0, 2.0, 5.0, 6.0], [np.nan] * 4]])
    f = flip_boxes(b, 10, (1, 0))
    assert np.isnan(f[0, 0]).all() and f[0, 1].tolist() == [4.0, 2.0, 8.0, 6.0]


def test_training_is_seeded():
    images, boxes = _blob_images(4, np.random.default_rng(3))
    a, _ = train_detector(images, boxes, TINY_DET, steps=3, batch=4, lr=1e-3, seed=5, threads=1)
    b, _ = train_detector(images, boxes, TINY_DET, steps=3, batch=4, lr=1e-3, seed=5, threads=1)
    for (k, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(x, y), k


def test_checkpoint_of_another_model_or_a_corrupt_file_is_refused(tmp_path):
    from reach.io.errors import CheckpointError

    model = det.CenterDetector(TINY_DET)
    path = save_checkpoint(tmp_path / "d.pt", "reach-detector", TINY_DET, model.state_dict())
    with pytest.raises(CheckpointError, match="holds a 'reach-detector' model"):
        load_checkpoint(path, "reach-bodynet")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="bad.pt"):
        load_checkpoint(tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")


def test_to_tensor_is_rgb_in_unit_range():
    bgr = np.zeros((1, 2, 2, 3), np.uint8)
    bgr[..., 0] = 255  # blue
    x = to_tensor(bgr)
    assert x.shape == (1, 3, 2, 2) and x[0, 2].min() == 1.0 and x[0, 0].max() == 0.0
