"""Textures: determinism, surface-fixed (view-consistent) mapping, image sampling, ArUco markers
rendered through a pinhole camera and detected by OpenCV."""

import cv2
import numpy as np
import pytest
import torch

from reach.render import (
    Boxes,
    Capsules,
    Checker,
    Ellipsoids,
    ImageTexture,
    Label,
    Quads,
    Scene,
    Spheres,
    Texture,
    Tiles,
    ValueNoise,
    Wood,
    aruco_marker_texture,
    downsample,
    poster_texture,
    render,
    supersample_pixels,
    to_uint8_bgr,
)


def uv_grid(n=64, extent=2.0):
    g = np.linspace(0, extent, n, dtype=np.float32)
    return np.stack(np.meshgrid(g, g), -1)


@pytest.mark.parametrize("make", [lambda s: ValueNoise(seed=s), lambda s: Tiles(seed=s), lambda s: Wood(seed=s)])
def test_procedural_textures_are_seeded(make):
    uv = uv_grid()
    a, b, c = make(3).sample(uv), make(3).sample(uv), make(4).sample(uv)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).mean() > 0.01
    assert a.min() >= 0 and a.max() <= 1 and a.std() > 0.02  # has contrast for feature matching


def test_value_noise_is_continuous_and_checker_exact():
    tex = ValueNoise(seed=1, cell=0.1, octaves=3)
    uv = np.random.default_rng(0).uniform(0, 3, (500, 2)).astype(np.float32)
    jump = np.abs(tex.sample(uv) - tex.sample(uv + 1e-4)).max()
    assert jump < 0.02
    ch = Checker(cell=0.1, color_a=(0, 0, 0), color_b=(1, 0.5, 0.25))
    np.testing.assert_array_equal(
        ch.sample([[0.05, 0.05], [0.15, 0.05], [0.15, 0.15], [-0.05, 0.05]]),
        [[0, 0, 0], [1, 0.5, 0.25], [0, 0, 0], [1, 0.5, 0.25]],
    )
    t = Tiles(size=(0.3, 0.2), grout=0.01, grout_color=(0.1, 0.2, 0.3))
    np.testing.assert_allclose(t.sample([[0.3, 0.1], [0.15, 0.2], [0.15, 0.399]]), [[0.1, 0.2, 0.3]] * 3, atol=1e-7)


def test_image_texture_orientation_and_filters():
    img = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 1, 1]]], np.float32)  # row 0 = top
    near = ImageTexture(img, (1.0, 2.0), filter="nearest")
    np.testing.assert_array_equal(near.sample([[0.25, 1.5], [0.75, 1.5], [0.25, 0.5], [0.75, 0.5]]), img.reshape(4, 3))
    bil = ImageTexture(img, (1.0, 2.0), filter="bilinear")
    np.testing.assert_allclose(
        bil.sample([[0.25, 1.5], [0.5, 1.0], [0.5, 1.5]]),
        [img[0, 0], img.mean((0, 1)), (img[0, 0] + img[0, 1]) / 2],
        atol=1e-6,
    )
    rep = ImageTexture(img, (1.0, 2.0), filter="nearest", wrap="repeat")
    np.testing.assert_array_equal(rep.sample([[1.25, 3.5]]), [img[0, 0]])
    with pytest.raises(ValueError, match="filter"):
        ImageTexture(img, (1, 1), filter="cubic")


def test_textures_are_fixed_to_the_surface():
    # the same surface point seen from two different origins gets the same albedo
    rng = np.random.default_rng(0)
    tex = ValueNoise(seed=5, cell=0.05)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.linalg.det(R)
    prims = [
        Quads([[0, 0, 0.0]], [[0.5, 0, 0]], [[0, 0.5, 0]], texture=tex),
        Boxes([[0, 0, 0.0]], [[0.3, 0.2, 0.4]], R[None], texture=tex),
        Spheres([[0, 0, 0.0]], 0.4, texture=tex),
        Ellipsoids([[0, 0, 0.0]], [[0.4, 0.3, 0.2]], R[None], texture=tex),
        Capsules([[-0.3, 0, 0.0]], [[0.3, 0.1, 0.1]], 0.2, 0.1, texture=tex),
    ]
    for prim in prims:
        scene = Scene([prim], ambient=1.0)
        # surface points: hits of rays from a first origin
        o1 = np.array([1.5, -1.0, 2.0], np.float32)
        aim = rng.uniform(-0.25, 0.25, (400, 3)) * [1, 1, 0.2 if isinstance(prim, Quads) else 1]
        d1 = (aim - o1) / np.linalg.norm(aim - o1, axis=1, keepdims=True)
        r1 = render(scene, o1, d1.astype(np.float32))
        hit = np.isfinite(r1.t)
        p = o1 + r1.t[hit, None] * d1[hit]
        # second origin, also on the visible side (front side of every hit point)
        o2 = np.array([2.0, 0.5, 1.2], np.float32)
        d2 = (p - o2) / np.linalg.norm(p - o2, axis=1, keepdims=True)
        r2 = render(scene, o2, d2.astype(np.float32))
        same_point = np.linalg.norm(o2 + r2.t[:, None] * d2 - p, axis=1) < 1e-4
        assert same_point.sum() > 100, type(prim).__name__
        assert np.std(r1.color[hit][same_point]) > 0.02
        np.testing.assert_allclose(
            r2.color[same_point], r1.color[hit][same_point], atol=2e-3, err_msg=type(prim).__name__
        )


