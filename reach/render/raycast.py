"""Vectorised nearest-hit ray casting of analytic scenes, Lambert shading, static/dynamic layers.

The renderer works on rays (world frame, metres): ``origins`` (3,) shared by all rays or one per
ray, ``dirs`` (H, W, 3) or (N, 3) unit vectors. Rays come from an exact camera model, so rendered
pixels agree with that model's projection by construction, whatever its distortion. Rays whose
direction is non-finite (e.g. outside a fisheye's image circle) are "invalid": black, t = inf,
label BACKGROUND, instance -1.

Implementation (torch float32 on CPU, no autograd): rays are grouped into tiles (``tile`` x
``tile`` pixels of an image grid, or runs of consecutive rays); each tile gets a bounding cone
(apex sphere + direction cone) and every primitive a bounding sphere; only (tile, primitive)
pairs whose cone and sphere overlap are intersected, in chunks of about ``chunk`` ray tests to
bound memory. The nearest hit per ray is an int64 ``amin`` over ``(float bits of t) << 32 | id``.
Quadratic intersections rebase the ray origin to the point of the ray closest to the primitive
centre, which keeps float32 accurate for millimetre fingers seen from metres away.

Static/dynamic split: :func:`render_static` renders the fixed room once per fixed camera and
keeps its buffers (and the tiled rays); :func:`render_dynamic` then casts only the dynamic
primitives (person, hands, held objects) in tiles their bounding spheres reach (optionally
restricted to a pixel ROI) and composites by ray distance with the static layer. Limitations:
shadows, when enabled, are cast by static primitives onto static surfaces and by everything onto
dynamic surfaces; dynamic primitives do not darken the cached static layer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .scene import PointLight, Scene

__all__ = ["RenderResult", "StaticLayer", "render", "render_static", "render_dynamic", "z_depth"]

_KINDS = ("quads", "boxes", "spheres", "ellipsoids", "capsules", "triangles")
_NONE = 0x7FFFFFFF  # id of "no hit" in the packed nearest-hit key
_BATCH_CULL_MIN = 64  # batches of this many primitives are culled as a whole first (see _nearest)
_INF_KEY = (int(np.array(np.inf, np.float32).view(np.int32)) << 32) | _NONE


@dataclass(frozen=True)
class RenderResult:
    """Per-ray buffers, shaped like the ray grid S = (H, W) or (N,).

    color: S+(3,) float32 linear RGB (shaded, not clipped); t: S float32 distance along the unit
    ray to the hit (metres, inf for no hit; see :func:`z_depth`); label: S int16 (:class:`Label`);
    instance: S int32 primitive id (-1 for no hit); normal: S+(3,) float32 world unit normal
    facing the ray (0 for no hit).
    """

    color: np.ndarray
    t: np.ndarray
    label: np.ndarray
    instance: np.ndarray
    normal: np.ndarray


@dataclass
class Hits:
    """The pixels a dynamic scene wrote over a static layer (:func:`render_dynamic_hits`):
    ``pixels (M,)`` int64 flat indices into the ray grid (row-major, each at most once) and
    their ``color (M, 3)``, ``t (M,)``, ``label (M,)``, ``instance (M,)``, ``normal (M, 3)`` as
    in :class:`RenderResult`. Every other pixel is the static layer's."""

    pixels: np.ndarray
    color: np.ndarray
    t: np.ndarray
    label: np.ndarray
    instance: np.ndarray
    normal: np.ndarray


def z_depth(t: np.ndarray, dirs: np.ndarray, forward) -> np.ndarray:
    """Convert ray distances to depth along the optical axis.

    t: S ray distances (metres); dirs: S+(3,) unit world ray directions; forward: (3,) world unit
    vector of the camera z axis (row 2 of cam_from_world R). Returns S float32 (inf stays inf).
    """
    t = np.asarray(t)
    dirs = np.asarray(dirs)
    f = np.asarray(forward, dtype=np.float64)
    if dirs.shape != t.shape + (3,):
        raise ValueError(f"dirs: expected shape {t.shape + (3,)}, got {dirs.shape}")
    if f.shape != (3,):
        raise ValueError(f"forward: expected shape (3,), got {f.shape}")
    with np.errstate(invalid="ignore"):
        return (t * (dirs @ f)).astype(np.float32)


# ----------------------------------------------------------------------------- scene packing


@dataclass
class _Packed:
    """A scene flattened for the kernels; global primitive id = position in kind order."""

    params: dict  # kind -> (K, n) float32 tensor
    offsets: dict  # kind -> (lo, hi) range of global ids
    bs: torch.Tensor  # (4, N) bounding spheres (x, y, z, r)
    color: torch.Tensor  # (N, 3)
    label: torch.Tensor  # (N,) int16
    instance: torch.Tensor  # (N,) int32
    tex_index: torch.Tensor  # (N,) int64, -1 none
    textures: list
    n: int
    batches: list  # (lo, hi, (4,) bounding sphere of the whole batch) per batch, in id order


