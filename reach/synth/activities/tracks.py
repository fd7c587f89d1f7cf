"""What :func:`~reach.synth.activities.simulate_take` returns: the per-frame hand, object and
body tracks of one take (world frame, metres, seconds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach.geometry.rotations import axis_angle_to_matrix
from reach.synth import grasps as G
from reach.synth.skeleton import BodyGeometry


@dataclass
class HandTrack:
    """Per-frame hand of one ``side``.

    ``global_orient (T, 3)`` axis-angle of R_world_from_mano (MANO canonical frame of this
    side, see :mod:`reach.synth.grasps`), ``hand_pose (T, 45)`` MANO articulation
    (flat-hand mean), ``betas (10,)``, ``wrist (T, 3)`` world (m; = ``transl`` of the
    built-in hand), ``grasp_label (T,)`` str in :data:`reach.synth.grasps.GRASP_NAMES`,
    ``contact (T,)`` bool (touching furniture or an object), ``contact_point (T, 3)`` the
    furniture/prop point the hand is placed on during contact with a fixed or scripted target
    (NaN elsewhere), ``target_wrist (T, 3)`` the IK wrist target in those frames (NaN
    elsewhere), ``hand_length`` (m)."""

    side: str
    global_orient: np.ndarray
    hand_pose: np.ndarray
    betas: np.ndarray
    wrist: np.ndarray
    grasp_label: np.ndarray
    contact: np.ndarray
    contact_point: np.ndarray
    target_wrist: np.ndarray
    hand_length: float

    @property
    def transl(self) -> np.ndarray:
        return self.wrist

    @property
    def grasp_id(self) -> np.ndarray:
        return np.array([G.GRASP_IDS[g] for g in self.grasp_label], dtype=np.int64)

    def rotation(self) -> np.ndarray:
        """``(T, 3, 3)`` R_world_from_mano."""
        return axis_angle_to_matrix(self.global_orient)


@dataclass
class ObjectTrack:
    """A prop over the take: ``shape`` 'box' (``size`` = full extents) or 'capsule' (axis z,
    radius ``size[0]/2``, length ``size[2]``), ``sizes (T, 3)`` per-frame extents (constant
    here: a garment folds as two rigid halves, ``garment_k`` and ``garment_k_flap``),
    ``pose (T, 4, 4)`` world-from-object, ``holder (T,)`` '' / 'left' / 'right' (the hand it
    is attached to). Every room prop appears once; the fridge door and its handle swing."""

    name: str
    kind: str
    shape: str
    size: np.ndarray
    sizes: np.ndarray
    pose: np.ndarray
    holder: np.ndarray
    material: str


@dataclass
class TakeMotion:
    """Ground-truth motion of one take (world frame, metres, seconds).

    ``time (T,)``, ``joint_names`` (COCO-17 then extras), ``body_joints (T, K, 3)``,
    ``body_rotations (T, K, 3, 3)`` joint frames, ``geometry`` (:class:`BodyGeometry` with
    per-frame arrays), ``hands`` {'left', 'right'} -> :class:`HandTrack`, ``activity (T,)`` /
    ``phase (T,)`` labels, ``objects`` list of :class:`ObjectTrack`, chest cameras
    ``cam_from_world_left/right (T, 4, 4)`` (OpenCV, ``x_cam = R x_world + t``) and their rig
    ``right_from_left (4, 4)``, ``root_xy (T, 2)``, ``heading (T,)``."""

    fps: float
    time: np.ndarray
    joint_names: tuple[str, ...]
    body_joints: np.ndarray
    body_rotations: np.ndarray
    geometry: BodyGeometry
    hands: dict
    activity: np.ndarray
    phase: np.ndarray
    objects: list
    cam_from_world_left: np.ndarray
    cam_from_world_right: np.ndarray
    right_from_left: np.ndarray
    root_xy: np.ndarray
    heading: np.ndarray
    subject_id: str
    room_name: str

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    def object(self, name: str) -> ObjectTrack:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)
