"""The ``segmentation`` role: the body backend's own, or MediaPipe's selfie segmentation with hand
discs at the keypoints; ``body2d`` writes and boxes whichever the params select."""

from __future__ import annotations

import numpy as np
import pytest
from stage_closure import ROOT

from reach import paths
from reach.annotate.body2d import body2d_take, hand_boxes
from reach.artifacts.body2d import SEG_CLASSES
from reach.io.capture import load_capture
from reach.perception import backends
from reach.perception import body_model as bm
from reach.perception.segmentation import HAND_RADIUS, hand_discs

L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = 7, 8, 9, 10


def _room_body(seg: np.ndarray, regions: np.ndarray, keypoints: np.ndarray | None = None) -> backends.RoomBody:
    B = len(seg)
    kp = np.zeros((B, 17, 3)) if keypoints is None else keypoints
    return backends.RoomBody(person_box=regions.copy(), person_score=np.ones(B), keypoints=kp, seg=seg, regions=regions)


def test_the_body_segmentation_is_the_body_backends_own():
    seg = np.random.default_rng(0).integers(0, 4, (2, 12, 9), dtype=np.uint8)
    body = _room_body(seg, np.tile([10.0, 20.0, 100.0, 140.0], (2, 1)))
    out = backends.load_backend("segmentation", "body", ROOT / paths.PERCEPTION)(np.zeros((2, 8, 8, 3), np.uint8), body)
    assert out is seg


def test_hand_discs_against_a_loop_over_the_cells():
    region = np.array([40.0, 30.0, 160.0, 190.0])  # 120 x 160 px: a 4:3 crop region
    kp = np.full((17, 3), np.nan)
    kp[L_ELBOW, :2], kp[L_WRIST, :2] = [70.0, 100.0], [90.0, 130.0]
    kp[R_ELBOW, :2] = [130.0, 100.0]  # no right wrist: no right disc
    hw = (16, 12)
    discs = hand_discs(kp, region, hw, 0.45)
    forearm = np.hypot(20.0, 30.0)
    centre = np.array([90.0, 130.0]) + 0.3 * np.array([20.0, 30.0])
    for v in range(hw[0]):
        for u in range(hw[1]):  # cell (u, v)'s centre in image px, by the crop's scale and offset
            x = region[0] + (u + 0.5) * (region[2] - region[0]) / hw[1]  # the region edge is crop px -0.5
            y = region[1] + (v + 0.5) * (region[3] - region[1]) / hw[0]
            assert discs[0, v, u] == (np.hypot(x - centre[0], y - centre[1]) <= 0.45 * forearm), (u, v)
    assert discs[0].any() and not discs[1].any()


def test_mediapipe_selfie_segmentation_covers_the_astronaut_and_puts_a_hand_at_her_wrist():
    pytest.importorskip("mediapipe", reason="the 'mediapipe' extra is not installed")
    data = pytest.importorskip("skimage.data", reason="scikit-image (the photograph) is not installed")
    frame = np.ascontiguousarray(data.astronaut()[..., ::-1])  # RGB → BGR
    seg_model = backends.load_backend("segmentation", "mediapipe", ROOT / paths.PERCEPTION)
    region = np.array([0.0, 0.0, 384.0, 512.0])  # her, with the flag and space to her left: 4:3
    kp = np.full((1, 17, 3), np.nan)
    kp[0, L_ELBOW, :2], kp[0, L_WRIST, :2] = [150.0, 380.0], [200.0, 440.0]  # low on her suit
    body = _room_body(np.zeros((1, 32, 24), np.uint8), region[None], kp)
    seg = seg_model(frame[None], body)[0]
    person = seg > 0
    assert seg.shape == (32, 24) and 0.25 < person.mean() < 0.85
    assert person[8:24, 8:16].mean() > 0.9  # her face and chest, the middle of the region
    assert not person[:6, :4].any()  # the top-left corner: space, not her
    left = seg == SEG_CLASSES.index("left_hand")
    assert left.any() and not (seg == SEG_CLASSES.index("right_hand")).any()  # no right wrist given
    assert (left <= (person & hand_discs(kp[0], region, (32, 24), HAND_RADIUS)[0])).all()


def test_body2d_boxes_the_hands_of_the_selected_segmentation(tiny_twin):
    """A segmentation that marks one block as the left hand: body2d writes it and boxes that block."""

    class Body:
        body = bm.BodyNet(bm.BodyNetConfig(widths=(4, 4, 8, 8), feature_channels=12))

        def __call__(self, frames):
            B = len(frames)
            return _room_body(np.zeros((B, 48, 36), np.uint8), np.tile([10.0, 20.0, 82.0, 116.0], (B, 1)))

    def left_block(frames, body):
        seg = body.seg.copy()
        seg[:, 10:14, 5:9] = SEG_CLASSES.index("left_hand")
        return seg

    take = sorted((tiny_twin[0] / "captures").iterdir())[0]
    rows = body2d_take(load_capture(take), Body(), 4, segmentation=left_block)
    block = np.zeros((48, 36), np.uint8)
    block[10:14, 5:9] = SEG_CLASSES.index("left_hand")
    assert (rows["seg"] == block).all()
    box, _ = hand_boxes(block[None], np.array([[10.0, 20.0, 82.0, 116.0]]), Body.body.cfg.crop_hw, 2)
    np.testing.assert_allclose(rows["left_hand_box"], np.tile(box, (len(rows["frame"]), 1)))
    assert np.isnan(rows["right_hand_box"]).all()
