"""Camera models against OpenCV, inverse accuracy up to (and past) the fisheye lens edge."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from reach.geometry.cameras import (
    FisheyeCamera,
    PinholeCamera,
    distort_radtan,
    fisheye_distort,
    fisheye_max_theta,
    fisheye_theta,
    fisheye_theta_d,
    fisheye_undistort,
    rays_in_reference,
    undistort_radtan,
)


def angle_between(a, b):
    """Accurate angle between direction arrays (..., 3) [rad] (atan2 form, no arccos floor)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def random_dist(rng, n):
    d = np.array(
        [
            rng.uniform(-0.35, 0.1),
            rng.uniform(-0.05, 0.12),
            rng.uniform(-1e-3, 1e-3),
            rng.uniform(-1e-3, 1e-3),
            rng.uniform(-0.02, 0.02),
            rng.uniform(-0.05, 0.05),
            rng.uniform(-0.01, 0.01),
            rng.uniform(-0.01, 0.01),
        ]
    )
    return d[:n]


def random_pinhole(rng, n_dist=5):
    w, h = 1280, 720
    f = rng.uniform(600, 1100)
    K = np.array(
        [
            [f, 0, w / 2 + rng.uniform(-20, 20)],
            [0, f * rng.uniform(0.98, 1.02), h / 2 + rng.uniform(-20, 20)],
            [0, 0, 1],
        ]
    )
    R = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    t = rng.normal(size=3)
    return PinholeCamera(w, h, K, random_dist(rng, n_dist), R, t)


LENS_D = {
    # realistic KB4 coefficients of wide fisheye lenses (theta_d > theta near the edge)
    175: np.array([0.05, 0.01, -0.005, 0.001]),
    190: np.array([0.03, -0.004, 0.002, -0.0004]),
}


def fisheye_cam(fov_deg, R=None, t=None):
    D = LENS_D[fov_deg]
    mt = np.deg2rad(fov_deg / 2)
    size = 1600
    f = (size / 2 - 10) / float(fisheye_theta_d(mt, D))  # lens circle just inside the image
    K = np.array([[f, 0, size / 2 - 0.5], [0, f, size / 2 - 0.5], [0, 0, 1]])
    return FisheyeCamera(size, size, K, D, np.eye(3) if R is None else R, np.zeros(3) if t is None else t, max_theta=mt)


def dirs_from_angles(theta, phi):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


# ---------------------------------------------------------------------------- against OpenCV


@pytest.mark.parametrize("n_dist", [4, 5, 8])
@pytest.mark.parametrize("seed", range(4))
def test_pinhole_matches_cv2_projectPoints(seed, n_dist):
    rng = np.random.default_rng(seed)
    cam = random_pinhole(rng, n_dist)
    # random points in front of the camera whose undistorted projection covers the image
    xy = rng.uniform(-0.8, 0.8, (500, 2)) * np.array([cam.width, cam.height]) / (2 * cam.K[0, 0])
    Xc = np.concatenate([xy, np.ones((500, 1))], 1) * rng.uniform(0.3, 8, (500, 1))
    X = (Xc - cam.t) @ cam.R  # independent world-from-cam
    uv, valid = cam.project(X, return_valid=True)
    ref, _ = cv2.projectPoints(X, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.dist)
    assert valid.all()
    assert np.abs(uv - ref[:, 0]).max() < 1e-6


@pytest.mark.parametrize("seed", range(4))
def test_fisheye_matches_cv2_fisheye_projectPoints(seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3)
    D = np.array(
        [rng.uniform(-0.05, 0.05), rng.uniform(-0.02, 0.02), rng.uniform(-0.005, 0.005), rng.uniform(-0.001, 0.001)]
    )
    K = np.array([[rng.uniform(300, 500), 0, 960], [0, rng.uniform(300, 500), 950], [0, 0, 1]])
    cam = FisheyeCamera(1920, 1920, K, D, R, t, max_theta=np.deg2rad(87.5))
    theta = rng.uniform(0, np.deg2rad(87.5), 500)
    Xc = dirs_from_angles(theta, rng.uniform(0, 2 * np.pi, 500)) * rng.uniform(0.2, 6, (500, 1))
    X = (Xc - t) @ R
    uv, valid = cam.project(X, return_valid=True)
    ref, _ = cv2.fisheye.projectPoints(X[:, None], cv2.Rodrigues(R)[0], t, K, D)
    assert valid.all()
    assert np.abs(uv - ref[:, 0]).max() < 1e-6


