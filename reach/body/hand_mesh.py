"""The built-in "reach-hand": a procedural hand model generator, no MANO files needed.

:func:`build_reach_hand` builds a :class:`~reach.body.hand.HandModelData` for
:class:`~reach.body.hand.HandLayer`: MANO's kinematic tree with anthropometric proportions, a
closed tube mesh (palm, thumb, four fingers), smooth skinning weights and an exact linear
10-beta shape basis (:data:`REACH_HAND_BETAS`). Metres, radians.

Built-in reach-hand canonical frame (right hand; the same axes as MANO_RIGHT's template):
origin at the wrist joint centre; fingers point along **-x** (wrist -> middle-finger MCP is -x);
**+z** points radially (towards the thumb/index side); **+y** is dorsal (back of the hand), so the
palm faces -y. The left reach-hand is the x-mirror: fingers along +x, thumb side +z, back +y.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach.body.hand import _SIDES, HandModelData, anatomical_frames, mirror_model_data, pose_from_anatomical
from reach.body.joints import FINGERS, NUM_MANO_JOINTS

__all__ = ["build_reach_hand", "REACH_HAND_BETAS"]

# Geometry is an exactly linear function of a parameter dict q (lengths, radii, positions) with
# fixed directions, so a shape mode is a fixed direction in q and its blend shapes are exact.

_D = np.array([-1.0, 0.0, 0.0])  # distal
_R = np.array([0.0, 0.0, 1.0])  # radial (thumb side)
_U = np.array([0.0, 1.0, 0.0])  # dorsal (back of the hand)
_P = -_U  # palmar

_CHAINS = ("index", "middle", "ring", "pinky", "thumb")
_CHAIN_JOINTS = {f: FINGERS[f][:3] for f in _CHAINS}
_TIP_ORDER = ("thumb", "index", "middle", "ring", "pinky")


def _direction(radial_deg: float, palmar_deg: float) -> np.ndarray:
    a, b = np.radians(radial_deg), np.radians(palmar_deg)
    return np.cos(b) * (np.cos(a) * _D + np.sin(a) * _R) + np.sin(b) * _P


# Rest directions of the three segments of each chain (flat hand, slight natural splay).
_SEG_DIR = {
    "index": [_direction(6, 0)] * 3,
    "middle": [_direction(0, 0)] * 3,
    "ring": [_direction(-6, 0)] * 3,
    "pinky": [_direction(-13, 0)] * 3,
    "thumb": [_direction(45, 10), _direction(32, 5), _direction(24, 0)],
}


def _section_axes(d: np.ndarray, nail: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = nail - (nail @ d) * d
    w = w / np.linalg.norm(w)
    return np.cross(w, d), w  # (width axis, thickness axis = nail side)


_THUMB_NAIL = np.cos(np.radians(50)) * _U + np.sin(np.radians(50)) * _R
_SEG_AXES = {f: [_section_axes(d, _THUMB_NAIL if f == "thumb" else _U) for d in _SEG_DIR[f]] for f in _CHAINS}

# Proportions. Lengths in units of hand length L (wrist joint -> middle fingertip), lateral
# positions and widths in units of hand breadth W (across the MCPs 2-5).
# Joint-centre phalanx lengths are rounded values in line with published radiographic hand
# proportions (proximal : middle : distal+pulp about 1 : 0.6 : 0.5 for the long fingers; middle
# finger longest, pinky shortest; see e.g. Buryanov & Kotiuk, "Proportions of hand segments",
# Int. J. Morphol. 2010); wrist -> MCP distances make the MCP arc with the middle MCP most
# distal. They are plausible adult proportions, not a fit to any data set.
_FINGER_SEG_L = {  # (P1, P2, P3 to the fingertip)
    "index": (0.225, 0.135, 0.110),
    "middle": (0.250, 0.155, 0.125),
    "ring": (0.235, 0.150, 0.120),
    "pinky": (0.195, 0.105, 0.100),
    "thumb": (0.250, 0.170, 0.145),  # metacarpal (CMC -> MCP), proximal, distal to the tip
}
_MCP_POS = {  # (distal [L], dorsal [L], radial [W]) of the MCP (thumb: the CMC) from the wrist
    "index": (0.455, 0.0, 0.30),
    "middle": (0.470, 0.0, 0.0),
    "ring": (0.450, -0.012, -0.25),
    "pinky": (0.410, -0.035, -0.47),
    "thumb": (0.130, -0.080, 0.31),
}
_RADIUS_W = {  # half-widths [W] at (MCP, PIP, DIP, tip); half-thickness = 0.92 x half-width
    "index": (0.125, 0.118, 0.105, 0.095),
    "middle": (0.128, 0.122, 0.108, 0.098),
    "ring": (0.120, 0.114, 0.102, 0.092),
    "pinky": (0.105, 0.098, 0.090, 0.082),
    "thumb": (0.160, 0.135, 0.125, 0.110),
}
_THICK = 0.92
# Palm loft: wrist section and MCP-level section (superellipse cross-sections).
_PALM = {
    "prox": 0.06,  # [L] proximal end of the palm behind the wrist joint
    "w0": 0.32,  # [W] half-width at the wrist
    "t0": 0.095,  # [L] half-thickness at the wrist
    "t1": 0.075,  # [L] half-thickness at the MCPs
    "margin_rad": 0.12,  # [W] palm edge beyond the index MCP centre
    "margin_uln": 0.11,  # [W] palm edge beyond the pinky MCP centre
    "bulge": 0.04,  # [W] extra half-width mid-palm
}

#: Shape basis of the reach-hand: per beta, the relative change of the named quantities for
#: beta = +1 (one beta unit is of the order of one standard deviation of adult variation).
REACH_HAND_BETAS: tuple[str, ...] = (
    "b0: overall size, everything x1.05 about the wrist",
    "b1: hand breadth, all lateral positions and half-widths x1.05 (lengths unchanged)",
    "b2: fingers vs palm, long-finger phalanges x1.05, wrist->MCP/CMC distal distances shortened so "
    "that the middle-finger hand length is unchanged",
    "b3: thumb size, thumb segment lengths and radii x1.06",
    "b4: finger girth, finger and thumb radii x1.08",
    "b5: palm thickness x1.08",
    "b6: index finger phalanges x1.04",
    "b7: ring finger phalanges x1.04",
    "b8: pinky finger phalanges x1.05",
    "b9: thumb base, CMC distal distance x1.08",
)

_N_AROUND = 16
_N_PALM = 32
# Rings along a chain as (segment, fraction): segment 0 runs from inside the palm to the first
# joint, 1..3 are the three phalanges (3 ends at the fingertip cap centre).
_CHAIN_RINGS = (
    (0, 0.0), (0, 0.5),
    (1, 0.0), (1, 0.12), (1, 0.5), (1, 0.88),
    (2, 0.0), (2, 0.12), (2, 0.5), (2, 0.88),
    (3, 0.0), (3, 0.15), (3, 0.6), (3, 1.0),
)  # fmt: skip
_CAP_DEG = (35.0, 65.0)
_BASE_BACK = {"thumb": 0.35}  # fraction of the first segment the tube starts inside the palm
_BLEND = 0.15  # skinning blend half-width, in segment units
_PALM_S = (0.0, 0.15, 0.3, 0.45, 0.6, 0.75, 0.88, 1.0)
_PALM_CAP = (0.7, 0.4)


def _reach_params(length: float, width: float) -> dict[str, np.ndarray]:
    L, W = length, width
    q: dict[str, np.ndarray] = {}
    for f in _CHAINS:
        dx, dy, rz = _MCP_POS[f]
        q[f + ".base"] = dx * L * _D + dy * L * _U + rz * W * _R
        q[f + ".seg"] = np.array(_FINGER_SEG_L[f]) * L
        q[f + ".rw"] = np.array(_RADIUS_W[f]) * W
        q[f + ".rt"] = np.array(_RADIUS_W[f]) * W * _THICK
    q["palm.prox"] = np.array(_PALM["prox"] * L)
    q["palm.w0"] = np.array(_PALM["w0"] * W)
    q["palm.t0"] = np.array(_PALM["t0"] * L)
    q["palm.t1"] = np.array(_PALM["t1"] * L)
    q["palm.margin_rad"] = np.array(_PALM["margin_rad"] * W)
    q["palm.margin_uln"] = np.array(_PALM["margin_uln"] * W)
    q["palm.bulge"] = np.array(_PALM["bulge"] * W)
    return q


def _beta_directions(q: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
    """Delta-q for beta_k = +1, k = 0..9 (see REACH_HAND_BETAS)."""

    def zero() -> dict[str, np.ndarray]:
        return {k: np.zeros_like(v) for k, v in q.items()}

    lat = np.abs(_R)  # lateral component selector (z)
    dist = np.abs(_D)  # distal component selector (x)
    long_fingers = ("index", "middle", "ring", "pinky")
    out = []
    d = {k: 0.05 * v for k, v in q.items()}  # b0
    out.append(d)
    d = zero()  # b1
    for f in _CHAINS:
        d[f + ".base"] = 0.05 * q[f + ".base"] * lat
        d[f + ".rw"] = 0.05 * q[f + ".rw"]
    for k in ("palm.w0", "palm.margin_rad", "palm.margin_uln", "palm.bulge"):
        d[k] = 0.05 * q[k]
    out.append(d)
    d = zero()  # b2
    grow = 0.05 * q["middle.seg"].sum()
    shrink = grow / abs(q["middle.base"] @ _D)
    for f in long_fingers:
        d[f + ".seg"] = 0.05 * q[f + ".seg"]
    for f in _CHAINS:
        d[f + ".base"] = -shrink * q[f + ".base"] * dist
    out.append(d)
    d = zero()  # b3
    for k in ("thumb.seg", "thumb.rw", "thumb.rt"):
        d[k] = 0.06 * q[k]
    out.append(d)
    d = zero()  # b4
    for f in _CHAINS:
        d[f + ".rw"] = 0.08 * q[f + ".rw"]
        d[f + ".rt"] = 0.08 * q[f + ".rt"]
    out.append(d)
    d = zero()  # b5
    d["palm.t0"], d["palm.t1"] = 0.08 * q["palm.t0"], 0.08 * q["palm.t1"]
    out.append(d)
    for f, c in (("index", 0.04), ("ring", 0.04), ("pinky", 0.05)):  # b6..b8
        d = zero()
        d[f + ".seg"] = c * q[f + ".seg"]
        out.append(d)
    d = zero()  # b9
    d["thumb.base"] = 0.08 * q["thumb.base"] * dist
    out.append(d)
    return out


def _superellipse(n: int) -> tuple[np.ndarray, np.ndarray]:
    phi = 2 * np.pi * np.arange(n) / n
    c, s = np.cos(phi), np.sin(phi)
    return np.sign(c) * np.abs(c) ** 0.5, np.sign(s) * np.abs(s) ** 0.5


def _chain_points(q: dict[str, np.ndarray], f: str) -> tuple[list[np.ndarray], np.ndarray]:
    """[S0, J1, J2, J3, cap centre] and the fingertip for chain f (linear in q)."""
    dirs, seg = _SEG_DIR[f], q[f + ".seg"]
    j1 = q[f + ".base"]
    j2 = j1 + seg[0] * dirs[0]
    j3 = j2 + seg[1] * dirs[1]
    tip = j3 + seg[2] * dirs[2]
    cap = tip - q[f + ".rw"][3] * dirs[2]
    s0 = j1 - _BASE_BACK.get(f, 0.5) * seg[0] * dirs[0]
    return [s0, j1, j2, j3, cap], tip


def _ring(center: np.ndarray, u: np.ndarray, w: np.ndarray, ru: Any, rw: Any, n: int) -> np.ndarray:
    phi = 2 * np.pi * np.arange(n) / n
    return center + np.cos(phi)[:, None] * ru * u + np.sin(phi)[:, None] * rw * w


def _palm_knots() -> tuple[np.ndarray, list[str]]:
    """Fixed lateral knots xi (-1 = ulnar edge .. +1 = radial edge) of the MCP-level section."""
    z = {f: _MCP_POS[f][2] for f in ("index", "middle", "ring", "pinky")}
    lo, hi = z["pinky"] - _PALM["margin_uln"], z["index"] + _PALM["margin_rad"]
    c, h = (lo + hi) / 2, (hi - lo) / 2
    names = ["uln", "pinky", "ring", "middle", "index", "rad"]
    xi = [-1.0] + [(z[f] - c) / h for f in ("pinky", "ring", "middle", "index")] + [1.0]
    return np.array(xi), names


def _hat(xi: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation weights (len(xi), len(knots))."""
    eye = np.eye(len(knots))
    return np.stack([np.interp(xi, knots, eye[k]) for k in range(len(knots))], axis=1)


