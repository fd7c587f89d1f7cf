"""Parametric body skeleton: proportions, forward kinematics, limb IK, postures, capsule
geometry and the chest-camera mount of the synthetic twin.

Frames and units
----------------
* World: metres, z up (``docs/conventions.md``).
* Body frames: every joint frame of the rest pose is aligned with the *body frame*
  ``x`` forward, ``y`` to the person's left, ``z`` up. A joint's world rotation ``R_j`` rotates
  the rest offsets of its children: ``p_child = p_j + R_j @ offset_child`` and
  ``R_child = R_j @ local_R_child`` (the root's world rotation is ``root_R``).
* Rest pose: standing upright, arms hanging straight down beside the body, feet flat.

Joints (``K = 26``)
-------------------
COCO-17 in ViTPose order first (0 nose, 1 l_eye, 2 r_eye, 3 l_ear, 4 r_ear, 5 l_shoulder,
6 r_shoulder, 7 l_elbow, 8 r_elbow, 9 l_wrist, 10 r_wrist, 11 l_hip, 12 r_hip, 13 l_knee,
14 r_knee, 15 l_ankle, 16 r_ankle), then the extras 17 pelvis (root, midway between the hip
joints and 0.02 H above them), 18 spine (top of the lumbar spine), 19 chest (mid thorax),
20 neck (base of the neck), 21 head (centre of the head, ear level), 22 l_collar, 23 r_collar
(sterno-clavicular joints), 24 l_toe, 25 r_toe (ball of the foot).

Proportions
-----------
Segment lengths are fractions of the body height ``H`` after Drillis & Contini (1966) (as
tabulated by Winter, *Biomechanics and Motor Control of Human Movement*): shoulder height
0.818 H, biacromial width 0.259 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, hip joint
height 0.530 H, thigh 0.245 H, shank 0.246 H, ankle height 0.039 H, foot 0.152 H. ``build``
(``slim`` / ``average`` / ``broad``) scales the body radii and the shoulder width; ``sex``
adjusts shoulder and hip widths.

Postures
--------
A posture is a vector of :data:`POSTURE_FIELDS` (pelvis height and offset, trunk pitch/yaw,
head pitch/yaw, ankle targets, knee hints, foot pitch), expressed in the *heading frame*:
origin at the root point ``root_xy`` on the floor (the support point between the feet for
standing, bending and sitting, the point below the pelvis for kneeling), x along the heading
``yaw``, y to the left, z = world z. Presets: :func:`posture_stand`, :func:`posture_bend`,
:func:`posture_sit`, :func:`posture_kneel`, :func:`posture_crouch`; postures blend linearly.
:func:`pose_trunk` turns root + posture (+ a gait overlay for walking) into joint rotations
(legs by two-bone IK), :func:`solve_arms` adds the arms by two-bone IK to wrist targets.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = [
    "JOINT_NAMES",
    "COCO17_NAMES",
    "NUM_JOINTS",
    "JOINT_INDEX",
    "PARENTS",
    "POSTURE_FIELDS",
    "POSTURE_SIZE",
    "BUILDS",
    "ARM_LIMITS",
    "Skeleton",
    "BodyState",
    "BodyGeometry",
    "make_skeleton",
    "rot_x",
    "rot_y",
    "rot_z",
    "look_rotation",
    "forward_kinematics",
    "two_bone_ik",
    "arm_ik",
    "posture_stand",
    "posture_bend",
    "posture_sit",
    "posture_kneel",
    "posture_crouch",
    "pose_trunk",
    "solve_arms",
    "body_geometry",
    "chest_camera_poses",
    "chest_rig",
]

COCO17_NAMES: tuple[str, ...] = (
    "nose", "l_eye", "r_eye", "l_ear", "r_ear",
    "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist",
    "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle",
)  # fmt: skip
EXTRA_NAMES: tuple[str, ...] = (
    "pelvis", "spine", "chest", "neck", "head", "l_collar", "r_collar", "l_toe", "r_toe",
)  # fmt: skip
JOINT_NAMES: tuple[str, ...] = COCO17_NAMES + EXTRA_NAMES
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(JOINT_NAMES)}

_PARENT_NAMES = {
    "nose": "head", "l_eye": "head", "r_eye": "head", "l_ear": "head", "r_ear": "head",
    "l_shoulder": "l_collar", "r_shoulder": "r_collar",
    "l_elbow": "l_shoulder", "r_elbow": "r_shoulder",
    "l_wrist": "l_elbow", "r_wrist": "r_elbow",
    "l_hip": "pelvis", "r_hip": "pelvis", "l_knee": "l_hip", "r_knee": "r_hip",
    "l_ankle": "l_knee", "r_ankle": "r_knee",
    "pelvis": None, "spine": "pelvis", "chest": "spine", "neck": "chest", "head": "neck",
    "l_collar": "chest", "r_collar": "chest", "l_toe": "l_ankle", "r_toe": "r_ankle",
}  # fmt: skip
#: Parent joint index of each joint (-1 for the pelvis root).
PARENTS = np.array(
    [-1 if _PARENT_NAMES[n] is None else JOINT_INDEX[_PARENT_NAMES[n]] for n in JOINT_NAMES],
    dtype=np.int64,
)
PARENTS.setflags(write=False)


def _topological_order() -> np.ndarray:
    order, frontier = [], [int(np.flatnonzero(PARENTS < 0)[0])]
    while frontier:
        j = frontier.pop(0)
        order.append(j)
        frontier.extend(int(c) for c in np.flatnonzero(j == PARENTS))
    return np.array(order, dtype=np.int64)


_FK_ORDER = _topological_order()

#: Posture vector layout (see module docstring); slices into a ``(..., POSTURE_SIZE)`` array.
POSTURE_FIELDS: dict[str, slice] = {
    "pelvis_z": slice(0, 1),  # world height of the pelvis joint (m)
    "pelvis_dx": slice(1, 2),  # pelvis offset from the root point along the heading (m)
    "pelvis_dy": slice(2, 3),  # ... and to the left (m)
    "trunk_pitch": slice(3, 4),  # forward lean (rad), split pelvis 0.5 / spine 0.3 / chest 0.2
    "trunk_yaw": slice(4, 5),  # twist to the left (rad), split spine / chest
    "head_pitch": slice(5, 6),  # nodding down (rad), split neck / head
    "head_yaw": slice(6, 7),  # turning left (rad), split neck / head
    "l_ankle": slice(7, 10),  # heading-frame ankle target (x, y, world z)
    "r_ankle": slice(10, 13),
    "l_knee": slice(13, 16),  # heading-frame point the knee should point towards
    "r_knee": slice(16, 19),
    "l_foot_pitch": slice(19, 20),  # toes-down rotation of the foot about the heading y (rad)
    "r_foot_pitch": slice(20, 21),
}
POSTURE_SIZE = 21

BUILDS: dict[str, float] = {"slim": 0.88, "average": 1.0, "broad": 1.15}

#: Arm joint limits used by :func:`arm_ik` (radians; unitless direction bounds).
ARM_LIMITS = {
    "elbow_flex_min": 0.0,
    "elbow_flex_max": 2.50,  # 143 deg
    "swivel_min": -0.35,  # elbow towards the body
    "swivel_max": 1.40,  # elbow out ("chicken wing")
    "upper_arm_medial_max": 0.55,  # max component of the upper-arm direction towards the midline
    "upper_arm_back_max": 0.60,  # max component of the upper-arm direction backwards
    "upper_arm_up_max": 0.97,  # max component of the upper-arm direction upwards
}


# --------------------------------------------------------------------------------------------
# small rotation helpers (numpy, batched)
# --------------------------------------------------------------------------------------------


def _axis_rot(angle, axis: int) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(angle) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` about +x by ``angle (...)`` radians."""
    return _axis_rot(angle, 0)


