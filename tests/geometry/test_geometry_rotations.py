"""Rotation conversions (against scipy), 6D averaging, geodesic angle, mirroring."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from reach.geometry.rotations import (
    axis_angle_to_matrix,
    chordal_l2_mean,
    euler_xyz_to_matrix,
    geodesic_angle,
    matrix_to_6d,
    matrix_to_axis_angle,
    matrix_to_euler_xyz,
    matrix_to_quat,
    mirror_axis_angle,
    mirror_rotation,
    quat_to_matrix,
    sixd_to_matrix,
    weighted_rotation_average_6d,
)

SETTINGS = settings(max_examples=50, deadline=None)
floats = st.floats(-1.0, 1.0, allow_nan=False)


def rotvecs(max_angle=np.pi - 1e-3):
    def build(v):
        n = np.linalg.norm(v)
        return v if n <= max_angle else v / n * max_angle

    return arrays(np.float64, (3,), elements=st.floats(-3.2, 3.2)).map(build)


def random_R(n, seed):
    return Rotation.random(n, random_state=seed).as_matrix()


def gram_schmidt_np(x):
    """Naive per-vector reference of Zhou et al.'s Gram–Schmidt."""
    a1, a2 = x[:3], x[3:]
    b1 = a1 / np.linalg.norm(a1)
    b2 = a2 - b1 @ a2 * b1
    b2 /= np.linalg.norm(b2)
    return np.stack([b1, b2, np.cross(b1, b2)], axis=1)


# ---------------------------------------------------------------------------- conversions


@SETTINGS
@given(rotvecs())
def test_axis_angle_roundtrip_and_scipy(aa):
    R = axis_angle_to_matrix(aa)
    np.testing.assert_allclose(R, Rotation.from_rotvec(aa).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(matrix_to_axis_angle(R), aa, atol=1e-9)


@SETTINGS
@given(arrays(np.float64, (4,), elements=floats).filter(lambda q: np.linalg.norm(q) > 0.1))
def test_quaternion_xyzw_roundtrip_and_scipy(q):
    R = quat_to_matrix(q)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), atol=1e-12)  # scipy is XYZW too
    q2 = matrix_to_quat(R)
    qn = q / np.linalg.norm(q)
    qn = qn if qn[3] >= 0 else -qn
    assert q2[3] >= 0
    if abs(qn[3]) > 1e-9:  # sign is unique unless w == 0
        np.testing.assert_allclose(q2, qn, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(q2), R, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-7, 9.9e-4, 1.01e-3, 0.3, np.pi - 1e-6, np.pi])
def test_axis_angle_small_and_near_pi_angles_match_scipy(angle):
    """Both sides of the small-angle switch, and the half-turn, where the axis-angle of a
    matrix is read off the largest diagonal entry."""
    axes = Rotation.random(16, random_state=3).as_rotvec()
    aa = axes / np.linalg.norm(axes, axis=1, keepdims=True) * angle
    R = axis_angle_to_matrix(aa)
    np.testing.assert_allclose(R, Rotation.from_rotvec(aa).as_matrix(), atol=1e-15)
    back = matrix_to_axis_angle(R)
    if angle < np.pi:
        np.testing.assert_allclose(back, aa, atol=2e-9 if angle > 3 else 1e-15)
    else:  # a half-turn's axis has both signs: compare the rotations
        np.testing.assert_allclose(np.linalg.norm(back, axis=1), np.pi, atol=1e-12)
        np.testing.assert_allclose(axis_angle_to_matrix(back), R, atol=1e-12)


def test_axis_angle_float32_and_finite_gradients_at_zero_and_pi():
    aa = torch.tensor(Rotation.random(64, random_state=4).as_rotvec(), dtype=torch.float32)
    R = axis_angle_to_matrix(aa)
    assert R.dtype == torch.float32
    np.testing.assert_allclose(R.numpy(), Rotation.from_rotvec(aa.double().numpy()).as_matrix(), atol=2e-6)
    np.testing.assert_allclose(matrix_to_axis_angle(R).numpy(), aa.numpy(), atol=2e-5)
    for start in (np.zeros(3), np.array([np.pi - 1e-4, 0.0, 0.0]), np.array([1e-8, -2e-8, 0.0])):
        x = torch.tensor(start, requires_grad=True)
        matrix_to_axis_angle(axis_angle_to_matrix(x)).sum().backward()
        assert torch.isfinite(x.grad).all()
        np.testing.assert_allclose(x.grad.numpy(), 1.0, atol=1e-6)  # the round trip is the identity
    x = torch.tensor([0.3, -0.2, 0.5], requires_grad=True, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda v: matrix_to_axis_angle(axis_angle_to_matrix(v)), (x,))
    assert torch.autograd.gradcheck(
        axis_angle_to_matrix, (torch.tensor([1e-5, 2e-5, -1e-5], dtype=torch.float64, requires_grad=True),)
    )


