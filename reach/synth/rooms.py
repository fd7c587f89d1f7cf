"""Rooms of the synthetic twin: furniture, surfaces, props, ceiling ArUco markers, room-camera
mounts and lights, as plain dataclasses/arrays (renderer-agnostic).

Frames and conventions
----------------------
* World frame: metres, z up, floor at z = 0, the room spans ``[0, size_x] x [0, size_y]``.
* Furniture local frame: x along the width, y along the depth with the *front* face at
  ``+depth/2`` (outward normal = ``R @ [0, 1, 0]``), z up from the floor. ``yaw`` rotates it
  about world z.
* :class:`Box`: ``centre (3,)``, full extents ``size (3,)`` along its local axes, ``R (3, 3)``
  world-from-box rotation.
* :class:`Quad`: ``corners (4, 3)`` ordered counter-clockwise when seen from the side the
  ``normal`` points to (walls/floor/ceiling: from inside the room).
* Camera mounts: ``R``, ``t`` are cam_from_world (``x_cam = R @ x_world + t``), OpenCV camera
  frame (x right, y down, z forward). Intrinsics are chosen by the integrator.
* Ceiling ArUco markers (``DICT_4X4_50``): each marker lies on the ceiling plane facing down.
  ``corners (4, 3)`` are, in this order, the marker bitmap's top-left, top-right,
  bottom-right and bottom-left corners (the bitmap of ``cv2.aruco.generateImageMarker`` has
  row 0 at the top) — exactly the order in which ``cv2.aruco.ArucoDetector.detectMarkers``
  returns the corners of that marker in an image of a camera looking up at it. Seen from
  below (projected into an upward-looking camera) the polygon TL->TR->BR->BL runs clockwise
  on the screen (x right, y down), i.e. its shoelace area in pixel coordinates is positive.
  A bitmap pixel at normalised position ``(u, v)`` in ``[0, 1]^2`` (u right, v down) sits at
  ``TL + u (TR - TL) + v (BL - TL)``. The marker frame ``R_world_from_marker`` has x from TL
  to TR, y from BL to TL and z = x cross y pointing down (towards the room), matching
  OpenCV's marker object points ``(-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Box",
    "Quad",
    "Ellipsoid",
    "Target",
    "Furniture",
    "Prop",
    "Marker",
    "CameraMount",
    "Light",
    "Room",
    "LAYOUTS",
    "MATERIAL_COLOURS",
    "make_room",
    "make_rooms",
    "look_at",
    "select_cameras",
    "yaw_matrix",
    "box_contains",
]


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation ``(3, 3)`` about world z by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Box:
    """Oriented box: ``centre (3,)`` (m, world), full ``size (3,)`` along the local axes,
    ``R (3, 3)`` world-from-box; ``kind`` is the semantic type of its furniture."""

    name: str
    kind: str
    centre: np.ndarray
    size: np.ndarray
    R: np.ndarray
    material: str

    def corners(self) -> np.ndarray:
        """The 8 corners ``(8, 3)`` in world coordinates."""
        s = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
        return self.centre + (s * self.size) @ self.R.T

    def pose(self) -> np.ndarray:
        """World-from-box ``(4, 4)``."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.centre
        return T


