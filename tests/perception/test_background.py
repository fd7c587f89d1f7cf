"""Room-camera backgrounds, the difference channel, and the person detector that reads it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach.io.capture import load_capture
from reach.io.shards import read_arrays
from reach.perception import detector as det
from reach.perception.background import camera_key, foreground, median_background, room_backgrounds
from reach.perception.body_data import person_box_from_joints
from reach.perception.training import train_detector
from reach.synth.truth import interp_at


def _scene(rng, hw=(48, 64)):
    return rng.integers(0, 256, (*hw, 3), np.uint8)


def test_median_background_removes_a_moving_object():
    rng = np.random.default_rng(0)
    bg = _scene(rng)
    frames = np.repeat(bg[None], 7, 0)
    for i in range(7):  # a square in a different place in every frame
        frames[i, 5:15, 5 + 8 * i : 15 + 8 * i] = 255 - frames[i, 5:15, 5 + 8 * i : 15 + 8 * i]
    assert np.array_equal(median_background(frames), bg)
    with pytest.raises(ValueError, match="uint8"):
        median_background(frames.astype(np.float32))


def test_foreground_is_the_largest_channel_difference():
    rng = np.random.default_rng(1)
    images, bg = rng.integers(0, 256, (3, 6, 5, 3), np.uint8), _scene(rng, (6, 5))
    got = foreground(images, bg)
    want = np.zeros((3, 6, 5), np.uint8)
    for b in range(3):
        for y in range(6):
            for x in range(5):
                want[b, y, x] = max(abs(int(images[b, y, x, c]) - int(bg[y, x, c])) for c in range(3))
    assert np.array_equal(got, want)
    with pytest.raises(ValueError, match="background"):
        foreground(images, bg[:5])


def test_room_backgrounds_share_a_camera_across_takes_and_leave_the_person_out(tiny_twin):
    root, _ = tiny_twin
    caps = sorted((root / "captures").iterdir())
    bgs = room_backgrounds(caps)
    loaded = {c.name: load_capture(c) for c in caps}
    assert set(bgs) == {(c.take.take_id, cam) for c in loaded.values() for cam in c.room_camera_ids}
    keys = {}
    for c in loaded.values():
        for cam in c.room_camera_ids:
            keys.setdefault(camera_key(c.calibration.room_cameras[cam]), []).append((c.take.take_id, cam))
    shared = [v for v in keys.values() if len(v) > 1]
    assert shared, "the tiny twin's two takes in one room share their cameras"
    for group in shared:
        assert all(bgs[g] is bgs[group[0]] for g in group)
    # the person stands out against the background: the difference is larger inside the true
    # person box than outside it
    from reach.io.video import read_frames

    inside, outside = [], []
    for c in loaded.values():
        take = c.take.take_id
        hands = read_arrays(root / "truth" / take / "hands", columns=["time", "body_joints"])
        frames = read_arrays(root / "truth" / take / "frames")
        for cam_id in c.room_camera_ids:
            cam = c.room_camera(cam_id)
            sel = np.flatnonzero(frames["camera"] == cam_id)[::3]
            J = interp_at(hands["time"], hands["body_joints"], frames["time"][sel])[:, :17]
            uv = cam.project(J.reshape(-1, 3)).reshape(len(sel), 17, 2)
            images = read_frames(c.room_videos[cam_id], frames["frame"][sel].astype(int))
            fg = foreground(images, bgs[(take, cam_id)]).astype(float)
            for k in range(len(sel)):
                box = person_box_from_joints(uv[k], cam.width, cam.height)
                if not np.isfinite(box).all():
                    continue
                x0, y0, x1, y1 = np.round(box).astype(int)
                mask = np.zeros(fg.shape[1:], bool)
                mask[y0 : y1 + 1, x0 : x1 + 1] = True
                inside.append(fg[k][mask].mean())
                outside.append(fg[k][~mask].mean())
    assert len(inside) > 5
    assert np.median(inside) > 3 * np.median(outside)


def test_camera_key_tells_cameras_apart(tiny_twin):
    root, _ = tiny_twin
    cap = load_capture(sorted((root / "captures").iterdir())[0])
    calib = cap.calibration.room_cameras[cap.room_camera_ids[0]]
    assert camera_key(calib) == camera_key(dataclasses.replace(calib))
    assert camera_key(calib) != camera_key(dataclasses.replace(calib, t=calib.t + np.array([0.01, 0, 0])))


TINY_BG_DET = det.DetectorConfig(classes=("person",), input_hw=(48, 64), widths=(8, 8, 16, 16), background=True)


def _objects_of_any_colour(n, rng, bg):
    """Frames of the background ``bg`` with one square of a random colour each, and its box."""
    images = np.repeat(bg[None], n, 0)
    boxes = np.full((n, 1, 4), np.nan)
    for i in range(n):
        s = int(rng.integers(8, 14))
        x, y = int(rng.integers(0, 64 - s)), int(rng.integers(0, 48 - s))
        images[i, y : y + s, x : x + s] = rng.integers(0, 256, 3)
        boxes[i, 0] = [x - 0.5, y - 0.5, x + s - 0.5, y + s - 0.5]
    return images, boxes


def test_background_detector_finds_objects_of_unseen_colours():
    rng = np.random.default_rng(3)
    bg = _scene(rng)
    images, boxes = _objects_of_any_colour(24, rng, bg)
    small, scale = det.prepare(TINY_BG_DET, images, bg)
    assert small.shape == (24, 48, 64, 4) and np.array_equal(scale, np.ones(2))
    model, _ = train_detector(small, boxes, TINY_BG_DET, steps=200, batch=8, lr=1e-2, seed=0, threads=1, augment=False)
    test_images, test_boxes = _objects_of_any_colour(12, np.random.default_rng(4), bg)
    pred, score = det.detect(model, test_images, bg)
    assert (det.box_iou(pred, test_boxes)[:, 0] > 0.5).mean() >= 0.9
    with pytest.raises(ValueError, match="background"):
        det.detect(model, test_images)
    with pytest.raises(ValueError, match="channels"):
        train_detector(images, boxes, TINY_BG_DET, steps=1, batch=2, lr=1e-2, seed=0, threads=1)