# ---------------------------------------------------------------------------- inverses


@pytest.mark.parametrize("fov", [175, 190])
def test_fisheye_unproject_project_identity_full_fov(fov):
    cam = fisheye_cam(fov)
    rng = np.random.default_rng(fov)
    mt = cam.max_theta
    theta = np.concatenate(
        [
            np.linspace(0, mt, 4001),
            rng.uniform(np.deg2rad(85), mt, 2000),
            rng.uniform(np.deg2rad(87), mt, 500),
            [0.0, mt],
        ]
    )
    d = dirs_from_angles(theta, rng.uniform(0, 2 * np.pi, theta.size))
    uv, valid = cam.project_cam(d * rng.uniform(0.1, 10, (theta.size, 1)), return_valid=True)
    assert valid.all()
    assert cam.in_image(uv).all()
    rays, rvalid = cam.pixel_rays_cam(uv, return_valid=True)
    assert rvalid.all()
    err = angle_between(rays, d)
    assert err.max() < 1e-9
    assert (theta > np.deg2rad(87)).sum() > 500  # the lens edge is really exercised
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-14)


@pytest.mark.parametrize("fov, lo_deg", [(175, 82.0), (190, 88.0)])
def test_cv2_fisheye_undistortPoints_fails_near_edge_while_ours_holds(fov, lo_deg):
    cam = fisheye_cam(fov)
    theta = np.linspace(np.deg2rad(lo_deg), cam.max_theta, 60)
    d = dirs_from_angles(theta, np.linspace(0, 2 * np.pi, 60))
    uv = cam.project_cam(d)
    # the cause: cv2 clamps theta_d to pi/2, and these lenses have theta_d > pi/2 there
    assert (fisheye_theta_d(theta, cam.D) > np.pi / 2).all()
    und = cv2.fisheye.undistortPoints(uv[:, None].astype(np.float64), cam.K, cam.D)[:, 0]
    # (x/z, y/z) output: a ray at most 90 degrees off-axis, whatever cv2 returns
    cv_rays = np.concatenate([und, np.ones((len(theta), 1))], 1)
    cv_err = angle_between(cv_rays, d)
    ours = angle_between(cam.pixel_rays_cam(uv), d)
    assert np.all(cv_err > 1e-3)
    assert ours.max() < 1e-9
    # ... whereas below the clamp point cv2 agrees with us (so the comparison itself is sound)
    th_ok = np.linspace(0.1, float(fisheye_theta(np.pi / 2, cam.D)) - np.deg2rad(2), 30)
    d_ok = dirs_from_angles(th_ok, np.zeros(30))
    und = cv2.fisheye.undistortPoints(cam.project_cam(d_ok)[:, None], cam.K, cam.D)[:, 0]
    assert angle_between(np.concatenate([und, np.ones((30, 1))], 1), d_ok).max() < 1e-6


@pytest.mark.parametrize("seed", range(3))
def test_pinhole_radtan_inverse_within_image(seed):
    rng = np.random.default_rng(10 + seed)
    cam = random_pinhole(rng, 5)
    uv = cam.pixel_grid(stride=8).reshape(-1, 2)
    uv = np.concatenate([uv, [[-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5]]])
    rays, valid = cam.pixel_rays_cam(uv, return_valid=True)
    assert valid.all()
    back = cam.project_cam(rays * 3.0)
    assert np.abs(back - uv).max() < 1e-8
    # and the other way: rays -> pixels -> rays
    xy = rng.uniform(-0.5, 0.5, (500, 2))
    d = np.concatenate([xy, np.ones((500, 1))], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert angle_between(cam.pixel_rays_cam(cam.project_cam(d)), d).max() < 1e-9
    # the pure function converges to < 1e-12 in normalised coordinates
    xd = distort_radtan(xy, cam.dist)
    assert np.abs(undistort_radtan(xd, cam.dist) - xy).max() < 1e-12
    # independent reference: OpenCV's iterative undistortPoints with tight criteria
    pix = xd @ cam.K[:2, :2].T + cam.K[:2, 2]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-15)
    ref = cv2.undistortPoints(pix[:, None], cam.K, cam.dist, R=np.eye(3), P=np.eye(3), criteria=crit)[:, 0]
    assert np.abs(undistort_radtan(xd, cam.dist) - ref).max() < 1e-9


