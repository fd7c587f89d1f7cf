"""Canonical joint order, tree, converters and the hands-mean convention."""

import numpy as np
import pytest
import torch

from reach.body import joints as J

# OpenPose hand keypoints, written out independently (openpose doc/02_output.md, hand).
OPENPOSE = [
    "wrist",
    "thumb1", "thumb2", "thumb3", "thumb_tip",
    "index1", "index2", "index3", "index_tip",
    "middle1", "middle2", "middle3", "middle_tip",
    "ring1", "ring2", "ring3", "ring_tip",
    "pinky1", "pinky2", "pinky3", "pinky_tip",
]  # fmt: skip
# ARCTIC = smplx MANO joints (kintree order) + smplx VERTEX_IDS['mano'] keys in dict order.
SMPLX_MANO_JOINTS = ["wrist", "index1", "index2", "index3", "middle1", "middle2", "middle3",
                     "pinky1", "pinky2", "pinky3", "ring1", "ring2", "ring3", "thumb1", "thumb2", "thumb3"]  # fmt: skip
SMPLX_MANO_TIPS = ["thumb", "index", "middle", "ring", "pinky"]
ARCTIC = SMPLX_MANO_JOINTS + [t + "_tip" for t in SMPLX_MANO_TIPS]


def test_names_and_tree_follow_the_finger_chains():
    assert len(J.JOINT_NAMES) == J.NUM_JOINTS == 21
    assert J.PARENTS[0] == -1 and all(J.PARENTS[j] < j for j in range(1, 16))
    for finger, chain in J.FINGERS.items():
        names = [J.JOINT_NAMES[j] for j in chain]
        assert names == [f"{finger}1", f"{finger}2", f"{finger}3", f"{finger}_tip"]
        assert J.PARENTS[chain[0]] == J.WRIST
        for a, b in zip(chain, chain[1:]):
            assert J.PARENTS[b] == a
    assert list(J.FINGER_JOINTS) == list(range(1, 16))
    assert [J.JOINT_NAMES[j] for j in J.TIP_JOINTS] == [t + "_tip" for t in SMPLX_MANO_TIPS]
    assert np.array_equal(J.MANO_PARENTS, [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])


def test_bones_form_a_spanning_tree():
    assert len(J.BONES) == 20
    children = sorted(c for _, c in J.BONES)
    assert children == list(range(1, 21))
    assert all(J.PARENTS[c] == p for p, c in J.BONES)


def test_openpose_converter_matches_the_openpose_layout_and_round_trips():
    assert [J.JOINT_NAMES[i] for i in J.CANONICAL_TO_OPENPOSE] == OPENPOSE
    assert list(J.OPENPOSE_JOINT_NAMES) == OPENPOSE
    x = np.random.default_rng(0).normal(size=(4, 21, 3))
    op = J.to_openpose(x)
    for k, name in enumerate(OPENPOSE):
        np.testing.assert_array_equal(op[:, k], x[:, J.JOINT_NAMES.index(name)])
    np.testing.assert_array_equal(J.from_openpose(op), x)
    t = torch.as_tensor(x)
    assert torch.equal(J.from_openpose(J.to_openpose(t)), t)


def test_arctic_order_is_canonical_and_converter_is_identity():
    assert list(J.JOINT_NAMES) == ARCTIC
    assert np.array_equal(J.CANONICAL_TO_ARCTIC, np.arange(21))
    x = np.random.default_rng(1).normal(size=(2, 21, 2))
    np.testing.assert_array_equal(J.to_arctic(x), x)
    np.testing.assert_array_equal(J.from_arctic(J.to_arctic(x)), x)


@pytest.mark.parametrize("fn", [J.to_openpose, J.from_openpose, J.to_arctic, J.from_arctic])
def test_converters_reject_wrong_joint_count(fn):
    with pytest.raises(ValueError, match=r"joints: expected shape \(\.\.\., 21, D\), got \(2, 16, 3\)"):
        fn(np.zeros((2, 16, 3)))


def test_hands_mean_helpers_are_inverse_offsets():
    rng = np.random.default_rng(2)
    mean, theta = rng.normal(size=45), rng.normal(size=(3, 45))
    np.testing.assert_allclose(J.to_flat(theta, mean), theta + mean)
    np.testing.assert_allclose(J.to_hands_mean(J.to_flat(theta, mean), mean), theta, atol=1e-15)
    t = torch.as_tensor(theta, dtype=torch.float32)
    assert J.to_flat(t, mean).dtype == torch.float32
    with pytest.raises(ValueError, match="hands_mean"):
        J.to_flat(theta, mean[:44])
    with pytest.raises(ValueError, match="theta"):
        J.to_flat(theta[:, :42], mean)
