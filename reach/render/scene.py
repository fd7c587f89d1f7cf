"""Analytic scene description for the ray caster: primitives as struct-of-arrays, lights.

Everything is in the world frame (z-up), metres. A scene is rebuilt per frame from arrays, so
each primitive *type* is one batch object holding ``N`` primitives as arrays (no Python object
per primitive):

- :class:`Quads`      oriented rectangles ``center + s*u + r*v, s, r in [-1, 1]`` (two-sided)
- :class:`Boxes`      oriented boxes ``center + R @ (s * half_size), s in [-1, 1]^3``
- :class:`Spheres`    ``|x - center| = radius``
- :class:`Ellipsoids` oriented, ``|R^T (x - center) / radii| = 1``
- :class:`Capsules`   segment ``a``-``b`` swept by a sphere; optionally tapered (radius ``r`` at
  ``a``, ``r_b`` at ``b``: the convex hull of the two end spheres, a "round cone")
- :class:`Triangles`  the faces of a closed mesh, counter-clockwise seen from outside, shaded
  with normals interpolated from its vertices (a smooth surface)

Closed solids (all but quads) are hit only where a ray *enters* them: a ray starting inside a
solid does not see it (useful for a chest camera sitting on the torso surface); a triangle is
hit only from the side its counter-clockwise winding faces (back faces are culled).

Every batch carries per-primitive material and semantics:
``label`` (:class:`Label`, int16), ``color`` (linear RGB albedo in 0..1, Lambert, no specular),
``texture`` (``None``, one :class:`reach.render.textures.Texture` for all, or a length-N list of
textures / ``None``; the texture's RGB multiplies ``color``), a ``group`` name and an optional
explicit ``instance`` id per primitive (int32; by default the scene numbers primitives in
batch order, starting at ``Scene.id_offset``).

Texture coordinates (``uv``, metres on the surface, so textures are fixed to the surface):
quads: ``uv = (s + 1) |u|, (r + 1) |v|`` (origin at corner ``center - u - v``; seen from the side
``u x v`` points to, u runs right and v up); box faces: the two other local axes ``(i, j)`` with
``i x j`` = outward face normal, origin at the face corner; spheres/ellipsoids: longitude and
latitude times radius; capsules: angle around the axis times mean radius, distance along
``a -> b``; triangles: the hit's distance along the edges ``a -> b`` and ``a -> c``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

import numpy as np

__all__ = [
    "Label",
    "Primitives",
    "Quads",
    "Boxes",
    "Spheres",
    "Ellipsoids",
    "Capsules",
    "Triangles",
    "mesh_triangles",
    "PointLight",
    "DirectionalLight",
    "Scene",
]


class Label(IntEnum):
    """Per-pixel semantic label written into ``RenderResult.label`` (int16)."""

    BACKGROUND = 0  #: no hit, and the room itself (walls, floor, ceiling)
    ROOM = 0
    BODY = 1
    LEFT_HAND = 2
    RIGHT_HAND = 3
    HELD_OBJECT = 4
    FURNITURE = 5
    MARKER = 6
    RIG = 7  #: the chest camera rig


def _vec3(x, name: str, n: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,) and n is not None:
        a = np.broadcast_to(a, (n, 3))
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and a.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values")
    return np.ascontiguousarray(a, dtype=np.float32)


def _per_prim(x, name: str, n: int, dtype) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim == 0:
        a = np.broadcast_to(a, (n,))
    if a.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or shape ({n},), got {a.shape}")
    if np.issubdtype(dtype, np.floating) and not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values")
    return np.ascontiguousarray(a, dtype=dtype)


def _rotations(x, name: str, n: int) -> np.ndarray:
    if x is None:
        return np.broadcast_to(np.eye(3, dtype=np.float32), (n, 3, 3)).copy()
    a = np.asarray(x, dtype=np.float64)
    if a.shape == (3, 3):
        a = np.broadcast_to(a, (n, 3, 3))
    if a.shape != (n, 3, 3):
        raise ValueError(f"{name}: expected shape ({n}, 3, 3) or (3, 3), got {a.shape}")
    err = np.abs(np.einsum("nji,njk->nik", a, a) - np.eye(3)).max(initial=0.0)
    if err > 1e-4 or (n and np.any(np.linalg.det(a) < 0)):
        raise ValueError(f"{name}: rotations must be orthonormal with det +1 (max |R^T R - I| = {err:.2e})")
    return np.ascontiguousarray(a, dtype=np.float32)


class Primitives:
    """Base of the primitive batches: material and semantics for ``N`` primitives.

    Args (keyword-only in subclasses):
        label: int or (N,) ints (see :class:`Label`).
        color: (3,) or (N, 3) linear RGB albedo, 0..1.
        texture: None, a Texture for all, or a length-N sequence of Texture/None.
        group: free-form name of the batch (e.g. "room", "body", "left_hand").
        instance: None (scene assigns ids) or (N,) int32 ids written to ``RenderResult.instance``.
    """

    kind: ClassVar[str] = ""

    def __init__(self, n: int, *, label, color, texture, group: str, instance) -> None:
        self.n = int(n)
        self.label = _per_prim(label, "label", self.n, np.int16)
        self.color = _vec3(color, "color", self.n)
        if texture is None or callable(texture):
            self.textures = [texture] * self.n
        else:
            tex = list(texture)
            if len(tex) != self.n:
                raise ValueError(f"texture: expected None, a Texture or {self.n} entries, got {len(tex)}")
            for i, t in enumerate(tex):
                if t is not None and not callable(t):
                    raise ValueError(f"texture[{i}]: expected a Texture or None, got {type(t).__name__}")
            self.textures = tex
        self.group = str(group)
        self.instance = None if instance is None else _per_prim(instance, "instance", self.n, np.int32)

    def __len__(self) -> int:
        return self.n

    def bounding_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (centers (N, 3), radii (N,)) of spheres enclosing each primitive (metres)."""
        raise NotImplementedError

    def params(self) -> np.ndarray:
        """Return the geometry as a (K, N) float32 array (layout private to ``raycast``)."""
        raise NotImplementedError