def rot_y(angle) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` about +y by ``angle (...)`` radians."""
    return _axis_rot(angle, 1)


def rot_z(angle) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` about +z by ``angle (...)`` radians."""
    return _axis_rot(angle, 2)


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def look_rotation(forward, up_hint) -> np.ndarray:
    """World-from-frame rotation ``(..., 3, 3)`` whose columns are (x, y, z) = (forward,
    left, up): x along ``forward (..., 3)``, z as close to ``up_hint (..., 3)`` as possible."""
    f = _unit(np.asarray(forward, dtype=np.float64))
    u = np.broadcast_to(np.asarray(up_hint, dtype=np.float64), f.shape)
    left = np.cross(u, f)
    bad = np.linalg.norm(left, axis=-1) < 1e-9
    if np.any(bad):
        alt = np.where(np.abs(f[..., 2:3]) < 0.9, np.array([0.0, 0, 1]), np.array([1.0, 0, 0]))
        left = np.where(bad[..., None], np.cross(alt, f), left)
    left = _unit(left)
    up = np.cross(f, left)
    return np.stack([f, left, up], axis=-1)


def _check(x, name: str, shape: tuple) -> np.ndarray:
    """As float64; ``shape`` may contain None for free dims."""
    a = np.asarray(x, dtype=np.float64)
    ok = a.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, a.shape))
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    return a


# --------------------------------------------------------------------------------------------
# skeleton
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Skeleton:
    """Body proportions of one person. All lengths in metres.

    ``offsets (K, 3)`` are the rest offsets of each joint in its parent's frame (body-frame
    axes, see module docstring); the root offset is zero. ``capsule_*`` / ``ellipsoid_*``
    describe the body geometry attached to joint frames (see :func:`body_geometry`).
    ``chest_from_cam_left/right (4, 4)`` place the chest fisheye cameras rigidly in the chest
    joint frame (camera frame OpenCV: x right, y down, z optical axis).
    """

    height: float
    build: str
    sex: str
    offsets: np.ndarray
    upper_arm: float
    forearm: float
    thigh: float
    shank: float
    ankle_height: float
    foot_radius: float
    knee_radius: float
    capsule_names: tuple[str, ...]
    capsule_joints: np.ndarray  # (N, 2) joint indices whose frames hold the end points
    capsule_local_a: np.ndarray  # (N, 3) end point a in the frame of capsule_joints[:, 0]
    capsule_local_b: np.ndarray  # (N, 3) end point b in the frame of capsule_joints[:, 1]
    capsule_radii: np.ndarray  # (N,)
    ellipsoid_names: tuple[str, ...]
    ellipsoid_joints: np.ndarray  # (M,)
    ellipsoid_local_centres: np.ndarray  # (M, 3)
    ellipsoid_radii: np.ndarray  # (M, 3) semi-axes along the joint frame's x, y, z
    chest_from_cam_left: np.ndarray
    chest_from_cam_right: np.ndarray

    @property
    def arm_length(self) -> float:
        return self.upper_arm + self.forearm

    @property
    def leg_length(self) -> float:
        return self.thigh + self.shank

    @property
    def standing_pelvis_z(self) -> float:
        """Pelvis height when standing with the knees very slightly flexed."""
        hip_drop = -self.offsets[JOINT_INDEX["l_hip"], 2]
        return hip_drop + 0.997 * self.leg_length + self.ankle_height + 0.002


def make_skeleton(
    height_m: float,
    build: str = "average",
    sex: str = "female",
    cam_pitch_deg: float = 15.0,
    cam_lateral_m: float = 0.09,
    cam_toe_out_deg: float = 8.0,
) -> Skeleton:
    """Skeleton of a person of ``height_m`` (1.2-2.2 m), ``build`` in :data:`BUILDS`,
    ``sex`` in {'female', 'male'}.

    Chest cameras: at sternum height, ``cam_lateral_m`` left/right of the midline, 1.2 cm in
    front of the chest surface, optical axis pitched ``cam_pitch_deg`` below the horizontal of
    the chest frame and turned ``cam_toe_out_deg`` outwards; with a 175 deg field of view they
    see the hands in front of the chest and the ceiling ahead.
    """
    if not 1.2 <= float(height_m) <= 2.2:
        raise ValueError(f"height_m: expected 1.2..2.2 m, got {height_m}")
    if build not in BUILDS:
        raise ValueError(f"build: expected one of {sorted(BUILDS)}, got {build!r}")
    if sex not in ("female", "male"):
        raise ValueError(f"sex: expected 'female' or 'male', got {sex!r}")
    H = float(height_m)
    b = BUILDS[build]
    sh_w = (0.95 if sex == "female" else 1.03) * (0.96 + 0.04 * b / 1.0)
    hip_w = 1.05 if sex == "female" else 0.97
    J = JOINT_INDEX
    off = np.zeros((NUM_JOINTS, 3))

    def put(name, x, y, z, mirror=True):
        off[J[name]] = (x * H, y * H, z * H)
        if mirror and name.startswith("l_"):
            off[J["r_" + name[2:]]] = (x * H, -y * H, z * H)

    put("spine", -0.010, 0.0, 0.090)
    put("chest", 0.005, 0.0, 0.100)
    put("neck", -0.005, 0.0, 0.090)
    put("head", 0.012, 0.0, 0.095)
    put("nose", 0.055, 0.0, -0.010)
    put("l_eye", 0.045, 0.018, 0.008)
    put("l_ear", 0.0, 0.043, 0.0)
    put("l_collar", 0.015, 0.012, 0.070)
    put("l_shoulder", -0.015, 0.1295 * sh_w - 0.012, 0.008)
    put("l_elbow", 0.0, 0.0, -0.186)
    put("l_wrist", 0.0, 0.0, -0.146)
    put("l_hip", 0.0, 0.052 * hip_w, -0.020)
    put("l_knee", 0.0, 0.0, -0.245)
    put("l_ankle", 0.0, 0.0, -0.246)
    put("l_toe", 0.105, 0.0, -0.032)
    off.setflags(write=False)

    rb = b
    foot_r = 0.016 * H * np.sqrt(rb)
    knee_r = 0.030 * H * rb
    ankle_h = 0.039 * H
    # capsules: (name, joint_a, local_a, joint_b, local_b, radius)
    caps = []
    for s in ("l", "r"):
        ys = 1.0 if s == "l" else -1.0
        caps += [
            (f"{s}_upper_arm", f"{s}_shoulder", (0, 0, 0), f"{s}_elbow", (0, 0, 0), 0.025 * H * rb),
            (f"{s}_forearm", f"{s}_elbow", (0, 0, 0), f"{s}_wrist", (0, 0, 0), 0.019 * H * rb),
            (f"{s}_thigh", f"{s}_hip", (0, 0, 0), f"{s}_knee", (0, 0, 0), 0.036 * H * rb),
            (f"{s}_shank", f"{s}_knee", (0, 0, 0), f"{s}_ankle", (0, 0, 0), knee_r * 0.9),
            (
                f"{s}_foot",
                f"{s}_ankle",
                (-0.030 * H, 0, -(ankle_h - foot_r)),
                f"{s}_ankle",
                (0.095 * H, 0.004 * H * ys, -(ankle_h - foot_r)),
                foot_r,
            ),
            (f"{s}_shoulder_girdle", f"{s}_collar", (0, 0, 0), f"{s}_shoulder", (0, 0, 0), 0.028 * H * rb),
        ]
    caps.append(("neck", "neck", (0, 0, -0.01 * H), "head", (0.0, 0, -0.045 * H), 0.030 * H * np.sqrt(rb)))
    ell = [
        ("head", "head", (0.006 * H, 0.0, 0.012 * H), (0.058 * H, 0.046 * H, 0.066 * H)),
        ("chest", "chest", (0.008 * H, 0.0, 0.012 * H), (0.068 * H * rb, 0.100 * H * rb * sh_w, 0.095 * H)),
        ("abdomen", "spine", (0.004 * H, 0.0, 0.010 * H), (0.064 * H * rb, 0.085 * H * rb, 0.075 * H)),
        ("pelvis", "pelvis", (-0.004 * H, 0.0, -0.005 * H), (0.066 * H * rb, 0.096 * H * rb * hip_w, 0.065 * H)),
    ]
    # the face and the back of the head: without them a person seen from behind is the mirror
    # image of one seen from the front, and a keypoint model cannot tell left from right
    head_c, head_r = np.array(ell[0][2]), np.array(ell[0][3])
    ell.append(("hair", "head", tuple(head_c + (-0.012 * H, 0.0, 0.010 * H)), tuple(head_r * (1.04, 1.06, 1.03))))
    for s, ys in (("l", 1.0), ("r", -1.0)):  # on the face's surface at the eye joints' height
        y, z = 0.018 * H * ys, 0.008 * H - head_c[2]
        x = head_c[0] + head_r[0] * np.sqrt(1.0 - (y / head_r[1]) ** 2 - (z / head_r[2]) ** 2) - 0.003 * H
        ell.append((f"{s}_eye", "head", (x, y, 0.008 * H), (0.007 * H,) * 3))
    ell.append(("nose", "head", (0.062 * H, 0.0, -0.006 * H), (0.012 * H, 0.007 * H, 0.014 * H)))

    c_centre = np.array(ell[1][2])
    c_rad = np.array(ell[1][3])
    cams = []
    for ys in (1.0, -1.0):
        y = ys * cam_lateral_m
        z = 0.010 * H  # sternum height relative to the chest joint
        frac = 1.0 - (y / c_rad[1]) ** 2 - ((z - c_centre[2]) / c_rad[2]) ** 2
        x = c_centre[0] + c_rad[0] * np.sqrt(max(frac, 0.05)) + 0.012
        a = np.deg2rad(cam_pitch_deg)
        yaw = np.deg2rad(cam_toe_out_deg) * ys
        fwd = rot_z(yaw) @ np.array([np.cos(a), 0.0, -np.sin(a)])
        right = rot_z(yaw) @ np.array([0.0, -1.0, 0.0])
        down = np.cross(fwd, right)
        T = np.eye(4)
        T[:3, :3] = np.stack([right, down, fwd], axis=1)
        T[:3, 3] = (x, y, z)
        T.setflags(write=False)
        cams.append(T)

    def arr(x, dtype=np.float64):
        a = np.array(x, dtype=dtype)
        a.setflags(write=False)
        return a

    return Skeleton(
        height=H,
        build=build,
        sex=sex,
        offsets=off,
        upper_arm=0.186 * H,
        forearm=0.146 * H,
        thigh=0.245 * H,
        shank=0.246 * H,
        ankle_height=ankle_h,
        foot_radius=foot_r,
        knee_radius=knee_r,
        capsule_names=tuple(c[0] for c in caps),
        capsule_joints=arr([[J[c[1]], J[c[3]]] for c in caps], np.int64),
        capsule_local_a=arr([c[2] for c in caps]),
        capsule_local_b=arr([c[4] for c in caps]),
        capsule_radii=arr([c[5] for c in caps]),
        ellipsoid_names=tuple(e[0] for e in ell),
        ellipsoid_joints=arr([J[e[1]] for e in ell], np.int64),
        ellipsoid_local_centres=arr([e[2] for e in ell]),
        ellipsoid_radii=arr([e[3] for e in ell]),
        chest_from_cam_left=cams[0],
        chest_from_cam_right=cams[1],
    )


@dataclass
class BodyState:
    """Posed body over ``T`` frames.

    ``joints (T, K, 3)`` world positions (m) in :data:`JOINT_NAMES` order, ``rotations
    (T, K, 3, 3)`` world rotations of the joint frames, ``local (T, K, 3, 3)`` local rotations,
    ``root_R (T, 3, 3)`` / ``root_t (T, 3)`` the pelvis pose, ``heading (T,)`` the yaw of the
    heading frame, ``arm_info`` per side diagnostics of :func:`arm_ik` (or empty).
    """

    skeleton: Skeleton
    joints: np.ndarray
    rotations: np.ndarray
    local: np.ndarray
    root_R: np.ndarray
    root_t: np.ndarray
    heading: np.ndarray
    arm_info: dict = field(default_factory=dict)

    def joint(self, name: str) -> np.ndarray:
        return self.joints[:, JOINT_INDEX[name]]

    def frame(self, name: str) -> np.ndarray:
        return self.rotations[:, JOINT_INDEX[name]]


def forward_kinematics(skel: Skeleton, root_R, root_t, local_R) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics.

    ``root_R (T, 3, 3)`` world rotation of the pelvis frame, ``root_t (T, 3)`` world pelvis
    position (m), ``local_R (T, K, 3, 3)`` local joint rotations (the pelvis entry is ignored).
    Returns ``(joints (T, K, 3), rotations (T, K, 3, 3))`` in world coordinates.
    """
    root_R = _check(root_R, "root_R", (None, 3, 3))
    T = root_R.shape[0]
    root_t = _check(root_t, "root_t", (T, 3))
    local_R = _check(local_R, "local_R", (T, NUM_JOINTS, 3, 3))
    P = np.zeros((T, NUM_JOINTS, 3))
    R = np.zeros((T, NUM_JOINTS, 3, 3))
    for j in _FK_ORDER:
        p = PARENTS[j]
        if p < 0:
            R[:, j] = root_R
            P[:, j] = root_t
        else:
            R[:, j] = R[:, p] @ local_R[:, j]
            P[:, j] = P[:, p] + R[:, p] @ skel.offsets[j]
    return P, R


