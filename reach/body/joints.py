"""The canonical 21-joint hand skeleton, its converters, and the hands-mean convention.

Canonical order (MANO's 16 joints in the smplx / ARCTIC order, then 5 fingertips)::

     0 wrist
     1 index1  (MCP)     2 index2  (PIP)     3 index3  (DIP)
     4 middle1 (MCP)     5 middle2 (PIP)     6 middle3 (DIP)
     7 pinky1  (MCP)     8 pinky2  (PIP)     9 pinky3  (DIP)
    10 ring1   (MCP)    11 ring2   (PIP)    12 ring3   (DIP)
    13 thumb1  (CMC)    14 thumb2  (MCP)    15 thumb3  (IP)
    16 thumb tip  17 index tip  18 middle tip  19 ring tip  20 pinky tip

Joints 0..15 are MANO's native joint order (``kintree_table`` of MANO_RIGHT/LEFT.pkl, which is
also the order smplx uses). Joints 1..15 carry the 45 MANO articulation parameters θ, three
axis-angle numbers each, in this order. The tips are mesh vertices, appended in the order of
smplx's ``VERTEX_IDS['mano']`` (thumb, index, middle, ring, pinky).

ARCTIC (``zc-alexfan/arctic``) computes its 21 hand joints with ``smplx==0.1.28``'s MANO layer
after uncommenting ``joints = self.vertex_joint_selector(vertices, joints)`` (docs/setup.md of
that repository), i.e. the 16 MANO joints followed by the smplx tips in the order above. ARCTIC's
order is therefore the canonical order and :data:`CANONICAL_TO_ARCTIC` is the identity.

OpenPose hand order: 0 wrist, 1-4 thumb (CMC, MCP, IP, tip), 5-8 index (MCP, PIP, DIP, tip),
9-12 middle, 13-16 ring, 17-20 pinky.

Index arrays follow one rule: ``x_dst = x_src[..., SRC_TO_DST, :]`` takes joints (axis -2) in
the source order and returns them in the destination order.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

__all__ = [
    "NUM_JOINTS",
    "NUM_MANO_JOINTS",
    "JOINT_NAMES",
    "PARENTS",
    "MANO_PARENTS",
    "FINGER_JOINTS",
    "TIP_JOINTS",
    "WRIST",
    "FINGERS",
    "BONES",
    "OPENPOSE_JOINT_NAMES",
    "CANONICAL_TO_OPENPOSE",
    "OPENPOSE_TO_CANONICAL",
    "CANONICAL_TO_ARCTIC",
    "ARCTIC_TO_CANONICAL",
    "to_openpose",
    "from_openpose",
    "to_arctic",
    "from_arctic",
    "to_flat",
    "to_hands_mean",
]

NUM_JOINTS = 21
NUM_MANO_JOINTS = 16
WRIST = 0

JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "index1", "index2", "index3",
    "middle1", "middle2", "middle3",
    "pinky1", "pinky2", "pinky3",
    "ring1", "ring2", "ring3",
    "thumb1", "thumb2", "thumb3",
    "thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip",
)  # fmt: skip

#: Parent of each canonical joint (-1 for the wrist). Tips hang off the last finger joint.
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14, 15, 3, 6, 12, 9], dtype=np.int64)
PARENTS.setflags(write=False)

#: MANO's kinematic tree (first row of ``kintree_table``, root as -1).
MANO_PARENTS = PARENTS[:NUM_MANO_JOINTS].copy()
MANO_PARENTS.setflags(write=False)

#: The 15 joints that carry θ (``hand_pose`` is ``(B, 45)`` = these joints x 3, in this order).
FINGER_JOINTS = np.arange(1, 16, dtype=np.int64)
FINGER_JOINTS.setflags(write=False)

#: Tip joints in canonical order: thumb, index, middle, ring, pinky.
TIP_JOINTS = np.arange(16, 21, dtype=np.int64)
TIP_JOINTS.setflags(write=False)

#: Per finger, the chain from the first joint to the tip (canonical indices), thumb to pinky.
FINGERS: dict[str, tuple[int, int, int, int]] = {
    "thumb": (13, 14, 15, 16),
    "index": (1, 2, 3, 17),
    "middle": (4, 5, 6, 18),
    "ring": (10, 11, 12, 19),
    "pinky": (7, 8, 9, 20),
}

#: The 20 bones as (parent, child) pairs, for drawing.
BONES: tuple[tuple[int, int], ...] = tuple((int(PARENTS[j]), j) for j in range(1, NUM_JOINTS))

OPENPOSE_JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb1", "thumb2", "thumb3", "thumb_tip",
    "index1", "index2", "index3", "index_tip",
    "middle1", "middle2", "middle3", "middle_tip",
    "ring1", "ring2", "ring3", "ring_tip",
    "pinky1", "pinky2", "pinky3", "pinky_tip",
)  # fmt: skip


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


#: ``openpose = canonical[..., CANONICAL_TO_OPENPOSE, :]``
CANONICAL_TO_OPENPOSE = _ro(np.array([JOINT_NAMES.index(n) for n in OPENPOSE_JOINT_NAMES], dtype=np.int64))
#: ``canonical = openpose[..., OPENPOSE_TO_CANONICAL, :]``
OPENPOSE_TO_CANONICAL = _ro(np.argsort(CANONICAL_TO_OPENPOSE).astype(np.int64))
#: ARCTIC's 21-joint order is the canonical order (see module docstring): identity.
CANONICAL_TO_ARCTIC = _ro(np.arange(NUM_JOINTS, dtype=np.int64))
ARCTIC_TO_CANONICAL = _ro(np.argsort(CANONICAL_TO_ARCTIC).astype(np.int64))


def _reorder(joints: Any, index: np.ndarray, name: str) -> Any:
    shape = tuple(joints.shape)
    if len(shape) < 2 or shape[-2] != NUM_JOINTS:
        raise ValueError(f"{name}: expected shape (..., {NUM_JOINTS}, D), got {shape}")
    if isinstance(joints, torch.Tensor):
        return joints[..., torch.from_numpy(np.array(index)).to(joints.device), :]
    return np.asarray(joints)[..., index, :]


def to_openpose(joints: Any) -> Any:
    """Canonical ``(..., 21, D)`` -> OpenPose hand order ``(..., 21, D)`` (numpy or torch)."""
    return _reorder(joints, CANONICAL_TO_OPENPOSE, "joints")


def from_openpose(joints: Any) -> Any:
    """OpenPose hand order ``(..., 21, D)`` -> canonical ``(..., 21, D)`` (numpy or torch)."""
    return _reorder(joints, OPENPOSE_TO_CANONICAL, "joints")


def to_arctic(joints: Any) -> Any:
    """Canonical ``(..., 21, D)`` -> ARCTIC order (the same order; returns a reindexed copy)."""
    return _reorder(joints, CANONICAL_TO_ARCTIC, "joints")


def from_arctic(joints: Any) -> Any:
    """ARCTIC order ``(..., 21, D)`` -> canonical (the same order; returns a reindexed copy)."""
    return _reorder(joints, ARCTIC_TO_CANONICAL, "joints")


def _check_pose(theta: Any, hands_mean: Any) -> None:
    ts, ms = tuple(theta.shape), tuple(hands_mean.shape)
    if len(ts) < 1 or ts[-1] != 45:
        raise ValueError(f"theta: expected shape (..., 45) axis-angle [rad], got {ts}")
    if ms != (45,):
        raise ValueError(f"hands_mean: expected shape (45,) axis-angle [rad], got {ms}")


def _mean_like(theta: Any, hands_mean: Any) -> Any:
    if isinstance(theta, torch.Tensor):
        if not isinstance(hands_mean, torch.Tensor):
            hands_mean = torch.from_numpy(np.array(hands_mean, dtype=np.float64))
        return hands_mean.to(dtype=theta.dtype, device=theta.device)
    return np.asarray(hands_mean, dtype=np.float64)


def to_flat(theta: Any, hands_mean: Any) -> Any:
    """Hands-mean-relative θ ``(..., 45)`` -> flat-hand-relative θ ``(..., 45)`` [rad].

    MANO/smplx with ``flat_hand_mean=False`` interpret ``hand_pose`` as an offset from the
    dataset mean pose: the rotation applied at each joint is ``hand_pose + hands_mean``
    (addition of axis-angle vectors, exactly as smplx does). ``flat_hand_mean=True`` applies
    ``hand_pose`` directly (zero = flat hand). This returns ``theta + hands_mean``.
    ``hands_mean`` is ``(45,)``, in the same joint order (canonical joints 1..15).
    """
    _check_pose(theta, hands_mean)
    return theta + _mean_like(theta, hands_mean)


def to_hands_mean(theta_flat: Any, hands_mean: Any) -> Any:
    """Flat-hand-relative θ ``(..., 45)`` -> hands-mean-relative θ: ``theta_flat - hands_mean``.

    Inverse of :func:`to_flat`; see there for the convention.
    """
    _check_pose(theta_flat, hands_mean)
    return theta_flat - _mean_like(theta_flat, hands_mean)
