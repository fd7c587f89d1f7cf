"""Ray-primitive intersection of every primitive type against independent references:
trimesh meshes of the same shape intersected by trimesh's own ray-triangle code, float64
analytic formulas, and known hits."""

import numpy as np
import pytest
import trimesh
from trimesh.ray.ray_triangle import ray_triangle_id

from reach.render import (
    Boxes,
    Capsules,
    Ellipsoids,
    Label,
    Quads,
    Scene,
    Spheres,
    Triangles,
    mesh_triangles,
    raycast,
    render,
)


class _BoxTree:
    """Stand-in for trimesh's rtree broad phase (rtree is not installed): AABB overlap in numpy."""

    def __init__(self, triangles):
        self.lo = triangles.min(1)
        self.hi = triangles.max(1)
        self.bounds = np.concatenate([self.lo.min(0), self.hi.max(0)])

    def intersection(self, b):
        ok = np.all(self.lo <= b[3:], 1) & np.all(self.hi >= b[:3], 1)
        return np.nonzero(ok)[0]


def mesh_depth(mesh, origin, dirs):
    """First-hit distance (inf for misses) and face normal per ray by trimesh's ray-triangle code."""
    o = np.broadcast_to(origin, dirs.shape).astype(np.float64)
    tri = mesh.triangles
    face, ray, loc = ray_triangle_id(
        tri, o, dirs.astype(np.float64), triangles_normal=mesh.face_normals, tree=_BoxTree(tri), multiple_hits=False
    )
    t = np.full(len(dirs), np.inf)
    t[ray] = np.linalg.norm(loc - o[ray], axis=1)
    normal = np.zeros(dirs.shape)
    normal[ray] = mesh.face_normals[face]
    normal *= -np.sign(np.einsum("ni,ni->n", normal, dirs))[:, None]  # facing the ray
    return t, normal