class Quads(Primitives):
    """Oriented rectangles ``center + s*u + r*v`` with s, r in [-1, 1]; ``u ⟂ v`` (half-extents).

    Args: center, u, v: (N, 3) metres (world). Two-sided; the shading normal faces the viewer.
    """

    kind = "quads"

    def __init__(
        self, center, u, v, *, label=Label.ROOM, color=(0.7, 0.7, 0.7), texture=None, group: str = "", instance=None
    ) -> None:
        self.center = _vec3(center, "center")
        n = self.center.shape[0]
        self.u = _vec3(u, "u", n)
        self.v = _vec3(v, "v", n)
        lu = np.linalg.norm(self.u, axis=1)
        lv = np.linalg.norm(self.v, axis=1)
        if np.any(lu <= 0) or np.any(lv <= 0):
            raise ValueError("u, v: half-extent vectors must be non-zero")
        cos = np.abs(np.einsum("ni,ni->n", self.u, self.v)) / (lu * lv)
        if np.any(cos > 1e-4):
            raise ValueError(f"u, v: must be perpendicular (max |cos| = {cos.max():.2e})")
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        return self.center, np.sqrt((self.u**2).sum(1) + (self.v**2).sum(1))

    def params(self):
        lu = np.linalg.norm(self.u, axis=1, keepdims=True)
        lv = np.linalg.norm(self.v, axis=1, keepdims=True)
        nrm = np.cross(self.u, self.v)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        # center 0:3, unit u 3:6, unit v 6:9, normal 9:12, |u| 12, |v| 13
        return np.concatenate([self.center, self.u / lu, self.v / lv, nrm, lu, lv], 1).T.astype(np.float32)


class Boxes(Primitives):
    """Oriented boxes. Args: center (N, 3), half_size (N, 3) > 0 metres, rotation (N, 3, 3) or
    (3, 3) world_from_box (None: axis-aligned)."""

    kind = "boxes"

    def __init__(
        self,
        center,
        half_size,
        rotation=None,
        *,
        label=Label.FURNITURE,
        color=(0.6, 0.5, 0.4),
        texture=None,
        group: str = "",
        instance=None,
    ) -> None:
        self.center = _vec3(center, "center")
        n = self.center.shape[0]
        self.half_size = _vec3(half_size, "half_size", n)
        if np.any(self.half_size <= 0):
            raise ValueError("half_size: must be > 0")
        self.rotation = _rotations(rotation, "rotation", n)
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        return self.center, np.linalg.norm(self.half_size, axis=1)

    def params(self):
        # center 0:3, box axes as world vectors e0 3:6, e1 6:9, e2 9:12, half sizes 12:15
        r = self.rotation.transpose(0, 2, 1).reshape(self.n, 9)
        return np.concatenate([self.center, r, self.half_size], 1).T.astype(np.float32)


