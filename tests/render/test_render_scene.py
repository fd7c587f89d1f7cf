"""Scene-level behaviour: depth test and labels, projection consistency with pinhole and
fisheye cameras, shading, shadows, static+dynamic compositing, supersampling."""

import numpy as np
import pytest

from reach.render import (
    Boxes,
    Capsules,
    DirectionalLight,
    Ellipsoids,
    Label,
    PointLight,
    Quads,
    Scene,
    Spheres,
    ValueNoise,
    downsample,
    render,
    render_dynamic,
    render_dynamic_hits,
    render_static,
    supersample_pixels,
    z_depth,
)


def camera(eye, target):
    """cam_from_world (R, t) of a camera at eye looking at target, OpenCV axes, world z up."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ eye


def pinhole_rays(K, R, t, w, h, pix=None):
    """World rays through pixel centres (or the given (..., 2) pixel coordinates)."""
    if pix is None:
        u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        pix = np.stack([u, v], -1)
    x = (pix[..., 0] - K[0, 2]) / K[0, 0]
    y = (pix[..., 1] - K[1, 2]) / K[1, 1]
    d = np.stack([x, y, np.ones_like(x)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return (-R.T @ t), (d @ R).astype(np.float32)


def equidistant_rays(f, cx, cy, R, t, w, h):
    """Fisheye (theta = r / f) world rays; NaN outside 90 degrees off axis."""
    u, v = np.meshgrid(np.arange(w) - cx, np.arange(h) - cy)
    r = np.hypot(u, v)
    th = r / f
    phi = np.arctan2(v, u)
    d = np.stack([np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)], -1)
    d[th > np.pi / 2] = np.nan
    return (-R.T @ t), (d @ R).astype(np.float32)


K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])


def ray_sphere_t(o, d, c, r):
    """float64 reference nearest positive ray-sphere distance (inf for misses)."""
    oc = o - c
    b = d @ oc
    h = b * b - (oc @ oc - r * r)
    t = -b - np.sqrt(np.where(h >= 0, h, np.nan))
    return np.where((h >= 0) & (t > 0), t, np.inf)


def test_depth_test_nearer_primitive_wins_and_labels_match():
    R, t = camera([0, -3.0, 1.0], [0, 0, 1.0])
    o, d = pinhole_rays(K, R, t, 320, 240)
    c1, c2, r1, r2 = np.array([-0.1, 0, 1.0]), np.array([0.3, 0.3, 1.1]), 0.4, 0.6
    scene = Scene(
        [
            Spheres(np.stack([c1, c2]), [r1, r2], label=[Label.LEFT_HAND, Label.RIGHT_HAND]),
            Quads([[0, 2.0, 1.0]], [[3.0, 0, 0]], [[0, 0, 3.0]], label=Label.ROOM),
        ]
    )
    res = render(scene, o, d)
    d64 = d.astype(np.float64)
    t1, t2 = ray_sphere_t(o, d64, c1, r1), ray_sphere_t(o, d64, c2, r2)
    tw = np.where(np.abs(d64[..., 1]) > 1e-9, (2.0 - o[1]) / d64[..., 1], np.inf)
    stack = np.stack([t1, t2, tw])
    expect_label = np.array([Label.LEFT_HAND, Label.RIGHT_HAND, Label.ROOM])[stack.argmin(0)]
    expect_inst = stack.argmin(0)
    srt = np.sort(stack, 0)
    clear = srt[1] - srt[0] > 1e-3  # leave out exact ties at intersection curves
    assert clear.mean() > 0.98
    np.testing.assert_array_equal(res.label[clear], expect_label[clear])
    np.testing.assert_array_equal(res.instance[clear], expect_inst[clear])
    err = np.abs(res.t[clear] - srt[0][clear])
    assert err.max() < 1e-4 and np.median(err) < 1e-6  # float32; worst at grazing silhouettes
    both = np.isfinite(t1) & np.isfinite(t2)
    assert np.any(both & (t2 < t1)) and np.any(both & (t1 < t2))  # both occlusion orders occur


@pytest.mark.parametrize("point", [[0.3, 0.2, 1.5], [-0.8, 0.4, 0.5], [0.05, -1.0, 1.2]])
def test_projection_consistency_pinhole(point):
    R, t = camera([0.2, -3.0, 1.4], [0, 0, 1.0])
    o, d = pinhole_rays(K, R, t, 320, 240)
    p = np.asarray(point, float)
    res = render(Scene([Spheres(p[None], 0.05, label=Label.MARKER)]), o, d)
    x = K @ (R @ p + t)
    uv = x[:2] / x[2]
    ys, xs = np.nonzero(res.label == Label.MARKER)
    assert len(xs) > 20
    assert np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]) < 0.5


def test_projection_consistency_equidistant_fisheye():
    R, t = camera([0, 0, 1.0], [0, 2.0, 1.0])
    f, w, h = 90.0, 301, 301
    o, d = equidistant_rays(f, 150.0, 150.0, R, t, w, h)
    for p in ([0.0, 1.5, 1.0], [1.2, 0.8, 1.3], [-1.5, 0.3, 0.6]):
        p = np.asarray(p, float)
        res = render(Scene([Spheres(p[None], 0.04, label=Label.MARKER)]), o, d)
        xc = R @ p + t
        th = np.arccos(xc[2] / np.linalg.norm(xc))
        phi = np.arctan2(xc[1], xc[0])
        uv = (150 + f * th * np.cos(phi), 150 + f * th * np.sin(phi))
        ys, xs = np.nonzero(res.label == Label.MARKER)
        assert len(xs) > 10
        assert np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]) < 0.5
    assert np.all(res.instance[np.isnan(d[..., 0])] == -1)
    assert np.all(res.color[np.isnan(d[..., 0])] == 0)


def test_z_depth_of_a_frontal_wall_is_constant():
    R, t = camera([0, -2.0, 1.0], [0, 0, 1.0])
    o, d = pinhole_rays(K, R, t, 320, 240)
    res = render(Scene([Quads([[0, 1.5, 1.0]], [[5.0, 0, 0]], [[0, 0, 5.0]])]), o, d)
    z = z_depth(res.t, d, R[2])
    np.testing.assert_allclose(z, 3.5, atol=1e-5)
    assert np.all(res.t >= z - 1e-6)


def _blocked(p, direction, dist, c, r):
    """Does the segment p + s * direction, 0 < s < dist, pass through sphere (c, r)?"""
    t = ray_sphere_t(p, direction / np.linalg.norm(direction), c, r)
    return bool(t < dist)


def test_lambert_shading_and_shadows_exact():
    albedo = np.array([0.8, 0.6, 0.4])
    floor = Quads([[0, 0, 0.0]], [[2.0, 0, 0]], [[0, 2.0, 0]], color=albedo)
    c, r = np.array([0, 0, 0.5]), 0.2
    ball = Spheres(c[None], r, color=(1, 1, 1))
    sun_dir = np.array([0.0, 0.6, -0.8])
    sun = DirectionalLight(tuple(sun_dir), color=(1.0, 0.9, 0.8), intensity=1.5)
    lamp_pos = np.array([0.0, 0.0, 2.0])
    lamp = PointLight(tuple(lamp_pos), intensity=2.0)
    ambient = 0.1
    o = np.array([1.2, -0.8, 0.9], np.float32)
    # in the lamp's shadow only; in the sun's shadow only; lit by both
    pts = np.array([[0.15, -0.15, 0.0], [0.0, 0.375, 0.0], [0.7, 0.7, 0.0]])
    d = (pts - o) / np.linalg.norm(pts - o, axis=1, keepdims=True)
    n = np.array([0, 0, 1.0])
    sun_irr = 1.5 * np.array([1.0, 0.9, 0.8]) * (n @ -sun_dir)
    vis = [
        (not _blocked(p, lamp_pos - p, np.linalg.norm(lamp_pos - p), c, r), not _blocked(p, -sun_dir, 1e9, c, r))
        for p in pts
    ]
    assert vis == [(False, True), (True, False), (True, True)]
    for shadows in (False, True):
        res = render(
            Scene([floor, ball], lights=[sun, lamp], ambient=ambient), o, d.astype(np.float32), shadows=shadows
        )
        for i, p in enumerate(pts):
            to_l = lamp_pos - p
            lamp_irr = 2.0 * (n @ to_l / np.linalg.norm(to_l)) / (to_l @ to_l)
            lamp_vis, sun_vis = vis[i] if shadows else (True, True)
            expect = albedo * (ambient + sun_vis * sun_irr + lamp_vis * lamp_irr)
            assert res.instance[i] == 0
            np.testing.assert_allclose(res.color[i], expect, rtol=1e-5, atol=1e-6)


def _room_and_person(rng):
    room = [
        Quads(
            np.array([[0, 0, 0.0], [0, 2.0, 1.3], [2.0, 0, 1.3]]),
            np.array([[2.0, 0, 0], [2.0, 0, 0], [0, 2.0, 0]]),
            np.array([[0, 2.0, 0], [0, 0, 1.3], [0, 0, 1.3]]),
            texture=ValueNoise(seed=1, cell=0.2),
            group="room",
        ),
        Boxes(
            np.array([[0.8, 1.2, 0.4], [-1.0, 1.0, 0.9]]),
            np.array([[0.4, 0.3, 0.4], [0.3, 0.5, 0.9]]),
            label=Label.FURNITURE,
            group="furniture",
        ),
    ]
    lights = [PointLight((0.0, 0.0, 2.5), intensity=3.0)]
    static = Scene(room, lights=lights, ambient=0.2)
    n_static = sum(p.n for p in room)
    a = rng.uniform([-0.4, 0.0, 0.3], [0.6, 1.0, 1.6], (30, 3))
    person = [
        Ellipsoids([[0.1, 0.5, 1.1]], [[0.18, 0.12, 0.3]], label=Label.BODY, group="body"),
        Capsules(
            a,
            a + rng.normal(0, 0.06, (30, 3)),
            0.015,
            0.01,
            label=Label.RIGHT_HAND,
            group="hand",
            color=(0.9, 0.7, 0.6),
        ),
        Spheres([[0.7, 1.0, 0.85]], 0.08, label=Label.HELD_OBJECT, group="cup"),
    ]
    return static, Scene(person, id_offset=n_static), Scene(room + person, lights=lights, ambient=0.2)


def test_static_plus_dynamic_equals_full_render_of_union():
    rng = np.random.default_rng(4)
    static, dynamic, union = _room_and_person(rng)
    R, t = camera([1.5, -1.8, 2.2], [0, 0.8, 0.9])
    o, d = pinhole_rays(K, R, t, 320, 240)
    full = render(union, o, d)
    layer = render_static(static, o, d)
    assert np.array_equal(layer.result.label, render(static, o, d).label)
    dyn = render_dynamic(layer, dynamic)
    hits = render_dynamic_hits(layer, dynamic)
    replaced = np.flatnonzero(dyn.instance != layer.result.instance)
    np.testing.assert_array_equal(np.sort(hits.pixels), replaced)
    for field in ("color", "t", "label", "instance", "normal"):
        full_grid = getattr(dyn, field)
        flat = full_grid.reshape(-1, *full_grid.shape[2:])
        np.testing.assert_array_equal(getattr(hits, field), flat[hits.pixels])
    roi = (100, 60, 230, 200)
    dyn_roi = render_dynamic(layer, dynamic, roi)
    is_dyn = full.instance >= dynamic.id_offset
    assert is_dyn.sum() > 1000 and (~is_dyn).sum() > 1000
    for field in ("label", "instance"):
        np.testing.assert_array_equal(getattr(dyn, field), getattr(full, field))
    for field in ("color", "t", "normal"):
        np.testing.assert_allclose(getattr(dyn, field), getattr(full, field), rtol=0, atol=1e-6)
    inside = np.zeros(full.label.shape, bool)
    inside[roi[1] : roi[3], roi[0] : roi[2]] = True
    assert np.any(is_dyn & ~inside)  # the ROI really cuts the person
    for field in ("label", "instance", "color", "t"):
        a, f, s = getattr(dyn_roi, field), getattr(full, field), getattr(layer.result, field)
        np.testing.assert_allclose(a[inside], f[inside], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(a[~inside], s[~inside])
    # re-lighting with the same lights reproduces the cached shading
    same = render_dynamic(
        layer, Scene(dynamic.primitives, static.lights, static.ambient, id_offset=dynamic.id_offset), relight=True
    )
    np.testing.assert_allclose(same.color, dyn.color, atol=1e-5)
    brighter = render_dynamic(
        layer, Scene(dynamic.primitives, static.lights, 0.6, id_offset=dynamic.id_offset), relight=True
    )
    hit = np.isfinite(full.t)
    assert np.all(brighter.color[hit].sum(-1) > dyn.color[hit].sum(-1))


def test_supersampled_render_downsamples_to_pixel_centre_geometry():
    rng = np.random.default_rng(5)
    _, _, union = _room_and_person(rng)
    R, t = camera([1.5, -1.8, 2.2], [0, 0.8, 0.9])
    w, h = 160, 120
    Ks = K.copy()
    Ks[:2] /= 2  # 160 x 120 camera
    Ks[0, 2], Ks[1, 2] = (w - 1) / 2, (h - 1) / 2
    o, d1 = pinhole_rays(Ks, R, t, w, h)
    _, d3 = pinhole_rays(Ks, R, t, w, h, supersample_pixels(h, w, 3))
    one, three = render(union, o, d1), downsample(render(union, o, d3), 3)
    np.testing.assert_array_equal(three.label, one.label)
    np.testing.assert_array_equal(three.instance, one.instance)
    np.testing.assert_allclose(three.t, one.t, atol=1e-5)
    # colour is the mean of 9 samples: equal on flat-shaded interiors, different at edges
    diff = np.abs(three.color - one.color).max(-1)
    assert 0.001 < np.mean(diff > 1e-3) < 0.5


def test_invalid_dynamic_inputs():
    static, dynamic, _ = _room_and_person(np.random.default_rng(0))
    R, t = camera([1.5, -1.8, 2.2], [0, 0.8, 0.9])
    o, d = pinhole_rays(K, R, t, 64, 48)
    layer = render_static(static, o, d)
    with pytest.raises(ValueError, match="roi"):
        render_dynamic(layer, dynamic, roi=(1, 2, 3))
    with pytest.raises(ValueError, match="relight"):
        render_dynamic(render_static(static, o, d, shadows=True), dynamic, relight=True)


def test_instance_ids_groups_and_explicit_ids():
    a = Spheres(np.zeros((2, 3)), 0.1, group="hand")
    b = Capsules(np.zeros((3, 3)), np.ones((3, 3)), 0.1, group="arm", instance=[70, 71, 72])
    c = Boxes(np.zeros((1, 3)), np.ones((1, 3)), group="table")
    scene = Scene([a, b, c], id_offset=10)
    ids = scene.instance_ids()
    assert [i.tolist() for i in ids] == [[10, 11], [70, 71, 72], [15]]
    assert scene.group_of(11) == "hand" and scene.group_of(71) == "arm" and scene.group_of(15) == "table"
    with pytest.raises(KeyError):
        scene.group_of(12)
    # rendered ids are those ids, whatever the internal order of primitive kinds
    o = np.array([[0, 0, 5.0], [3.0, 0, 0]], np.float32)
    res = render(
        Scene([Boxes([[0, 0, 0.0]], [[0.5, 0.5, 0.5]]), Spheres([[0, 0, 1.0]], 0.3, instance=[99])], id_offset=3),
        o,
        np.array([[0, 0, -1.0], [-1.0, 0, 0]], np.float32),
    )
    assert res.instance.tolist() == [99, 3]
    np.testing.assert_allclose(res.t, [3.7, 2.5], atol=1e-6)


def test_invalid_rays_inside_a_partly_valid_tile_stay_black_misses():
    """Rays outside a fisheye's image circle share tiles with valid ones; they must not be shaded."""
    from reach.render.raycast import render
    from reach.render.scene import Quads, Scene

    scene = Scene([Quads([[0.0, 0.0, 2.0]], [[5.0, 0.0, 0.0]], [[0.0, 5.0, 0.0]])], ambient=0.5)
    dirs = np.zeros((16, 16, 3), np.float32)
    dirs[..., 2] = 1.0
    dirs[:8] = np.nan  # half of the one tile is invalid
    res = render(scene, np.zeros(3), dirs)
    assert np.all(res.color[:8] == 0) and np.all(np.isinf(res.t[:8])) and np.all(res.instance[:8] == -1)
    assert np.all(res.color[8:] > 0) and np.all(np.isfinite(res.t[8:]))
