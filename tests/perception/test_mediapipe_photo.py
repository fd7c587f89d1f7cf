"""The real MediaPipe on a real photograph: scikit-image's ``astronaut`` (Eileen Collins, facing
the camera, head and shoulders). The ``body`` backend ``mediapipe`` must find her and put the
COCO joints where the photo shows them (reference regions read off the 512×512 image by eye).
Skipped, with the reason, without the ``mediapipe`` extra or scikit-image; CI installs both."""

from __future__ import annotations

import numpy as np
import pytest
from stage_closure import ROOT

from reach import paths
from reach.perception import backends

# COCO-17 indices
NOSE, L_EYE, R_EYE, L_SHOULDER, R_SHOULDER = 0, 1, 2, 5, 6
PERSON_BOX = np.array([20.0, 15.0, 365.0, 511.0])  # xyxy px: her hair to the frame's bottom


def test_mediapipe_pose_finds_the_astronaut_where_the_photo_shows_her(monkeypatch):
    pytest.importorskip("mediapipe", reason="the 'mediapipe' extra is not installed")
    data = pytest.importorskip("skimage.data", reason="scikit-image (the photograph) is not installed")
    frame = np.ascontiguousarray(data.astronaut()[..., ::-1])  # RGB → BGR, as the stages decode video

    def the_box(detector, cfg, frames, background):  # the person detector's part: her box
        box, score, kp, seg, regions = real_detect(detector, cfg, frames, background)
        return np.tile(PERSON_BOX, (len(frames), 1)), np.ones(len(frames)), kp, seg, regions

    real_detect = backends.detect_people
    monkeypatch.setattr(backends, "detect_people", the_box)
    body = backends.load_backend("body", "mediapipe", ROOT / paths.PERCEPTION)
    out = body(frame[None], background=np.zeros_like(frame) if body.needs_background else None)
    kp = out.keypoints[0]
    assert np.all(kp[[NOSE, L_EYE, R_EYE, L_SHOULDER, R_SHOULDER], 2] > 0.5)
    x, y = kp[:, 0], kp[:, 1]
    assert 200 < x[NOSE] < 245 and 110 < y[NOSE] < 150  # the tip of her nose
    assert 95 < y[L_EYE] < 125 and 95 < y[R_EYE] < 125 and x[R_EYE] < x[NOSE] < x[L_EYE]  # she faces us
    assert 170 < y[L_SHOULDER] < 290 and 170 < y[R_SHOULDER] < 290  # below her chin, above the badges
    assert x[R_SHOULDER] < 160 and x[L_SHOULDER] > 270
    person = out.seg[0] > 0
    assert 0.2 < person.mean() < 0.9  # her mask covers a good part of the crop region, not all of it