def look_rays(eye, target, w=32, h=24, f=40.0):
    """Pinhole rays (h*w, 3) of a camera at eye looking at target (OpenCV axes, z forward)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    up = np.array([0, 0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0, 0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    u, v = np.meshgrid(np.arange(w) - (w - 1) / 2, np.arange(h) - (h - 1) / 2)
    d = np.stack([u / f, v / f, np.ones_like(u)], -1).reshape(-1, 3) @ np.stack([x, y, z])
    return eye, (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def compare(scene, mesh, eye, target, depth_tol, max_mask_mismatch):
    o, d = look_rays(eye, target)
    res = render(scene, o, d)
    ref, ref_n = mesh_depth(mesh, o, d.astype(np.float64))
    hit, ref_hit = np.isfinite(res.t), np.isfinite(ref)
    assert hit.sum() > 40, "the view must actually see the object"
    assert (hit != ref_hit).mean() <= max_mask_mismatch
    both = hit & ref_hit
    # silhouette rays graze the surface, where the mesh chord and the true surface diverge
    cos = np.abs(np.einsum("ni,ni->n", res.normal, d))
    sel = both & (cos > 0.3)
    err = np.abs(res.t[sel] - ref[sel])
    assert sel.sum() > 25 and err.max() < depth_tol, err.max()
    ang = np.arccos(np.clip(np.einsum("ni,ni->n", res.normal[sel], ref_n[sel]), -1, 1))
    assert np.median(ang) < 0.06 and ang.max() < 0.15, (np.median(ang), ang.max())  # facet vs true normal


def test_box_matches_trimesh_box_exactly():
    rng = np.random.default_rng(1)
    R = random_rotation(rng)
    c, half = np.array([0.3, -0.2, 1.0]), np.array([0.4, 0.25, 0.6])
    scene = Scene([Boxes(c[None], half[None], R[None], label=Label.FURNITURE)])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    mesh = trimesh.creation.box(extents=2 * half, transform=T)
    for eye in ([3.0, 2.0, 2.5], [-2.0, 3.0, -1.0], [0.3, -0.2, 5.0]):
        compare(scene, mesh, eye, c, depth_tol=1e-4, max_mask_mismatch=0.002)


def test_sphere_and_ellipsoid_match_icospheres():
    rng = np.random.default_rng(2)
    c = np.array([0.5, 0.2, 1.2])
    sph = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    sph.apply_translation(c)
    compare(Scene([Spheres(c[None], 0.5)]), sph, [2.5, -1.5, 2.0], c, depth_tol=2e-3, max_mask_mismatch=0.02)

    R, radii = random_rotation(rng), np.array([0.5, 0.3, 0.15])
    ell = trimesh.creation.icosphere(subdivisions=4)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R * radii[None, :], c
    ell.apply_transform(T)
    scene = Scene([Ellipsoids(c[None], radii[None], R[None])])
    for eye in ([2.5, -1.5, 2.0], [-1.0, 2.0, -0.5]):
        compare(scene, ell, eye, c, depth_tol=2e-3, max_mask_mismatch=0.02)


def _capsule_mesh(a, b, r):
    axis = b - a
    length = np.linalg.norm(axis)
    mesh = trimesh.creation.capsule(height=length, radius=r, count=[40, 40])
    T = trimesh.geometry.align_vectors([0, 0, 1.0], axis / length)
    T[:3, 3] = (a + b) / 2
    mesh.apply_transform(T)
    return mesh


def test_capsule_matches_trimesh_capsule():
    a, b, r = np.array([0.0, 0.0, 0.5]), np.array([0.6, 0.4, 1.4]), 0.2
    scene = Scene([Capsules(a[None], b[None], r)])
    mesh = _capsule_mesh(a, b, r)
    mid = (a + b) / 2
    # side view, oblique view, and a view down the axis (rays almost parallel to the segment)
    for eye in ([2.5, -1.5, 1.0], [-1.0, 2.0, 2.5], list(b + 1.2 * (b - a))):
        compare(scene, mesh, eye, mid, depth_tol=2e-3, max_mask_mismatch=0.02)


def test_tapered_capsule_matches_convex_hull_of_end_spheres():
    a, b, ra, rb = np.array([0.0, 0.0, 0.4]), np.array([0.2, 0.5, 1.2]), 0.25, 0.08
    s1 = trimesh.creation.icosphere(subdivisions=4, radius=ra).vertices + a
    s2 = trimesh.creation.icosphere(subdivisions=4, radius=rb).vertices + b
    hull = trimesh.convex.convex_hull(np.vstack([s1, s2]))
    scene = Scene([Capsules(a[None], b[None], ra, rb)])
    mid = (a + b) / 2
    # includes views along the axis from both ends: rays steeper than the cone's half angle
    for eye in ([2.0, -1.5, 0.8], [-1.5, 1.0, 2.0], list(b + 0.6 * (b - a)), list(a - 1.5 * (b - a))):
        compare(scene, hull, eye, mid, depth_tol=2e-3, max_mask_mismatch=0.02)


def test_quad_matches_two_triangles_and_is_two_sided():
    c = np.array([0.2, 0.1, 1.0])
    u, v = np.array([0.5, 0.0, 0.2]), np.array([0.0, 0.3, 0.0])
    corners = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    mesh = trimesh.Trimesh(corners, [[0, 1, 2], [0, 2, 3]], process=False)
    scene = Scene([Quads(c[None], u[None], v[None])])
    n = np.cross(u, v)
    for side in (1, -1):
        compare(scene, mesh, c + side * 2.0 * n / np.linalg.norm(n) + [0.3, 0.2, 0.0], c, 1e-4, 0.002)


def _random_mesh(rng):
    """A closed, non-convex mesh: an icosphere pushed in and out along random directions."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.4)
    v = mesh.vertices
    bumps = rng.normal(size=(4, 3))
    bumps /= np.linalg.norm(bumps, axis=1, keepdims=True)
    scale = 1 + 0.25 * np.tanh(4 * (v / 0.4) @ bumps.T).sum(1) / 4
    return trimesh.Trimesh(v * scale[:, None] + [0.2, -0.1, 1.1], mesh.faces, process=False)


