"""Hand body models: the canonical 21-joint skeleton, one MANO-style hand layer, MANO loading.

- :mod:`reach.body.joints` — canonical joint order, parents, bones, OpenPose/ARCTIC converters,
  ``to_flat`` / ``to_hands_mean``.
- :mod:`reach.body.hand` — ``HandModelData``, ``HandLayer`` (LBS, torch), anatomical frames /
  limits / ``clamp_pose``, mirroring, ``to_trimesh``.
- :mod:`reach.body.hand_mesh` — the built-in reach-hand generator ``build_reach_hand``.
- :mod:`reach.body.mano` — ``load_mano`` (restricted unpickler, no chumpy), ``UnsafePickleError``.
- :mod:`reach.body.hand_model` — ``HandModel``: which of the two the annotation's θ/β (and every
  stage after it) are posed with, ``labels_hand_model`` from the params' hand regressor.
"""

from reach.body.hand import (
    HandLayer,
    HandModelData,
    HandOutput,
    JointLimits,
    clamp_pose,
    joint_limits,
    mirror_pose,
    to_trimesh,
)
from reach.body.hand_mesh import build_reach_hand
from reach.body.joints import JOINT_NAMES, NUM_JOINTS, PARENTS, to_flat, to_hands_mean
from reach.body.mano import UnsafePickleError, load_mano

__all__ = [
    "HandLayer",
    "HandModelData",
    "HandOutput",
    "JointLimits",
    "build_reach_hand",
    "clamp_pose",
    "joint_limits",
    "mirror_pose",
    "to_trimesh",
    "JOINT_NAMES",
    "NUM_JOINTS",
    "PARENTS",
    "to_flat",
    "to_hands_mean",
    "UnsafePickleError",
    "load_mano",
]