def _palm_vertices(q: dict[str, np.ndarray]) -> np.ndarray:
    """Palm rings (start centre, cap rings, loft rings, cap rings, end centre), linear in q."""
    xi, eta = _superellipse(_N_PALM)
    knots, names = _palm_knots()
    b = _hat(xi, knots)
    mcp = {f: q[f + ".base"] for f in ("index", "middle", "ring", "pinky")}
    edge_x = {"uln": 0.85 * mcp["pinky"], "rad": 0.85 * mcp["index"]}
    knot_pt = np.stack([edge_x[n] if n in edge_x else mcp[n] for n in names])  # (6, 3)
    lo = mcp["pinky"] @ _R - q["palm.margin_uln"]
    hi = mcp["index"] @ _R + q["palm.margin_rad"]
    cz1, hw1 = (lo + hi) / 2, (hi - lo) / 2
    # MCP-level section: distal (x) and dorsal (y) follow the MCP arc, z spans the palm breadth.
    arc = b @ knot_pt
    sec1 = (arc @ np.abs(_D))[:, None] * np.abs(_D) + (arc @ _U)[:, None] * _U
    sec1 = sec1 + (eta * q["palm.t1"])[:, None] * _U + (cz1 + xi * hw1)[:, None] * _R
    c0 = -q["palm.prox"] * _D
    sec0 = c0 + (eta * q["palm.t0"])[:, None] * _U + (xi * q["palm.w0"])[:, None] * _R
    rings = []
    dome0 = 0.35 * q["palm.t0"]
    for lam in _PALM_CAP[::-1]:
        rings.append(c0 + lam * (sec0 - c0) - (1 - lam**2) * dome0 * _D)
    for s in _PALM_S:
        bulge = 4 * s * (1 - s) * q["palm.bulge"] * xi
        rings.append((1 - s) * sec0 + s * sec1 + bulge[:, None] * _R)
    c1 = sec1.mean(axis=0)
    dome1 = 0.5 * q["palm.t1"]
    for lam in _PALM_CAP:
        rings.append(c1 + lam * (sec1 - c1) + (1 - lam**2) * dome1 * _D)
    start = c0 - dome0 * _D
    end = c1 + dome1 * _D
    return np.concatenate([start[None], *rings, end[None]])


