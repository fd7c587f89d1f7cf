"""One hand layer for every hand model: MANO-style linear blend skinning in torch.

:class:`HandLayer` is built from a :class:`HandModelData` (the official MANO model through
:func:`reach.body.mano.load_mano`, or the built-in "reach-hand" through
:func:`reach.body.hand_mesh.build_reach_hand`) and maps ``(global_orient, hand_pose, betas,
transl)`` to 21 joints in the canonical order of :mod:`reach.body.joints`, the mesh vertices and
the per-joint global rotations. Metres, radians.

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

The built-in reach-hand's canonical frame (MANO_RIGHT's axes, wrist at the origin) is
documented in :mod:`reach.body.hand_mesh`.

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
    "to_trimesh",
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
            :func:`reach.body.hand_mesh.build_reach_hand`).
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