def test_triangles_match_trimesh_on_a_closed_mesh():
    """Depth, mask and flat normals of every face against trimesh's ray-triangle code; smooth
    normals interpolate the vertex normals (within the facets' angle of the flat ones)."""
    mesh = _random_mesh(np.random.default_rng(3))
    flat = Triangles(*(mesh.triangles[:, k] for k in range(3)))
    smooth = mesh_triangles(mesh.vertices, mesh.faces)
    centre = mesh.vertices.mean(0)
    for eye in ([2.5, -1.5, 2.0], [-1.0, 2.0, -0.5], [0.2, -0.1, 4.0]):
        compare(Scene([flat]), mesh, eye, centre, depth_tol=1e-4, max_mask_mismatch=0.002)
        o, d = look_rays(eye, centre)
        a, b = render(Scene([flat]), o, d), render(Scene([smooth]), o, d)
        np.testing.assert_array_equal(a.t, b.t)
        hit = np.isfinite(a.t)
        cos = np.einsum("ni,ni->n", a.normal[hit], b.normal[hit])
        assert np.median(cos) > np.cos(0.1) and np.all(np.einsum("ni,ni->n", b.normal[hit], d[hit]) <= 0)


def test_smooth_normals_are_the_vertex_normals_at_the_vertices():
    """Each corner's normal is the area-weighted mean of the faces around its vertex (a naive
    loop), and on a sphere that is the radial direction to within the facets' size."""
    mesh = _random_mesh(np.random.default_rng(5))
    tri = mesh_triangles(mesh.vertices, mesh.faces)
    for v in (0, 17, 100, len(mesh.vertices) - 1):
        n = np.zeros(3)
        for face in mesh.faces:
            if v in face:
                a, b, c = mesh.vertices[face]
                n += np.cross(b - a, c - a)  # 2 x area x unit normal
        f, k = np.argwhere(mesh.faces == v)[0]
        np.testing.assert_allclose(tri.normals[f, k], n / np.linalg.norm(n), atol=1e-9)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    cos = np.einsum("fki,fki->fk", mesh_triangles(sphere.vertices, sphere.faces).normals, sphere.vertices[sphere.faces])
    assert cos.min() > np.cos(np.radians(2.0))


def test_two_level_culling_keeps_exactly_the_per_primitive_pairs(monkeypatch):
    """A mesh batch culled as one sphere first renders bit for bit as culling every face alone."""
    mesh = _random_mesh(np.random.default_rng(4))
    scene = Scene(
        [
            mesh_triangles(mesh.vertices, mesh.faces, color=(0.8, 0.6, 0.5)),
            Capsules(np.array([[0.0, 0.0, 0.5]]), np.array([[0.6, 0.4, 1.4]]), 0.05),
            Spheres(np.array([[0.9, 0.3, 1.0]]), 0.2),
        ]
    )
    o, d = look_rays([2.0, -1.5, 1.5], [0.3, 0.0, 1.0], w=64, h=48, f=60.0)
    assert len(mesh.faces) >= raycast._BATCH_CULL_MIN
    two_level = render(scene, o, d)
    monkeypatch.setattr(raycast, "_BATCH_CULL_MIN", 10**9)
    every_face = render(scene, o, d)
    for name in ("t", "color", "label", "instance", "normal"):
        np.testing.assert_array_equal(getattr(two_level, name), getattr(every_face, name))
    assert np.isfinite(two_level.t).mean() > 0.1