def test_fisheye_theta_inverse_and_monotonic_limit():
    D = np.array([-0.08, 0.002, 0.0, 0.0])  # theta_d(theta) peaks, so the map folds
    lim = fisheye_max_theta(D)
    ths = np.linspace(0, lim, 200)
    assert np.all(np.diff(fisheye_theta_d(ths, D)) > 0)
    ths = ths[:-1]  # at the limit itself d theta_d / d theta = 0: the inverse is ill-conditioned
    beyond = np.linspace(lim, lim + 0.3, 50)[1:]
    assert np.all(np.diff(fisheye_theta_d(beyond, D)) < 0)
    back = fisheye_theta(fisheye_theta_d(ths, D), D)
    assert np.abs(back - ths).max() < 1e-10
    _, valid = fisheye_theta(np.array([fisheye_theta_d(lim, D) * 1.01]), D, return_valid=True)
    assert not valid.any()
    with pytest.raises(ValueError, match="max_theta"):
        FisheyeCamera(100, 100, np.array([[50.0, 0, 50], [0, 50, 50], [0, 0, 1]]), D, max_theta=lim + 0.1)


def test_fisheye_distort_matches_cv2_distortPoints():
    rng = np.random.default_rng(3)
    D = LENS_D[175]
    X = dirs_from_angles(rng.uniform(0, np.deg2rad(85), 300), rng.uniform(0, 2 * np.pi, 300))
    ours = fisheye_distort(X, D)
    ref = cv2.fisheye.distortPoints((X[:, :2] / X[:, 2:])[:, None], np.eye(3), D)[:, 0]
    assert np.abs(ours - ref).max() < 1e-9
    back = fisheye_undistort(ours, D)
    assert angle_between(back, X).max() < 1e-9


# ---------------------------------------------------------------------------- validity


def test_invalid_points_are_nan_and_flagged():
    rng = np.random.default_rng(0)
    cam = random_pinhole(rng)
    X = cam.cam_to_world(np.array([[0.1, 0.2, 2.0], [0.1, 0.2, -2.0], [0.0, 0.0, 0.0]]))
    uv, valid = cam.project(X, return_valid=True)
    assert valid.tolist() == [True, False, False]
    assert np.isfinite(uv[0]).all() and np.isnan(uv[1:]).all()

    fc = fisheye_cam(175)
    d = dirs_from_angles(np.deg2rad(np.array([80.0, 87.5, 88.0, 120.0, 180.0])), np.zeros(5))
    uv, valid = fc.project_cam(d, return_valid=True)
    assert valid.tolist() == [True, True, False, False, False]
    # a pixel outside the lens circle has no ray
    rays, rvalid = fc.pixel_rays_cam(np.array([[5.0, 5.0], [799.5, 799.5]]), return_valid=True)
    assert rvalid.tolist() == [False, True]
    assert np.isnan(rays[0]).all()
    np.testing.assert_allclose(rays[1], [0, 0, 1], atol=1e-15)


def test_pinhole_fold_back_region_is_invalid():
    # strong barrel distortion: r * (1 + k1 r^2) peaks at r = 1/sqrt(-3 k1)
    dist = np.array([-0.3, 0.0, 0.0, 0.0, 0.0])
    cam = PinholeCamera(640, 480, np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]]), dist)
    rmax = 1 / np.sqrt(0.9)
    assert abs(cam.max_radius - rmax) < 1e-3
    X = np.array([[0.9 * rmax, 0, 1], [1.2 * rmax, 0, 1]])
    _, valid = cam.project_cam(X, return_valid=True)
    assert valid.tolist() == [True, False]


# ---------------------------------------------------------------------------- poses, grids, scaling


def test_pose_helpers_and_grid_rays():
    rng = np.random.default_rng(5)
    cam = random_pinhole(rng)
    np.testing.assert_allclose(cam.world_to_cam(cam.center), 0, atol=1e-12)
    X = rng.normal(size=(7, 3))
    np.testing.assert_allclose(cam.cam_to_world(cam.world_to_cam(X)), X, atol=1e-12)
    origin, dirs = cam.pixel_grid_rays_world(stride=40)
    assert dirs.shape == (len(range(0, 720, 40)), len(range(0, 1280, 40)), 3)
    np.testing.assert_allclose(origin, cam.center)
    uv = cam.project(origin + 2.5 * dirs)
    v, u = np.mgrid[0:720:40, 0:1280:40]
    np.testing.assert_allclose(uv[..., 0], u, atol=1e-8)
    np.testing.assert_allclose(uv[..., 1], v, atol=1e-8)
    R2 = Rotation.random(random_state=3).as_matrix()
    moved = cam.with_pose(R2, np.ones(3))
    np.testing.assert_allclose(moved.center, -R2.T @ np.ones(3))
    np.testing.assert_array_equal(moved.K, cam.K)


