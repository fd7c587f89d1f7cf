"""The annotation-accuracy stage's stand-in for manual clicks."""

from __future__ import annotations

import numpy as np
import pytest

from reach.annotate.accuracy import simulated_clicks
from reach.geometry.cameras import PinholeCamera


@pytest.mark.parametrize("width", [640, 2704])
def test_click_noise_is_the_same_share_of_the_image_at_any_resolution(width):
    """2 px at the paper's 2704 px width are 2 * 640 / 2704 = 0.47 px at 640 px; the clicks
    are centred on the projections."""
    f = 0.55 * width
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (0.75 * width - 1) / 2], [0, 0, 1]])
    cam = PinholeCamera(width, int(0.75 * width), K, np.zeros(5), np.eye(3), np.zeros(3))
    rng = np.random.default_rng(0)
    joints = np.column_stack([rng.uniform(-1, 1, (20000, 2)), rng.uniform(4, 8, 20000)])
    err = simulated_clicks(cam, joints, rng, 2.0, 2704) - cam.project(joints)
    assert np.std(err) == pytest.approx(2.0 * width / 2704, rel=0.02)
    assert np.abs(err.mean(0)).max() < 0.02 * width / 2704
    assert np.array_equal(simulated_clicks(cam, joints[:5], rng, 0.0, 2704), cam.project(joints[:5]))