class UVColour(Texture):
    """Test texture returning (u, v, 0): exposes the surface coordinates in the colour."""

    def __call__(self, uv):
        return torch.cat([uv, torch.zeros_like(uv[:, :1])], 1)


def test_box_and_quad_uv_follow_the_documented_convention():
    rng = np.random.default_rng(1)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.linalg.det(R)
    c, half = np.array([0.2, 0.1, 0.3]), np.array([0.3, 0.2, 0.4])
    box = Boxes(c[None], half[None], R[None], color=(1, 1, 1), texture=UVColour())
    for k in range(3):
        for sgn in (1, -1):
            n = sgn * R[:, k]
            o = (c + 2.0 * n).astype(np.float32)
            aim = c + (rng.uniform(-0.9, 0.9, (200, 3)) * half) @ R.T
            aim = aim - ((aim - c) @ n)[:, None] * n + half[k] * n  # points on that face
            d = ((aim - o) / np.linalg.norm(aim - o, axis=1, keepdims=True)).astype(np.float32)
            res = render(Scene([box], ambient=1.0), o, d)
            loc = (aim - c) @ R  # box-local coordinates
            i, j = ((k + 1) % 3, (k + 2) % 3) if sgn > 0 else ((k + 2) % 3, (k + 1) % 3)
            assert np.allclose(np.cross(np.eye(3)[i], np.eye(3)[j]), sgn * np.eye(3)[k])
            np.testing.assert_allclose(res.color[:, 0], loc[:, i] + half[i], atol=1e-5)
            np.testing.assert_allclose(res.color[:, 1], loc[:, j] + half[j], atol=1e-5)
            np.testing.assert_allclose(res.normal, np.broadcast_to(n, (200, 3)), atol=1e-5)
    u, v = np.array([0.4, 0.0, 0.0]), np.array([0.0, 0.0, 0.25])
    quad = Quads(c[None], u[None], v[None], texture=UVColour(), color=(1, 1, 1))
    st = rng.uniform(-1, 1, (200, 2))
    aim = c + st[:, :1] * u + st[:, 1:] * v
    for side in (-1, 1):  # two-sided, same uv from both sides
        o = (c + side * np.array([0, 1.5, 0])).astype(np.float32)
        d = ((aim - o) / np.linalg.norm(aim - o, axis=1, keepdims=True)).astype(np.float32)
        res = render(Scene([quad], ambient=1.0), o, d)
        np.testing.assert_allclose(res.color[:, :2], (st + 1) * [0.4, 0.25], atol=1e-5)
        np.testing.assert_allclose(res.normal, np.broadcast_to([0, side, 0], (200, 3)), atol=1e-6)


def test_poster_texture_is_deterministic():
    a = poster_texture(np.random.default_rng(7), (0.5, 0.7), pixels=64)
    b = poster_texture(np.random.default_rng(7), (0.5, 0.7), pixels=64)
    c = poster_texture(np.random.default_rng(8), (0.5, 0.7), pixels=64)
    np.testing.assert_array_equal(a.image, b.image)
    assert np.abs(a.image - c.image).mean() > 0.01
    assert len(np.unique(a.image.reshape(-1, 3).round(2), axis=0)) > 5


def _camera(eye, target):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ eye