# --------------------------------------------------------------------------------------------
# two-bone IK
# --------------------------------------------------------------------------------------------


def two_bone_ik(
    root,
    target,
    l1: float,
    l2: float,
    pole,
    upper_x_sign: float = 1.0,
    max_flex: float = np.pi - 1e-3,
    min_flex: float = 0.0,
) -> dict:
    """Analytic two-bone IK (shoulder-elbow-wrist, hip-knee-ankle).

    ``root (T, 3)`` start joint, ``target (T, 3)`` desired end-joint position, bone lengths
    ``l1``, ``l2`` (m), ``pole (T, 3)`` direction the middle joint should point to (only its
    component perpendicular to root->target matters). The reached distance is clamped so that
    the middle-joint flexion (0 = straight) stays in ``[min_flex, max_flex]``.

    Returns a dict with ``mid (T, 3)``, ``end (T, 3)``, ``flex (T,)`` (rad), ``reached (T,)``
    (bool: target inside the reachable shell), ``upper_R``/``lower_R (T, 3, 3)``: world frames
    of the two bones whose -z axis runs along the bone and whose x axis is
    ``upper_x_sign`` times the direction into which the lower bone bends (+1 for elbows, which
    bend forwards, -1 for knees, which bend backwards); their y axes coincide (hinge axis).
    """
    root = _check(root, "root", (None, 3))
    T = root.shape[0]
    target = _check(target, "target", (T, 3))
    pole = _check(pole, "pole", (T, 3))
    if not (l1 > 0 and l2 > 0):
        raise ValueError(f"l1, l2: expected positive bone lengths, got {l1}, {l2}")
    v = target - root
    d_raw = np.linalg.norm(v, axis=-1)
    fallback = np.array([1.0, 0.0, 0.0])
    u = np.where(d_raw[:, None] > 1e-9, v / np.maximum(d_raw, 1e-12)[:, None], fallback)
    d_min = np.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * np.cos(np.pi - max_flex))
    d_max = np.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * np.cos(np.pi - min_flex))
    d = np.clip(d_raw, d_min, d_max)
    reached = (d_raw >= d_min - 1e-9) & (d_raw <= d_max + 1e-9)
    a = (l1**2 - l2**2 + d**2) / (2 * d)
    r = np.sqrt(np.maximum(l1**2 - a**2, 0.0))
    e = pole - np.sum(pole * u, -1, keepdims=True) * u
    en = np.linalg.norm(e, axis=-1)
    # degenerate pole: any perpendicular
    alt = np.cross(u, np.where(np.abs(u[:, 2:3]) < 0.9, [0.0, 0, 1], [1.0, 0, 0]))
    e = np.where(en[:, None] > 1e-9, e / np.maximum(en, 1e-12)[:, None], _unit(alt))
    mid = root + a[:, None] * u + r[:, None] * e
    end = root + d[:, None] * u
    up_dir = (mid - root) / l1
    low_dir = (end - mid) / l2
    bend = (r[:, None] * u - a[:, None] * e) / l1  # unit, perpendicular to up_dir
    z_u = -up_dir
    x_u = upper_x_sign * bend
    y_u = np.cross(z_u, x_u)
    upper_R = np.stack([x_u, y_u, z_u], axis=-1)
    z_l = -low_dir
    x_l = np.cross(y_u, z_l)
    lower_R = np.stack([x_l, y_u, z_l], axis=-1)
    flex = np.arccos(np.clip(np.sum(up_dir * low_dir, -1), -1.0, 1.0))
    return {"mid": mid, "end": end, "flex": flex, "reached": reached, "upper_R": upper_R, "lower_R": lower_R}