def box_contains(box: Box, points, margin: float = 0.0) -> np.ndarray:
    """Whether ``points (..., 3)`` lie inside ``box`` grown by ``margin`` (m); bool ``(...)``."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points: expected shape (..., 3), got {p.shape}")
    loc = (p - box.centre) @ box.R
    return np.all(np.abs(loc) <= box.size / 2 + margin, axis=-1)


def markers_in_view(
    room: Room,
    cam_from_world: np.ndarray,
    half_fov_deg: float,
    *,
    margin_deg: float = 7.5,
    min_size_rad: float = 0.1,
) -> np.ndarray:
    """Which ceiling markers a camera sees by geometry alone: ``(T, M)`` bool for poses
    ``cam_from_world (T, 4, 4)`` (OpenCV frame) and ``room.markers``. Seen: the marker's centre
    lies within ``half_fov_deg - margin_deg`` of the optical axis (a fisheye's rim compresses
    markers past reading), it looks at least ``min_size_rad`` large (edge / distance × the square
    root of its foreshortening ``|cos|`` of the viewing angle to its normal), and no furniture
    box cuts the line of sight (the person and moving props are not tested). The defaults are
    fitted to what the annotation's detector reads in the twin's 384-px, 175° chest frames: it
    reads 70-80 % of the markers they admit, and those it reads at a wider angle or smaller
    size than they admit are few (``tests/synth/test_protocol.py``)."""
    T = np.asarray(cam_from_world, dtype=np.float64)
    R, t = T[:, :3, :3], T[:, :3, 3]
    centres = -np.einsum("tji,tj->ti", R, t)  # (T, 3) camera centres
    mc = np.stack([m.centre for m in room.markers])  # (M, 3)
    normals = np.stack([m.R_world_from_marker[:, 2] for m in room.markers])
    sizes = np.array([m.size for m in room.markers])
    d = mc[None] - centres[:, None]  # (T, M, 3) camera -> marker
    dist = np.linalg.norm(d, axis=-1)
    cos_axis = np.einsum("tmk,tk->tm", d, R[:, 2, :]) / dist  # optical axis = row 2 of R in world
    foreshortening = np.abs(np.einsum("tmk,mk->tm", d, normals)) / dist
    seen = cos_axis >= np.cos(np.radians(half_fov_deg - margin_deg))
    seen &= sizes[None] / dist * np.sqrt(foreshortening) >= min_size_rad
    for box in room.boxes:  # slab test of the segment centre -> marker in the box frame
        o = (centres - box.centre) @ box.R  # (T, 3)
        v = np.einsum("tmk,kj->tmj", d, box.R)  # (T, M, 3)
        half = box.size / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (-half - o[:, None]) / v
            b = (half - o[:, None]) / v
        lo = np.nanmax(np.where(np.isnan(a), -np.inf, np.minimum(a, b)), axis=-1)
        hi = np.nanmin(np.where(np.isnan(a), np.inf, np.maximum(a, b)), axis=-1)
        inside_slabs = np.all((np.abs(v) > 1e-12) | (np.abs(o[:, None]) <= half), axis=-1)
        seen &= ~(inside_slabs & (lo <= hi) & (hi > 0.0) & (lo < 1.0))
    return seen


@dataclass(frozen=True)
class Quad:
    """Planar rectangle ``corners (4, 3)`` (counter-clockwise seen along -normal),
    ``normal (3,)`` unit, textured with ``material``."""

    name: str
    kind: str
    corners: np.ndarray
    normal: np.ndarray
    material: str


@dataclass(frozen=True)
class Ellipsoid:
    """``centre (3,)``, ``axes (3, 3)`` world rotation (columns = semi-axis directions),
    ``radii (3,)`` semi-axes (m)."""

    name: str
    kind: str
    centre: np.ndarray
    axes: np.ndarray
    radii: np.ndarray
    material: str


@dataclass(frozen=True)
class Target:
    """Interaction target of a furniture piece.

    ``position (3,)`` world point (m) that a hand touches / a body part goes to,
    ``normal (3,)`` unit approach direction (pointing from the furniture towards where the
    person comes from), ``yaw`` heading the person faces when using it (rad),
    ``kind`` e.g. 'book_slot', 'seat', 'wipe_area', 'remote_rest', 'screen', 'handle',
    'cup_slot', 'shelf', 'fold_spot', 'place'; ``extent (3,)`` half extents of an area target
    (zeros for points).
    """

    name: str
    kind: str
    furniture: str
    position: np.ndarray
    normal: np.ndarray
    yaw: float
    extent: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Furniture:
    """A piece of furniture: its boxes (all solid parts), decoration ellipsoids and targets.

    ``centre (3,)`` floor-level centre, ``size (3,)`` overall extents, ``yaw`` (rad)."""

    name: str
    kind: str
    centre: np.ndarray
    size: np.ndarray
    yaw: float
    boxes: tuple[Box, ...]
    targets: dict
    quads: tuple[Quad, ...] = ()


@dataclass(frozen=True)
class Prop:
    """A movable object at its initial rest pose.

    ``shape``: 'box' (``size`` = full extents along local x, y, z) or 'capsule' (axis along
    local z, radius ``size[0] / 2``, total length ``size[2]`` including the caps).
    ``pose (4, 4)`` world-from-object. Hinged props (the fridge door and its handle) carry
    ``hinge_point (3,)`` and ``hinge_axis (3,)``; opening by angle a rotates them by
    ``a`` about that axis (right-hand rule)."""

    name: str
    kind: str
    shape: str
    size: np.ndarray
    pose: np.ndarray
    material: str
    hinge_point: np.ndarray | None = None
    hinge_axis: np.ndarray | None = None


@dataclass(frozen=True)
class Marker:
    """Ceiling ArUco marker (``DICT_4X4_50`` id ``marker_id``), ``size`` edge length (m),
    ``centre (3,)``, ``corners (4, 3)`` TL, TR, BR, BL (see module docstring),
    ``R_world_from_marker (3, 3)``."""

    marker_id: int
    size: float
    centre: np.ndarray
    corners: np.ndarray
    R_world_from_marker: np.ndarray


@dataclass(frozen=True)
class CameraMount:
    """Room camera: ``name``, ``kind`` ('ceiling_corner', 'ceiling_wall', 'wall'),
    cam_from_world ``R (3, 3)``, ``t (3,)`` (OpenCV), ``position (3,)`` centre (m),
    ``look_at (3,)`` the point on its optical axis it was aimed at."""

    name: str
    kind: str
    R: np.ndarray
    t: np.ndarray
    position: np.ndarray
    look_at: np.ndarray


@dataclass(frozen=True)
class Light:
    """Point light at ``position (3,)`` with relative ``intensity`` and linear RGB
    ``colour (3,)``."""

    name: str
    kind: str
    position: np.ndarray
    intensity: float
    colour: np.ndarray


@dataclass(frozen=True)
class Room:
    """A furnished room. ``size (3,)`` = (x extent, y extent, ceiling height) in m.

    ``cameras`` holds the 16 mounts in the default selection order (4 ceiling corners, 4
    ceiling mid-wall, 8 wall cameras at 0.9-1.4 m); see :func:`select_cameras`."""

    name: str
    layout: int
    seed: int
    size: np.ndarray
    surfaces: tuple[Quad, ...]
    furniture: tuple[Furniture, ...]
    decorations: tuple[Ellipsoid, ...]
    props: tuple[Prop, ...]
    markers: tuple[Marker, ...]
    cameras: tuple[CameraMount, ...]
    lights: tuple[Light, ...]

    @property
    def centre(self) -> np.ndarray:
        """Centre of the floor area at 1.0 m height."""
        return np.array([self.size[0] / 2, self.size[1] / 2, 1.0])

    @property
    def area(self) -> float:
        return float(self.size[0] * self.size[1])

    @property
    def boxes(self) -> tuple[Box, ...]:
        return tuple(b for f in self.furniture for b in f.boxes)

    def get(self, name: str) -> Furniture:
        for f in self.furniture:
            if f.name == name:
                return f
        raise KeyError(f"room {self.name!r} has no furniture {name!r}")

    def of_kind(self, kind: str) -> list[Furniture]:
        return [f for f in self.furniture if f.kind == kind]

    def targets(self, kind: str | None = None) -> list[Target]:
        out = [t for f in self.furniture for t in f.targets.values()]
        return [t for t in out if kind is None or t.kind == kind]


#: Base colours (linear RGB) of the material names used by the rooms; the integrator maps
#: names to procedural textures and may use these as their mean colour.
MATERIAL_COLOURS: dict[str, tuple[float, float, float]] = {
    "wall_plaster_cream": (0.78, 0.74, 0.64), "wall_plaster_grey": (0.62, 0.63, 0.64),
    "wall_wallpaper_stripes": (0.70, 0.66, 0.58), "wall_wallpaper_floral": (0.66, 0.70, 0.62),
    "floor_oak_planks": (0.52, 0.36, 0.22), "floor_tiles_grey": (0.45, 0.45, 0.46),
    "floor_walnut_parquet": (0.36, 0.24, 0.15),
    "ceiling_plaster_white": (0.90, 0.90, 0.88),
    "wood_birch": (0.78, 0.66, 0.48), "wood_walnut": (0.38, 0.25, 0.16),
    "wood_white_laminate": (0.85, 0.85, 0.82), "wood_oak": (0.58, 0.42, 0.27),
    "fabric_grey_weave": (0.40, 0.41, 0.43), "fabric_blue_weave": (0.20, 0.28, 0.45),
    "fabric_green_corduroy": (0.25, 0.38, 0.26),
    "book_spines_mixed": (0.50, 0.30, 0.25), "book_cover_red": (0.60, 0.12, 0.10),
    "book_cover_blue": (0.12, 0.22, 0.55), "book_cover_green": (0.15, 0.45, 0.22),
    "tv_bezel_black": (0.03, 0.03, 0.03), "tv_screen": (0.05, 0.06, 0.08),
    "metal_brushed": (0.60, 0.60, 0.62), "fridge_white": (0.88, 0.88, 0.86),
    "plastic_black": (0.05, 0.05, 0.05), "glass_shelf": (0.70, 0.78, 0.78),
    "rug_wool_pattern": (0.55, 0.25, 0.22), "rug_wool_geometric": (0.30, 0.35, 0.50),
    "cloth_terry_yellow": (0.85, 0.70, 0.20), "garment_cotton_red": (0.70, 0.15, 0.15),
    "garment_cotton_blue": (0.15, 0.30, 0.70), "garment_cotton_white": (0.88, 0.88, 0.86),
    "ceramic_white": (0.92, 0.92, 0.90), "ceramic_teal": (0.15, 0.50, 0.50),
    "plush_brown": (0.45, 0.30, 0.18), "plush_pink": (0.85, 0.55, 0.60),
    "lamp_shade_paper": (0.92, 0.88, 0.75),
}  # fmt: skip


# --------------------------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------------------------


class _Frame:
    """Furniture local frame helper: local (x, y, z) -> world."""

    def __init__(self, centre_xy, yaw: float):
        self.o = np.array([centre_xy[0], centre_xy[1], 0.0])
        self.R = yaw_matrix(yaw)
        self.yaw = float(yaw)

    def p(self, x, y, z) -> np.ndarray:
        return self.o + self.R @ np.array([x, y, z], dtype=np.float64)

    def d(self, x, y, z) -> np.ndarray:
        return self.R @ np.array([x, y, z], dtype=np.float64)

    def box(self, name, kind, x, y, z, sx, sy, sz, material, extra_yaw: float = 0.0) -> Box:
        """Box whose *local* centre is (x, y, z) and extents (sx, sy, sz)."""
        return Box(
            name=name,
            kind=kind,
            centre=self.p(x, y, z),
            size=np.array([sx, sy, sz]),
            R=self.R @ yaw_matrix(extra_yaw),
            material=material,
        )

    def pose(self, x, y, z, R_local=None) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.R if R_local is None else self.R @ R_local
        T[:3, 3] = self.p(x, y, z)
        return T

    @property
    def front(self) -> np.ndarray:
        return self.d(0, 1, 0)

    @property
    def facing_yaw(self) -> float:
        """Heading of a person facing the front of this piece (looking along -front)."""
        f = -self.front
        return float(np.arctan2(f[1], f[0]))


def _target(name, kind, fr: _Frame, furniture, local_xyz, normal=None, yaw=None, extent=(0, 0, 0)):
    n = fr.front if normal is None else np.asarray(normal, dtype=np.float64)
    return Target(
        name=name,
        kind=kind,
        furniture=furniture,
        position=fr.p(*local_xyz),
        normal=n / np.linalg.norm(n),
        yaw=fr.facing_yaw if yaw is None else float(yaw),
        extent=np.asarray(extent, dtype=np.float64),
    )


def _cabinet(fr: _Frame, name, kind, width, depth, height, material, shelves, board=0.02, back_material=None):
    """Open-front cabinet (sides, back, top, bottom, shelf boards with top faces at
    ``shelves``). Local frame: x width, y depth (front at +depth/2), z up from the floor."""
    b = board
    m2 = back_material or material
    parts = [
        fr.box(f"{name}_side_l", kind, -width / 2 + b / 2, 0, height / 2, b, depth, height, material),
        fr.box(f"{name}_side_r", kind, width / 2 - b / 2, 0, height / 2, b, depth, height, material),
        fr.box(f"{name}_back", kind, 0, -depth / 2 + b / 2, height / 2, width - 2 * b, b, height, m2),
        fr.box(f"{name}_top", kind, 0, b / 2, height - b / 2, width - 2 * b, depth - b, b, material),
    ]
    for i, top in enumerate(shelves):
        parts.append(fr.box(f"{name}_shelf{i}", kind, 0, b / 2, top - b / 2, width - 2 * b, depth - b, b, material))
    return parts


# --------------------------------------------------------------------------------------------
# furniture builders (each returns a Furniture and the props it holds)
# --------------------------------------------------------------------------------------------


def _bookshelf(name, xy, yaw, rng, width=1.1, depth=0.32, height=1.9, material="wood_birch"):
    fr = _Frame(xy, yaw)
    shelves = [0.08, 0.46, 0.84, 1.22, 1.60]
    boxes = _cabinet(fr, name, "bookshelf", width, depth, height, material, shelves)
    targets, props = {}, {}
    inner = width - 0.04
    book_levels = [2, 3, 1]  # shelf indices holding a removable book (0.84 m, 1.22 m, 0.46 m)
    covers = ["book_cover_red", "book_cover_blue", "book_cover_green"]
    for k, lev in enumerate(book_levels):
        top = shelves[lev]
        bh = float(rng.uniform(0.21, 0.25))
        bt = float(rng.uniform(0.028, 0.040))
        bd = 0.17
        x = float(rng.uniform(-inner / 2 + 0.25, inner / 2 - 0.25))
        y = depth / 2 - 0.015 - bd / 2
        z = top + bh / 2 + 0.001
        props[f"book_{k}"] = Prop(
            name=f"book_{k}",
            kind="book",
            shape="box",
            size=np.array([bt, bd, bh]),
            pose=fr.pose(x, y, z),
            material=covers[k],
        )
        targets[f"book_slot_{k}"] = _target(f"book_slot_{k}", "book_slot", fr, name, (x, y, z))
        # static book blocks either side of the removable book
        gap = 0.012
        left_w = x - bt / 2 - gap - (-inner / 2)
        right_w = inner / 2 - (x + bt / 2 + gap)
        for side, w0, sgn in (("a", left_w, -1.0), ("b", right_w, 1.0)):
            w = w0 * float(rng.uniform(0.55, 0.9))
            cx = x + sgn * (bt / 2 + gap + w / 2)  # block leaning against the removable book
            hh = float(rng.uniform(0.18, 0.27))
            boxes.append(fr.box(f"{name}_books{k}{side}", "books", cx, y, top + hh / 2, w, bd, hh, "book_spines_mixed"))
    for lev in (0, 4):  # other shelves: one block each
        top = shelves[lev]
        hh = float(rng.uniform(0.20, 0.28))
        w = float(rng.uniform(0.4, 0.7)) * inner
        boxes.append(
            fr.box(
                f"{name}_books_l{lev}",
                "books",
                -inner / 2 + w / 2 + 0.01,
                depth / 2 - 0.015 - 0.085,
                top + hh / 2,
                w,
                0.17,
                hh,
                "book_spines_mixed",
            )
        )
    targets["stand"] = _target("stand", "stand", fr, name, (0, depth / 2 + 0.45, 0))
    f = Furniture(
        name=name,
        kind="bookshelf",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    )
    return f, list(props.values())


def _sofa(name, xy, yaw, width=2.0, depth=0.9, material="fabric_grey_weave"):
    fr = _Frame(xy, yaw)
    seat_h, back_h, arm_w = 0.42, 0.86, 0.18
    back_d = 0.24
    boxes = [
        fr.box(f"{name}_seat", "sofa", 0, back_d / 2, seat_h / 2, width - 2 * arm_w, depth - back_d, seat_h, material),
        fr.box(f"{name}_back", "sofa", 0, -depth / 2 + back_d / 2, back_h / 2, width, back_d, back_h, material),
        fr.box(
            f"{name}_arm_l", "sofa", -width / 2 + arm_w / 2, back_d / 2, 0.31, arm_w, depth - back_d, 0.62, material
        ),
        fr.box(f"{name}_arm_r", "sofa", width / 2 - arm_w / 2, back_d / 2, 0.31, arm_w, depth - back_d, 0.62, material),
    ]
    targets = {}
    for k, x in enumerate((-0.42, 0.42)):
        # seat surface point below the pelvis; the person faces away from the backrest
        targets[f"seat_{k}"] = _target(
            f"seat_{k}", "seat", fr, name, (x, 0.07, seat_h), yaw=float(np.arctan2(fr.front[1], fr.front[0]))
        )
    f = Furniture(
        name=name,
        kind="sofa",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, back_h]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    )
    return f


def _low_table(name, xy, yaw, rng, width=1.1, depth=0.6, height=0.42, material="wood_walnut"):
    fr = _Frame(xy, yaw)
    t = 0.04
    boxes = [fr.box(f"{name}_top", "low_table", 0, 0, height - t / 2, width, depth, t, material)]
    for i, (sx, sy) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
        boxes.append(
            fr.box(
                f"{name}_leg{i}",
                "low_table",
                sx * (width / 2 - 0.05),
                sy * (depth / 2 - 0.05),
                (height - t) / 2,
                0.05,
                0.05,
                height - t,
                material,
            )
        )
    x = float(rng.uniform(-0.25, 0.25))
    y = float(rng.uniform(-0.1, 0.1))
    size = np.array([0.05, 0.17, 0.022])
    ryaw = float(rng.uniform(-0.4, 0.4))
    remote = Prop(
        name="remote",
        kind="remote",
        shape="box",
        size=size,
        pose=fr.pose(x, y, height + size[2] / 2 + 0.001, yaw_matrix(ryaw)),
        material="plastic_black",
    )
    targets = {
        "remote_rest": _target(
            "remote_rest", "remote_rest", fr, name, (x, y, height + size[2] / 2 + 0.001), normal=(0, 0, 1)
        ),
        "top": _target("top", "place", fr, name, (0, 0, height), normal=(0, 0, 1), extent=(width / 2, depth / 2, 0)),
    }
    f = Furniture(
        name=name,
        kind="low_table",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    )
    return f, [remote]


def _tv(name, xy, yaw, material="wood_white_laminate"):
    fr = _Frame(xy, yaw)
    sw, sd, sh = 1.6, 0.42, 0.5
    tw, td, th = 1.23, 0.06, 0.72
    z0 = sh + 0.06
    boxes = [
        fr.box(f"{name}_stand", "tv_stand", 0, 0, sh / 2, sw, sd, sh, material),
        fr.box(f"{name}_foot", "tv", 0, -0.05, sh + 0.03, 0.3, 0.2, 0.06, "plastic_black"),
        fr.box(f"{name}_panel", "tv", 0, -0.05, z0 + th / 2, tw, td, th, "tv_bezel_black"),
    ]
    yf = -0.05 + td / 2 + 0.002
    m = 0.02
    corners = np.stack(
        [
            fr.p(-tw / 2 + m, yf, z0 + m),
            fr.p(tw / 2 - m, yf, z0 + m),
            fr.p(tw / 2 - m, yf, z0 + th - m),
            fr.p(-tw / 2 + m, yf, z0 + th - m),
        ]
    )
    screen = Quad(name=f"{name}_screen", kind="tv_screen", corners=corners, normal=fr.front, material="tv_screen")
    targets = {"screen": _target("screen", "screen", fr, name, (0, yf, z0 + th / 2), extent=(tw / 2, 0, th / 2))}
    return Furniture(
        name=name,
        kind="tv",
        centre=fr.p(0, 0, 0),
        size=np.array([sw, sd, z0 + th]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
        quads=(screen,),
    )


def _dining(
    name,
    xy,
    yaw,
    rng,
    width=1.6,
    depth=0.9,
    height=0.74,
    chairs=("back", "left", "right"),
    material="wood_oak",
    chair_material="wood_walnut",
):
    """Dining table; its front (+y local) long side is kept free for wiping."""
    fr = _Frame(xy, yaw)
    t = 0.04
    boxes = [fr.box(f"{name}_top", "dining_table", 0, 0, height - t / 2, width, depth, t, material)]
    for i, (sx, sy) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
        boxes.append(
            fr.box(
                f"{name}_leg{i}",
                "dining_table",
                sx * (width / 2 - 0.06),
                sy * (depth / 2 - 0.06),
                (height - t) / 2,
                0.06,
                0.06,
                height - t,
                material,
            )
        )
    cs = 0.44
    spots = []
    if "back" in chairs:
        spots += [(-width / 4, -depth / 2 - 0.22, 0.0), (width / 4, -depth / 2 - 0.22, 0.0)]
    if "left" in chairs:
        spots.append((-width / 2 - 0.22, 0.0, np.pi / 2))
    if "right" in chairs:
        spots.append((width / 2 + 0.22, 0.0, -np.pi / 2))
    for i, (cx, cy, cyaw) in enumerate(spots):
        # seat block and backrest; the backrest is on the side away from the table
        R = yaw_matrix(cyaw)
        back_off = R @ np.array([0, -cs / 2 + 0.02, 0])
        boxes.append(
            fr.box(f"{name}_chair{i}_seat", "chair", cx, cy, 0.23, cs, cs, 0.46, chair_material, extra_yaw=cyaw)
        )
        bo = np.array([cx, cy, 0]) + back_off
        boxes.append(
            fr.box(
                f"{name}_chair{i}_back",
                "chair",
                bo[0],
                bo[1],
                0.46 + 0.22,
                cs,
                0.04,
                0.44,
                chair_material,
                extra_yaw=cyaw,
            )
        )
    cloth_x = float(rng.uniform(-0.35, 0.05))
    cloth = Prop(
        name="cloth",
        kind="cloth",
        shape="box",
        size=np.array([0.26, 0.20, 0.012]),
        pose=fr.pose(cloth_x, depth / 2 - 0.22, height + 0.0065, yaw_matrix(rng.uniform(-0.3, 0.3))),
        material="cloth_terry_yellow",
    )
    targets = {
        "wipe_area": _target(
            "wipe_area", "wipe_area", fr, name, (0, depth / 2 - 0.24, height), extent=(width / 2 - 0.15, 0.10, 0)
        ),
        "cup_place": _target(
            "cup_place", "place", fr, name, (float(rng.uniform(-0.3, 0.3)), depth / 2 - 0.2, height), normal=fr.front
        ),
        "stand": _target("stand", "stand", fr, name, (0, depth / 2 + 0.4, 0)),
    }
    return Furniture(
        name=name,
        kind="dining_table",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    ), [cloth]


def _fridge(name, xy, yaw, rng, width=0.7, depth=0.68, height=1.8):
    """Open-front fridge cabinet + a door hinged at its right front edge (seen from the front;
    local -x) that opens outwards, and a vertical bar handle near the left edge."""
    fr = _Frame(xy, yaw)
    shelves = [0.06, 0.5, 0.88, 1.26]
    boxes = _cabinet(fr, name, "fridge", width, depth, height, "fridge_white", shelves[:1], board=0.04)
    for i, top in enumerate(shelves[1:]):
        boxes.append(
            fr.box(f"{name}_glass{i}", "fridge", 0, 0.02, top - 0.005, width - 0.08, depth - 0.08, 0.01, "glass_shelf")
        )
    door_t = 0.05
    hinge = fr.p(-width / 2, depth / 2, 0)
    axis = np.array([0.0, 0.0, 1.0])
    door = Prop(
        name=f"{name}_door",
        kind="door",
        shape="box",
        size=np.array([width, door_t, height]),
        pose=fr.pose(0, depth / 2 + door_t / 2, height / 2),
        material="fridge_white",
        hinge_point=hinge,
        hinge_axis=axis,
    )
    hz = 1.05
    hx = width / 2 - 0.07
    hy = depth / 2 + door_t + 0.045
    handle = Prop(
        name=f"{name}_handle",
        kind="handle",
        shape="box",
        size=np.array([0.024, 0.024, 0.36]),
        pose=fr.pose(hx, hy, hz),
        material="metal_brushed",
        hinge_point=hinge,
        hinge_axis=axis,
    )
    props = [door, handle]
    targets = {"handle": _target("handle", "handle", fr, name, (hx, hy, hz), extent=(0.012, 0.012, 0.18))}
    cup_mats = ["ceramic_white", "ceramic_teal"]
    for k in range(2):
        x = (-0.14 if k == 0 else 0.12) + float(rng.uniform(-0.03, 0.03))
        top = shelves[3]
        z = top + 0.05 + 0.001
        y = depth / 2 - 0.13
        props.append(
            Prop(
                name=f"cup_{k}",
                kind="cup",
                shape="capsule",
                size=np.array([0.08, 0.08, 0.10]),
                pose=fr.pose(x, y, z),
                material=cup_mats[k],
            )
        )
        targets[f"cup_slot_{k}"] = _target(f"cup_slot_{k}", "cup_slot", fr, name, (x, y, z))
    return Furniture(
        name=name,
        kind="fridge",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    ), props


def _wardrobe(name, xy, yaw, width=1.2, depth=0.58, height=2.0, material="wood_white_laminate"):
    fr = _Frame(xy, yaw)
    shelves = [0.05, 0.42, 1.08, 1.62]
    boxes = _cabinet(fr, name, "wardrobe", width, depth, height, material, shelves)
    boxes.append(fr.box(f"{name}_rail", "wardrobe", 0, 0, 1.52, width - 0.04, 0.02, 0.02, "metal_brushed"))
    targets = {
        "shelf": _target(
            "shelf", "shelf", fr, name, (0.0, depth / 2 - 0.22, shelves[2]), extent=(width / 2 - 0.1, 0.15, 0)
        )
    }
    return Furniture(
        name=name,
        kind="wardrobe",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets=targets,
    )


def _desk(name, xy, yaw, width=1.2, depth=0.6, height=0.74, material="wood_oak"):
    fr = _Frame(xy, yaw)
    boxes = [
        fr.box(f"{name}_top", "desk", 0, 0, height - 0.02, width, depth, 0.04, material),
        fr.box(
            f"{name}_side_l", "desk", -width / 2 + 0.02, 0, (height - 0.04) / 2, 0.04, depth, height - 0.04, material
        ),
        fr.box(
            f"{name}_side_r", "desk", width / 2 - 0.02, 0, (height - 0.04) / 2, 0.04, depth, height - 0.04, material
        ),
        fr.box(
            f"{name}_lamp_base",
            "desk_light",
            width / 2 - 0.2,
            -depth / 2 + 0.15,
            height + 0.015,
            0.15,
            0.15,
            0.03,
            "metal_brushed",
        ),
        fr.box(
            f"{name}_lamp_pole",
            "desk_light",
            width / 2 - 0.2,
            -depth / 2 + 0.15,
            height + 0.23,
            0.02,
            0.02,
            0.4,
            "metal_brushed",
        ),
        fr.box(
            f"{name}_lamp_shade",
            "desk_light",
            width / 2 - 0.2,
            -depth / 2 + 0.24,
            height + 0.44,
            0.18,
            0.14,
            0.09,
            "lamp_shade_paper",
        ),
        fr.box(f"{name}_papers", "papers", -0.2, 0.05, height + 0.006, 0.21, 0.297, 0.012, "garment_cotton_white"),
    ]
    light = Light(
        name=f"{name}_lamp",
        kind="desk_light",
        position=fr.p(width / 2 - 0.2, -depth / 2 + 0.24, height + 0.38),
        intensity=0.25,
        colour=np.array([1.0, 0.9, 0.75]),
    )
    return Furniture(
        name=name,
        kind="desk",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, height]),
        yaw=fr.yaw,
        boxes=tuple(boxes),
        targets={},
    ), light


def _rug(name, xy, yaw, rng, width=2.2, depth=1.6, material="rug_wool_pattern"):
    fr = _Frame(xy, yaw)
    z = 0.004
    corners = np.stack(
        [
            fr.p(-width / 2, -depth / 2, z),
            fr.p(width / 2, -depth / 2, z),
            fr.p(width / 2, depth / 2, z),
            fr.p(-width / 2, depth / 2, z),
        ]
    )
    quad = Quad(name=f"{name}_quad", kind="rug", corners=corners, normal=np.array([0, 0, 1.0]), material=material)
    props, targets = [], {}
    mats = ["garment_cotton_red", "garment_cotton_blue"]
    for k in range(2):
        x = (-0.5 if k == 0 else 0.45) + float(rng.uniform(-0.08, 0.08))
        y = float(rng.uniform(-0.15, 0.15))
        gyaw = float(rng.uniform(-0.3, 0.3))
        # a garment lies as two halves (the far half and the near half that gets folded over
        # it); the person kneels on the rug's -y side facing +y
        W, D, th = 0.50, 0.40, 0.010
        Rg = yaw_matrix(gyaw)
        for part, sgn in (("", 1.0), ("_flap", -1.0)):
            c = np.array([x, y, 0.0]) + Rg @ np.array([0.0, sgn * D / 4, 0.0])
            props.append(
                Prop(
                    name=f"garment_{k}{part}",
                    kind="garment" + part,
                    shape="box",
                    size=np.array([W, D / 2, th]),
                    pose=fr.pose(c[0], c[1], z + th / 2 + 0.001, Rg),
                    material=mats[k],
                )
            )
        targets[f"fold_spot_{k}"] = _target(f"fold_spot_{k}", "fold_spot", fr, name, (x, y, z), normal=(0, 0, 1))
    return Furniture(
        name=name,
        kind="rug",
        centre=fr.p(0, 0, 0),
        size=np.array([width, depth, z]),
        yaw=fr.yaw,
        boxes=(),
        targets=targets,
        quads=(quad,),
    ), props


def _plush(name, centre, yaw, scale, material):
    R = yaw_matrix(yaw)
    c = np.asarray(centre, dtype=np.float64)
    body = Ellipsoid(
        name=f"{name}_body",
        kind="stuffed_animal",
        centre=c + [0, 0, 0.11 * scale],
        axes=R,
        radii=np.array([0.09, 0.10, 0.12]) * scale,
        material=material,
    )
    head = Ellipsoid(
        name=f"{name}_head",
        kind="stuffed_animal",
        centre=c + [0, 0, 0.29 * scale],
        axes=R,
        radii=np.array([0.075, 0.08, 0.07]) * scale,
        material=material,
    )
    return [body, head]


# --------------------------------------------------------------------------------------------
# shells, markers, cameras, lights
# --------------------------------------------------------------------------------------------


def _shell(sx, sy, h, wall_mats, floor_mat, ceil_mat):
    P = lambda x, y, z: np.array([x, y, z], dtype=np.float64)  # noqa: E731
    quads = [
        Quad(
            "floor",
            "floor",
            np.stack([P(0, 0, 0), P(sx, 0, 0), P(sx, sy, 0), P(0, sy, 0)]),
            np.array([0, 0, 1.0]),
            floor_mat,
        ),
        Quad(
            "ceiling",
            "ceiling",
            np.stack([P(0, 0, h), P(0, sy, h), P(sx, sy, h), P(sx, 0, h)]),
            np.array([0, 0, -1.0]),
            ceil_mat,
        ),
        Quad(
            "wall_south",
            "wall",
            np.stack([P(0, 0, 0), P(0, 0, h), P(sx, 0, h), P(sx, 0, 0)]),
            np.array([0, 1.0, 0]),
            wall_mats[0],
        ),
        Quad(
            "wall_east",
            "wall",
            np.stack([P(sx, 0, 0), P(sx, 0, h), P(sx, sy, h), P(sx, sy, 0)]),
            np.array([-1.0, 0, 0]),
            wall_mats[1],
        ),
        Quad(
            "wall_north",
            "wall",
            np.stack([P(sx, sy, 0), P(sx, sy, h), P(0, sy, h), P(0, sy, 0)]),
            np.array([0, -1.0, 0]),
            wall_mats[2],
        ),
        Quad(
            "wall_west",
            "wall",
            np.stack([P(0, sy, 0), P(0, sy, h), P(0, 0, h), P(0, 0, 0)]),
            np.array([1.0, 0, 0]),
            wall_mats[3],
        ),
    ]
    return tuple(quads)


def _markers(sx, sy, h, rng, nx, ny, size, lamps, margin=1.3):
    """A jittered ``nx`` x ``ny`` grid of ceiling markers, ``margin`` (m) away from the walls so
    that the ceiling-corner room cameras see them only far off and small (the paper's markers are
    "barely visible" from the room cameras), and clear of the ceiling lamps."""
    ids = rng.permutation(50)[: nx * ny]
    xs = np.linspace(margin, sx - margin, nx)
    ys = np.linspace(margin, sy - margin, ny)
    out = []
    k = 0
    lamp_xy = np.array([[l_[0], l_[1]] for l_ in lamps])
    for x in xs:
        for y in ys:
            for _ in range(50):
                c = np.array([x, y]) + rng.uniform(-0.18, 0.18, size=2)
                if np.min(np.linalg.norm(lamp_xy - c, axis=1)) > 0.45:
                    break
            yaw = float(rng.uniform(-np.pi, np.pi))
            xa = yaw_matrix(yaw) @ np.array([1.0, 0, 0])  # marker x (TL->TR) in world
            za = np.array([0, 0, -1.0])  # marker normal, facing down
            ya = np.cross(za, xa)  # marker y (BL->TL)
            R = np.stack([xa, ya, za], axis=1)
            centre = np.array([c[0], c[1], h - 0.001])
            s2 = size / 2
            obj = np.array([[-s2, s2, 0], [s2, s2, 0], [s2, -s2, 0], [-s2, -s2, 0]])
            corners = centre + obj @ R.T
            out.append(
                Marker(marker_id=int(ids[k]), size=float(size), centre=centre, corners=corners, R_world_from_marker=R)
            )
            k += 1
    return tuple(out)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """cam_from_world ``(R (3, 3), t (3,))`` of an OpenCV camera at ``eye (3,)`` whose optical
    axis (+z) points at ``target (3,)`` and whose image "up" (-y) is as close as possible to
    world ``up`` (z-up). ``x_cam = R @ x_world + t``."""
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    for name, v in (("eye", eye), ("target", target), ("up", up)):
        if v.shape != (3,):
            raise ValueError(f"{name}: expected shape (3,), got {v.shape}")
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction parallel to up")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=0)
    return R, -R @ eye


def _free_wall_spot(room_boxes, p, along, z, span, step=0.1):
    """Move a wall camera position along its wall until no furniture box (grown by 0.15 m)
    contains it; returns the nearest admissible position."""
    for k in range(0, int(span / step) + 1):
        for sgn in (1, -1):
            q = p + sgn * k * step * along
            q = q.copy()
            q[2] = z
            if not any(box_contains(b, q, 0.15) for b in room_boxes):
                return q
    return p


def _cameras(sx, sy, h, rng, boxes):
    centre = np.array([sx / 2, sy / 2, 0.95])
    mounts = []

    def aim():
        return centre + np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.1, 0.1)])

    inset = 0.12
    zc = h - 0.10
    corners = [(inset, inset), (sx - inset, inset), (sx - inset, sy - inset), (inset, sy - inset)]
    for i, (x, y) in enumerate(corners):
        eye = np.array([x, y, zc])
        tgt = aim()
        R, t = look_at(eye, tgt)
        mounts.append(CameraMount(f"cam{i:02d}", "ceiling_corner", R, t, eye, tgt))
    walls = [  # (point on wall, inward normal, along)
        (np.array([sx / 2, 0.0, 0]), np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), sx),
        (np.array([sx, sy / 2, 0]), np.array([-1.0, 0, 0]), np.array([0, 1.0, 0]), sy),
        (np.array([sx / 2, sy, 0]), np.array([0, -1.0, 0]), np.array([-1.0, 0, 0]), sx),
        (np.array([0.0, sy / 2, 0]), np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), sy),
    ]
    for i, (p, n, a, L) in enumerate(walls):
        eye = p + n * 0.10 + a * rng.uniform(-0.12, 0.12) * L
        eye[2] = zc
        tgt = aim()
        R, t = look_at(eye, tgt)
        mounts.append(CameraMount(f"cam{4 + i:02d}", "ceiling_wall", R, t, eye, tgt))
    k = 8
    for p, n, a, L in walls:
        for frac in (-0.22, 0.22):
            z = float(rng.uniform(0.9, 1.4))
            eye = p + n * 0.06 + a * (frac + rng.uniform(-0.05, 0.05)) * L
            eye = _free_wall_spot(boxes, eye, a, z, span=L / 2 - 0.3)
            tgt = aim()
            R, t = look_at(eye, tgt)
            mounts.append(CameraMount(f"cam{k:02d}", "wall", R, t, eye, tgt))
            k += 1
    return tuple(mounts)


def select_cameras(room: Room, n: int = 4, names=None) -> tuple[CameraMount, ...]:
    """The room cameras to use: the first ``n`` in the default order (ceiling corners first)
    or, when ``names`` is given, those mounts in that order (``n`` is then ignored)."""
    if names is not None:
        by = {c.name: c for c in room.cameras}
        missing = [nm for nm in names if nm not in by]
        if missing:
            raise ValueError(f"names: room {room.name!r} has no camera(s) {missing}; available {sorted(by)}")
        return tuple(by[nm] for nm in names)
    if not 1 <= int(n) <= len(room.cameras):
        raise ValueError(f"n: expected 1..{len(room.cameras)}, got {n}")
    return room.cameras[: int(n)]


# --------------------------------------------------------------------------------------------
# layouts
# --------------------------------------------------------------------------------------------

#: Layout ids -> (name, (size_x, size_y, height)).
LAYOUTS: dict[int, tuple[str, tuple[float, float, float]]] = {
    0: ("living_a", (8.5, 7.0, 2.5)),
    1: ("living_b", (10.0, 6.0, 2.6)),
}


def _jit(rng, xy, s=0.06):
    return (xy[0] + float(rng.uniform(-s, s)), xy[1] + float(rng.uniform(-s, s)))


def _layout_a(rng, sx, sy):
    furn, props, deco, lights = [], [], [], []
    f, p = _bookshelf("bookshelf", _jit(rng, (0.18, 1.7), 0.0), -np.pi / 2, rng)
    furn.append(f)
    props += p
    furn.append(_sofa("sofa", (2.6 + rng.uniform(-0.1, 0.1), sy - 0.47), np.pi))
    f, p = _low_table("low_table", _jit(rng, (2.6, sy - 1.72)), np.pi, rng)
    furn.append(f)
    props += p
    furn.append(_tv("tv", (2.6 + rng.uniform(-0.1, 0.1), 0.23), 0.0))
    f, p = _dining("dining_table", _jit(rng, (6.1, 4.55)), 0.0, rng)
    furn.append(f)
    props += p
    f, p = _fridge("fridge", (sx - 0.36, 1.4 + rng.uniform(-0.1, 0.1)), np.pi / 2, rng)
    furn.append(f)
    props += p
    furn.append(_wardrobe("wardrobe", (5.9 + rng.uniform(-0.1, 0.1), 0.31), 0.0))
    f, p = _rug("rug", _jit(rng, (4.3, 2.7)), 0.0, rng)
    furn.append(f)
    props += p
    f, light = _desk("desk", (sx - 0.32, 6.2), np.pi / 2)
    furn.append(f)
    lights.append(light)
    sofa = furn[1]
    deco += _plush(
        "plush_bear",
        sofa.centre + yaw_matrix(sofa.yaw) @ np.array([0.72, 0.1, 0.42]),
        sofa.yaw + 0.3,
        1.0,
        "plush_brown",
    )
    shelf = furn[0]
    deco += _plush(
        "plush_bunny", shelf.centre + yaw_matrix(shelf.yaw) @ np.array([0.3, 0.0, 1.9]), shelf.yaw, 0.7, "plush_pink"
    )
    lamps = [(2.5, 2.4), (2.5, 5.0), (6.2, 3.3)]
    return (
        furn,
        props,
        deco,
        lights,
        lamps,
        (5, 4, 0.40),
        (
            ("wall_plaster_cream", "wall_wallpaper_stripes", "wall_plaster_cream", "wall_plaster_cream"),
            "floor_oak_planks",
        ),
    )


def _layout_b(rng, sx, sy):
    furn, props, deco, lights = [], [], [], []
    f, p = _fridge("fridge", (0.9 + rng.uniform(-0.1, 0.1), sy - 0.36), np.pi, rng)
    furn.append(f)
    props += p
    f, p = _dining(
        "dining_table", _jit(rng, (2.2, 3.0)), -np.pi / 2, rng, width=1.4, depth=0.8, chairs=("back", "left")
    )
    furn.append(f)
    props += p
    furn.append(_wardrobe("wardrobe", (3.6 + rng.uniform(-0.1, 0.1), sy - 0.31), np.pi, width=1.0))
    furn.append(_tv("tv", (7.0 + rng.uniform(-0.1, 0.1), sy - 0.23), np.pi))
    furn.append(_sofa("sofa", (7.0 + rng.uniform(-0.1, 0.1), 0.47), 0.0, width=2.2, material="fabric_blue_weave"))
    f, p = _low_table(
        "low_table", _jit(rng, (7.0, 1.75)), 0.0, rng, width=1.0, depth=0.55, material="wood_white_laminate"
    )
    furn.append(f)
    props += p
    f, p = _bookshelf(
        "bookshelf", (sx - 0.18, 3.7 + rng.uniform(-0.1, 0.1)), np.pi / 2, rng, width=1.2, material="wood_walnut"
    )
    furn.append(f)
    props += p
    f, p = _rug("rug", _jit(rng, (5.0, 3.0)), 0.1, rng, width=2.0, material="rug_wool_geometric")
    furn.append(f)
    props += p
    f, light = _desk("desk", (0.32, 1.2), -np.pi / 2, material="wood_white_laminate")
    furn.append(f)
    lights.append(light)
    sofa = furn[4]
    deco += _plush(
        "plush_bear",
        sofa.centre + yaw_matrix(sofa.yaw) @ np.array([-0.8, 0.1, 0.42]),
        sofa.yaw - 0.3,
        1.1,
        "plush_brown",
    )
    deco += _plush("plush_cat", np.array([0.32, 1.6, 0.74]), 0.5, 0.6, "plush_pink")
    lamps = [(2.0, 3.0), (5.0, 3.0), (8.0, 3.0)]
    return (
        furn,
        props,
        deco,
        lights,
        lamps,
        (5, 4, 0.40),
        (
            ("wall_plaster_grey", "wall_plaster_grey", "wall_wallpaper_floral", "wall_plaster_grey"),
            "floor_walnut_parquet",
        ),
    )


def make_room(layout: int = 0, seed: int = 0) -> Room:
    """Deterministic room for ``layout`` in :data:`LAYOUTS` (0: 'living_a' 8.5 x 7 x 2.5 m,
    1: 'living_b' 10 x 6 x 2.6 m) and ``seed`` (small furniture jitter, removable props,
    marker placement/ids, camera jitter)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout: expected one of {sorted(LAYOUTS)}, got {layout!r}")
    name, (sx, sy, h) = LAYOUTS[layout]
    rng = np.random.default_rng([int(seed), int(layout), 7_0_6])
    builder = _layout_a if layout == 0 else _layout_b
    furn, props, deco, lights, lamps, (mx, my, msize), (walls, floor) = builder(rng, sx, sy)
    surfaces = _shell(sx, sy, h, walls, floor, "ceiling_plaster_white")
    markers = _markers(sx, sy, h, rng, mx, my, msize, lamps)
    boxes = [b for f in furn for b in f.boxes]
    cams = _cameras(sx, sy, h, rng, boxes)
    for i, (x, y) in enumerate(lamps):
        lights.append(
            Light(
                name=f"ceiling_lamp{i}",
                kind="ceiling_lamp",
                position=np.array([x, y, h - 0.25]),
                intensity=1.0,
                colour=np.array([1.0, 0.95, 0.88]),
            )
        )
    return Room(
        name=name,
        layout=int(layout),
        seed=int(seed),
        size=np.array([sx, sy, h]),
        surfaces=surfaces,
        furniture=tuple(furn),
        decorations=tuple(deco),
        props=tuple(props),
        markers=markers,
        cameras=cams,
        lights=tuple(lights),
    )


def make_rooms(seed: int = 0) -> tuple[Room, ...]:
    """All layouts, for the cross-room protocol."""
    return tuple(make_room(k, seed) for k in sorted(LAYOUTS))
