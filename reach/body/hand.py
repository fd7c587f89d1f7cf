"""One hand layer for every hand model: MANO-style linear blend skinning in torch.

:class:`HandLayer` is built from a :class:`HandModelData` (the official MANO model through
:func:`reach.body.mano.load_mano`, or the built-in "reach-hand" through :func:`build_reach_hand`)
and maps ``(global_orient, hand_pose, betas, transl)`` to 21 joints in the canonical order of
:mod:`reach.body.joints`, the mesh vertices and the per-joint global rotations. Metres, radians.

Pose semantics are MANO's: every joint rotation is an axis-angle vector expressed in axes
parallel to the model's rest (template) frame, applied relative to the parent joint; the root
rotation ``global_orient`` turns the hand about joint 0 (the wrist). ``hand_pose`` is relative to
the flat hand when ``flat_hand_mean=True`` and relative to the model's ``hands_mean`` when
``flat_hand_mean=False`` (see :func:`reach.body.joints.to_flat`).

Where the wrist lands: ``joints[:, 0] = J_0(betas) + transl`` for any ``global_orient``. For the
built-in reach-hand ``J_0(betas) = 0`` (the wrist is the origin of the template), so
``joints[:, 0] == transl``. For official MANO ``J_0(betas)`` is the regressed wrist (about
``(0.096, 0.006, 0.006)`` m for the mean right hand), as in smplx.

Left hands. A left model is the x-mirror of a right model (as MANO_LEFT is of MANO_RIGHT):
with ``M = diag(-1, 1, 1)``, posing the left model with the mirrored parameters
(axis-angle ``(x, y, z) -> (x, -y, -z)`` per joint, ``transl -> M transl``, same ``betas``) gives
``M`` applied to the right model's output. :func:`mirror_pose` does the axis-angle part.

Built-in reach-hand canonical frame (right hand; the same axes as MANO_RIGHT's template):
origin at the wrist joint centre; fingers point along **-x** (wrist -> middle-finger MCP is -x);
**+z** points radially (towards the thumb/index side); **+y** is dorsal (back of the hand), so the
palm faces -y. The left reach-hand is the x-mirror: fingers along +x, thumb side +z, back +y.

Anatomical joint frames and limits. Each of the 16 joints has a rest frame
``F = [flexion axis, abduction axis, twist axis]`` (columns, see :func:`anatomical_frames`).
A joint rotation ``R`` (rest-aligned axes, as MANO) has anatomical angles
``(flexion, abduction, twist)`` = intrinsic XYZ Euler angles of ``F^T R F``. Positive flexion curls
the segment towards the palm (thumb: towards its pulp), positive abduction moves it radially,
the same for left and right hands (left frames are the mirrored right frames, so equal angles
give mirrored poses).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from reach.body.joints import FINGERS, MANO_PARENTS, NUM_MANO_JOINTS, to_flat, to_hands_mean
from reach.geometry.rotations import (
    axis_angle_to_matrix,
    euler_xyz_to_matrix,
    matrix_to_axis_angle,
    matrix_to_euler_xyz,
)

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "HandModelData",
    "HandOutput",
    "HandLayer",
    "JointLimits",
    "anatomical_frames",
    "joint_limits",
    "pose_from_anatomical",
    "pose_to_anatomical",
    "clamp_pose",
    "mirror_pose",
    "mirror_points",
    "mirror_model_data",
    "build_reach_hand",
    "to_trimesh",
    "REACH_HAND_BETAS",
]

_SIDES = ("right", "left")
_MIRROR = np.array([-1.0, 1.0, 1.0])


# --------------------------------------------------------------------------------------------
# Model data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HandModelData:
    """Everything a :class:`HandLayer` needs, as numpy arrays (metres, radians).

    Attributes:
        name: model name ("mano", "reach-hand").
        side: "right" or "left".
        v_template: ``(V, 3)`` rest vertices (flat hand, zero betas), model frame.
        faces: ``(F, 3)`` int64 triangle indices, counter-clockwise seen from outside.
        weights: ``(V, 16)`` skinning weights over the 16 MANO joints (rows sum to 1).
        shapedirs: ``(V, 3, NB)`` shape blend shapes: ``v = v_template + shapedirs @ betas``.
        hands_mean: ``(45,)`` mean articulation (axis-angle of joints 1..15), used when a layer
            has ``flat_hand_mean=False``.
        tip_vertex_ids: ``(5,)`` vertex ids of the thumb, index, middle, ring, pinky tips.
        joint_frames: ``(16, 3, 3)`` anatomical rest frames (columns flexion, abduction, twist).
        parents: ``(16,)`` kinematic tree; must be MANO's (:data:`reach.body.joints.MANO_PARENTS`).
        joint_regressor: ``(16, V)``; rest joints ``J = joint_regressor @ v_shaped`` (MANO).
        joint_template, joint_shapedirs: ``(16, 3)`` and ``(16, 3, NB)``; rest joints
            ``J = joint_template + joint_shapedirs @ betas`` (reach-hand). Give these or
            ``joint_regressor``, not both.
        posedirs: ``(V, 3, 135)`` pose-corrective blend shapes or None. The pose feature is
            ``(R_j - I)`` flattened row-major for joints 1..15 in order (MANO/smplx).
    """

    name: str
    side: str
    v_template: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    shapedirs: np.ndarray
    hands_mean: np.ndarray
    tip_vertex_ids: np.ndarray
    joint_frames: np.ndarray
    parents: np.ndarray = field(default_factory=lambda: MANO_PARENTS.copy())
    joint_regressor: np.ndarray | None = None
    joint_template: np.ndarray | None = None
    joint_shapedirs: np.ndarray | None = None
    posedirs: np.ndarray | None = None

    def __post_init__(self) -> None:
        def arr(name: str, shape: tuple[int | None, ...], dtype: Any = np.float64) -> np.ndarray:
            a = getattr(self, name)
            a = np.asarray(a)
            if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
                want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
                raise ValueError(f"HandModelData field '{name}': expected shape {want}, got {a.shape}")
            if dtype is np.int64:
                if not np.issubdtype(a.dtype, np.integer):
                    raise ValueError(f"HandModelData field '{name}': expected integers, got {a.dtype}")
            elif not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
                raise ValueError(f"HandModelData field '{name}': expected real numbers, got {a.dtype}")
            a = np.ascontiguousarray(a, dtype=dtype)
            if dtype is not np.int64 and not np.all(np.isfinite(a)):
                raise ValueError(f"HandModelData field '{name}': contains non-finite values")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
            return a

        if self.side not in _SIDES:
            raise ValueError(f"HandModelData field 'side': expected 'right' or 'left', got {self.side!r}")
        v = arr("v_template", (None, 3))
        n_v = v.shape[0]
        f = arr("faces", (None, 3), np.int64)
        if f.size and (f.min() < 0 or f.max() >= n_v):
            raise ValueError(f"HandModelData field 'faces': indices outside [0, {n_v})")
        w = arr("weights", (n_v, NUM_MANO_JOINTS))
        if not np.allclose(w.sum(axis=1), 1.0, atol=1e-4):
            raise ValueError("HandModelData field 'weights': rows must sum to 1")
        s = arr("shapedirs", (n_v, 3, None))
        arr("hands_mean", (45,))
        t = arr("tip_vertex_ids", (5,), np.int64)
        if t.min() < 0 or t.max() >= n_v:
            raise ValueError(f"HandModelData field 'tip_vertex_ids': ids outside [0, {n_v})")
        fr = arr("joint_frames", (NUM_MANO_JOINTS, 3, 3))
        if not np.allclose(fr @ np.swapaxes(fr, 1, 2), np.eye(3), atol=1e-6) or not np.allclose(
            np.linalg.det(fr), 1.0, atol=1e-6
        ):
            raise ValueError("HandModelData field 'joint_frames': expected rotation matrices")
        p = arr("parents", (NUM_MANO_JOINTS,), np.int64)
        if not np.array_equal(p, MANO_PARENTS):
            raise ValueError(
                f"HandModelData field 'parents': expected MANO's tree {MANO_PARENTS.tolist()}, got {p.tolist()}"
            )
        has_reg = self.joint_regressor is not None
        has_tpl = self.joint_template is not None or self.joint_shapedirs is not None
        if has_reg == has_tpl:
            raise ValueError("HandModelData: give either 'joint_regressor' or ('joint_template', 'joint_shapedirs')")
        if has_reg:
            arr("joint_regressor", (NUM_MANO_JOINTS, n_v))
        else:
            if self.joint_template is None or self.joint_shapedirs is None:
                raise ValueError("HandModelData: 'joint_template' and 'joint_shapedirs' go together")
            arr("joint_template", (NUM_MANO_JOINTS, 3))
            arr("joint_shapedirs", (NUM_MANO_JOINTS, 3, s.shape[2]))
        if self.posedirs is not None:
            arr("posedirs", (n_v, 3, 9 * (NUM_MANO_JOINTS - 1)))

    @property
    def num_betas(self) -> int:
        return int(self.shapedirs.shape[2])

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    def rest_joints(self, betas: np.ndarray | None = None) -> np.ndarray:
        """Rest joints ``(16, 3)`` [m] for ``betas`` ``(NB,)`` (zeros if None), model frame."""
        b = np.zeros(self.num_betas) if betas is None else np.asarray(betas, dtype=np.float64)
        if b.shape != (self.num_betas,):
            raise ValueError(f"betas: expected shape ({self.num_betas},), got {b.shape}")
        if self.joint_regressor is not None:
            return self.joint_regressor @ (self.v_template + self.shapedirs @ b)
        return self.joint_template + self.joint_shapedirs @ b


# --------------------------------------------------------------------------------------------
# Mirroring
# --------------------------------------------------------------------------------------------


def mirror_pose(pose: Any) -> Any:
    """Mirror axis-angle poses through the x = 0 plane: ``(..., 3k)`` -> ``(..., 3k)``.

    Each joint's ``(x, y, z)`` becomes ``(x, -y, -z)`` (``M R M`` with ``M = diag(-1, 1, 1)``).
    Works for ``global_orient (..., 3)``, ``hand_pose (..., 45)`` or full poses; numpy or torch.
    """
    shape = tuple(pose.shape)
    if len(shape) < 1 or shape[-1] % 3:
        raise ValueError(f"pose: expected shape (..., 3k) axis-angle, got {shape}")
    sign = np.tile([1.0, -1.0, -1.0], shape[-1] // 3)
    if isinstance(pose, torch.Tensor):
        return pose * torch.as_tensor(sign, dtype=pose.dtype, device=pose.device)
    return np.asarray(pose, dtype=np.float64) * sign


def mirror_points(points: Any) -> Any:
    """Mirror points ``(..., 3)`` through the x = 0 plane (negate x); numpy or torch."""
    if tuple(points.shape)[-1:] != (3,):
        raise ValueError(f"points: expected shape (..., 3), got {tuple(points.shape)}")
    if isinstance(points, torch.Tensor):
        return points * torch.as_tensor(_MIRROR, dtype=points.dtype, device=points.device)
    return np.asarray(points, dtype=np.float64) * _MIRROR


def mirror_model_data(data: HandModelData) -> HandModelData:
    """The x-mirrored model: right <-> left, with mirrored pose semantics (module docstring).

    Template, joints and shape directions are x-mirrored, face winding is reversed (so normals
    stay outward), ``hands_mean`` is mirrored with :func:`mirror_pose`, joint frames become
    ``-M F`` (:func:`anatomical_frames` of the mirrored joints). Pose correctives are not
    mirrored (their feature is pose-dependent); models with ``posedirs`` are refused.
    """
    if data.posedirs is not None:
        raise ValueError("mirror_model_data: models with posedirs cannot be mirrored here")
    m3 = _MIRROR[None, :, None]
    return HandModelData(
        name=data.name,
        side="left" if data.side == "right" else "right",
        v_template=data.v_template * _MIRROR,
        faces=data.faces[:, [0, 2, 1]],
        weights=data.weights,
        shapedirs=data.shapedirs * m3,
        hands_mean=mirror_pose(data.hands_mean),
        tip_vertex_ids=data.tip_vertex_ids,
        joint_frames=-(_MIRROR[None, :, None] * data.joint_frames),
        parents=data.parents,
        joint_regressor=data.joint_regressor,
        joint_template=None if data.joint_template is None else data.joint_template * _MIRROR,
        joint_shapedirs=None if data.joint_shapedirs is None else data.joint_shapedirs * m3,
    )


# --------------------------------------------------------------------------------------------
# Anatomical frames, limits, clamping
# --------------------------------------------------------------------------------------------

#: The segment each joint rotates ends at this canonical joint (wrist: the middle MCP).
_CHILD = np.array([4, 2, 3, 17, 5, 6, 18, 8, 9, 20, 11, 12, 19, 14, 15, 16], dtype=np.int64)
_THUMB_PULP_DEG = 40.0  # thumb pulp direction: ulnar, tilted this much towards the palm


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("degenerate hand geometry: zero-length direction")
    return v / n


def anatomical_frames(rest_joints: np.ndarray, side: str) -> np.ndarray:
    """Anatomical rest frames ``(16, 3, 3)`` from rest joints ``(21, 3)`` (canonical order, metres).

    For joint j with segment direction ``d`` (towards its child joint; wrist: towards the
    middle MCP) and palmar direction ``p`` (palm normal, pointing out of the palm; for the
    thumb joints the pulp direction: ulnar, tilted 40 deg palmar) made orthogonal to ``d``, the
    frame columns are ``[d x p, -s p, s d]`` with ``s = +1`` for a right hand, ``-1`` for a left
    hand: flexion axis, abduction axis, twist axis. A positive rotation about the flexion axis
    moves ``d`` towards ``p``; about the abduction axis, radially. The palm normal comes from
    ``s (index1 - wrist) x (pinky1 - wrist)``, the radial direction from ``index1 - pinky1``.
    Frames are rotations (det +1); the left frames of a mirrored hand are ``-M F_right``.
    """
    j = np.asarray(rest_joints, dtype=np.float64)
    if j.shape != (21, 3):
        raise ValueError(f"rest_joints: expected shape (21, 3), got {j.shape}")
    if side not in _SIDES:
        raise ValueError(f"side: expected 'right' or 'left', got {side!r}")
    s = 1.0 if side == "right" else -1.0
    palmar = _unit(s * np.cross(j[1] - j[0], j[7] - j[0]))
    radial = _unit(j[1] - j[7])
    a = np.radians(_THUMB_PULP_DEG)
    thumb_pulp = -np.cos(a) * radial + np.sin(a) * palmar
    frames = np.empty((NUM_MANO_JOINTS, 3, 3))
    for k in range(NUM_MANO_JOINTS):
        d = _unit(j[_CHILD[k]] - j[k])
        p = thumb_pulp if k in FINGERS["thumb"] else palmar
        p = _unit(p - (p @ d) * d)
        frames[k] = np.stack([np.cross(d, p), -s * p, s * d], axis=1)
    return frames


@dataclass(frozen=True)
class JointLimits:
    """Per finger joint (canonical joints 1..15) anatomical angle limits [rad].

    ``lower``/``upper`` are ``(15, 3)``: columns flexion, abduction, twist (module docstring).
    """

    lower: np.ndarray
    upper: np.ndarray


# Approximate active ranges of motion [deg] (clinical goniometry norms, rounded generously);
# meant to keep synthetic poses plausible, not as a biomechanical model.
_LIMITS_DEG = {
    "mcp": ((-30, -25, -15), (90, 25, 15)),
    "pip": ((-5, -5, -5), (110, 5, 5)),
    "dip": ((-10, -5, -5), (90, 5, 5)),
    "thumb_cmc": ((-25, -30, -30), (55, 45, 30)),
    "thumb_mcp": ((-15, -10, -10), (65, 10, 10)),
    "thumb_ip": ((-20, -5, -5), (90, 5, 5)),
}
_JOINT_KIND = ["mcp", "pip", "dip"] * 4 + ["thumb_cmc", "thumb_mcp", "thumb_ip"]


def joint_limits() -> JointLimits:
    """Anatomical limits for the 15 finger joints, canonical order (index, middle, pinky, ring,
    thumb), as (flexion, abduction, twist) in radians. The same for left and right hands.

    MCP: flexion -30..90 deg, abduction +-25, twist +-15. PIP: -5..110, +-5, +-5.
    DIP: -10..90, +-5, +-5. Thumb CMC: -25..55, -30..45, +-30; thumb MCP: -15..65, +-10, +-10;
    thumb IP: -20..90, +-5, +-5.
    """
    lo = np.radians([_LIMITS_DEG[k][0] for k in _JOINT_KIND])
    hi = np.radians([_LIMITS_DEG[k][1] for k in _JOINT_KIND])
    return JointLimits(lower=lo, upper=hi)


def _torch_in(x: Any, name: str, trailing: tuple[int, ...]) -> tuple[torch.Tensor, bool]:
    shape = tuple(x.shape)
    if len(shape) < len(trailing) or shape[len(shape) - len(trailing) :] != trailing:
        want = "(..., " + ", ".join(map(str, trailing)) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {shape}")
    if isinstance(x, torch.Tensor):
        return x, False
    return torch.from_numpy(np.array(x, dtype=np.float64)), True


def _frames_like(joint_frames: Any, ref: torch.Tensor) -> torch.Tensor:
    f = joint_frames if isinstance(joint_frames, torch.Tensor) else torch.from_numpy(np.array(joint_frames))
    if tuple(f.shape) != (NUM_MANO_JOINTS, 3, 3):
        raise ValueError(f"joint_frames: expected shape (16, 3, 3), got {tuple(f.shape)}")
    return f[1:].to(dtype=ref.dtype, device=ref.device)


def pose_to_anatomical(hand_pose: Any, joint_frames: Any) -> Any:
    """Flat-relative ``hand_pose (..., 45)`` [rad] -> anatomical angles ``(..., 15, 3)`` [rad].

    Angles are (flexion, abduction, twist), intrinsic XYZ Euler of ``F^T R F`` per joint, with
    ``joint_frames (16, 3, 3)`` from :func:`anatomical_frames`. numpy or torch (differentiable).
    """
    t, was_np = _torch_in(hand_pose, "hand_pose", (45,))
    f = _frames_like(joint_frames, t)
    rot = axis_angle_to_matrix(t.reshape(*t.shape[:-1], 15, 3))
    local = f.transpose(-1, -2) @ rot @ f
    out = matrix_to_euler_xyz(local)
    return out.numpy() if was_np else out


def pose_from_anatomical(angles: Any, joint_frames: Any) -> Any:
    """Anatomical angles ``(..., 15, 3)`` [rad] -> flat-relative ``hand_pose (..., 45)`` [rad].

    Inverse of :func:`pose_to_anatomical` (for abduction within +-90 deg). numpy or torch.
    """
    t, was_np = _torch_in(angles, "angles", (15, 3))
    f = _frames_like(joint_frames, t)
    local = euler_xyz_to_matrix(t)
    rot = f @ local @ f.transpose(-1, -2)
    out = matrix_to_axis_angle(rot).reshape(*t.shape[:-2], 45)
    return out.numpy() if was_np else out


def clamp_pose(hand_pose: Any, joint_frames: Any, limits: JointLimits | None = None) -> Any:
    """Clamp a flat-relative ``hand_pose (..., 45)`` [rad] to anatomical ``limits``.

    The pose goes to anatomical angles (:func:`pose_to_anatomical`), each angle is clipped to
    ``[lower, upper]`` (default :func:`joint_limits`) and the result is converted back. A pose
    inside the limits comes back unchanged (up to round-off). numpy or torch.
    """
    lim = joint_limits() if limits is None else limits
    t, was_np = _torch_in(hand_pose, "hand_pose", (45,))
    ang = pose_to_anatomical(t, joint_frames)
    lo = torch.as_tensor(lim.lower, dtype=t.dtype, device=t.device)
    hi = torch.as_tensor(lim.upper, dtype=t.dtype, device=t.device)
    if tuple(lo.shape) != (15, 3) or tuple(hi.shape) != (15, 3):
        raise ValueError(f"limits: expected (15, 3) lower/upper, got {tuple(lo.shape)}, {tuple(hi.shape)}")
    out = pose_from_anatomical(torch.maximum(torch.minimum(ang, hi), lo), joint_frames)
    return out.numpy() if was_np else out


# --------------------------------------------------------------------------------------------
# The layer
# --------------------------------------------------------------------------------------------


@dataclass
class HandOutput:
    """Result of :meth:`HandLayer.forward` (torch tensors; metres, model/world frame).

    Attributes:
        joints: ``(B, 21, 3)`` canonical order (16 MANO joints + 5 tip vertices), incl. ``transl``.
        vertices: ``(B, V, 3)`` posed mesh, incl. ``transl``.
        faces: ``(F, 3)`` int64, shared by the batch.
        global_rotations: ``(B, 16, 3, 3)`` world rotation of each joint's frame (the product
            of the rotations along its chain, root first).
        full_pose: ``(B, 16, 3)`` the applied axis-angle rotations, flat-hand-relative
            (``hands_mean`` already added when ``flat_hand_mean=False``).
        rest_joints: ``(B, 16, 3)`` unposed joints ``J(betas)`` (no ``transl``).
    """

    joints: torch.Tensor
    vertices: torch.Tensor
    faces: torch.Tensor
    global_rotations: torch.Tensor
    full_pose: torch.Tensor
    rest_joints: torch.Tensor


def _levels(parents: np.ndarray) -> list[np.ndarray]:
    depth = np.zeros(len(parents), dtype=np.int64)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    return [np.flatnonzero(depth == d) for d in range(1, int(depth.max()) + 1)]


class HandLayer(nn.Module):
    """Batched, differentiable MANO-style hand layer (see the module docstring for conventions).

    Args:
        data: the hand model (MANO from :func:`reach.body.mano.load_mano`, or
            :func:`build_reach_hand`).
        flat_hand_mean: required. True: ``hand_pose = 0`` is the flat hand. False: ``hand_pose``
            is an offset from ``data.hands_mean`` (smplx's default).
        dtype: floating dtype of the buffers; inputs are cast to it.
    """

    def __init__(self, data: HandModelData, *, flat_hand_mean: bool, dtype: torch.dtype = torch.float32):
        super().__init__()
        if not isinstance(data, HandModelData):
            raise ValueError(f"data: expected HandModelData, got {type(data).__name__}")
        if not isinstance(flat_hand_mean, bool):
            raise ValueError(f"flat_hand_mean: expected a bool, got {flat_hand_mean!r}")
        if not dtype.is_floating_point:
            raise ValueError(f"dtype: expected a floating dtype, got {dtype}")
        self.data = data
        self.side = data.side
        self.flat_hand_mean = flat_hand_mean
        self.num_betas = data.num_betas

        def buf(name: str, a: np.ndarray | None, dt: torch.dtype = dtype) -> None:
            self.register_buffer(name, None if a is None else torch.as_tensor(np.array(a), dtype=dt))

        buf("v_template", data.v_template)
        buf("shapedirs", data.shapedirs)
        buf("posedirs", data.posedirs)
        buf("weights", data.weights)
        buf("hands_mean", data.hands_mean)
        buf("joint_regressor", data.joint_regressor)
        buf("joint_template", data.joint_template)
        buf("joint_shapedirs", data.joint_shapedirs)
        buf("joint_frames", data.joint_frames)
        buf("faces", data.faces, torch.int64)
        buf("tip_vertex_ids", data.tip_vertex_ids, torch.int64)
        self._parents = data.parents.copy()
        self._levels = _levels(self._parents)

    @property
    def dtype(self) -> torch.dtype:
        return self.v_template.dtype

    def _input(self, x: Any, name: str, width: int, batch: int | None) -> torch.Tensor:
        if not isinstance(x, torch.Tensor):
            x = torch.from_numpy(np.array(x, dtype=np.float64))
        shape = tuple(x.shape)
        if len(shape) != 2 or shape[1] != width or (batch is not None and shape[0] != batch):
            b = "B" if batch is None else str(batch)
            raise ValueError(f"{name}: expected shape ({b}, {width}), got {shape}")
        return x.to(dtype=self.dtype, device=self.v_template.device)

    def forward(
        self,
        global_orient: torch.Tensor,
        hand_pose: torch.Tensor,
        betas: torch.Tensor | None = None,
        transl: torch.Tensor | None = None,
    ) -> HandOutput:
        """Pose the hand.

        Args:
            global_orient: ``(B, 3)`` axis-angle [rad] of the wrist, model frame -> world.
            hand_pose: ``(B, 45)`` axis-angle [rad] of joints 1..15 (canonical order),
                flat-relative or hands-mean-relative according to ``flat_hand_mean``.
            betas: ``(B, k)`` shape coefficients, ``k <= num_betas`` (missing ones are zero);
                None = zeros.
            transl: ``(B, 3)`` [m] added to every output point; None = zeros.

        Returns:
            :class:`HandOutput`.
        """
        go = self._input(global_orient, "global_orient", 3, None)
        bsz = go.shape[0]
        hp = self._input(hand_pose, "hand_pose", 45, bsz)
        dev, dt = go.device, go.dtype
        if betas is None:
            b = torch.zeros(bsz, self.num_betas, dtype=dt, device=dev)
        else:
            if not isinstance(betas, torch.Tensor):
                betas = torch.from_numpy(np.array(betas, dtype=np.float64))
            if betas.ndim != 2 or betas.shape[0] != bsz or betas.shape[1] > self.num_betas:
                raise ValueError(f"betas: expected shape ({bsz}, k<={self.num_betas}), got {tuple(betas.shape)}")
            b = betas.to(dtype=dt, device=dev)
            if b.shape[1] < self.num_betas:
                b = torch.cat([b, b.new_zeros(bsz, self.num_betas - b.shape[1])], dim=1)
        t = torch.zeros(bsz, 3, dtype=dt, device=dev) if transl is None else self._input(transl, "transl", 3, bsz)

        pose = hp if self.flat_hand_mean else to_flat(hp, self.hands_mean)
        full = torch.cat([go, pose], dim=1).reshape(bsz, NUM_MANO_JOINTS, 3)
        rot = axis_angle_to_matrix(full)  # (B, 16, 3, 3)

        v_shaped = self.v_template + torch.einsum("vck,bk->bvc", self.shapedirs, b)
        if self.joint_regressor is not None:
            rest = torch.einsum("jv,bvc->bjc", self.joint_regressor, v_shaped)
        else:
            rest = self.joint_template + torch.einsum("jck,bk->bjc", self.joint_shapedirs, b)
        if self.posedirs is not None:
            eye = torch.eye(3, dtype=dt, device=dev)
            feat = (rot[:, 1:] - eye).reshape(bsz, 9 * (NUM_MANO_JOINTS - 1))
            v_posed = v_shaped + torch.einsum("vck,bk->bvc", self.posedirs, feat)
        else:
            v_posed = v_shaped

        # Forward kinematics, level by level (parents always on the previous level).
        par = self._parents
        rel = rest.clone()
        rel[:, 1:] = rest[:, 1:] - rest[:, par[1:]]
        g_rot = [rot[:, 0]] + [None] * (NUM_MANO_JOINTS - 1)
        g_pos = [rest[:, 0]] + [None] * (NUM_MANO_JOINTS - 1)
        for level in self._levels:
            p_rot = torch.stack([g_rot[par[j]] for j in level], dim=1)
            p_pos = torch.stack([g_pos[par[j]] for j in level], dim=1)
            lv = torch.as_tensor(level, device=dev)
            r = p_rot @ rot[:, lv]
            x = p_pos + (p_rot @ rel[:, lv, :, None])[..., 0]
            for i, j in enumerate(level):
                g_rot[j], g_pos[j] = r[:, i], x[:, i]
        G = torch.stack(g_rot, dim=1)  # (B, 16, 3, 3)
        Jp = torch.stack(g_pos, dim=1)  # (B, 16, 3)

        # Skinning: v = sum_j w_j (G_j (v - J_j) + Jp_j).
        skin_t = Jp - (G @ rest[..., None])[..., 0]
        blend_r = torch.einsum("vj,bjrc->bvrc", self.weights, G)
        blend_t = torch.einsum("vj,bjc->bvc", self.weights, skin_t)
        verts = (blend_r @ v_posed[..., None])[..., 0] + blend_t

        joints = torch.cat([Jp, verts[:, self.tip_vertex_ids]], dim=1) + t[:, None]
        return HandOutput(
            joints=joints,
            vertices=verts + t[:, None],
            faces=self.faces,
            global_rotations=G,
            full_pose=full,
            rest_joints=rest,
        )

    def clamp_pose(self, hand_pose: torch.Tensor, limits: JointLimits | None = None) -> torch.Tensor:
        """Clamp ``hand_pose (B, 45)`` in this layer's convention (flat or hands-mean-relative)
        to anatomical limits (:func:`clamp_pose`); returns the same convention."""
        if self.flat_hand_mean:
            return clamp_pose(hand_pose, self.joint_frames, limits)
        flat = to_flat(hand_pose, self.hands_mean.to(hand_pose.dtype))
        return to_hands_mean(clamp_pose(flat, self.joint_frames, limits), self.hands_mean.to(hand_pose.dtype))


def to_trimesh(output: HandOutput, i: int = 0) -> trimesh.Trimesh:
    """Batch element ``i`` of ``output`` as a ``trimesh.Trimesh`` (metres, not processed)."""
    import trimesh  # here, not at the top: it costs every process that poses a hand 0.7 s

    n = output.vertices.shape[0]
    if not -n <= i < n:
        raise ValueError(f"i: batch index {i} outside a batch of {n}")
    v = output.vertices[i].detach().cpu().double().numpy()
    f = output.faces.detach().cpu().numpy()
    return trimesh.Trimesh(vertices=v, faces=f, process=False)


# --------------------------------------------------------------------------------------------
# Built-in "reach-hand" model
# --------------------------------------------------------------------------------------------
#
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
