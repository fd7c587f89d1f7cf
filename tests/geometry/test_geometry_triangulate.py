"""Triangulation from rays and pixels on synthetic multi-camera rigs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from reach.geometry.cameras import FisheyeCamera, PinholeCamera
from reach.geometry.triangulate import ray_distances, triangulate_pixels_dlt, triangulate_rays_dlt

SETTINGS = settings(max_examples=50, deadline=None)


def look_at(center, target=np.zeros(3)):
    """cam_from_world (R, t) of a camera at `center` looking at `target` (world z up)."""
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0, 1])
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ center


def room_rig(rng, n_cams):
    cams = []
    K = np.array([[600.0, 0, 639.5], [0, 600, 359.5], [0, 0, 1]])
    for i in range(n_cams):
        c = rng.uniform([-3, -3, 0.5], [3, 3, 2.5])
        R, t = look_at(c, rng.normal(scale=0.1, size=3))
        if i % 2:
            Kf = np.array([[300.0, 0, 799.5], [0, 300, 799.5], [0, 0, 1]])
            cams.append(
                FisheyeCamera(1600, 1600, Kf, np.array([0.03, -0.004, 0.002, -0.0004]), R, t, max_theta=np.deg2rad(95))
            )
        else:
            cams.append(PinholeCamera(1280, 720, K, np.array([-0.2, 0.05, 1e-3, -1e-3, 0.0]), R, t))
    return cams


def visible_points(rng, cams, n, scale=0.3):
    """n random points near the origin that every camera sees inside its image."""
    X = rng.normal(scale=scale, size=(20 * n, 3))
    ok = np.ones(len(X), bool)
    for cam in cams:
        uv, valid = cam.project(X, return_valid=True)
        ok &= valid & cam.in_image(uv)
    assert ok.sum() >= n
    return X[ok][:n]


def rays_for(cams, X):
    """origins (P, V, 3), dirs (P, V, 3) through each camera's pixel of each point."""
    O, D = [], []
    for cam in cams:
        o, d = cam.pixel_rays_world(cam.project(X))
        O.append(np.broadcast_to(o, d.shape))
        D.append(d)
    return np.stack(O, -2), np.stack(D, -2)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(2, 6))
def test_rays_dlt_exact_from_noiseless_views(seed, n_cams):
    rng = np.random.default_rng(seed)
    cams = room_rig(rng, n_cams)
    X = visible_points(rng, cams, 25)
    O, D = rays_for(cams, X)
    Xh = triangulate_rays_dlt(O, D)
    np.testing.assert_allclose(Xh, X, atol=1e-8)
    np.testing.assert_allclose(ray_distances(Xh, O, D), 0, atol=1e-8)


def test_rays_dlt_weighted_matches_stacked_lstsq():
    rng = np.random.default_rng(1)
    O = rng.normal(size=(6, 4, 3))
    D = rng.normal(size=(6, 4, 3))
    w = rng.uniform(0.1, 2, size=(6, 4))
    X = triangulate_rays_dlt(O, D, w)
    for p in range(6):
        rows, rhs = [], []
        for v in range(4):
            d = D[p, v] / np.linalg.norm(D[p, v])
            A = np.sqrt(w[p, v]) * (np.eye(3) - np.outer(d, d))
            rows.append(A)
            rhs.append(A @ O[p, v])
        ref = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
        np.testing.assert_allclose(X[p], ref, atol=1e-10)


def test_zero_weight_and_nan_views_are_ignored():
    rng = np.random.default_rng(2)
    cams = room_rig(rng, 4)
    X = visible_points(rng, cams, 10)
    O, D = rays_for(cams, X)
    Dg = D.copy()
    Dg[:, 1] = rng.normal(size=(10, 3))  # garbage view...
    w = np.ones((10, 4))
    w[:, 1] = 0.0  # ...with weight 0
    np.testing.assert_allclose(triangulate_rays_dlt(O, Dg, w), X, atol=1e-8)
    Dn = D.copy()
    Dn[:, 2] = np.nan  # missing observation
    np.testing.assert_allclose(triangulate_rays_dlt(O, Dn), X, atol=1e-8)
    # and it really matters: with weight 1 the garbage view moves the point
    assert np.abs(triangulate_rays_dlt(O, Dg) - X).max() > 1e-3