def _elbow_pole(u: np.ndarray, chest_R: np.ndarray, side: str, swivel: np.ndarray) -> np.ndarray:
    """Elbow direction for swivel angle ``swivel (T,)`` around the shoulder->wrist axis
    ``u (T, 3)``; 0 = elbow as low (and slightly back) as possible, positive = outwards."""
    down = -chest_R[:, :, 2] - 0.25 * chest_R[:, :, 0]
    p0 = down - np.sum(down * u, -1, keepdims=True) * u
    n0 = np.linalg.norm(p0, axis=-1)
    lateral = chest_R[:, :, 1] * (1.0 if side == "left" else -1.0)
    alt = lateral - np.sum(lateral * u, -1, keepdims=True) * u
    p0 = np.where(n0[:, None] > 1e-6, p0, alt)
    p0 = _unit(p0)
    q0 = np.cross(u, p0)
    sgn = 1.0 if side == "left" else -1.0
    return np.cos(swivel)[:, None] * p0 + sgn * np.sin(swivel)[:, None] * q0


def _shoulder_violation(up_dir: np.ndarray, chest_R: np.ndarray, side: str) -> np.ndarray:
    """Amount (>= 0) by which an upper-arm direction violates the shoulder limits."""
    loc = np.einsum("...ji,...j->...i", chest_R, up_dir)  # chest-frame coordinates
    lat = loc[..., 1] * (1.0 if side == "left" else -1.0)
    L = ARM_LIMITS
    return (
        np.maximum(-lat - L["upper_arm_medial_max"], 0)
        + np.maximum(-loc[..., 0] - L["upper_arm_back_max"], 0)
        + np.maximum(loc[..., 2] - L["upper_arm_up_max"], 0)
    )


