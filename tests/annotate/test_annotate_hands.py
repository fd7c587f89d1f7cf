"""Hand annotation fusion and the accuracy helpers, against independent references."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from reach.annotate.accuracy import angular_velocity_deg, markdown_table
from reach.annotate.annotate_hands import fuse
from reach.synth.truth import reference_to_true_time


def test_fusing_one_estimate_returns_it_and_weights_pull_towards_the_heavier():
    rng = np.random.default_rng(0)
    O = Rotation.random(random_state=1).as_matrix()[None]
    pose = rng.normal(0, 0.3, (1, 45))
    betas = rng.normal(0, 1, (1, 10))
    O1, p1, b1 = fuse(O, pose, betas, np.array([0.7]))
    np.testing.assert_allclose(O1, O[0], atol=1e-9)
    np.testing.assert_allclose(p1, pose[0], atol=1e-9)
    np.testing.assert_allclose(b1, betas[0])
    a, b = Rotation.from_rotvec([0, 0, 0.0]), Rotation.from_rotvec([0, 0, 0.6])
    Os = np.stack([a.as_matrix(), b.as_matrix()])
    O2, _, _ = fuse(Os, np.zeros((2, 45)), np.zeros((2, 10)), np.array([3.0, 1.0]))
    angle = Rotation.from_matrix(O2).as_rotvec()[2]
    assert 0.0 < angle < 0.3  # between the two, closer to the heavier one


def test_angular_velocity_matches_a_naive_loop():
    rng = np.random.default_rng(2)
    pose = rng.normal(0, 0.4, (6, 45))
    v = angular_velocity_deg(pose)
    for t in range(5):
        angles = [
            np.degrees(
                (
                    Rotation.from_rotvec(pose[t, 3 * j : 3 * j + 3]).inv()
                    * Rotation.from_rotvec(pose[t + 1, 3 * j : 3 * j + 3])
                ).magnitude()
            )
            for j in range(15)
        ]
        assert v[t] == np.float64(np.mean(angles)) or abs(v[t] - np.mean(angles)) < 1e-6


def test_reference_to_true_time_inverts_the_reference_clock():
    clocks = {"cameras": {"cam00": {"start_s": -0.2, "drift_ppm": 40.0, "fps": 15.0}}}
    k = np.arange(5)
    t_true = -0.2 + (1 + 40e-6) * k / 15.0  # the twin's clock: frame k starts at this true time
    np.testing.assert_allclose(reference_to_true_time(clocks, "cam00", k / 15.0), t_true)


def test_table_prints_missing_values_as_na():
    md = markdown_table({"sync_error_ms_median": 0.01, "sync_error_ms_max": float("nan")})
    assert "| Sync error, each camera's worst frame (ms, median / max over non-reference cameras) | 0.01 / n/a |" in md