def _chain_vertices(q: dict[str, np.ndarray], f: str) -> np.ndarray:
    pts, tip = _chain_points(q, f)
    rw, rt = q[f + ".rw"], q[f + ".rt"]
    rings = []
    for k, t in _CHAIN_RINGS:
        center = pts[k] + t * (pts[k + 1] - pts[k])
        u, w = _SEG_AXES[f][max(k - 1, 0)]
        if k == 0:
            ru, rv = rw[0], rt[0]
        else:
            ru, rv = (1 - t) * rw[k - 1] + t * rw[k], (1 - t) * rt[k - 1] + t * rt[k]
        rings.append(_ring(center, u, w, ru, rv, _N_AROUND))
    d3 = _SEG_DIR[f][2]
    u, w = _SEG_AXES[f][2]
    for a in np.radians(_CAP_DEG):
        rings.append(_ring(pts[4] + np.sin(a) * rw[3] * d3, u, w, np.cos(a) * rw[3], np.cos(a) * rt[3], _N_AROUND))
    return np.concatenate([pts[0][None], *rings, tip[None]])


def _reach_geometry(q: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(rest joints (16, 3), vertices (V, 3)); exactly linear in q. Layout: palm, then chains."""
    joints = np.zeros((NUM_MANO_JOINTS, 3))
    for f in _CHAINS:
        pts, _ = _chain_points(q, f)
        joints[list(_CHAIN_JOINTS[f])] = pts[1:4]
    verts = [_palm_vertices(q)] + [_chain_vertices(q, f) for f in _CHAINS]
    return joints, np.concatenate(verts)


def _tube_faces(n_rings: int, n: int, offset: int) -> np.ndarray:
    """Faces of [start centre, n_rings rings of n, end centre] starting at vertex ``offset``."""
    ring = lambda r: offset + 1 + r * n + np.arange(n)  # noqa: E731
    k = np.arange(n)
    faces = [np.stack([np.full(n, offset), ring(0)[(k + 1) % n], ring(0)], axis=1)]
    for r in range(n_rings - 1):
        a, b = ring(r), ring(r + 1)
        faces.append(np.stack([a, a[(k + 1) % n], b[(k + 1) % n]], axis=1))
        faces.append(np.stack([a, b[(k + 1) % n], b], axis=1))
    end = offset + 1 + n_rings * n
    z = ring(n_rings - 1)
    faces.append(np.stack([z, z[(k + 1) % n], np.full(n, end)], axis=1))
    return np.concatenate(faces)


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def _chain_coord_weights(coords: np.ndarray, owners: tuple[int, int, int, int]) -> np.ndarray:
    """Skinning weights (n, 16) along a chain: segment i belongs to owners[i], linear blends of
    half-width _BLEND (segment units) around each joint."""
    w = np.zeros((len(coords), NUM_MANO_JOINTS))
    for n, c in enumerate(coords):
        i = int(min(np.floor(c), 3))
        cur, wt = owners[i], {owners[i]: 1.0}
        if i >= 1 and c - i < _BLEND:
            a = 0.5 + (c - i) / (2 * _BLEND)
            wt = {cur: a, owners[i - 1]: 1 - a}
        elif i + 1 <= 3 and (i + 1) - c < _BLEND:
            a = 0.5 - ((i + 1) - c) / (2 * _BLEND)
            wt = {cur: 1 - a, owners[i + 1]: a}
        for j, x in wt.items():
            w[n, j] += x
    return w


def _reach_weights(v0: np.ndarray, joints0: np.ndarray, L: float) -> np.ndarray:
    n_palm = 2 + (len(_PALM_S) + 2 * len(_PALM_CAP)) * _N_PALM
    # Palm: the wrist, with the distal rim partly following the MCPs and the thenar region the
    # thumb CMC.
    xi, _ = _superellipse(_N_PALM)
    knots, names = _palm_knots()
    hat = _hat(xi, knots)
    mcp_of = {"uln": 7, "pinky": 7, "ring": 10, "middle": 4, "index": 1, "rad": 1}
    ring_s = [0.0] * len(_PALM_CAP) + list(_PALM_S) + [1.0] * len(_PALM_CAP)
    wp = np.zeros((n_palm, NUM_MANO_JOINTS))
    wp[0, 0] = 1.0
    wp[-1, 0], wp[-1, 4] = 0.6, 0.4
    for r, s in enumerate(ring_s):
        m = 0.45 * np.clip((s - 0.7) / 0.3, 0.0, 1.0) if r >= len(_PALM_CAP) else 0.0
        rows = 1 + r * _N_PALM + np.arange(_N_PALM)
        wp[rows, 0] = 1.0 - m
        for k, name in enumerate(names):
            wp[rows, mcp_of[name]] += m * hat[:, k]
    dist = np.linalg.norm(v0[:n_palm] - joints0[13], axis=1)
    wt = 0.5 * np.clip(1.0 - dist / (0.3 * L), 0.0, 1.0) ** 2
    wp = (1.0 - wt)[:, None] * wp
    wp[:, 13] += wt
    out = [wp]
    coords = [0.0] + [k + t for k, t in _CHAIN_RINGS for _ in range(_N_AROUND)]
    coords += [4.0] * (len(_CAP_DEG) * _N_AROUND + 1)
    for f in _CHAINS:
        out.append(_chain_coord_weights(np.array(coords), (0, *_CHAIN_JOINTS[f])))
    return np.concatenate(out)


# Relaxed mean articulation (flexion, abduction, twist) [deg] per finger joint, canonical order.
_MEAN_DEG = (
    (8, 0, 0), (12, 0, 0), (6, 0, 0),  # index
    (12, 0, 0), (18, 0, 0), (8, 0, 0),  # middle
    (18, 0, 0), (22, 0, 0), (10, 0, 0),  # pinky
    (15, 0, 0), (20, 0, 0), (10, 0, 0),  # ring
    (10, 0, 0), (8, 0, 0), (6, 0, 0),  # thumb
)  # fmt: skip


def build_reach_hand(side: str, hand_length_m: float = 0.18, hand_width_m: float = 0.085) -> HandModelData:
    """The built-in "reach-hand" model (no MANO files needed).

    MANO's kinematic tree (wrist + 15 finger joints; tips are mesh vertices) with anthropometric
    proportions scaled to ``hand_length_m`` (wrist joint -> middle fingertip, straight) and
    ``hand_width_m`` (palm breadth across the MCPs 2-5). The mesh is six closed tubes (palm,
    thumb, four fingers; ~1.7k vertices) with smooth linear-blend-skinning weights; every
    component is closed, so the mesh is watertight. ``betas`` (10) act through the fixed basis
    documented in :data:`REACH_HAND_BETAS`; joints and mesh move together. ``hands_mean`` is a
    relaxed hand (slight flexion). No pose correctives. Frames: module docstring (MANO's axes;
    wrist at the origin). ``side='left'`` is the exact x-mirror of the right model.
    """
    if side not in _SIDES:
        raise ValueError(f"side: expected 'right' or 'left', got {side!r}")
    for name, val, lo, hi in (("hand_length_m", hand_length_m, 0.05, 0.4), ("hand_width_m", hand_width_m, 0.02, 0.2)):
        if not np.isfinite(val) or not lo <= val <= hi:
            raise ValueError(f"{name}: expected metres in [{lo}, {hi}], got {val!r}")
    L, W = float(hand_length_m), float(hand_width_m)
    q0 = _reach_params(L, W)
    j0, v0 = _reach_geometry(q0)
    dj, dv = [], []
    for delta in _beta_directions(q0):
        jk, vk = _reach_geometry({k: q0[k] + delta[k] for k in q0})
        dj.append(jk - j0)
        dv.append(vk - v0)

    # Faces: one closed tube per component; orient each outward.
    faces, offset = [], 0
    comps = [(len(_PALM_S) + 2 * len(_PALM_CAP), _N_PALM)] + [(len(_CHAIN_RINGS) + len(_CAP_DEG), _N_AROUND)] * len(
        _CHAINS
    )
    tips = {}
    for ci, (n_rings, n) in enumerate(comps):
        f = _tube_faces(n_rings, n, offset)
        if _signed_volume(v0, f) < 0:
            f = f[:, [0, 2, 1]]
        faces.append(f)
        offset += n_rings * n + 2
        if ci >= 1:
            tips[_CHAINS[ci - 1]] = offset - 1
    tip_ids = np.array([tips[f] for f in _TIP_ORDER])
    rest21 = np.concatenate([j0, v0[tip_ids]])
    frames = anatomical_frames(rest21, "right")
    hands_mean = pose_from_anatomical(np.radians(np.array(_MEAN_DEG, dtype=np.float64)), frames)
    right = HandModelData(
        name="reach-hand",
        side="right",
        v_template=v0,
        faces=np.concatenate(faces),
        weights=_reach_weights(v0, j0, L),
        shapedirs=np.stack(dv, axis=2),
        hands_mean=hands_mean,
        tip_vertex_ids=tip_ids,
        joint_frames=frames,
        joint_template=j0,
        joint_shapedirs=np.stack(dj, axis=2),
    )
    return right if side == "right" else mirror_model_data(right)