def arm_ik(skel: Skeleton, shoulder, chest_R, side: str, wrist_target, swivel) -> dict:
    """Two-bone arm IK with joint limits.

    ``shoulder (T, 3)`` world shoulder positions, ``chest_R (T, 3, 3)`` world chest frames,
    ``side`` 'left'/'right', ``wrist_target (T, 3)`` (m), ``swivel (T,)`` desired elbow swivel
    angle (rad) about the shoulder->wrist axis (0 = elbow down, > 0 = elbow outwards).

    Limits (:data:`ARM_LIMITS`): elbow flexion in [elbow_flex_min, elbow_flex_max] (targets
    too close or too far are clamped along the shoulder->target ray); the swivel is clipped
    to [swivel_min, swivel_max] and, where the upper arm would leave the shoulder's range
    (too far across the body, behind the back or above the head), replaced by the nearest
    admissible swivel (a 29-value grid, then bisection to the limit). Returns the dict of :func:`two_bone_ik` plus
    ``swivel (T,)`` (used) and ``violation (T,)`` (remaining shoulder-limit violation).
    """
    if side not in ("left", "right"):
        raise ValueError(f"side: expected 'left' or 'right', got {side!r}")
    shoulder = _check(shoulder, "shoulder", (None, 3))
    T = shoulder.shape[0]
    chest_R = _check(chest_R, "chest_R", (T, 3, 3))
    wrist_target = _check(wrist_target, "wrist_target", (T, 3))
    swivel = _check(swivel, "swivel", (T,))
    L = ARM_LIMITS
    l1, l2 = skel.upper_arm, skel.forearm
    v = wrist_target - shoulder
    u = _unit(v)
    d_min = np.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * np.cos(np.pi - L["elbow_flex_max"]))
    d_max = np.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * np.cos(np.pi - L["elbow_flex_min"]))
    d = np.clip(np.linalg.norm(v, axis=-1), d_min, d_max)
    a = (l1**2 - l2**2 + d**2) / (2 * d)
    r = np.sqrt(np.maximum(l1**2 - a**2, 0.0))
    want = np.clip(swivel, L["swivel_min"], L["swivel_max"])
    grid = np.linspace(L["swivel_min"], L["swivel_max"], 29)
    cand = np.concatenate([want[:, None], np.broadcast_to(grid, (T, grid.size))], axis=1)
    C = cand.shape[1]
    uu = np.repeat(u[:, None], C, axis=1).reshape(-1, 3)
    cR = np.repeat(chest_R[:, None], C, axis=1).reshape(-1, 3, 3)
    e = _elbow_pole(uu, cR, side, cand.reshape(-1)).reshape(T, C, 3)
    up_dir = (a[:, None, None] * u[:, None] + r[:, None, None] * e) / l1
    viol = _shoulder_violation(up_dir, chest_R[:, None], side)  # (T, C)
    # the admissible candidate nearest the wish; where none is, the least violating one
    cost = np.where(viol <= 0, np.abs(cand - want[:, None]), 1e3 + viol)
    best = np.argmin(cost, axis=1)
    sw = cand[np.arange(T), best]
    # between an inadmissible wish and its nearest admissible grid value, bisect to the boundary
    lo, hi = want.copy(), sw.copy()
    refine = (viol[:, 0] > 0) & (viol[np.arange(T), best] <= 0)
    if refine.any():
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            up_mid = (a[:, None] * u + r[:, None] * _elbow_pole(u, chest_R, side, mid)) / l1
            ok = _shoulder_violation(up_mid, chest_R, side) <= 0
            hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid)
        sw = np.where(refine, hi, sw)
    pole = _elbow_pole(u, chest_R, side, sw)
    out = two_bone_ik(
        shoulder,
        wrist_target,
        l1,
        l2,
        pole,
        upper_x_sign=1.0,
        max_flex=L["elbow_flex_max"],
        min_flex=L["elbow_flex_min"],
    )
    out["swivel"] = sw
    up_used = (a[:, None] * u + r[:, None] * pole) / l1
    out["violation"] = _shoulder_violation(up_used, chest_R, side)
    return out