def test_fewer_than_two_views_or_parallel_rays_give_nan():
    rng = np.random.default_rng(3)
    O = rng.normal(size=(4, 3, 3))
    D = rng.normal(size=(4, 3, 3))
    w = np.ones((4, 3))
    w[0] = [1, 0, 0]  # one view
    w[1] = 0  # none
    D[2] = [0.0, 0, 1]  # all parallel
    X, valid = triangulate_rays_dlt(O, D, w, return_valid=True)
    assert valid.tolist() == [False, False, False, True]
    assert np.isnan(X[:3]).all() and np.isfinite(X[3]).all()


def test_pixel_dlt_recovers_points_and_ignores_views():
    rng = np.random.default_rng(4)
    X = rng.normal(scale=0.3, size=(30, 3))
    Ps, uvs = [], []
    for _ in range(4):
        R, t = look_at(rng.uniform([-3, -3, 0.5], [3, 3, 2.5]))
        cam = PinholeCamera(1280, 720, np.array([[700.0, 0, 640], [0, 700, 360], [0, 0, 1]]), np.zeros(5), R, t)
        Ps.append(cam.K @ np.c_[cam.R, cam.t])
        uvs.append(cam.project(X))
    P = np.stack(Ps)
    uv = np.stack(uvs, -2)  # (30, 4, 2)
    np.testing.assert_allclose(triangulate_pixels_dlt(P, uv), X, atol=1e-8)
    uv2 = uv.copy()
    uv2[:, 0] = np.nan
    uv2[:, 3] += 50.0
    w = np.array([1.0, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(triangulate_pixels_dlt(P, uv2, w), X, atol=1e-8)
    w1 = np.array([1.0, 1.0, 0.0, 0.0])
    Xn, valid = triangulate_pixels_dlt(P, uv2, w1, return_valid=True)
    assert not valid.any() and np.isnan(Xn).all()


def test_ray_distances_match_naive_loop():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(7, 3))
    O = rng.normal(size=(7, 5, 3))
    D = rng.normal(size=(7, 5, 3))
    got = ray_distances(X, O, D)
    for p in range(7):
        for v in range(5):
            d = D[p, v] / np.linalg.norm(D[p, v])
            r = X[p] - O[p, v]
            foot = O[p, v] + (r @ d) * d
            assert abs(got[p, v] - np.linalg.norm(X[p] - foot)) < 1e-12
    # origins shared across points broadcast
    assert ray_distances(X, O[0], D[0]).shape == (7, 5)


def test_torch_path_matches_and_is_differentiable():
    rng = np.random.default_rng(6)
    O = rng.normal(size=(3, 4, 3))
    D = rng.normal(size=(3, 4, 3))
    w = rng.uniform(0.5, 1, (3, 4))
    X = triangulate_rays_dlt(O, D, w)
    Ot, Dt, wt = (torch.tensor(a, requires_grad=True) for a in (O, D, w))
    Xt = triangulate_rays_dlt(Ot, Dt, wt)
    np.testing.assert_allclose(Xt.detach().numpy(), X, atol=1e-12)
    assert torch.autograd.gradcheck(triangulate_rays_dlt, (Ot, Dt, wt))
    assert torch.autograd.gradcheck(ray_distances, (torch.tensor(X, requires_grad=True), Ot, Dt))


def test_shape_errors():
    with pytest.raises(ValueError, match="dirs"):
        triangulate_rays_dlt(np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="weights"):
        triangulate_rays_dlt(np.zeros((4, 3)), np.ones((4, 3)), np.ones(5))
    with pytest.raises(ValueError, match="P"):
        triangulate_pixels_dlt(np.zeros((4, 3, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="non-negative"):
        triangulate_rays_dlt(np.zeros((2, 3)), np.ones((2, 3)), np.array([1.0, -1.0]))
