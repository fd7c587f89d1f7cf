"""Umeyama similarity alignment, degeneracy handling, trajectory errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from reach.geometry.align import (
    DegenerateAlignmentError,
    Similarity,
    apply_similarity,
    ate_rmse,
    paper_translation,
    rotation_errors,
    similarity_from_paper,
    umeyama,
)

SETTINGS = settings(max_examples=50, deadline=None)


def random_sim(rng, seed):
    return rng.uniform(0.2, 5.0), Rotation.random(random_state=seed).as_matrix(), rng.normal(scale=3, size=3)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(3, 40))
def test_umeyama_recovers_exact_similarity(seed, n):
    rng = np.random.default_rng(seed)
    s, R, t = random_sim(rng, seed)
    src = rng.normal(size=(n, 3))
    dst = s * src @ R.T + t
    sim = umeyama(src, dst)
    assert abs(sim.s - s) < 1e-9 * s
    np.testing.assert_allclose(sim.R, R, atol=1e-9)
    np.testing.assert_allclose(sim.t, t, atol=1e-8)
    np.testing.assert_allclose(sim.apply(src), dst, atol=1e-8)


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_umeyama_noisy_matches_scipy_kabsch_and_truth(seed):
    """Reference: scipy's weighted Kabsch rotation of the centred points, then the scale and
    translation that minimise the weighted squared error for that rotation."""
    rng = np.random.default_rng(seed)
    s, R, t = random_sim(rng, seed)
    src = rng.normal(size=(200, 3))
    dst = s * src @ R.T + t + rng.normal(scale=0.01, size=(200, 3))
    w = rng.uniform(0.2, 1.0, 200)
    sim = umeyama(src, dst, weights=w)
    mu_s, mu_d = np.average(src, axis=0, weights=w), np.average(dst, axis=0, weights=w)
    Rr = Rotation.align_vectors(dst - mu_d, src - mu_s, weights=w)[0].as_matrix()
    sr = np.sum(w * np.einsum("ij,ij->i", dst - mu_d, (src - mu_s) @ Rr.T)) / np.sum(w * np.sum((src - mu_s) ** 2, 1))
    np.testing.assert_allclose(sim.R, Rr, atol=1e-9)
    assert abs(sim.s - sr) < 1e-9
    np.testing.assert_allclose(sim.t, mu_d - sr * Rr @ mu_s, atol=1e-9)
    assert abs(sim.s - s) < 0.01 * s
    assert np.degrees(np.arccos(np.clip((np.trace(sim.R.T @ R) - 1) / 2, -1, 1))) < 0.5


def test_rigid_mode_and_zero_weight_outliers():
    rng = np.random.default_rng(1)
    s, R, t = random_sim(rng, 1)
    src = rng.normal(size=(20, 3))
    dst = src @ R.T + t
    sim = umeyama(src, dst, with_scale=False)
    assert sim.s == 1.0
    np.testing.assert_allclose(sim.R, R, atol=1e-10)
    dst2 = s * src @ R.T + t
    dst2[:4] = np.nan  # outliers / missing with weight 0 are ignored
    w = np.ones(20)
    w[:4] = 0
    sim = umeyama(src, dst2, weights=w)
    np.testing.assert_allclose(sim.R, R, atol=1e-10)
    assert abs(sim.s - s) < 1e-10


def test_reflection_handling():
    rng = np.random.default_rng(2)
    src = rng.normal(size=(30, 3))
    R = Rotation.random(random_state=2).as_matrix()
    M = np.diag([-1.0, 1, 1])
    dst = 2.0 * src @ (R @ M).T + 1.0  # a reflected copy
    fixed = umeyama(src, dst)
    assert abs(np.linalg.det(fixed.R) - 1) < 1e-12
    free = umeyama(src, dst, allow_reflection=True)
    assert abs(np.linalg.det(free.R) + 1) < 1e-12
    np.testing.assert_allclose(free.apply(src), dst, atol=1e-9)
    assert np.abs(fixed.apply(src) - dst).max() > 0.1


@pytest.mark.parametrize(
    "make, why",
    [
        (lambda rng: np.outer(rng.normal(size=10), [1.0, 2, 3]) + 5, "collinear"),
        (lambda rng: np.tile([1.0, 2, 3], (10, 1)), "coincident"),
        (lambda rng: rng.normal(size=(2, 3)), "fewer than 3"),
    ],
)
def test_degenerate_inputs_raise(make, why):
    rng = np.random.default_rng(3)
    src = make(rng)
    dst = src @ Rotation.random(random_state=1).as_matrix().T
    with pytest.raises(DegenerateAlignmentError, match=why):
        umeyama(src, dst)
    assert issubclass(DegenerateAlignmentError, ValueError)
    if src.shape[0] >= 3:  # a degenerate target is caught too
        with pytest.raises(DegenerateAlignmentError, match=f"dst points are .*{why}"):
            umeyama(rng.normal(size=src.shape), src)


def test_nearly_collinear_but_resolvable_is_accepted():
    rng = np.random.default_rng(8)
    src = np.outer(np.linspace(-1, 1, 30), [1.0, 0, 0]) + rng.normal(scale=1e-3, size=(30, 3))
    R = Rotation.random(random_state=8).as_matrix()
    sim = umeyama(src, src @ R.T)
    np.testing.assert_allclose(sim.R, R, atol=1e-8)


def test_nan_mode_only_degenerate_entries():
    rng = np.random.default_rng(4)
    src = rng.normal(size=(5, 12, 3))
    src[1] = np.outer(np.linspace(0, 1, 12), [0.3, -0.2, 0.9])  # collinear
    src[3] = 7.0  # coincident
    R = Rotation.random(5, random_state=4).as_matrix()
    dst = np.einsum("bij,bnj->bni", R, src) + 1.0
    sim = umeyama(src, dst, on_degenerate="nan")
    bad = np.array([False, True, False, True, False])
    assert np.isnan(sim.s[bad]).all() and np.isnan(sim.R[bad]).all() and np.isnan(sim.t[bad]).all()
    assert np.isfinite(sim.s[~bad]).all()
    for i in np.flatnonzero(~bad):
        one = umeyama(src[i], dst[i])
        np.testing.assert_allclose(sim.R[i], one.R, atol=1e-12)
        np.testing.assert_allclose(sim.t[i], one.t, atol=1e-12)
    with pytest.raises(DegenerateAlignmentError, match=r"batch entry \(1,\), 2 of 5"):
        umeyama(src, dst)
    # per-entry weights leaving < 3 points
    w = np.ones((5, 12))
    w[0, 2:] = 0
    sim = umeyama(src, dst, weights=w, on_degenerate="nan")
    assert np.isnan(sim.s[0])


def test_torch_batched_matches_numpy_and_differentiable():
    rng = np.random.default_rng(5)
    src = rng.normal(size=(4, 3, 10, 3))
    dst = rng.normal(size=(4, 3, 10, 3))
    sim = umeyama(src, dst)
    simt = umeyama(torch.tensor(src), torch.tensor(dst))
    assert isinstance(simt.R, torch.Tensor) and simt.R.shape == (4, 3, 3, 3) and simt.s.shape == (4, 3)
    np.testing.assert_allclose(simt.R.numpy(), sim.R, atol=1e-12)
    np.testing.assert_allclose(simt.t.numpy(), sim.t, atol=1e-12)
    x = torch.tensor(src[0, 0], requires_grad=True)
    y = torch.tensor(dst[0, 0])
    assert torch.autograd.gradcheck(lambda a: apply_similarity(umeyama(a, y), a), (x,))


def test_paper_convention_and_helpers():
    rng = np.random.default_rng(6)
    s, R, t = random_sim(rng, 6)
    sim = Similarity(s, R, t)
    x = rng.normal(size=(7, 3))
    tp = paper_translation(sim)
    np.testing.assert_allclose(s * (x @ R.T + tp), sim.apply(x), atol=1e-12)  # y = s (R x + t_paper)
    back = similarity_from_paper(s, R, tp)
    np.testing.assert_allclose(back.t, t, atol=1e-12)
    np.testing.assert_allclose(sim.inverse().apply(sim.apply(x)), x, atol=1e-12)
    H = sim.matrix()
    np.testing.assert_allclose((np.c_[x, np.ones(7)] @ H.T)[:, :3], sim.apply(x), atol=1e-12)


def test_ate_and_rotation_errors_match_naive():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    naive = np.sqrt(np.mean([np.sum((p - q) ** 2) for p, q in zip(a, b)]))
    assert abs(ate_rmse(a, b) - naive) < 1e-12
    m = rng.uniform(size=50) > 0.3
    assert abs(ate_rmse(a, b, mask=m) - np.sqrt(np.mean(np.sum((a[m] - b[m]) ** 2, 1)))) < 1e-12
    est = Rotation.random(20, random_state=1)
    G = Rotation.random(random_state=2)
    noise = Rotation.from_rotvec(rng.normal(scale=0.05, size=(20, 3)))
    ref = noise * G * est
    stats = rotation_errors(est.as_matrix(), ref.as_matrix(), R_align=G.as_matrix())
    want = np.degrees(noise.magnitude())
    np.testing.assert_allclose(stats.per_frame_deg, want, atol=1e-9)
    assert abs(stats.mean_deg - want.mean()) < 1e-9 and abs(stats.median_deg - np.median(want)) < 1e-9


def test_shape_errors():
    with pytest.raises(ValueError, match="src"):
        umeyama(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="do not broadcast"):
        umeyama(np.zeros((5, 3)), np.zeros((6, 3)))
    with pytest.raises(ValueError, match="weights"):
        umeyama(np.zeros((5, 3)), np.zeros((5, 3)), weights=np.ones(4))
    with pytest.raises(ValueError, match="on_degenerate"):
        umeyama(np.zeros((5, 3)), np.zeros((5, 3)), on_degenerate="zero")