# --------------------------------------------------------------------------------------------
# postures
# --------------------------------------------------------------------------------------------


def _posture(skel: Skeleton, **values) -> np.ndarray:
    p = np.zeros(POSTURE_SIZE)
    for k, v in values.items():
        p[POSTURE_FIELDS[k]] = v
    return p


def _feet_y(skel: Skeleton) -> float:
    return abs(skel.offsets[JOINT_INDEX["l_hip"], 1]) + 0.006 * skel.height


def posture_stand(skel: Skeleton) -> np.ndarray:
    """Upright standing, feet below the hips (root point between the feet)."""
    H, y = skel.height, _feet_y(skel)
    az = skel.ankle_height + 0.002
    return _posture(
        skel,
        pelvis_z=skel.standing_pelvis_z,
        l_ankle=(0.0, y, az),
        r_ankle=(0.0, -y, az),
        l_knee=(0.3 * H, y, 0.29 * H),
        r_knee=(0.3 * H, -y, 0.29 * H),
    )


def posture_bend(skel: Skeleton, depth: float) -> np.ndarray:
    """Bending forward to reach low: ``depth`` in [0, 1] maps to a trunk pitch of up to
    1.5 rad (hip + spine flexion) with the hips moving back and the knees bending (pelvis
    down by up to 0.12 H)."""
    depth = float(np.clip(depth, 0.0, 1.0))
    H = skel.height
    p = posture_stand(skel)
    p[POSTURE_FIELDS["trunk_pitch"]] = 1.5 * depth
    p[POSTURE_FIELDS["pelvis_z"]] -= 0.12 * H * depth**1.5
    p[POSTURE_FIELDS["pelvis_dx"]] = -0.09 * H * depth
    p[POSTURE_FIELDS["head_pitch"]] = -0.5 * depth
    return p


def posture_sit(skel: Skeleton, pelvis_z: float, lean: float = -0.05) -> np.ndarray:
    """Sitting with the pelvis joint at height ``pelvis_z`` (seat top + ~0.06 H); the root
    point is between the feet, the pelvis one thigh length behind it; ``lean`` trunk pitch."""
    H = skel.height
    y = _feet_y(skel) + 0.01 * H
    az = skel.ankle_height + 0.002
    return _posture(
        skel,
        pelvis_z=pelvis_z,
        pelvis_dx=-0.96 * skel.thigh,
        trunk_pitch=lean,
        l_ankle=(0.03 * H, y, az),
        r_ankle=(0.03 * H, -y, az),
        l_knee=(0.1 * H, y, pelvis_z + 0.3 * H),
        r_knee=(0.1 * H, -y, pelvis_z + 0.3 * H),
    )


def posture_kneel(skel: Skeleton, trunk_pitch: float = 1.35, sit_back: float = 0.5) -> np.ndarray:
    """Kneeling on both knees (toes tucked), trunk pitched forward by ``trunk_pitch`` (rad)
    to work on the floor; ``sit_back`` in [0, 1] goes from kneeling upright (thighs vertical)
    to sitting back towards the heels. The root point is below the pelvis."""
    H, y = skel.height, _feet_y(skel)
    sit_back = float(np.clip(sit_back, 0.0, 1.0))
    knee_z = skel.knee_radius + 0.004
    thigh_tilt = 0.12 + 0.8 * sit_back
    hip_drop = -skel.offsets[JOINT_INDEX["l_hip"], 2]
    pz = knee_z + skel.thigh * np.cos(thigh_tilt) + hip_drop * np.cos(0.5 * trunk_pitch)
    kx = skel.thigh * np.sin(thigh_tilt)
    pitch = np.pi / 2
    az = 0.105 * H + skel.foot_radius + 0.004
    ax = kx - np.sqrt(max(skel.shank**2 - (az - knee_z) ** 2, 1e-6))
    return _posture(
        skel,
        pelvis_z=pz,
        trunk_pitch=trunk_pitch,
        head_pitch=-0.35,
        l_ankle=(ax, y, az),
        r_ankle=(ax, -y, az),
        l_knee=(kx + 0.05 * H, y, knee_z - 0.05 * H),
        r_knee=(kx + 0.05 * H, -y, knee_z - 0.05 * H),
        l_foot_pitch=pitch,
        r_foot_pitch=pitch,
    )


