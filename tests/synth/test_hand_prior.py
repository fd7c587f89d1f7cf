"""The perception corpus's broad hand-pose prior (reach.synth.hand_prior)."""

from __future__ import annotations

import numpy as np
import pytest

from reach.synth import grasps as G
from reach.synth.activities import simulate_take
from reach.synth.hand_prior import broad_hand_poses
from reach.synth.people import make_subjects
from reach.synth.rooms import make_rooms


def _anatomical(pose, side):
    return G.hand_pose_to_anatomical(pose, side)


@pytest.mark.parametrize("side", ["left", "right"])
def test_broad_poses_stay_in_the_joint_limits_and_are_deterministic(side):
    pose, labels = broad_hand_poses(np.random.default_rng(3), 240, 60.0, side, 0.18)
    again, labels2 = broad_hand_poses(np.random.default_rng(3), 240, 60.0, side, 0.18)
    assert pose.shape == (240, 45) and labels.shape == (240,)
    np.testing.assert_array_equal(pose, again)
    np.testing.assert_array_equal(labels, labels2)
    a = _anatomical(pose, side)
    lo, hi = G.JOINT_LIMITS[..., 0], G.JOINT_LIMITS[..., 1]
    assert np.all(a >= lo - 1e-9) and np.all(a <= hi + 1e-9)
    assert set(labels) <= set(G.GRASP_NAMES)


def test_broad_poses_cover_far_more_articulations_than_a_scripted_take():
    """The reason for the prior: within a short take the scripts hold one or two finger poses,
    the prior sweeps the repertoire (spread about the mean, per joint, and distinct keyposes)."""
    fps, n = 60.0, 90  # a 1.5 s corpus take on the motion grid
    room = make_rooms(0)[0]
    subject = make_subjects(1, 0)[0]
    motion = simulate_take(room, subject, ["change_channel"], fps=fps, n_frames=n, rng=np.random.default_rng(0))
    scripted = _anatomical(motion.hands["right"].hand_pose, "right")
    pose, labels = broad_hand_poses(np.random.default_rng(0), n, fps, "right", subject.hand_length_m)
    broad = _anatomical(pose, "right")

    def spread(a):  # RMS distance from the mean, rad, averaged over joints
        return float(np.sqrt(((a - a.mean(0)) ** 2).sum(-1).mean(0)).mean())

    assert spread(broad) > 1.8 * spread(scripted)
    assert len(set(labels)) >= 5 > len(set(motion.hands["right"].grasp_label))
    # consecutive frames move like fingers: no jump above ~1500 deg/s on any angle
    assert np.abs(np.diff(broad, axis=0)).max() * fps < np.deg2rad(1500)


def test_broad_poses_reject_bad_arguments():
    with pytest.raises(ValueError, match="n >= 1"):
        broad_hand_poses(np.random.default_rng(0), 0, 60.0, "left", 0.18)