class Spheres(Primitives):
    """Spheres. Args: center (N, 3), radius (N,) or scalar, metres."""

    kind = "spheres"

    def __init__(
        self, center, radius, *, label=Label.ROOM, color=(0.7, 0.7, 0.7), texture=None, group: str = "", instance=None
    ) -> None:
        self.center = _vec3(center, "center")
        n = self.center.shape[0]
        self.radius = _per_prim(radius, "radius", n, np.float32)
        if np.any(self.radius <= 0):
            raise ValueError("radius: must be > 0")
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        return self.center, self.radius

    def params(self):
        return np.concatenate([self.center, self.radius[:, None]], 1).T.astype(np.float32)


class Ellipsoids(Primitives):
    """Oriented ellipsoids. Args: center (N, 3), radii (N, 3) > 0 metres (semi-axes along the
    local axes), rotation (N, 3, 3) or (3, 3) world_from_local (None: axis-aligned)."""

    kind = "ellipsoids"

    def __init__(
        self,
        center,
        radii,
        rotation=None,
        *,
        label=Label.BODY,
        color=(0.7, 0.7, 0.7),
        texture=None,
        group: str = "",
        instance=None,
    ) -> None:
        self.center = _vec3(center, "center")
        n = self.center.shape[0]
        self.radii = _vec3(radii, "radii", n)
        if np.any(self.radii <= 0):
            raise ValueError("radii: must be > 0")
        self.rotation = _rotations(rotation, "rotation", n)
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        return self.center, self.radii.max(1)

    def params(self):
        r = self.rotation.transpose(0, 2, 1).reshape(self.n, 9)
        return np.concatenate([self.center, r, self.radii], 1).T.astype(np.float32)


class Capsules(Primitives):
    """Capsules / tapered capsules (limbs, fingers). Args: a, b (N, 3) segment end points,
    radius (N,) or scalar at ``a``, radius_b (N,) at ``b`` (None: same as ``radius``), metres."""

    kind = "capsules"

    def __init__(
        self,
        a,
        b,
        radius,
        radius_b=None,
        *,
        label=Label.BODY,
        color=(0.7, 0.7, 0.7),
        texture=None,
        group: str = "",
        instance=None,
    ) -> None:
        self.a = _vec3(a, "a")
        n = self.a.shape[0]
        self.b = _vec3(b, "b", n)
        self.radius = _per_prim(radius, "radius", n, np.float32)
        self.radius_b = self.radius.copy() if radius_b is None else _per_prim(radius_b, "radius_b", n, np.float32)
        if np.any(self.radius <= 0) or np.any(self.radius_b <= 0):
            raise ValueError("radius, radius_b: must be > 0")
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        half = 0.5 * np.linalg.norm(self.b - self.a, axis=1)
        return 0.5 * (self.a + self.b), half + np.maximum(self.radius, self.radius_b)

    def params(self):
        return np.concatenate([self.a, self.b, self.radius[:, None], self.radius_b[:, None]], 1).T.astype(np.float32)


class Triangles(Primitives):
    """Triangles of a closed mesh (a hand). Args: a, b, c (N, 3) corners, counter-clockwise seen
    from outside, metres; normals (N, 3, 3) unit normals at a, b, c (None: each face's own, flat
    shading). :func:`mesh_triangles` builds them from vertices and faces."""

    kind = "triangles"

    def __init__(
        self,
        a,
        b,
        c,
        normals=None,
        *,
        label=Label.BODY,
        color=(0.7, 0.7, 0.7),
        texture=None,
        group: str = "",
        instance=None,
    ) -> None:
        self.a = _vec3(a, "a")
        n = self.a.shape[0]
        self.b, self.c = _vec3(b, "b", n), _vec3(c, "c", n)
        face = np.cross(self.b - self.a, self.c - self.a)
        area2 = np.linalg.norm(face, axis=1)
        if np.any(~(area2 > 0)):
            raise ValueError(f"a, b, c: triangle {int(np.argmin(area2))} is degenerate (zero area)")
        if normals is None:
            self.normals = np.repeat((face / area2[:, None])[:, None], 3, axis=1)
        else:
            nv = np.asarray(normals, float)
            if nv.shape != (n, 3, 3) or not np.all(np.isfinite(nv)):
                raise ValueError(f"normals: expected finite shape ({n}, 3, 3), got {nv.shape}")
            self.normals = nv / np.maximum(np.linalg.norm(nv, axis=2, keepdims=True), 1e-12)
        super().__init__(n, label=label, color=color, texture=texture, group=group, instance=instance)

    def bounding_spheres(self):
        centre = (self.a + self.b + self.c) / 3
        r = np.max([np.linalg.norm(v - centre, axis=1) for v in (self.a, self.b, self.c)], axis=0)
        return centre, r

    def params(self):
        return np.concatenate([self.a, self.b - self.a, self.c - self.a, self.normals.reshape(self.n, 9)], 1).T.astype(
            np.float32
        )