@SETTINGS
@given(arrays(np.float64, (3,), elements=st.floats(-3.1, 3.1)).map(lambda e: np.array([e[0], e[1] / 2.05, e[2]])))
def test_euler_xyz_is_intrinsic_xyz_of_scipy_and_round_trips(e):
    R = euler_xyz_to_matrix(e)
    np.testing.assert_allclose(R, Rotation.from_euler("XYZ", e).as_matrix(), atol=1e-12)  # uppercase: intrinsic
    np.testing.assert_allclose(matrix_to_euler_xyz(R), e, atol=1e-9)


def test_euler_xyz_gimbal_lock_and_gradients():
    for b in (np.pi / 2, -np.pi / 2):
        R = euler_xyz_to_matrix(np.array([0.4, b, -0.3]))
        e = matrix_to_euler_xyz(R)
        assert e[2] == 0.0 and abs(e[1] - b) < 1e-9
        np.testing.assert_allclose(euler_xyz_to_matrix(e), R, atol=1e-9)
    x = torch.tensor([0.2, 1.2, -2.0], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda v: matrix_to_euler_xyz(euler_xyz_to_matrix(v)), (x,))


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_6d_roundtrip_columns(seed):
    R = random_R(8, seed)
    x = matrix_to_6d(R)
    np.testing.assert_array_equal(x[:, :3], R[:, :, 0])
    np.testing.assert_array_equal(x[:, 3:], R[:, :, 1])
    np.testing.assert_allclose(sixd_to_matrix(x), R, atol=1e-12)


@SETTINGS
@given(arrays(np.float64, (6,), elements=floats).filter(lambda x: np.linalg.norm(np.cross(x[:3], x[3:])) > 0.05))
def test_6d_gram_schmidt_matches_naive(x):
    R = sixd_to_matrix(x)
    np.testing.assert_allclose(R, gram_schmidt_np(x), atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1) < 1e-12


# ---------------------------------------------------------------------------- geodesic angle


def test_geodesic_known_angles():
    Rz90 = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert abs(geodesic_angle(np.eye(3), Rz90) - np.pi / 2) < 1e-15
    for ang in [0.0, 1e-9, 1e-5, 0.3, np.pi - 1e-3, np.pi - 1e-8, np.pi]:
        R = Rotation.from_rotvec(ang * np.array([0.36, 0.48, 0.8])).as_matrix()
        got = geodesic_angle(np.eye(3), R)
        assert abs(got - ang) <= 1e-12 + 1e-9 * ang, (ang, got)


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_geodesic_matches_scipy_batched(seed):
    A, B = random_R(16, seed), random_R(16, seed + 1)
    want = (Rotation.from_matrix(A).inv() * Rotation.from_matrix(B)).magnitude()
    np.testing.assert_allclose(geodesic_angle(A, B), want, atol=1e-10)
    np.testing.assert_allclose(geodesic_angle(A[:, None], B[None, :2]).shape, (16, 2))


def test_geodesic_gradient_safe_at_identity_and_gradcheck():
    R = torch.eye(3, dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(geodesic_angle(R, torch.eye(3, dtype=torch.float64)), R)
    assert torch.isfinite(g).all()
    x = torch.tensor(np.random.default_rng(0).normal(size=(3, 6)), requires_grad=True)
    y = torch.tensor(np.random.default_rng(1).normal(size=(3, 6)), requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: geodesic_angle(sixd_to_matrix(a), sixd_to_matrix(b)), (x, y))


# ---------------------------------------------------------------------------- averaging


def naive_6d_mean(R, w):
    g = np.concatenate([R[:, :, 0], R[:, :, 1]], axis=1)
    return gram_schmidt_np((w[:, None] * g).sum(0) / w.sum())


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(2, 6))
def test_6d_average_equal_and_weighted_matches_naive(seed, n):
    rng = np.random.default_rng(seed)
    center = Rotation.random(random_state=seed)
    R = (center * Rotation.from_rotvec(rng.normal(scale=0.4, size=(n, 3)))).as_matrix()
    eq = weighted_rotation_average_6d(R, np.ones(n))
    np.testing.assert_allclose(eq, naive_6d_mean(R, np.ones(n)), atol=1e-12)
    w = rng.uniform(0.1, 2.0, n)
    np.testing.assert_allclose(weighted_rotation_average_6d(R, w), naive_6d_mean(R, w), atol=1e-12)
    # a zero-weight garbage view (NaN, or a random matrix) changes nothing
    for junk in (np.full((3, 3), np.nan), rng.normal(size=(3, 3))):
        R2 = np.concatenate([R, junk[None]])
        w2 = np.concatenate([w, [0.0]])
        np.testing.assert_allclose(weighted_rotation_average_6d(R2, w2), naive_6d_mean(R, w), atol=1e-12)