def _pack(scene: Scene) -> _Packed:
    by_kind = {k: [] for k in _KINDS}
    for batch, ids in zip(scene.primitives, scene.instance_ids()):
        if batch.kind not in by_kind:
            raise ValueError(f"primitives: unsupported primitive kind {batch.kind!r}")
        if batch.n:
            by_kind[batch.kind].append((batch, ids))
    params, offsets, bs, color, label, inst, texi = {}, {}, [], [], [], [], []
    batches: list = []
    textures: list = []
    tex_pos: dict = {}
    lo = 0
    for k in _KINDS:
        items = by_kind[k]
        n = sum(b.n for b, _ in items)
        offsets[k] = (lo, lo + n)
        lo += n
        if not n:
            continue
        params[k] = torch.from_numpy(np.concatenate([b.params() for b, _ in items], 1))
        at = lo - n
        for b, ids in items:
            c, r = b.bounding_spheres()
            bs.append(np.concatenate([c, np.asarray(r, np.float32)[:, None]], 1))
            batches.append((at, at + b.n, _enclosing_sphere(np.asarray(c, float), np.asarray(r, float))))
            at += b.n
            color.append(b.color)
            label.append(b.label)
            inst.append(ids)
            ti = np.full(b.n, -1, np.int64)
            for i, t in enumerate(b.textures):
                if t is not None:
                    if id(t) not in tex_pos:
                        tex_pos[id(t)] = len(textures)
                        textures.append(t)
                    ti[i] = tex_pos[id(t)]
            texi.append(ti)
    if lo:

        def cat(xs: list, dt: type) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(np.concatenate(xs, 0), dtype=dt))

        return _Packed(
            params,
            offsets,
            cat(bs, np.float32).T.contiguous(),
            cat(color, np.float32),
            cat(label, np.int16),
            cat(inst, np.int32),
            cat(texi, np.int64),
            textures,
            lo,
            batches,
        )
    z = torch.zeros
    return _Packed(
        params,
        offsets,
        z(4, 0),
        z(0, 3),
        z(0, dtype=torch.int16),
        z(0, dtype=torch.int32),
        z(0, dtype=torch.int64),
        textures,
        0,
        [],
    )


def _enclosing_sphere(centres: np.ndarray, radii: np.ndarray) -> torch.Tensor:
    """``(4,)`` a sphere containing every sphere ``centres (n, 3)``, ``radii (n,)`` (about their
    box centre), padded by 1e-4 relative + 1 um so that float32 rounding cannot cull a member."""
    c = 0.5 * (centres.min(0) + centres.max(0))
    r = float((np.linalg.norm(centres - c, axis=1) + radii).max())
    return torch.tensor([*c, r * (1 + 1e-4) + 1e-6], dtype=torch.float32)


# ----------------------------------------------------------------------------- rays and tiles


@dataclass
class _Rays:
    o: torch.Tensor  # (3, 1, 1) shared origin, or (3, T, R) per ray
    d: torch.Tensor  # (3, T, R) unit (padding / invalid rays: +z)
    valid: torch.Tensor  # (T, R) bool
    slot_pix: torch.Tensor  # (T*R,) flat ray index of each slot, -1 for padding
    shape: tuple  # ray grid shape S
    axis: torch.Tensor  # (3, T) cone axis
    half_angle: torch.Tensor  # (T,) cone half angle (rad); > pi means "no culling"
    apex: torch.Tensor  # (3, T) centre of the origins of the tile
    apex_r: torch.Tensor  # (T,) radius of the origins of the tile
    tile_box: torch.Tensor | None  # (4, T) pixel bbox x0, y0, x1, y1 (inclusive) of grid tiles
    shared_origin: bool