@pytest.mark.parametrize("marker_id,eye", [(7, [0.9, -0.4, 1.6]), (23, [-0.5, -0.9, 0.9])])
def test_aruco_marker_is_detected_with_its_id_and_corners(marker_id, eye):
    size = 0.12
    tex = aruco_marker_texture("DICT_4X4_50", marker_id, 120, marker_size=size)
    half = tex.size[0] / 2
    c = np.array([0.0, 1.0, 1.2])
    u, v = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])  # u x v = -y: faces the camera
    wall = Quads([[0, 1.01, 1.2]], [[2.0, 0, 0]], [[0, 0, 1.5]], color=(0.5, 0.45, 0.4))
    marker = Quads(c[None], half * u[None], half * v[None], label=Label.MARKER, color=(1, 1, 1), texture=tex)
    scene = Scene([wall, marker], ambient=0.9)
    R, t = _camera(eye, c)
    w, h, f = 640, 480, 600.0
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    pix = supersample_pixels(h, w, 2)
    d = np.stack([(pix[..., 0] - K[0, 2]) / f, (pix[..., 1] - K[1, 2]) / f, np.ones(pix.shape[:2])], -1)
    d = (d / np.linalg.norm(d, axis=-1, keepdims=True)) @ R
    res = downsample(render(scene, -R.T @ t, d.astype(np.float32)), 2)
    gray = cv2.cvtColor(to_uint8_bgr(res.color), cv2.COLOR_BGR2GRAY)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters()).detectMarkers(gray)
    assert ids is not None and ids.ravel().tolist() == [marker_id]
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, params).detectMarkers(gray)
    s = size / 2
    world = [c - s * u + s * v, c + s * u + s * v, c + s * u - s * v, c - s * u - s * v]  # TL, TR, BR, BL
    proj = np.array([(K @ (R @ p + t))[:2] / (K @ (R @ p + t))[2] for p in world])
    # sub-pixel corners land within a pixel (the detector's refinement is biased inwards by ~0.5 px
    # on anti-aliased convex corners; exact texel placement is tested below)
    assert np.abs(corners[0][0] - proj).max() < 1.0


def test_quad_texel_lookup_matches_float64_ray_plane_reference():
    tex = aruco_marker_texture("DICT_4X4_50", 11, 60, marker_size=0.2)
    c, hu, hv = np.array([0.1, 1.0, 1.0]), np.array([0.0, 0.0, 0.1]), np.array([-0.1, 0.0, 0.0])
    hu, hv = hu * tex.size[0] / 0.2, hv * tex.size[1] / 0.2  # half extents = size / 2 (u up, v -x)
    n = np.cross(hu, hv)
    assert n[1] < 0  # the front side faces -y, where the camera is
    scene = Scene([Quads(c[None], hu[None], hv[None], color=(1, 1, 1), texture=tex)], ambient=1.0)
    o = np.array([0.3, -0.5, 1.15])
    rng = np.random.default_rng(0)
    aim = c + rng.uniform(-1, 1, (4000, 1)) * hu + rng.uniform(-1, 1, (4000, 1)) * hv
    d = ((aim - o) / np.linalg.norm(aim - o, axis=1, keepdims=True)).astype(np.float32)
    res = render(scene, o, d)
    d64 = d.astype(np.float64)
    tt = ((c - o) @ n) / (d64 @ n)
    rel = o + tt[:, None] * d64 - c
    s_u = (rel @ hu) / (hu @ hu)
    s_v = (rel @ hv) / (hv @ hv)
    px, py = (s_u + 1) / 2 * tex.image.shape[1], (1 - (s_v + 1) / 2) * tex.image.shape[0]
    away = (np.abs(px - np.round(px)) > 1e-3) & (np.abs(py - np.round(py)) > 1e-3)
    expect = tex.image[np.floor(py).astype(int).clip(0, 89), np.floor(px).astype(int).clip(0, 89)]
    np.testing.assert_allclose(res.t, tt, rtol=1e-6)
    np.testing.assert_array_equal(res.color[away], expect[away])


def test_aruco_texture_validation():
    with pytest.raises(ValueError, match="dictionary"):
        aruco_marker_texture("DICT_NOPE", 0, 60)
    with pytest.raises(ValueError, match="marker_id"):
        aruco_marker_texture("DICT_4X4_50", 50, 60)
    tex = aruco_marker_texture("DICT_4X4_50", 3, 60, marker_size=0.2, quiet_zone=0.25)
    assert tex.image.shape == (90, 90, 3) and tex.size == (0.3, 0.3)
    assert np.all(tex.image[:15] == 1.0) and tex.image[15:75, 15:75].min() == 0.0
    # the same marker image as OpenCV's generator inside the quiet zone
    ref = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), 3, 60)
    np.testing.assert_array_equal(tex.image[15:75, 15:75, 0], ref / 255.0)
    with torch.no_grad():
        assert tex(torch.tensor([[0.15, 0.15]])).shape == (1, 3)
