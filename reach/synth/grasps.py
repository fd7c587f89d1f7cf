"""Grasp library and hand-frame conventions of the synthetic twin.

Hand frame (what ``global_orient`` means)
-----------------------------------------
The twin outputs, per hand, ``global_orient (3,)`` = axis-angle of ``R_world_from_mano``, the
world rotation of **MANO's canonical hand frame** of that side: the frame of the MANO template
with ``global_orient = 0`` and a flat hand. Anatomically, in MANO's canonical coordinates
(approximately, from MANO's mean-shape joints):

* right hand (MANO_RIGHT): fingers point along **-x** (wrist -> middle MCP), the back of the
  hand faces **+y** (palm normal -y), the thumb is on the **+z** side;
* left hand (MANO_LEFT, the x-mirror of the right): fingers along **+x**, back of the hand
  **+y**, thumb **+z**.

So a world direction ``d`` of the hand is ``R_world_from_mano @ d_mano``; it is exactly MANO's
``global_orient`` (the rotation MANO applies about its root joint, the wrist). MANO's
translation is then ``transl = wrist - J0(betas)``; for the built-in hand layer, whose wrist
sits at ``transl``, ``transl = wrist``. A hand layer with another canonical frame converts with
:func:`convert_to_frame` (give it that frame's distal/dorsal/radial axes).

``hand_pose (45,)`` is MANO's articulation, **flat-hand mean** (``flat_hand_mean=True``: zeros
are the flat hand), 15 joints x axis-angle in the smplx order index (MCP, PIP, DIP), middle,
pinky, ring, thumb (CMC, MCP, IP), each relative to its parent and expressed in axes aligned
with the canonical frame at rest (MANO's convention). Left-hand poses are the mirrored right
poses ``(a, -b, -c)`` per joint (MANO_LEFT is the mirror of MANO_RIGHT), so the same
anatomical angles mean the same finger motion on both sides.

Anatomical angles
-----------------
Per joint the pose is written in an orthonormal anatomical basis ``(flex, abd, twist)``: ``twist``
along the rest bone direction, ``flex`` the axis about which a positive rotation curls the bone
towards the palm, ``abd = twist x flex`` (towards the back of the hand; positive rotation about it
moves a finger towards the thumb side). The axis-angle vector is
``aa = f * flex + a * abd + t * twist``, so anatomical angles are linear in ``hand_pose`` and the
joint limits :data:`JOINT_LIMITS` (boxes in ``(f, a, t)``) are preserved by any convex blend.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "GRASP_NAMES",
    "TASK_GRASPS",
    "GRASP_VARIANTS",
    "GESTURE_POSES",
    "GRASP_IDS",
    "JOINT_LIMITS",
    "MANO_AXES",
    "FINGER_NAMES",
    "anatomical_bases",
    "anatomical_to_hand_pose",
    "hand_pose_to_anatomical",
    "grasp_anatomical",
    "subject_hand_style",
    "clip_to_limits",
    "hand_rotation",
    "hand_axes_world",
    "grip_offset",
    "hand_to_world",
    "convert_to_frame",
]

#: The task grasps the activity scripts form on objects and furniture.
TASK_GRASPS: tuple[str, ...] = (
    "relaxed", "open", "flat", "power", "precision", "pinch", "point", "remote", "book",
)  # fmt: skip
#: Per-person alternatives of a task grasp (Feix et al.'s taxonomy): the same object, held
#: another way (the grip point stays the task grasp's, :func:`grip_offset`).
GRASP_VARIANTS: dict[str, tuple[str, ...]] = {
    "power": ("power", "adducted_thumb"),
    "precision": ("precision", "tripod", "prismatic_2f"),
    "pinch": ("pinch", "lateral_pinch"),
    "book": ("book", "palmar"),
}
#: Free-hand keyposes of gestures and idle hands (:mod:`reach.synth.activities.gestures` moves between them).
GESTURE_POSES: tuple[str, ...] = (
    "fist", "half_fist", "spread", "hook", "claw", "count_2", "count_3", "count_4", "thumbs_up", "ok",
    "pinch_air", "typing", "scratch", "wave",
)  # fmt: skip
#: Every hand-pose label of the twin; a label's integer id is its position.
GRASP_NAMES: tuple[str, ...] = (
    TASK_GRASPS + tuple(v for vs in GRASP_VARIANTS.values() for v in vs if v not in TASK_GRASPS) + GESTURE_POSES
)
GRASP_IDS: dict[str, int] = {n: i for i, n in enumerate(GRASP_NAMES)}
FINGER_NAMES = ("index", "middle", "pinky", "ring", "thumb")

#: MANO canonical anatomical axes per side: columns (distal, dorsal, radial) in MANO coords.
MANO_AXES: dict[str, np.ndarray] = {
    "right": np.array([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]).T,
    "left": np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]).T,
}
for _a in MANO_AXES.values():
    _a.setflags(write=False)

# Approximate MANO mean right-hand joint positions (m, flat hand, canonical frame), MANO order
# 0 wrist, index 1-3, middle 4-6, pinky 7-9, ring 10-12, thumb 13-15; used for the thumb's rest
# bone directions (and to check the frame convention).
_REST_RIGHT = np.array([
    [0.0957, 0.0064, 0.0062],
    [0.0076, 0.0012, 0.0269], [-0.0251, 0.0052, 0.0291], [-0.0473, 0.0039, 0.0290],
    [0.0010, 0.0049, 0.0028], [-0.0302, 0.0068, -0.0028], [-0.0531, 0.0055, -0.0067],
    [0.0269, -0.0036, -0.0370], [0.0099, -0.0035, -0.0495], [-0.0060, -0.0042, -0.0599],
    [0.0139, 0.0024, -0.0205], [-0.0144, 0.0045, -0.0256], [-0.0379, 0.0028, -0.0332],
    [0.0716, -0.0091, 0.0320], [0.0519, -0.0082, 0.0557], [0.0297, -0.0137, 0.0702],
])  # fmt: skip

# Joint limits per joint, rows (f, a, t) x (min, max), radians; joint order as hand_pose.
# (Kept inside the ranges of the built-in hand layer's anatomical limits, reach.body.hand.)
_FL = np.array([[-0.35, 1.55], [-0.40, 0.40], [-0.25, 0.25]])  # finger MCP
_FP = np.array([[-0.08, 1.90], [-0.08, 0.08], [-0.08, 0.08]])  # PIP
_FD = np.array([[-0.17, 1.45], [-0.08, 0.08], [-0.08, 0.08]])  # DIP
_TC = np.array([[-0.40, 0.95], [-0.50, 0.75], [-0.40, 0.40]])  # thumb CMC
_TM = np.array([[-0.25, 1.10], [-0.17, 0.17], [-0.17, 0.17]])  # thumb MCP
_TI = np.array([[-0.34, 1.50], [-0.08, 0.08], [-0.08, 0.08]])  # thumb IP
#: ``(15, 3, 2)`` anatomical joint limits (min, max) of (flex, abd, twist) per joint.
JOINT_LIMITS = np.stack([_FL, _FP, _FD] * 4 + [_TC, _TM, _TI])
JOINT_LIMITS.setflags(write=False)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _right_bases() -> np.ndarray:
    """``(15, 3, 3)``: per joint the rows (flex, abd, twist) in right-MANO coordinates.

    Finger bones are taken as (nearly) parallel, pointing distally with a small spread
    (index slightly radial, ring and pinky ulnar) and flexing towards the palm (-y); the thumb
    bones follow MANO's rest thumb and flex towards the thumb pulp direction (ulnar, tilted
    40 deg palmar)."""
    out = np.zeros((15, 3, 3))
    spread = {0: 0.08, 1: 0.0, 2: -0.22, 3: -0.10}  # index, middle, pinky, ring (z per unit -x)
    volar = _unit(np.array([0.0, -1.0, 0.1]))  # palm normal, tilted slightly ulnar
    pulp = np.array([0.0, -np.sin(np.deg2rad(40.0)), -np.cos(np.deg2rad(40.0))])
    for f in range(5):
        for k in range(3):
            j = 1 + 3 * f + k
            if f < 4:
                t = _unit(np.array([-1.0, 0.0, spread[f]]))
                w = volar
            else:
                if k < 2:
                    t = _unit(_REST_RIGHT[j + 1] - _REST_RIGHT[j])
                else:  # distal phalanx: MANO has no tip joint; bent a little further ulnar
                    t = _unit(np.array([-0.90, -0.08, 0.42]))
                w = pulp
            w = _unit(w - np.dot(w, t) * t)
            flex = np.cross(t, w)
            abd = np.cross(t, flex)
            out[j - 1] = np.stack([flex, abd, t])
    return out


_BASES_R = _right_bases()
_MIRROR = np.array([1.0, -1.0, -1.0])  # axis-angle mirror: M R M with M = diag(-1, 1, 1)
_BASES = {"right": _BASES_R, "left": _BASES_R * _MIRROR}
for _b in _BASES.values():
    _b.setflags(write=False)


def _side(side: str) -> str:
    if side not in ("left", "right"):
        raise ValueError(f"side: expected 'left' or 'right', got {side!r}")
    return side


def anatomical_bases(side: str) -> np.ndarray:
    """``(15, 3, 3)``: per joint the unit axes (flex, abd, twist) as rows, MANO coords."""
    return _BASES[_side(side)]


def anatomical_to_hand_pose(angles, side: str) -> np.ndarray:
    """Anatomical angles ``(..., 15, 3)`` (flex, abd, twist; rad) -> ``hand_pose (..., 45)``."""
    a = np.asarray(angles, dtype=np.float64)
    if a.shape[-2:] != (15, 3):
        raise ValueError(f"angles: expected shape (..., 15, 3), got {a.shape}")
    aa = np.einsum("...jk,jkc->...jc", a, anatomical_bases(side))
    return aa.reshape(a.shape[:-2] + (45,))


def hand_pose_to_anatomical(hand_pose, side: str) -> np.ndarray:
    """Inverse of :func:`anatomical_to_hand_pose`: ``(..., 45)`` -> ``(..., 15, 3)``."""
    p = np.asarray(hand_pose, dtype=np.float64)
    if p.shape[-1:] != (45,):
        raise ValueError(f"hand_pose: expected shape (..., 45), got {p.shape}")
    aa = p.reshape(p.shape[:-1] + (15, 3))
    return np.einsum("...jc,jkc->...jk", aa, anatomical_bases(side))


def clip_to_limits(angles) -> np.ndarray:
    """Clip anatomical angles ``(..., 15, 3)`` into :data:`JOINT_LIMITS`."""
    a = np.asarray(angles, dtype=np.float64)
    if a.shape[-2:] != (15, 3):
        raise ValueError(f"angles: expected shape (..., 15, 3), got {a.shape}")
    return np.clip(a, JOINT_LIMITS[..., 0], JOINT_LIMITS[..., 1])


def _fingers(mcp, pip, dip, abd=(0.0, 0.0, 0.0, 0.0)):
    """Rows for index, middle, pinky, ring given per-finger (index, middle, ring, pinky)
    values (anatomical order) -> (12, 3) in hand_pose order (index, middle, pinky, ring)."""
    order = (0, 1, 3, 2)  # hand_pose finger order in terms of (index, middle, ring, pinky)
    rows = []
    for i in order:
        rows += [[mcp[i], abd[i], 0.0], [pip[i], 0.0, 0.0], [dip[i], 0.0, 0.0]]
    return np.array(rows)


def _thumb(cmc_f, cmc_a, cmc_t, mcp, ip):
    return np.array([[cmc_f, cmc_a, cmc_t], [mcp, 0.0, 0.0], [ip, 0.0, 0.0]])


def _curl(mcp, pip, dip, spread=(0.05, 0.0, -0.05, -0.10)):
    """Finger rows (12, 3) with every finger of (index, middle, ring, pinky) given one value
    per joint, or four values each."""

    def four(v):
        return (v,) * 4 if np.isscalar(v) else tuple(v)

    return _fingers(four(mcp), four(pip), four(dip), four(spread))


#: Anatomical templates (15, 3) of the variants and gestures (flex, abd, twist; rad).
_POSES: dict[str, np.ndarray] = {
    # taxonomy variants of task grasps
    "adducted_thumb": np.vstack([_curl(1.05, 1.30, 0.75, (0.0, 0.0, -0.03, -0.06)), _thumb(0.15, 0.35, 0.10, 0.10, 0.15)]),
    "tripod": np.vstack([_curl((0.60, 0.70, 1.30, 1.40), (0.55, 0.60, 1.50, 1.55), (0.25, 0.25, 0.90, 0.90)), _thumb(0.80, -0.30, 0.30, 0.25, 0.20)]),
    "prismatic_2f": np.vstack([_curl((0.55, 1.20, 1.30, 1.40), (0.30, 1.40, 1.50, 1.55), (0.10, 0.80, 0.90, 0.90)), _thumb(0.70, -0.25, 0.25, 0.20, 0.05)]),
    "lateral_pinch": np.vstack([_curl((0.90, 1.20, 1.30, 1.40), (1.30, 1.50, 1.55, 1.60), (0.70, 0.90, 0.90, 0.95)), _thumb(0.30, 0.10, 0.20, 0.30, 0.35)]),
    "palmar": np.vstack([_curl(0.20, 0.15, 0.10, (0.10, 0.0, -0.10, -0.20)), _thumb(0.25, 0.45, 0.15, 0.05, 0.05)]),
    # gestures and idle hands
    "fist": np.vstack([_curl(1.45, 1.80, 0.95), _thumb(0.80, -0.30, 0.30, 0.70, 0.60)]),
    "half_fist": np.vstack([_curl((0.70, 0.80, 0.90, 1.00), (0.95, 1.05, 1.10, 1.15), (0.50, 0.55, 0.60, 0.60)), _thumb(0.55, -0.10, 0.25, 0.35, 0.40)]),
    "spread": np.vstack([_curl(-0.10, 0.05, 0.05, (0.35, 0.0, -0.30, -0.40)), _thumb(0.20, 0.70, 0.20, 0.0, 0.0)]),
    "hook": np.vstack([_curl(0.10, 1.55, 1.10), _thumb(0.30, 0.15, 0.15, 0.10, 0.15)]),
    "claw": np.vstack([_curl(0.30, 1.25, 1.00, (0.15, 0.0, -0.12, -0.22)), _thumb(0.45, 0.20, 0.25, 0.30, 0.50)]),
    "count_2": np.vstack([_curl((0.0, 0.0, 1.45, 1.50), (0.05, 0.05, 1.75, 1.75), (0.02, 0.02, 0.90, 0.90), (0.25, -0.15, -0.05, -0.10)), _thumb(0.85, -0.40, 0.25, 0.60, 0.60)]),
    "count_3": np.vstack([_curl((0.0, 0.0, 0.05, 1.50), (0.05, 0.05, 0.05, 1.75), (0.02, 0.02, 0.02, 0.90), (0.25, 0.0, -0.20, -0.10)), _thumb(0.95, -0.45, 0.25, 0.70, 0.70)]),
    "count_4": np.vstack([_curl(0.0, 0.05, 0.02, (0.25, 0.0, -0.20, -0.35)), _thumb(0.95, -0.50, 0.25, 0.80, 0.80)]),
    "thumbs_up": np.vstack([_curl(1.45, 1.80, 0.95), _thumb(0.10, 0.50, 0.10, -0.15, -0.20)]),
    "ok": np.vstack([_curl((0.75, 0.15, 0.20, 0.30), (0.95, 0.20, 0.25, 0.30), (0.55, 0.10, 0.10, 0.15), (0.05, 0.0, -0.15, -0.30)), _thumb(0.75, -0.25, 0.30, 0.35, 0.45)]),
    "pinch_air": np.vstack([_curl((0.75, 0.90, 1.10, 1.25), (0.70, 1.10, 1.30, 1.40), (0.35, 0.60, 0.70, 0.75)), _thumb(0.75, -0.30, 0.30, 0.30, 0.35)]),
    "typing": np.vstack([_curl((0.35, 0.40, 0.45, 0.50), (0.65, 0.70, 0.70, 0.75), (0.30, 0.30, 0.35, 0.35), (0.10, 0.0, -0.08, -0.15)), _thumb(0.40, 0.10, 0.20, 0.20, 0.20)]),
}  # fmt: skip
_POSES["scratch"] = _POSES["claw"]  # the hold of scratching (its motion: reach.synth.activities.gestures)
_POSES["wave"] = np.vstack([_curl(0.05, 0.10, 0.05, (0.20, 0.0, -0.15, -0.28)), _thumb(0.50, 0.35, 0.30, 0.10, 0.10)])


def grasp_anatomical(name: str, param: float | None = None, hand_length: float = 0.185) -> np.ndarray:
    """Template anatomical angles ``(15, 3)`` (flex, abd, twist; rad) of grasp ``name``.

    ``param``: 'power' — object diameter (m, default 0.04); 'remote' — thumb press in [0, 1]
    (0 = thumb resting on the buttons); unused otherwise. ``hand_length`` (m, wrist to
    middle fingertip) scales the wrap of the power grasp.
    """
    if name not in GRASP_IDS:
        raise ValueError(f"name: expected one of {GRASP_NAMES}, got {name!r}")
    if name in _POSES:
        g = _POSES[name]
    elif name == "relaxed":
        g = np.vstack(
            [
                _fingers(
                    (0.25, 0.35, 0.45, 0.55),
                    (0.45, 0.55, 0.60, 0.65),
                    (0.25, 0.30, 0.30, 0.35),
                    (0.05, 0.0, -0.05, -0.10),
                ),
                _thumb(0.35, -0.10, 0.20, 0.25, 0.30),
            ]
        )
    elif name == "open":
        g = np.vstack(
            [
                _fingers((0.05,) * 4, (0.10,) * 4, (0.05,) * 4, (0.20, 0.0, -0.15, -0.28)),
                _thumb(0.50, 0.35, 0.30, 0.10, 0.10),
            ]
        )
    elif name == "flat":
        g = np.vstack(
            [
                _fingers((-0.05,) * 4, (0.03,) * 4, (0.02,) * 4, (0.06, 0.0, -0.05, -0.10)),
                _thumb(0.10, 0.10, 0.05, 0.05, 0.05),
            ]
        )
    elif name == "power":
        D = 0.04 if param is None else float(param)
        if not 0.005 <= D <= 0.2:
            raise ValueError(f"param: power-grasp diameter expected 0.005..0.2 m, got {param}")
        curl = min(3.4, 0.5 * hand_length / (D / 2 + 0.012))
        inc = np.array([0.0, 0.03, 0.06, 0.10])  # the ulnar fingers curl a little more
        g = np.vstack(
            [
                _fingers(0.33 * curl + inc, 0.42 * curl + inc, 0.25 * curl + inc, (0.03, 0.0, -0.03, -0.06)),
                _thumb(0.70 + 0.05 * curl, -0.20, 0.30, 0.15 + 0.12 * curl, 0.15 + 0.15 * curl),
            ]
        )
    elif name == "precision":
        g = np.vstack(
            [
                _fingers(
                    (0.55, 0.60, 0.70, 0.80),
                    (0.35, 0.40, 0.50, 0.60),
                    (0.15, 0.20, 0.25, 0.30),
                    (0.03, 0.0, -0.04, -0.08),
                ),
                _thumb(0.75, -0.35, 0.30, 0.20, 0.10),
            ]
        )
    elif name == "pinch":
        g = np.vstack(
            [
                _fingers(
                    (0.65, 0.70, 0.90, 1.00),
                    (0.85, 0.95, 1.20, 1.30),
                    (0.45, 0.50, 0.70, 0.75),
                    (0.05, 0.0, -0.05, -0.10),
                ),
                _thumb(0.70, -0.25, 0.30, 0.35, 0.45),
            ]
        )
    elif name == "point":
        g = np.vstack(
            [
                _fingers(
                    (0.05, 1.45, 1.50, 1.50),
                    (0.05, 1.70, 1.75, 1.75),
                    (0.02, 0.90, 0.90, 0.90),
                    (0.05, 0.0, -0.05, -0.10),
                ),
                _thumb(0.80, -0.40, 0.20, 0.60, 0.60),
            ]
        )
    elif name == "remote":
        p = 0.0 if param is None else float(np.clip(param, 0.0, 1.0))
        g = np.vstack(
            [
                _fingers(
                    (0.85, 1.00, 1.05, 1.10),
                    (1.00, 1.15, 1.20, 1.25),
                    (0.55, 0.65, 0.70, 0.75),
                    (0.02, 0.0, -0.03, -0.06),
                ),
                _thumb(0.55, -0.15, 0.30, 0.05 + 0.35 * p, 0.45 * p),
            ]
        )
    else:  # book: holding an open book from below / the side
        g = np.vstack(
            [
                _fingers(
                    (0.45, 0.50, 0.55, 0.60),
                    (0.30, 0.35, 0.40, 0.45),
                    (0.15, 0.15, 0.20, 0.20),
                    (0.04, 0.0, -0.04, -0.08),
                ),
                _thumb(0.50, 0.20, 0.30, 0.10, 0.05),
            ]
        )
    return clip_to_limits(g)


def subject_hand_style(rng: np.random.Generator) -> dict:
    """Per-person variation: ``offset (15, 3)`` added to every pose, ``gain`` scaling the
    flexion of the templates (tighter / looser grippers) and ``variants``: the way this person
    forms each task grasp of :data:`GRASP_VARIANTS` (task grasp -> variant name)."""
    offset = np.zeros((15, 3))
    offset[:, 0] = rng.normal(0.0, 0.08, 15)
    offset[:, 1] = rng.normal(0.0, 0.03, 15)
    offset[:, 2] = rng.normal(0.0, 0.015, 15)
    variants = {task: str(alts[int(rng.integers(len(alts)))]) for task, alts in GRASP_VARIANTS.items()}
    return {"offset": offset, "gain": float(rng.uniform(0.85, 1.15)), "variants": variants}


# --------------------------------------------------------------------------------------------
# hand orientation
# --------------------------------------------------------------------------------------------


def hand_axes_world(distal, volar, side: str) -> np.ndarray:
    """World anatomical axes ``(..., 3, 3)`` with columns (distal, dorsal, radial) from a
    finger direction ``distal (..., 3)`` and a palm-normal hint ``volar (..., 3)`` (made
    orthogonal to ``distal``). Right hand: radial = dorsal x distal; left: distal x dorsal."""
    _side(side)
    d = _unit(np.asarray(distal, dtype=np.float64))
    v = np.broadcast_to(np.asarray(volar, dtype=np.float64), d.shape)
    v = v - np.sum(v * d, -1, keepdims=True) * d
    if np.any(np.linalg.norm(v, axis=-1) < 1e-9):
        raise ValueError("volar: parallel to distal")
    dorsal = -_unit(v)
    radial = np.cross(dorsal, d) if side == "right" else np.cross(d, dorsal)
    return np.stack([d, dorsal, radial], axis=-1)


def hand_rotation(side: str, distal, volar) -> np.ndarray:
    """``R_world_from_mano (..., 3, 3)`` of a ``side`` hand whose fingers point along
    ``distal (..., 3)`` and whose palm faces ``volar (..., 3)`` (world)."""
    W = hand_axes_world(distal, volar, side)
    return W @ MANO_AXES[side].T


def grip_offset(grasp: str, hand_length: float, diameter: float | None = None) -> np.ndarray:
    """Where grasp ``grasp`` holds its object, relative to the wrist, in anatomical hand
    coordinates (distal, dorsal, radial) (m): the palm centre for 'flat', the cylinder axis
    for 'power' (``diameter`` m), the pinch point for 'pinch', etc."""
    L = float(hand_length)
    if grasp == "power":
        D = 0.04 if diameter is None else float(diameter)
        return np.array([0.43 * L, -(D / 2 + 0.10 * L), -0.03 * L])
    table = {
        "flat": (0.42, -0.13, 0.0),
        "relaxed": (0.40, -0.15, 0.0),
        "open": (0.42, -0.13, 0.0),
        "precision": (0.62, -0.12, 0.05),
        "pinch": (0.70, -0.16, 0.12),
        "point": (1.0, 0.0, 0.0),
        "remote": (0.45, -0.15, 0.0),
        "book": (0.55, -0.12, 0.0),
    }
    if grasp not in table:
        raise ValueError(f"grasp: expected one of {GRASP_NAMES}, got {grasp!r}")
    return np.array(table[grasp]) * L


def hand_to_world(R_world_from_mano, side: str, vec_anatomical) -> np.ndarray:
    """World vector ``(..., 3)`` of an anatomical-coordinates vector (distal, dorsal, radial)
    of a hand with rotation ``R_world_from_mano (..., 3, 3)``."""
    R = np.asarray(R_world_from_mano, dtype=np.float64)
    v = MANO_AXES[_side(side)] @ np.asarray(vec_anatomical, dtype=np.float64)
    return np.einsum("...ij,...j->...i", R, v)


def convert_to_frame(global_orient, hand_pose, side: str, target_axes) -> tuple[np.ndarray, np.ndarray]:
    """Express MANO-frame parameters in another hand layer's canonical frame.

    ``global_orient (..., 3)``, ``hand_pose (..., 45)`` as output by the twin; ``target_axes
    (3, 3)`` the target layer's canonical anatomical axes of this side as columns (distal,
    dorsal, radial) in its own coordinates (e.g. for a layer whose right hand has fingers
    along +x, back of the hand +y, thumb -z: ``[[1,0,0],[0,1,0],[0,0,-1]]`` transposed).
    With ``C = MANO_AXES[side] @ target_axes.T`` (mano_from_target):
    ``R_target = R_mano @ C`` and every joint's axis-angle becomes ``C.T @ aa`` (valid when the
    target layer's joint frames are aligned with its canonical frame at rest, as in MANO).
    """
    from reach.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    A = np.asarray(target_axes, dtype=np.float64)
    if A.shape != (3, 3):
        raise ValueError(f"target_axes: expected shape (3, 3), got {A.shape}")
    C = MANO_AXES[_side(side)] @ A.T
    if not np.allclose(C @ C.T, np.eye(3), atol=1e-6) or np.linalg.det(C) < 0:
        raise ValueError("target_axes: must be orthonormal with the same handedness as MANO's axes")
    go = np.asarray(global_orient, dtype=np.float64)
    hp = np.asarray(hand_pose, dtype=np.float64)
    if go.shape[-1:] != (3,) or hp.shape[-1:] != (45,):
        raise ValueError(f"global_orient/hand_pose: expected (..., 3)/(..., 45), got {go.shape}/{hp.shape}")
    R = axis_angle_to_matrix(go) @ C
    aa = hp.reshape(hp.shape[:-1] + (15, 3)) @ C  # (C.T @ aa) as row vectors
    return matrix_to_axis_angle(R), aa.reshape(hp.shape)