def posture_crouch(skel: Skeleton, depth: float = 0.7) -> np.ndarray:
    """Squatting (feet flat, knees forward), ``depth`` in [0, 1] lowers the pelvis down to
    ~0.45 of its standing height with a forward trunk lean."""
    depth = float(np.clip(depth, 0.0, 1.0))
    H = skel.height
    p = posture_stand(skel)
    p[POSTURE_FIELDS["pelvis_z"]] = skel.standing_pelvis_z * (1 - 0.55 * depth)
    p[POSTURE_FIELDS["pelvis_dx"]] = -0.06 * H * depth
    p[POSTURE_FIELDS["trunk_pitch"]] = 0.75 * depth
    p[POSTURE_FIELDS["head_pitch"]] = -0.25 * depth
    for s in ("l", "r"):
        k = p[POSTURE_FIELDS[f"{s}_knee"]]
        k[0] = 0.5 * H
        k[2] = 0.35 * H
    return p


# --------------------------------------------------------------------------------------------
# posing
# --------------------------------------------------------------------------------------------


def _gait_feet(skel: Skeleton, phase: np.ndarray, amp: np.ndarray):
    """Per-side ankle offsets (T, 3) in the heading frame for gait phase ``phase (T,)`` (rad,
    2 pi per stride) scaled by ``amp (T,)``; also the arm swing signal per side (T,)."""
    step = 0.40 * skel.height  # step length (half stride)
    a = step / 2
    lift = 0.055 * skel.height
    out, swing = {}, {}
    for s, off in (("l", 0.0), ("r", np.pi)):
        ph = np.mod(phase + off, 2 * np.pi)
        sw = ph < np.pi
        x = np.where(sw, -a * np.cos(ph), a - 2 * a * (ph - np.pi) / np.pi)
        z = np.where(sw, lift * np.sin(ph), 0.0)
        out[s] = np.stack([x * amp, np.zeros_like(x), z * amp], axis=-1)
        swing[s] = x / a * amp
    return out, swing


def pose_trunk(skel: Skeleton, root_xy, yaw, posture, gait_phase=None, gait_amp=None) -> BodyState:
    """Pose pelvis, spine, head and legs; arms hang in the rest pose.

    ``root_xy (T, 2)`` root point on the floor (m, world), ``yaw (T,)`` heading (rad, about
    world z from +x), ``posture (T, POSTURE_SIZE)``, optional walking overlay ``gait_phase
    (T,)`` (rad, 2 pi per stride; drives the ankle targets and a pelvis bob) and ``gait_amp
    (T,)`` in [0, 1]. Legs are solved by two-bone IK from the hips to the ankle targets with the
    knees pointing at the posture's knee hints; ankles are raised where needed to keep the
    foot capsules above the floor.
    """
    root_xy = _check(root_xy, "root_xy", (None, 2))
    T = root_xy.shape[0]
    yaw = _check(yaw, "yaw", (T,))
    posture = _check(posture, "posture", (T, POSTURE_SIZE))
    gp = np.zeros(T) if gait_phase is None else _check(gait_phase, "gait_phase", (T,))
    ga = np.zeros(T) if gait_amp is None else _check(gait_amp, "gait_amp", (T,))
    F = {k: posture[:, s] for k, s in POSTURE_FIELDS.items()}
    Rh = rot_z(yaw)  # heading frame
    pitch = F["trunk_pitch"][:, 0]
    twist = F["trunk_yaw"][:, 0]
    root_R = Rh @ rot_y(0.5 * pitch)
    bob = -0.012 * skel.height * ga * np.cos(2 * gp)
    off_h = np.stack([F["pelvis_dx"][:, 0], F["pelvis_dy"][:, 0], np.zeros(T)], -1)
    root_t = np.concatenate([root_xy, np.zeros((T, 1))], -1) + np.einsum("tij,tj->ti", Rh, off_h)
    root_t[:, 2] = F["pelvis_z"][:, 0] + bob

    J = JOINT_INDEX
    local = np.broadcast_to(np.eye(3), (T, NUM_JOINTS, 3, 3)).copy()
    local[:, J["spine"]] = rot_y(0.3 * pitch) @ rot_z(0.5 * twist)
    local[:, J["chest"]] = rot_y(0.2 * pitch) @ rot_z(0.5 * twist)
    hp, hy = F["head_pitch"][:, 0], F["head_yaw"][:, 0]
    local[:, J["neck"]] = rot_y(0.5 * hp) @ rot_z(0.5 * hy)
    local[:, J["head"]] = rot_y(0.5 * hp) @ rot_z(0.5 * hy)
    P, R = forward_kinematics(skel, root_R, root_t, local)

    feet, _ = _gait_feet(skel, gp, ga)
    base = np.concatenate([root_xy, np.zeros((T, 1))], -1)
    for s in ("l", "r"):
        hip = P[:, J[f"{s}_hip"]]
        ank_h = F[f"{s}_ankle"] + feet[s]
        ank = base + np.einsum("tij,tj->ti", Rh, ank_h * [1, 1, 0])
        ank[:, 2] = ank_h[:, 2]
        foot_R = Rh @ rot_y(F[f"{s}_foot_pitch"][:, 0])
        pts = np.stack(
            [
                skel.capsule_local_a[skel.capsule_names.index(f"{s}_foot")],
                skel.capsule_local_b[skel.capsule_names.index(f"{s}_foot")],
                skel.offsets[J[f"{s}_toe"]],
            ]
        )
        low = np.einsum("tij,pj->tpi", foot_R, pts)[..., 2]
        low[:, :2] -= skel.foot_radius
        ank[:, 2] = np.maximum(ank[:, 2], -low.min(axis=1) + 0.002)
        knee_pt = base + np.einsum("tij,tj->ti", Rh, F[f"{s}_knee"] * [1, 1, 0])
        knee_pt[:, 2] = F[f"{s}_knee"][:, 2]
        ik = two_bone_ik(hip, ank, skel.thigh, skel.shank, knee_pt - hip, upper_x_sign=-1.0, max_flex=2.8, min_flex=0.0)
        local[:, J[f"{s}_hip"]] = np.swapaxes(R[:, J["pelvis"]], -1, -2) @ ik["upper_R"]
        local[:, J[f"{s}_knee"]] = np.swapaxes(ik["upper_R"], -1, -2) @ ik["lower_R"]
        local[:, J[f"{s}_ankle"]] = np.swapaxes(ik["lower_R"], -1, -2) @ foot_R
    P, R = forward_kinematics(skel, root_R, root_t, local)
    return BodyState(
        skeleton=skel, joints=P, rotations=R, local=local, root_R=root_R, root_t=root_t, heading=yaw.copy()
    )