def test_6d_average_single_confident_view_and_batching():
    R = random_R(5, 0)
    w = np.array([1e-12, 1e-12, 1.0, 1e-12, 0.0])
    assert geodesic_angle(weighted_rotation_average_6d(R, w), R[2]) < 1e-9
    Rb = np.stack([random_R(4, s) for s in range(3)])
    wb = np.random.default_rng(0).uniform(0.1, 1, (3, 4))
    out = weighted_rotation_average_6d(Rb, wb)
    assert out.shape == (3, 3, 3)
    for i in range(3):
        np.testing.assert_allclose(out[i], naive_6d_mean(Rb[i], wb[i]), atol=1e-12)


def test_6d_average_zero_weights():
    R = random_R(3, 1)
    with pytest.raises(ValueError, match="all weights are zero"):
        weighted_rotation_average_6d(R, np.zeros(3))
    Rb = np.stack([R, R])
    out = weighted_rotation_average_6d(Rb, np.array([[0.0, 0, 0], [1, 1, 1]]), on_zero_weight="nan")
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()
    with pytest.raises(ValueError, match="non-negative"):
        weighted_rotation_average_6d(R, np.array([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="w"):
        weighted_rotation_average_6d(R, np.ones(4))


def test_6d_average_torch_matches_numpy_and_has_gradients():
    R = random_R(4, 2)
    w = np.array([0.2, 0.5, 1.0, 0.3])
    Rt = torch.tensor(R)
    wt = torch.tensor(w, requires_grad=True)
    out = weighted_rotation_average_6d(Rt, wt)
    np.testing.assert_allclose(out.detach().numpy(), weighted_rotation_average_6d(R, w), atol=1e-14)
    assert torch.autograd.gradcheck(lambda c: weighted_rotation_average_6d(Rt, c), (wt,))
    out32 = weighted_rotation_average_6d(Rt.float(), wt.float())
    assert out32.dtype == torch.float32


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(2, 7))
def test_chordal_mean_matches_scipy(seed, n):
    rng = np.random.default_rng(seed)
    rots = Rotation.random(random_state=seed) * Rotation.from_rotvec(rng.normal(scale=0.5, size=(n, 3)))
    w = rng.uniform(0.1, 1.0, n)
    want = rots.mean(weights=w).as_matrix()  # scipy: weighted chordal L2 mean
    got = chordal_l2_mean(rots.as_matrix(), w)
    assert geodesic_angle(got, want) < 1e-9
    np.testing.assert_allclose(chordal_l2_mean(rots.as_matrix()), rots.mean().as_matrix(), atol=1e-9)


# ---------------------------------------------------------------------------- mirroring


@SETTINGS
@given(rotvecs())
def test_mirror_rotation_matches_mirrored_points_and_axis_angle(aa):
    R = axis_angle_to_matrix(aa)
    M = np.diag([-1.0, 1.0, 1.0])
    X = np.random.default_rng(0).normal(size=(5, 3))
    # rotating mirrored points with the mirrored rotation = mirroring the rotated points
    np.testing.assert_allclose((X @ M) @ mirror_rotation(R).T, (X @ R.T) @ M, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(mirror_axis_angle(aa)), mirror_rotation(R), atol=1e-12)
    np.testing.assert_allclose(mirror_rotation(mirror_rotation(R)), R, atol=0)
    assert abs(np.linalg.det(mirror_rotation(R)) - 1) < 1e-12


def test_torch_in_torch_out_and_shape_errors():
    R = torch.tensor(random_R(2, 3), dtype=torch.float32)
    for f in (matrix_to_axis_angle, matrix_to_quat, matrix_to_6d, mirror_rotation):
        assert isinstance(f(R), torch.Tensor) and f(R).dtype == torch.float32
    with pytest.raises(ValueError, match=r"aa: expected shape \(\.\.\., 3\), got \(2, 4\)"):
        axis_angle_to_matrix(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="R"):
        matrix_to_6d(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="x"):
        sixd_to_matrix(np.zeros(5))
    with pytest.raises(ValueError, match="q"):
        quat_to_matrix(np.zeros(3))