def test_rays_in_reference_frame():
    rng = np.random.default_rng(6)
    ref = random_pinhole(rng)
    d = rng.normal(size=(4, 5, 3))
    got = rays_in_reference(d, ref.R)
    # independent: direction = difference of two camera-frame points
    want = ref.world_to_cam(ref.center + d) - ref.world_to_cam(ref.center)
    np.testing.assert_allclose(got, want, atol=1e-12)
    got_t = rays_in_reference(torch.tensor(d), ref.R)
    np.testing.assert_allclose(got_t.numpy(), want, atol=1e-12)


def test_scaled_intrinsics_follow_cv2_resize_pixel_centres():
    # INTER_AREA 2x downsampling preserves the intensity centroid under u' = (u + 0.5)/2 - 0.5
    h, w = 64, 96
    v, u = np.mgrid[0:h, 0:w].astype(float)
    u0, v0 = 40.3, 21.7
    img = np.exp(-((u - u0) ** 2 + (v - v0) ** 2) / (2 * 3.0**2))
    small = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    vs, us = np.mgrid[0 : h // 2, 0 : w // 2].astype(float)
    cu, cv_ = (small * us).sum() / small.sum(), (small * vs).sum() / small.sum()
    cam = PinholeCamera(w, h, np.array([[80.0, 0, w / 2 - 0.5], [0, 80.0, h / 2 - 0.5], [0, 0, 1]]))
    X = np.array(cam.pixel_rays_cam(np.array([(img * u).sum() / img.sum(), (img * v).sum() / img.sum()])))
    uv_small = cam.scaled(0.5).project_cam(X)
    assert abs(uv_small[0] - cu) < 1e-6 and abs(uv_small[1] - cv_) < 1e-6
    big = cam.resized(3 * w, 3 * h)
    uv = cam.project_cam(X)
    np.testing.assert_allclose(big.project_cam(X), 3 * (uv + 0.5) - 0.5, atol=1e-9)
    fc = fisheye_cam(175).scaled(0.25)
    assert fc.width == 400 and fc.max_theta == np.deg2rad(87.5)


# ---------------------------------------------------------------------------- numpy / torch


@pytest.mark.parametrize("kind", ["pinhole", "fisheye"])
def test_torch_matches_numpy_and_keeps_dtype(kind):
    rng = np.random.default_rng(7)
    cam = (
        random_pinhole(rng)
        if kind == "pinhole"
        else fisheye_cam(190, Rotation.random(random_state=1).as_matrix(), rng.normal(size=3))
    )
    Xc = dirs_from_angles(rng.uniform(0, 0.5, (3, 40)), rng.uniform(0, 2 * np.pi, (3, 40))) * 2
    X = cam.cam_to_world(Xc)
    uv = cam.project(X)
    uv64 = cam.project(torch.tensor(X))
    assert isinstance(uv64, torch.Tensor) and uv64.dtype == torch.float64 and uv64.shape == (3, 40, 2)
    np.testing.assert_allclose(uv64.numpy(), uv, atol=1e-10)
    uv32 = cam.project(torch.tensor(X, dtype=torch.float32))
    assert uv32.dtype == torch.float32
    np.testing.assert_allclose(uv32.numpy(), uv, atol=5e-3)
    o, d = cam.pixel_rays_world(uv)
    ot, dt = cam.pixel_rays_world(torch.tensor(uv))
    np.testing.assert_allclose(dt.numpy(), d, atol=1e-12)
    np.testing.assert_allclose(ot.numpy(), o, atol=1e-12)
    d32 = cam.pixel_rays_cam(torch.tensor(uv, dtype=torch.float32))
    assert d32.dtype == torch.float32
    np.testing.assert_allclose(d32.numpy(), cam.pixel_rays_cam(uv), atol=1e-5)


@pytest.mark.parametrize("kind", ["pinhole", "fisheye"])
def test_gradcheck_project_and_unproject(kind):
    rng = np.random.default_rng(8)
    cam = random_pinhole(rng) if kind == "pinhole" else fisheye_cam(190)
    Xc = dirs_from_angles(rng.uniform(0.1, 0.5 if kind == "pinhole" else 1.6, 4), rng.uniform(0, 6, 4)) * 2
    X = torch.tensor(cam.cam_to_world(Xc), requires_grad=True)
    assert torch.autograd.gradcheck(cam.project, (X,))
    uv = torch.tensor(cam.project_cam(Xc), requires_grad=True)
    assert torch.autograd.gradcheck(cam.pixel_rays_cam, (uv,))


def test_gradcheck_pure_functions_wrt_coefficients():
    xy = torch.tensor([[0.1, -0.2], [0.3, 0.25]], dtype=torch.float64, requires_grad=True)
    dist = torch.tensor([-0.2, 0.05, 1e-3, -2e-3, 0.01], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(distort_radtan, (xy, dist))
    assert torch.autograd.gradcheck(lambda a, b: undistort_radtan(a, b), (xy, dist))
    th = torch.tensor([0.2, 1.0, 1.6], dtype=torch.float64, requires_grad=True)
    D = torch.tensor(LENS_D[190], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(fisheye_theta_d, (th, D))
    assert torch.autograd.gradcheck(fisheye_theta, (th, D))
    xyd = torch.tensor([[0.3, -0.4], [1.2, 0.5]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(fisheye_undistort, (xyd, D))


def test_on_axis_gradients_are_finite():
    for cam in (random_pinhole(np.random.default_rng(1)), fisheye_cam(175)):
        X = torch.tensor([[0.0, 0.0, 2.0]], dtype=torch.float64, requires_grad=True)
        (g,) = torch.autograd.grad(cam.project_cam(X).sum(), X)
        assert torch.isfinite(g).all()
        uv = torch.tensor([[float(cam.K[0, 2]), float(cam.K[1, 2])]], dtype=torch.float64, requires_grad=True)
        (g,) = torch.autograd.grad(cam.pixel_rays_cam(uv).sum(), uv)
        assert torch.isfinite(g).all()


# ---------------------------------------------------------------------------- validation

K_OK = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(K=np.eye(4)), "K"),
        (dict(K=np.array([[-500.0, 0, 320], [0, 500, 240], [0, 0, 1]])), "K"),
        (dict(K=np.array([[500.0, 0, 320], [0, np.nan, 240], [0, 0, 1]])), "K"),
        (dict(R=np.diag([1.0, 1.0, 1.1])), "R"),
        (dict(R=np.diag([1.0, 1.0, -1.0])), "R"),
        (dict(R=np.eye(3)[:2]), "R"),
        (dict(t=np.zeros(4)), "t"),
        (dict(width=0), "width"),
        (dict(height=-3), "height"),
        (dict(dist=np.zeros(6)), "dist"),
    ],
)
def test_pinhole_validation_names_field(kwargs, field):
    args = dict(width=640, height=480, K=K_OK, dist=np.zeros(5), R=np.eye(3), t=np.zeros(3)) | kwargs
    with pytest.raises(ValueError, match=f"'{field}'"):
        PinholeCamera(**args)


@pytest.mark.parametrize(
    "kwargs, field", [(dict(D=np.zeros(5)), "D"), (dict(K=np.ones((3, 2))), "K"), (dict(R=2 * np.eye(3)), "R")]
)
def test_fisheye_validation_names_field(kwargs, field):
    args = dict(width=640, height=480, K=K_OK, D=np.zeros(4), R=np.eye(3), t=np.zeros(3)) | kwargs
    with pytest.raises(ValueError, match=f"'{field}'"):
        FisheyeCamera(**args)


def test_method_shape_errors():
    cam = PinholeCamera(640, 480, K_OK)
    with pytest.raises(ValueError, match=r"X.*\(\.\.\., 3\)"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="uv"):
        cam.pixel_rays_cam(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="dist"):
        distort_radtan(np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="D"):
        fisheye_distort(np.zeros((2, 3)), np.zeros(5))


def test_fov():
    w, h, f = 640, 480, 320.0
    cam = PinholeCamera(w, h, np.array([[f, 0, w / 2 - 0.5], [0, f, h / 2 - 0.5], [0, 0, 1]]))
    hf, vf = cam.fov_deg
    assert abs(hf - 2 * np.degrees(np.arctan(w / 2 / f))) < 1e-9
    assert abs(vf - 2 * np.degrees(np.arctan(h / 2 / f))) < 1e-9
    assert abs(fisheye_cam(175).fov_deg - 175.0) < 1e-9