def solve_arms(state: BodyState, wrist_targets: dict, swivels: dict) -> BodyState:
    """Add both arms to a trunk pose by :func:`arm_ik`.

    ``wrist_targets[side] (T, 3)`` world wrist targets (m), ``swivels[side] (T,)`` elbow
    swivel (rad), side in ('left', 'right'). Returns a new :class:`BodyState` whose
    ``arm_info[side]`` holds the IK result (``flex``, ``swivel``, ``reached``, ``violation``).
    """
    skel = state.skeleton
    J = JOINT_INDEX
    local = state.local.copy()
    info = {}
    chest_R = state.frame("chest")
    for side in ("left", "right"):
        s = side[0]
        sh = state.joint(f"{s}_shoulder")
        ik = arm_ik(skel, sh, chest_R, side, wrist_targets[side], swivels[side])
        collar_R = state.frame(f"{s}_collar")
        local[:, J[f"{s}_shoulder"]] = np.swapaxes(collar_R, -1, -2) @ ik["upper_R"]
        local[:, J[f"{s}_elbow"]] = np.swapaxes(ik["upper_R"], -1, -2) @ ik["lower_R"]
        info[side] = ik
    P, R = forward_kinematics(skel, state.root_R, state.root_t, local)
    return replace(state, joints=P, rotations=R, local=local, arm_info=info)


# --------------------------------------------------------------------------------------------
# geometry and cameras
# --------------------------------------------------------------------------------------------


@dataclass
class BodyGeometry:
    """Body surface as primitives (hands excluded; forearms end at the wrists).

    ``capsules_a``/``capsules_b (..., N, 3)`` world end points (m), ``radii (N,)``,
    ``capsule_names`` (N names); ``ellipsoid_centres (..., M, 3)``, ``ellipsoid_axes
    (..., M, 3, 3)`` world rotations whose columns are the semi-axis directions,
    ``ellipsoid_radii (M, 3)`` semi-axis lengths (m), ``ellipsoid_names`` (M names).
    Leading dims are frames (``T``) when computed from a multi-frame :class:`BodyState`.
    """

    capsules_a: np.ndarray
    capsules_b: np.ndarray
    radii: np.ndarray
    capsule_names: tuple[str, ...]
    ellipsoid_centres: np.ndarray
    ellipsoid_axes: np.ndarray
    ellipsoid_radii: np.ndarray
    ellipsoid_names: tuple[str, ...]


def body_geometry(state: BodyState) -> BodyGeometry:
    """Capsules (limbs, neck, shoulder girdle, feet) and ellipsoids (head, chest, abdomen,
    pelvis) of a posed body, per frame: arrays ``(T, N, 3)`` / ``(T, M, ...)``."""
    s = state.skeleton
    ja, jb = s.capsule_joints[:, 0], s.capsule_joints[:, 1]
    A = state.joints[:, ja] + np.einsum("tnij,nj->tni", state.rotations[:, ja], s.capsule_local_a)
    B = state.joints[:, jb] + np.einsum("tnij,nj->tni", state.rotations[:, jb], s.capsule_local_b)
    je = s.ellipsoid_joints
    Re = state.rotations[:, je]
    C = state.joints[:, je] + np.einsum("tnij,nj->tni", Re, s.ellipsoid_local_centres)
    return BodyGeometry(
        capsules_a=A,
        capsules_b=B,
        radii=s.capsule_radii.copy(),
        capsule_names=s.capsule_names,
        ellipsoid_centres=C,
        ellipsoid_axes=Re,
        ellipsoid_radii=s.ellipsoid_radii.copy(),
        ellipsoid_names=s.ellipsoid_names,
    )


def chest_rig(skel: Skeleton) -> np.ndarray:
    """Fixed rig transform ``right_from_left (4, 4)``: ``x_right = T @ x_left`` maps points
    from the left chest camera's frame into the right one's (both OpenCV frames)."""
    return np.linalg.inv(skel.chest_from_cam_right) @ skel.chest_from_cam_left


def chest_camera_poses(state: BodyState) -> tuple[np.ndarray, np.ndarray]:
    """World->camera extrinsics of the two chest fisheye cameras.

    Returns ``(cam_from_world_left (T, 4, 4), cam_from_world_right (T, 4, 4))`` with
    ``x_cam = R @ x_world + t`` (OpenCV camera frames; the optical axis points forward and
    ~15 deg down from the chest). ``cam_from_world_right @ inv(cam_from_world_left)`` equals
    :func:`chest_rig` at every frame.
    """
    s = state.skeleton
    T = state.joints.shape[0]
    W = np.zeros((T, 4, 4))
    W[:, :3, :3] = state.frame("chest")
    W[:, :3, 3] = state.joint("chest")
    W[:, 3, 3] = 1.0
    out = []
    for M in (s.chest_from_cam_left, s.chest_from_cam_right):
        world_from_cam = W @ M
        Rwc = world_from_cam[:, :3, :3]
        cw = np.zeros((T, 4, 4))
        cw[:, :3, :3] = np.swapaxes(Rwc, -1, -2)
        cw[:, :3, 3] = -np.einsum("tji,tj->ti", Rwc, world_from_cam[:, :3, 3])
        cw[:, 3, 3] = 1.0
        out.append(cw)
    return out[0], out[1]