def _slots(shape: tuple, tile: int) -> np.ndarray:
    """Flat ray index of each tile slot (-1 for padding): tile x tile blocks of an (H, W) grid,
    or runs of tile**2 consecutive rays of an (N,) list."""
    r = tile * tile
    if len(shape) == 2:
        h, w = shape
        th, tw = -(-h // tile), -(-w // tile)
        pad = np.full((th * tile, tw * tile), -1, np.int64)
        pad[:h, :w] = np.arange(h * w, dtype=np.int64).reshape(h, w)
        return pad.reshape(th, tile, tw, tile).transpose(0, 2, 1, 3).reshape(-1)
    n = int(shape[0])
    slot = np.full(max(1, -(-n // r)) * r, -1, np.int64)
    slot[:n] = np.arange(n)
    return slot


def _as_rays(origins, dirs, tile: int) -> _Rays:
    d = np.asarray(dirs, dtype=np.float32)
    if d.ndim not in (2, 3) or d.shape[-1] != 3:
        raise ValueError(f"dirs: expected shape (H, W, 3) or (N, 3), got {d.shape}")
    o = np.asarray(origins, dtype=np.float32)
    if o.shape != (3,) and o.shape != d.shape:
        raise ValueError(f"origins: expected shape (3,) or {d.shape}, got {o.shape}")
    if not np.all(np.isfinite(o)):
        raise ValueError("origins: contains non-finite values")
    if int(tile) != tile or tile < 1:
        raise ValueError(f"tile: must be a positive integer, got {tile}")
    shape = d.shape[:-1]
    flat = torch.from_numpy(np.ascontiguousarray(d.reshape(-1, 3).T))  # (3, N)
    valid = torch.isfinite(flat).all(0)
    norm = torch.sqrt(flat[0] * flat[0] + flat[1] * flat[1] + flat[2] * flat[2])
    if bool(((norm - 1).abs() > 1e-3).logical_and_(valid).any()):
        raise ValueError("dirs: valid ray directions must be unit vectors (|d| = 1 +- 1e-3)")
    flat = flat / torch.where(valid, norm, torch.ones_like(norm))
    flat[:, ~valid] = torch.tensor([[0.0], [0.0], [1.0]])
    slot_np = _slots(shape, int(tile))
    slot = torch.from_numpy(slot_np)
    r = int(tile) * int(tile)
    t = slot.numel() // r
    take = slot.clamp(min=0)
    ok = (slot >= 0) & valid[take]
    d_t = flat[:, take]
    d_t[:, ~ok] = torch.tensor([[0.0], [0.0], [1.0]])
    d_t = d_t.view(3, t, r)
    valid_t = ok.view(t, r)
    if o.shape == (3,):
        o_t = torch.from_numpy(o.copy()).view(3, 1, 1)
    else:
        o_t = torch.from_numpy(np.ascontiguousarray(o.reshape(-1, 3).T))[:, take].view(3, t, r)
    axis, half, apex, apex_r = _cones(o_t, d_t, valid_t, o.shape == (3,))
    box = None
    if d.ndim == 3:
        w = shape[1]
        sx = np.where(slot_np >= 0, slot_np % w, -1).reshape(t, r)
        sy = np.where(slot_np >= 0, slot_np // w, -1).reshape(t, r)
        big = np.iinfo(np.int64).max
        box = torch.from_numpy(
            np.stack([np.where(sx >= 0, sx, big).min(1), np.where(sy >= 0, sy, big).min(1), sx.max(1), sy.max(1)])
        )
    return _Rays(o_t, d_t, valid_t, slot, shape, axis, half, apex, apex_r, box, o.shape == (3,))


def _cones(o, d, valid, shared: bool):
    """Bounding cone of each tile: axis (3, T), half angle (T,), apex centre (3, T), radius (T,)."""
    vf = valid.to(torch.float32)
    cnt = vf.sum(1).clamp(min=1)
    axis = (d * vf).sum(2)
    axis = axis / axis.norm(dim=0).clamp(min=1e-12)
    ax, ay, az = axis[0][:, None], axis[1][:, None], axis[2][:, None]
    cos = torch.where(valid, _dot(d[0], d[1], d[2], ax, ay, az), torch.ones_like(d[0])).amin(1)
    cx, cy, cz = d[1] * az - d[2] * ay, d[2] * ax - d[0] * az, d[0] * ay - d[1] * ax
    sin = torch.where(valid, torch.sqrt(cx * cx + cy * cy + cz * cz), torch.zeros_like(d[0])).amax(1)
    half = torch.asin(sin.clamp(max=1.0)) * 1.001 + 1e-6  # asin: accurate for small angles
    half = torch.where(cos > 0.05, half, torch.full_like(half, 10.0))  # too wide: no culling
    if shared:
        t = d.shape[1]
        apex = o[:, 0, :].expand(3, t).contiguous()
        apex_r = torch.zeros(t)
    else:
        apex = (o * vf).sum(2) / cnt
        dist = (o - apex[:, :, None]).norm(dim=0)
        apex_r = torch.where(valid, dist, torch.zeros_like(dist)).amax(1)
    half = torch.where(valid.any(1), half, torch.full_like(half, -1.0))  # empty tile: culls all
    return axis, half, apex, apex_r


def _cull(rays: _Rays, tiles: torch.Tensor, bs: torch.Tensor) -> torch.Tensor:
    """(len(tiles), N) bool: may a ray of the tile hit the bounding sphere of primitive n?"""
    apex, axis = rays.apex[:, tiles], rays.axis[:, tiles]
    half, ar = rays.half_angle[tiles], rays.apex_r[tiles]
    vx, vy, vz = (bs[k][None, :] - apex[k][:, None] for k in range(3))  # (T, N)
    dist = torch.sqrt(vx * vx + vy * vy + vz * vz)
    rad = bs[3][None, :] + ar[:, None] + 1e-4
    inside = dist <= rad
    ax, ay, az = axis[0][:, None], axis[1][:, None], axis[2][:, None]
    cx, cy, cz = vy * az - vz * ay, vz * ax - vx * az, vx * ay - vy * ax
    ang = torch.atan2(torch.sqrt(cx * cx + cy * cy + cz * cz), _dot(vx, vy, vz, ax, ay, az))
    beta = torch.asin((rad / dist.clamp(min=1e-12)).clamp(max=1.0))
    ok = inside | (ang <= half[:, None] + beta)
    return ok & (half[:, None] >= 0)


# ----------------------------------------------------------------------------- kernels
# Each kernel: p (K, P, 1) per-pair parameters, o (3, P|1, R|1), d (3, P, R), returns t (P, R)
# (inf where missed). Closed solids return their entry distance only.


def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


def _k_quads(p, o, d, t_min):
    ocx, ocy, ocz = p[0] - o[0], p[1] - o[1], p[2] - o[2]
    den = _dot(d[0], d[1], d[2], p[9], p[10], p[11])
    t = _dot(ocx, ocy, ocz, p[9], p[10], p[11]) / den
    # position relative to the centre: (o - c) + t d
    s = t * _dot(d[0], d[1], d[2], p[3], p[4], p[5]) - _dot(ocx, ocy, ocz, p[3], p[4], p[5])
    r = t * _dot(d[0], d[1], d[2], p[6], p[7], p[8]) - _dot(ocx, ocy, ocz, p[6], p[7], p[8])
    hit = (s.abs() <= p[12]) & (r.abs() <= p[13]) & (t > t_min)
    return torch.where(hit, t, torch.inf)


def _k_boxes(p, o, d, t_min):
    ox, oy, oz = o[0] - p[0], o[1] - p[1], o[2] - p[2]
    tn = tf = None
    for k in range(3):
        ex, ey, ez = p[3 + 3 * k], p[4 + 3 * k], p[5 + 3 * k]
        ol = _dot(ox, oy, oz, ex, ey, ez)
        dl = _dot(d[0], d[1], d[2], ex, ey, ez)
        dl = torch.where(dl.abs() < 1e-12, torch.full_like(dl, 1e-12), dl)
        inv = 1.0 / dl
        h = p[12 + k]
        t1, t2 = (-h - ol) * inv, (h - ol) * inv
        lo, hi = torch.minimum(t1, t2), torch.maximum(t1, t2)
        tn = lo if tn is None else torch.maximum(tn, lo)
        tf = hi if tf is None else torch.minimum(tf, hi)
    return torch.where((tn <= tf) & (tn > t_min), tn, torch.inf)


def _rebase(cx, cy, cz, o, d):
    """Closest point of the ray to (cx, cy, cz): returns t0 and that point relative to c."""
    ox, oy, oz = o[0] - cx, o[1] - cy, o[2] - cz
    t0 = -_dot(ox, oy, oz, d[0], d[1], d[2])
    return t0, ox + t0 * d[0], oy + t0 * d[1], oz + t0 * d[2]


def _k_spheres(p, o, d, t_min):
    t0, qx, qy, qz = _rebase(p[0], p[1], p[2], o, d)
    h = p[3] * p[3] - _dot(qx, qy, qz, qx, qy, qz)
    t = t0 - torch.sqrt(h.clamp(min=0))
    return torch.where((h >= 0) & (t > t_min), t, torch.inf)


def _k_ellipsoids(p, o, d, t_min):
    t0, qx, qy, qz = _rebase(p[0], p[1], p[2], o, d)
    a = b = c = 0.0
    for k in range(3):
        ex, ey, ez, rk = p[3 + 3 * k], p[4 + 3 * k], p[5 + 3 * k], p[12 + k]
        ql = _dot(qx, qy, qz, ex, ey, ez) / rk
        dl = _dot(d[0], d[1], d[2], ex, ey, ez) / rk
        a = a + dl * dl
        b = b + ql * dl
        c = c + ql * ql
    h = b * b - a * (c - 1)
    t = t0 + (-b - torch.sqrt(h.clamp(min=0))) / a
    return torch.where((h >= 0) & (t > t_min), t, torch.inf)


def _k_capsules(p, o, d, t_min):
    ax, ay, az, bx, by, bz, ra, rb = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    t0, qx, qy, qz = _rebase(0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz), o, d)
    hx, hy, hz = 0.5 * (bx - ax), 0.5 * (by - ay), 0.5 * (bz - az)  # b - centre
    oax, oay, oaz = qx + hx, qy + hy, qz + hz  # rebased origin - a
    bax, bay, baz = 2 * hx, 2 * hy, 2 * hz
    m0 = _dot(bax, bay, baz, bax, bay, baz)
    m1 = _dot(bax, bay, baz, oax, oay, oaz)
    m2 = _dot(bax, bay, baz, d[0], d[1], d[2])
    m3 = _dot(d[0], d[1], d[2], oax, oay, oaz)
    m5 = _dot(oax, oay, oaz, oax, oay, oaz)
    m6 = m3 - m2  # d . (origin - b)
    m7 = m5 - 2 * m1 + m0  # |origin - b|^2
    rr = ra - rb
    d2 = m0 - rr * rr
    # cone body (round cone, after Inigo Quilez): both roots, kept where on the finite band
    k2 = d2 - m2 * m2
    k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
    k0 = d2 * m5 - m1 * m1 + 2 * m1 * rr * ra - m0 * ra * ra
    h = k1 * k1 - k0 * k2
    sq = torch.sqrt(h.clamp(min=0))
    q = -(k1 + torch.where(k1 >= 0, sq, -sq))
    q = torch.where(q == 0, torch.full_like(q, 1e-30), q)
    best = torch.full_like(h, torch.inf)
    for root in (q / k2, k0 / q):
        y = m1 - ra * rr + root * m2
        ok = (h >= 0) & (y > 0) & (y < d2)
        best = torch.where(ok & (root < best), root, best)
    # end spheres (entry points)
    for mm, mq, r in ((m3, m5, ra), (m6, m7, rb)):
        hs = mm * mm - mq + r * r
        ts = -mm - torch.sqrt(hs.clamp(min=0))
        best = torch.where((hs >= 0) & (ts < best), ts, best)
    t = t0 + best
    return torch.where(t > t_min, t, torch.inf)


def _k_triangles(p, o, d, t_min):
    """Moller-Trumbore, front faces only (``e1 . (d x e2) > 0``: the ray meets the
    counter-clockwise side)."""
    e1x, e1y, e1z, e2x, e2y, e2z = p[3], p[4], p[5], p[6], p[7], p[8]
    px, py, pz = d[1] * e2z - d[2] * e2y, d[2] * e2x - d[0] * e2z, d[0] * e2y - d[1] * e2x  # d x e2
    det = _dot(e1x, e1y, e1z, px, py, pz)
    inv = 1.0 / torch.where(det > 0, det, torch.ones_like(det))
    tx, ty, tz = o[0] - p[0], o[1] - p[1], o[2] - p[2]
    u = _dot(tx, ty, tz, px, py, pz) * inv
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x  # (o - a) x e1
    v = _dot(d[0], d[1], d[2], qx, qy, qz) * inv
    t = _dot(e2x, e2y, e2z, qx, qy, qz) * inv
    hit = (det > 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min)
    return torch.where(hit, t, torch.inf)


_KERNELS = {
    "quads": _k_quads,
    "boxes": _k_boxes,
    "spheres": _k_spheres,
    "ellipsoids": _k_ellipsoids,
    "capsules": _k_capsules,
    "triangles": _k_triangles,
}


def _cull_pairs(pk: _Packed, rays: _Rays, tiles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The (tile position in ``tiles``, global primitive id) pairs whose cone and bounding sphere
    overlap, as two (M,) int64 tensors.

    Two-level: a batch of many primitives (a hand mesh) is first culled as one sphere around all
    of them, and only the tiles it may reach test its primitives' own spheres. A primitive's
    sphere lies inside its batch's, so the pairs are exactly those that testing every primitive
    against every tile keeps."""
    small = [(lo, hi) for lo, hi, _ in pk.batches if hi - lo < _BATCH_CULL_MIN]
    large = [(lo, hi, sphere) for lo, hi, sphere in pk.batches if hi - lo >= _BATCH_CULL_MIN]
    pairs_t, pairs_p = [torch.zeros(0, dtype=torch.int64)], [torch.zeros(0, dtype=torch.int64)]
    if small:
        ids = torch.cat([torch.arange(lo, hi) for lo, hi in small])
        pt, pp = _cull(rays, tiles, pk.bs[:, ids]).nonzero(as_tuple=True)
        pairs_t.append(pt), pairs_p.append(ids[pp])
    if large:
        reach = _cull(rays, tiles, torch.stack([s for *_, s in large], 1))  # (T, B)
        for (lo, hi, _), hit in zip(large, reach.T):
            near = hit.nonzero().squeeze(1)
            if near.numel():
                pt, pp = _cull(rays, tiles[near], pk.bs[:, lo:hi]).nonzero(as_tuple=True)
                pairs_t.append(near[pt]), pairs_p.append(pp + lo)
    return torch.cat(pairs_t), torch.cat(pairs_p)


def _nearest(
    pk: _Packed,
    rays: _Rays,
    tiles: torch.Tensor,
    t_min: float,
    chunk: int,
    pairs: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> torch.Tensor:
    """Packed nearest-hit keys (len(tiles), R) int64 for the rays of the given tiles
    (``pairs``: :func:`_cull_pairs` of these tiles, if already known)."""
    r = rays.d.shape[2]
    best = torch.full((tiles.numel(), r), _INF_KEY, dtype=torch.int64)
    if pk.n == 0 or tiles.numel() == 0:
        return best
    all_t, all_p = _cull_pairs(pk, rays, tiles) if pairs is None else pairs
    per = max(1, chunk // r)
    for kind in _KINDS:
        lo, hi = pk.offsets[kind]
        if hi == lo:
            continue
        sel = ((all_p >= lo) & (all_p < hi)).nonzero().squeeze(1)
        pt, pp = all_t[sel], all_p[sel] - lo
        params = pk.params[kind]
        for s in range(0, pt.numel(), per):
            ct, cp = pt[s : s + per], pp[s : s + per]
            gt = tiles[ct]
            d = rays.d[:, gt]
            o = rays.o if rays.shared_origin else rays.o[:, gt]
            t = _KERNELS[kind](params[:, cp, None], o, d, t_min)
            key = (t.view(torch.int32).to(torch.int64) << 32) | (cp + lo)[:, None]
            best.scatter_reduce_(0, ct[:, None].expand(-1, r), key, "amin")
    return best


def _unpack(key: torch.Tensor):
    t = (key >> 32).to(torch.int32).view(torch.float32)
    gid = key & 0xFFFFFFFF
    return t, gid


# ----------------------------------------------------------------------------- surface attributes


def _d3(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise dot product of (M, 3) tensors."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _unit(a: torch.Tensor) -> torch.Tensor:
    return a / _d3(a, a).sqrt().clamp(min=1e-12)[:, None]


def _surface(pk: _Packed, gid: torch.Tensor, p: torch.Tensor, d: torch.Tensor):
    """Normals (M, 3) facing the ray and uv (M, 2) at hit points p (M, 3) of primitives gid."""
    m = gid.numel()
    nrm = torch.zeros(m, 3)
    uv = torch.zeros(m, 2)
    for kind in _KINDS:
        lo, hi = pk.offsets[kind]
        sel = ((gid >= lo) & (gid < hi)).nonzero().squeeze(1)
        if sel.numel() == 0:
            continue
        q = pk.params[kind][:, gid[sel] - lo].T  # (M_k, K)
        x = p[sel]
        if kind == "quads":
            rel = x - q[:, 0:3]
            n = q[:, 9:12]
            flip = torch.where(_d3(n, d[sel]) > 0, -1.0, 1.0)
            nrm[sel] = n * flip[:, None]
            uv[sel, 0] = _d3(rel, q[:, 3:6]) + q[:, 12]
            uv[sel, 1] = _d3(rel, q[:, 6:9]) + q[:, 13]
        elif kind in ("boxes", "ellipsoids"):
            rel = x - q[:, 0:3]
            axes = q[:, 3:12].reshape(-1, 3, 3)  # rows: local axes in world
            loc = torch.einsum("mkj,mj->mk", axes, rel)
            size = q[:, 12:15]
            if kind == "boxes":
                k = (loc.abs() / size).argmax(1)
                sgn = torch.sign(loc.gather(1, k[:, None])).squeeze(1)
                sgn = torch.where(sgn == 0, torch.ones_like(sgn), sgn)
                nl = torch.zeros_like(loc).scatter_(1, k[:, None], sgn[:, None])
                i = (k + 1) % 3
                j = (k + 2) % 3
                i, j = torch.where(sgn > 0, i, j), torch.where(sgn > 0, j, i)
                uv[sel, 0] = loc.gather(1, i[:, None]).squeeze(1) + size.gather(1, i[:, None]).squeeze(1)
                uv[sel, 1] = loc.gather(1, j[:, None]).squeeze(1) + size.gather(1, j[:, None]).squeeze(1)
            else:
                nl = loc / (size * size)
                u = loc / size
                uv[sel, 0] = torch.atan2(u[:, 1], u[:, 0]) * 0.5 * (size[:, 0] + size[:, 1])
                uv[sel, 1] = torch.asin((u[:, 2] / _d3(u, u).sqrt().clamp(min=1e-12)).clamp(-1, 1)) * size[:, 2]
            n = torch.einsum("mkj,mk->mj", axes, nl)
            nrm[sel] = _unit(n)
        elif kind == "spheres":
            rel = (x - q[:, 0:3]) / q[:, 3:4]
            nrm[sel] = _unit(rel)
            uv[sel, 0] = torch.atan2(rel[:, 1], rel[:, 0]) * q[:, 3]
            uv[sel, 1] = torch.asin(nrm[sel][:, 2].clamp(-1, 1)) * q[:, 3]
        elif kind == "triangles":
            e1, e2 = q[:, 3:6], q[:, 6:9]
            w = x - q[:, 0:3]
            d00, d01, d11 = _d3(e1, e1), _d3(e1, e2), _d3(e2, e2)
            d20, d21 = _d3(w, e1), _d3(w, e2)
            den = (d00 * d11 - d01 * d01).clamp(min=1e-30)
            bv = ((d11 * d20 - d01 * d21) / den).clamp(0, 1)
            bw = ((d00 * d21 - d01 * d20) / den).clamp(0, 1)
            bu = (1 - bv - bw).clamp(min=0)
            n = bu[:, None] * q[:, 9:12] + bv[:, None] * q[:, 12:15] + bw[:, None] * q[:, 15:18]
            n = _unit(n)
            flip = torch.where(_d3(n, d[sel]) > 0, -1.0, 1.0)  # a smooth normal past the silhouette
            nrm[sel] = n * flip[:, None]
            uv[sel, 0] = bv * d00.sqrt()
            uv[sel, 1] = bw * d11.sqrt()
        else:  # capsules
            a, b, ra, rb = q[:, 0:3], q[:, 3:6], q[:, 6], q[:, 7]
            ba = b - a
            qa = x - a
            m0 = _d3(ba, ba)
            rr = ra - rb
            d2 = m0 - rr * rr
            y = _d3(ba, qa) - ra * rr
            body = d2[:, None] * qa - ba * y[:, None]
            cap_a = qa
            cap_b = x - b
            n = torch.where(((y > 0) & (y < d2))[:, None], body, torch.where((y <= 0)[:, None], cap_a, cap_b))
            n = _unit(n)
            nrm[sel] = n
            w = ba / m0.sqrt().clamp(min=1e-12)[:, None]
            helper = torch.where((w[:, 0].abs() < 0.9)[:, None], torch.tensor([1.0, 0, 0]), torch.tensor([0, 1.0, 0]))
            e1 = torch.linalg.cross(w, helper)
            e1 = _unit(e1)
            e2 = torch.linalg.cross(w, e1)
            uv[sel, 0] = torch.atan2(_d3(qa, e2), _d3(qa, e1)) * 0.5 * (ra + rb)
            uv[sel, 1] = _d3(qa, w)
    return nrm, uv


def _albedo(pk: _Packed, gid: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    alb = pk.color[gid].clone()
    ti = pk.tex_index[gid]
    used = torch.bincount(ti + 1, minlength=len(pk.textures) + 1)[1:]
    for k in used.nonzero().squeeze(1).tolist():
        sel = (ti == k).nonzero().squeeze(1)
        alb[sel] = alb[sel] * pk.textures[k](uv[sel])
    return alb


def _ambient(scene: Scene) -> torch.Tensor:
    return torch.as_tensor(np.broadcast_to(np.asarray(scene.ambient, np.float32), (3,)).copy())


def _shade(scene: Scene, occluders: list, p, n, alb, t_min: float, chunk: int, shadows: bool) -> torch.Tensor:
    """Lambert + ambient radiance (M, 3) at points p with normals n and albedo alb."""
    irr = _ambient(scene).expand(p.shape[0], 3).clone()
    for light in scene.lights:
        col = torch.tensor(light.color, dtype=torch.float32) * float(light.intensity)
        if isinstance(light, PointLight):
            to_l = torch.tensor(light.position, dtype=torch.float32)[None] - p
            dist = _d3(to_l, to_l).sqrt().clamp(min=1e-6)
            ldir = to_l / dist[:, None]
            e = 1.0 / (dist * dist)
        else:
            dl = torch.tensor(light.direction, dtype=torch.float32)
            ldir = (-dl / dl.norm()).expand_as(p)
            dist = torch.full((p.shape[0],), torch.inf)
            e = torch.ones(p.shape[0])
        cos = _d3(n, ldir).clamp(min=0)
        if shadows and occluders:
            lit = (cos > 0).nonzero().squeeze(1)
            if lit.numel():
                blocked = _occluded(occluders, p[lit] + n[lit] * 1e-3, ldir[lit], dist[lit], t_min, chunk)
                cos[lit[blocked]] = 0
        irr += (cos * e)[:, None] * col[None]
    return alb * irr


def _occluded(occluders: list, o, d, dist, t_min, chunk) -> torch.Tensor:
    """Is anything of the packed scenes ``occluders`` between o (M, 3) and o + dist d?"""
    rays = _as_rays(o.numpy(), d.numpy(), 16)
    tiles = torch.arange(rays.d.shape[1])
    blocked = torch.zeros(o.shape[0], dtype=torch.bool)
    ok = rays.slot_pix >= 0
    for pk in occluders:
        t, _ = _unpack(_nearest(pk, rays, tiles, t_min, chunk))
        tt = t.reshape(-1)[ok]
        blocked[rays.slot_pix[ok]] |= tt < dist[rays.slot_pix[ok]]
    return blocked


# ----------------------------------------------------------------------------- public API


def _hits(pk: _Packed, scene: Scene, rays: _Rays, tiles, key, occluders, t_min, chunk, shadows):
    """Shade hit slots of tiles: returns dict of flat slot indices and per-slot attributes."""
    t, gid = _unpack(key)
    slots = (tiles[:, None] * rays.d.shape[2] + torch.arange(rays.d.shape[2])[None]).reshape(-1)
    tf, gf = t.reshape(-1), gid.reshape(-1)
    # Invalid rays travel as +z inside their tile; they must stay black misses.
    hit = (torch.isfinite(tf) & rays.valid.reshape(-1)[slots]).nonzero().squeeze(1)
    slots, tf, gf = slots[hit], tf[hit], gf[hit]
    d = rays.d.reshape(3, -1)[:, slots].T
    o = rays.o.reshape(3, 1).T.expand_as(d) if rays.shared_origin else rays.o.reshape(3, -1)[:, slots].T
    p = o + tf[:, None] * d
    n, uv = _surface(pk, gf, p, d)
    alb = _albedo(pk, gf, uv)
    col = _shade(scene, occluders, p, n, alb, t_min, chunk, shadows)
    return dict(slots=slots, t=tf, gid=gf, p=p, n=n, alb=alb, col=col)


def _blank(rays: _Rays, scene: Scene) -> dict:
    s = rays.shape
    bg = np.asarray(scene.background, np.float32)
    valid = np.zeros(int(np.prod(s)), bool)
    sp = rays.slot_pix.numpy()
    valid[sp[rays.valid.reshape(-1).numpy()]] = True
    color = np.zeros(s + (3,), np.float32)
    color.reshape(-1, 3)[valid] = bg
    return dict(
        color=color,
        t=np.full(s, np.inf, np.float32),
        label=np.zeros(s, np.int16),
        instance=np.full(s, -1, np.int32),
        normal=np.zeros(s + (3,), np.float32),
    )


def _hit_record(rays: _Rays, pk: _Packed, h: dict) -> Hits:
    """The shaded hit slots of :func:`_hits` as :class:`Hits` (flat pixel indices of the grid)."""
    return Hits(
        pixels=rays.slot_pix[h["slots"]].numpy(),
        color=h["col"].numpy(),
        t=h["t"].numpy(),
        label=pk.label[h["gid"]].numpy(),
        instance=pk.instance[h["gid"]].numpy(),
        normal=h["n"].numpy(),
    )


def _scatter(buf: dict, hits: Hits) -> None:
    """Write ``hits`` into full-grid buffers (``color, t, label, instance, normal``)."""
    pix = hits.pixels
    buf["color"].reshape(-1, 3)[pix] = hits.color
    buf["t"].reshape(-1)[pix] = hits.t
    buf["label"].reshape(-1)[pix] = hits.label
    buf["instance"].reshape(-1)[pix] = hits.instance
    buf["normal"].reshape(-1, 3)[pix] = hits.normal


def _write(buf: dict, rays: _Rays, pk: _Packed, h: dict, extra: dict | None = None) -> None:
    hits = _hit_record(rays, pk, h)
    _scatter(buf, hits)
    if extra is not None:
        pix = hits.pixels
        extra["albedo"].reshape(-1, 3)[pix] = h["alb"].numpy()
        extra["point"].reshape(-1, 3)[pix] = h["p"].numpy()


def _cast(scene: Scene, origins, dirs, shadows: bool, tile: int, chunk: int, t_min: float, keep_surface: bool):
    """Nearest hits and shading of ``scene`` for a ray set: (buffers, surface extras or None,
    rays, packed scene, nearest-hit keys)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene: expected a Scene, got {type(scene).__name__}")
    with torch.no_grad():
        rays = _as_rays(origins, dirs, tile)
        pk = _pack(scene)
        tiles = torch.arange(rays.d.shape[1])
        key = _nearest(pk, rays, tiles, t_min, chunk)
        buf = _blank(rays, scene)
        s = rays.shape
        extra = (
            dict(albedo=np.zeros(s + (3,), np.float32), point=np.zeros(s + (3,), np.float32)) if keep_surface else None
        )
        _write(buf, rays, pk, _hits(pk, scene, rays, tiles, key, [pk], t_min, chunk, shadows), extra)
    return buf, extra, rays, pk, key


def render(
    scene: Scene, origins, dirs, *, shadows: bool = False, tile: int = 16, chunk: int = 1 << 20, t_min: float = 1e-4
) -> RenderResult:
    """Render ``scene`` for rays (world frame, metres).

    origins: (3,) shared or same shape as dirs; dirs: (H, W, 3) or (N, 3) unit (non-finite =
    invalid ray); shadows: hard shadows from every light (costs one shadow ray per light and lit
    pixel); tile: tile side (pixels) for culling; chunk: ray-primitive tests per batch (memory);
    t_min: minimal hit distance (metres). Returns a :class:`RenderResult` shaped like the grid.
    """
    buf, *_ = _cast(scene, origins, dirs, shadows, tile, chunk, t_min, keep_surface=False)
    return RenderResult(**buf)


@dataclass
class StaticLayer:
    """Cached render of the static part of a scene for one fixed ray set (see render_static)."""

    scene: Scene
    result: RenderResult
    albedo: np.ndarray  # S+(3,) float32 albedo at hits
    point: np.ndarray  # S+(3,) float32 world hit points
    shadows: bool
    t_min: float
    chunk: int
    _rays: _Rays
    _packed: _Packed
    _t_slots: torch.Tensor  # (T, R) static hit distance per slot


def render_static(
    scene: Scene, origins, dirs, *, shadows: bool = False, tile: int = 16, chunk: int = 1 << 20, t_min: float = 1e-4
) -> StaticLayer:
    """Render the static ``scene`` once for a fixed ray set and keep everything needed to add
    dynamic primitives per frame (arguments as :func:`render`)."""
    buf, extra, rays, pk, key = _cast(scene, origins, dirs, shadows, tile, chunk, t_min, keep_surface=True)
    t_slots, _ = _unpack(key)
    return StaticLayer(
        scene, RenderResult(**buf), extra["albedo"], extra["point"], shadows, t_min, chunk, rays, pk, t_slots
    )


def _roi_tiles(rays: _Rays, roi):
    """Tiles overlapping roi=(x0, y0, x1, y1) (half-open pixel ranges) and, per such tile, the
    (len(tiles), R) bool mask of its slots inside the ROI. roi None: all tiles, mask None."""
    if roi is None:
        return torch.arange(rays.d.shape[1]), None
    if rays.tile_box is None:
        raise ValueError(f"roi: needs an (H, W) ray grid, got ray shape {rays.shape}")
    try:
        x0, y0, x1, y1 = (int(v) for v in roi)
    except (TypeError, ValueError):
        raise ValueError(f"roi: expected (x0, y0, x1, y1), got {roi!r}") from None
    b = rays.tile_box
    tiles = ((b[0] < x1) & (b[2] >= x0) & (b[1] < y1) & (b[3] >= y0)).nonzero().squeeze(1)
    w = rays.shape[1]
    sp = rays.slot_pix.view(rays.d.shape[1], -1)[tiles]
    x, y = sp % w, sp // w
    return tiles, (sp >= 0) & (x >= x0) & (x < x1) & (y >= y0) & (y < y1)


def render_dynamic(layer: StaticLayer, scene: Scene, roi=None, *, relight: bool = False) -> RenderResult:
    """Composite the dynamic primitives of ``scene`` over a cached static layer.

    Only rays in tiles reached by the dynamic bounding spheres (and inside ``roi`` =
    (x0, y0, x1, y1), half-open pixel ranges of the ray grid, if given) are cast; a dynamic hit
    replaces the static pixel where it is nearer along the ray. The result equals ``render`` of
    the union scene (static primitives first, then dynamic; set ``scene.id_offset`` to keep ids
    apart) inside the ROI, and the static layer outside it. :func:`render_dynamic_hits` returns
    the replaced pixels alone.

    Lighting: by default the static scene's lights/ambient shade the dynamic hits; with
    ``relight=True`` the dynamic scene's lights/ambient/background shade every pixel (the
    static layer is re-shaded from its cached albedo; not available for layers with shadows).
    """
    hits = render_dynamic_hits(layer, scene, roi, relight=relight)
    res = layer.result
    buf = {k: getattr(res, k).copy() for k in ("color", "t", "label", "instance", "normal")}
    if relight:
        with torch.no_grad():
            _relight(buf, layer, scene)
    _scatter(buf, hits)
    return RenderResult(**buf)


def render_dynamic_hits(layer: StaticLayer, scene: Scene, roi=None, *, relight: bool = False) -> Hits:
    """The pixels :func:`render_dynamic` replaces in the static layer, and their values, without
    copying the layer's full-frame buffers (what a video of a mostly static view needs per
    frame). ``relight``: the dynamic hits are shaded by ``scene``'s lights (the static pixels'
    re-shading is :func:`render_dynamic`'s)."""
    if not isinstance(layer, StaticLayer):
        raise ValueError(f"layer: expected a StaticLayer, got {type(layer).__name__}")
    if not isinstance(scene, Scene):
        raise ValueError(f"scene: expected a Scene, got {type(scene).__name__}")
    if relight and layer.shadows:
        raise ValueError("relight: not supported for a static layer rendered with shadows")
    rays = layer._rays
    light_scene = scene if relight else layer.scene
    with torch.no_grad():
        pk = _pack(scene)
        cand, inside = _roi_tiles(rays, roi)
        if pk.n == 0:
            return _no_hits()
        pt, pp = _cull_pairs(pk, rays, cand)
        keep = torch.zeros(cand.numel(), dtype=torch.bool)
        keep[pt] = True
        tiles = cand[keep]
        position = torch.cumsum(keep, 0) - 1  # candidate -> position among the kept tiles
        key = _nearest(pk, rays, tiles, layer.t_min, layer.chunk, (position[pt], pp))
        t_dyn, _ = _unpack(key)
        lose = t_dyn >= layer._t_slots[tiles]
        if inside is not None:
            lose |= ~inside[keep]
        key = torch.where(lose, torch.full_like(key, _INF_KEY), key)
        occluders = [layer._packed, pk]
        h = _hits(pk, light_scene, rays, tiles, key, occluders, layer.t_min, layer.chunk, layer.shadows)
        return _hit_record(rays, pk, h)


def _no_hits() -> Hits:
    return Hits(
        pixels=np.zeros(0, np.int64),
        color=np.zeros((0, 3), np.float32),
        t=np.zeros(0, np.float32),
        label=np.zeros(0, np.int16),
        instance=np.zeros(0, np.int32),
        normal=np.zeros((0, 3), np.float32),
    )


def _relight(buf: dict, layer: StaticLayer, scene: Scene) -> None:
    hit = np.isfinite(layer.result.t).reshape(-1)
    valid = np.zeros(hit.size, bool)
    sp = layer._rays.slot_pix.numpy()
    valid[sp[layer._rays.valid.reshape(-1).numpy()]] = True
    col = buf["color"].reshape(-1, 3)
    col[valid & ~hit] = np.asarray(scene.background, np.float32)
    idx = np.nonzero(hit)[0]
    if idx.size:
        p = torch.from_numpy(layer.point.reshape(-1, 3)[idx])
        n = torch.from_numpy(layer.result.normal.reshape(-1, 3)[idx])
        alb = torch.from_numpy(layer.albedo.reshape(-1, 3)[idx])
        col[idx] = _shade(scene, [], p, n, alb, layer.t_min, layer.chunk, False).numpy()