def test_known_hits_and_entry_only_semantics():
    caps = Capsules(np.array([[0, 0, -1.0]]), np.array([[0, 0, 1.0]]), 0.5)
    o = np.array([[5.0, 0, 0.3], [0, 0, 5.0], [0.0, 0.0, -4.0], [5.0, 0, 1.2]])
    d = np.array([[-1.0, 0, 0], [0, 0, -1.0], [0, 0, 1.0], [-1.0, 0, 0]], np.float32)
    res = render(Scene([caps]), o.astype(np.float32), d)
    np.testing.assert_allclose(res.t, [4.5, 3.5, 2.5, 5 - np.sqrt(0.25 - 0.04)], atol=1e-5)
    np.testing.assert_allclose(res.normal[0], [1, 0, 0], atol=1e-5)
    np.testing.assert_allclose(res.normal[1], [0, 0, 1], atol=1e-5)
    # rays starting inside a closed solid do not see it
    solids = [
        Spheres(np.zeros((1, 3)), 1.0),
        Boxes(np.zeros((1, 3)), np.full((1, 3), 0.5)),
        Ellipsoids(np.zeros((1, 3)), np.array([[1.0, 0.5, 0.3]])),
        caps,
        mesh_triangles(
            trimesh.creation.icosphere(subdivisions=2).vertices, trimesh.creation.icosphere(subdivisions=2).faces
        ),
    ]
    _, dirs = look_rays([0, 0, 0.0], [1.0, 0.2, 0.1], w=8, h=8)
    for s in solids:
        assert np.all(np.isinf(render(Scene([s]), np.zeros(3, np.float32), dirs).t))


def test_float32_accuracy_for_a_finger_far_away():
    # an 8 mm finger segment 5 m away: the rebased float32 intersection must be float64-accurate
    rng = np.random.default_rng(3)
    a = np.array([3.0, 4.0, 1.0])
    b = a + np.array([0.02, 0.01, -0.025])
    r = 0.008
    eye = np.zeros(3)
    target = a + rng.normal(0, 0.004, (200, 3))
    d = target - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    res = render(Scene([Capsules(a[None], b[None], r), Spheres(b[None] + 0.03, r)]), eye, d.astype(np.float32))

    # float64 reference: bisection on the signed distance to the capsule (entry point)
    def sdf(p):
        ab = b - a
        h = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
        return np.linalg.norm(p - a - h[..., None] * ab, axis=-1) - r

    d64 = d.astype(np.float32).astype(np.float64)
    ts = np.linspace(4.0, 7.0, 6001)
    vals = sdf(ts[None, :, None] * d64[:, None, :])
    inside = vals < 0
    hit = inside.any(1)
    first = inside.argmax(1)
    lo, hi = ts[np.maximum(first - 1, 0)], ts[first]
    for _ in range(40):
        mid = (lo + hi) / 2
        neg = sdf(mid[:, None] * d64) < 0
        hi, lo = np.where(neg, mid, hi), np.where(neg, lo, mid)
    cap = res.instance == 0
    assert hit.sum() > 50
    np.testing.assert_array_equal(cap[hit], True)
    np.testing.assert_allclose(res.t[hit], hi[hit], atol=2e-5)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="u, v"):
        Quads(np.zeros((1, 3)), [[1, 0, 0]], [[1, 1, 0]])
    with pytest.raises(ValueError, match="radius"):
        Spheres(np.zeros((2, 3)), [1.0, -1.0])
    with pytest.raises(ValueError, match="dirs"):
        render(Scene([]), np.zeros(3), np.ones((4, 3)))
    with pytest.raises(ValueError, match="rotation"):
        Boxes(np.zeros((1, 3)), np.ones((1, 3)), np.ones((1, 3, 3)))
    with pytest.raises(ValueError, match="degenerate"):
        Triangles([[0, 0, 0.0]], [[1, 0, 0.0]], [[2, 0, 0.0]])
    with pytest.raises(ValueError, match="normals"):
        Triangles([[0, 0, 0.0]], [[1, 0, 0.0]], [[0, 1, 0.0]], np.ones((1, 3, 2)))
    with pytest.raises(ValueError, match="faces"):
        mesh_triangles(np.zeros((3, 3)), [[0, 1, 3]])