def mesh_triangles(vertices, faces, **kwargs) -> Triangles:
    """:class:`Triangles` of a mesh, ``vertices (V, 3)`` metres and ``faces (F, 3)`` int indices
    (counter-clockwise seen from outside), smooth-shaded with area-weighted vertex normals;
    ``kwargs`` go to :class:`Triangles` (``color`` may be per face)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"vertices, faces: expected (V, 3) and (F, 3), got {v.shape} and {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces: indices must lie in 0..{len(v) - 1}")
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 x area
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], face_n)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
    return Triangles(v[f[:, 0]], v[f[:, 1]], v[f[:, 2]], vn[f], **kwargs)


@dataclass(frozen=True)
class PointLight:
    """Point light: irradiance ``intensity * color / d**2`` at distance d (metres)."""

    position: tuple[float, float, float]
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0

    def __post_init__(self):
        p = np.asarray(self.position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"position: expected a finite (3,) vector, got {p.shape}")
        if np.asarray(self.color, dtype=float).shape != (3,):
            raise ValueError(f"color: expected shape (3,), got {np.asarray(self.color).shape}")


@dataclass(frozen=True)
class DirectionalLight:
    """Directional light travelling along ``direction`` (world); irradiance ``intensity * color``."""

    direction: tuple[float, float, float]
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0

    def __post_init__(self):
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ValueError(f"direction: expected a finite non-zero (3,) vector, got {d}")
        if np.asarray(self.color, dtype=float).shape != (3,):
            raise ValueError(f"color: expected shape (3,), got {np.asarray(self.color).shape}")


@dataclass(frozen=True)
class Scene:
    """Primitive batches + lighting.

    Args:
        primitives: sequence of primitive batches (any mix of types, several per type allowed).
        lights: 0-3 (or more) PointLight / DirectionalLight.
        ambient: scalar or (3,) RGB ambient irradiance added to every lit point.
        background: (3,) linear RGB of rays that hit nothing.
        id_offset: first instance id given to primitives without explicit ``instance``.
    """

    primitives: Sequence[Primitives] = ()
    lights: Sequence[PointLight | DirectionalLight] = ()
    ambient: float | tuple[float, float, float] = 0.25
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    id_offset: int = 0

    def __post_init__(self):
        for i, p in enumerate(self.primitives):
            if not isinstance(p, Primitives):
                raise ValueError(f"primitives[{i}]: expected a Primitives batch, got {type(p).__name__}")
        for i, l in enumerate(self.lights):
            if not isinstance(l, (PointLight, DirectionalLight)):
                raise ValueError(f"lights[{i}]: expected PointLight or DirectionalLight, got {type(l).__name__}")
        amb = np.asarray(self.ambient, dtype=float)
        if amb.shape not in ((), (3,)):
            raise ValueError(f"ambient: expected a scalar or shape (3,), got {amb.shape}")
        if np.asarray(self.background, dtype=float).shape != (3,):
            raise ValueError(f"background: expected shape (3,), got {np.asarray(self.background).shape}")

    def instance_ids(self) -> list[np.ndarray]:
        """Instance ids (int32) of each batch, in ``primitives`` order."""
        out, nxt = [], int(self.id_offset)
        for p in self.primitives:
            if p.instance is not None:
                out.append(p.instance)
            else:
                out.append(np.arange(nxt, nxt + p.n, dtype=np.int32))
            nxt += p.n
        return out

    def group_of(self, instance_id: int) -> str:
        """Group name of the batch holding primitive ``instance_id`` (KeyError if absent)."""
        for p, ids in zip(self.primitives, self.instance_ids()):
            if np.any(ids == instance_id):
                return p.group
        raise KeyError(instance_id)
