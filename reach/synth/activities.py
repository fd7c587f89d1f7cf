"""Scripted daily activities of the synthetic twin and the take simulator.

A take is a sequence of activities (:data:`ACTIVITIES`), each a sequence of *phases* with
durations (scaled by the subject's tempo and jittered). Each phase says where the body root
goes (walking along planned paths between furniture, turning, standing), which posture it
blends to (stand, bend to reach low, sit, kneel), where each hand goes (relaxed at the side,
carried relative to the body, at a furniture target, along a scripted path such as wiping
circles or a swinging fridge door, or on an object held by the other hand), which grasp each
hand forms and when (:mod:`reach.synth.grasps`), whether it touches something, and what the
objects do (rest, scripted motion, attached to a hand). Arms are solved by analytic IK with
minimum-jerk blending between successive hand targets, so that hand articulation is coupled to
the body motion and to the activity phase. Approach phases pre-shape the hand ('open'), contact
phases close the task's grasp, release phases relax it. Where a grasp leaves freedom (palm on a
plane, fingers round a cylinder or an edge), the hand is turned about that free axis so that
the fingers follow the forearm (a near-neutral wrist); a last clamp keeps the wrist within
75 deg of the forearm.

Activities and their phases (each starts with 'turn'/'walk' to its place):

* ``take_book_read_sofa``: reach_book, grasp_book (precision pinch), pull_book, walk, sit_down,
  open_book, read (both hands 'book'), close_book, place_book, release_book, stand_up
* ``wipe_table``: reach_cloth, grasp_cloth, wipe (flat hand circling, other hand resting flat),
  release_cloth, settle
* ``change_channel``: reach_remote (bend), grasp_remote, lift_remote, turn_to_tv, point_remote,
  press (thumb presses), lower_remote, turn_back, put_remote, release_remote, settle
* ``fold_clothes``: kneel_down, reach_garment, pinch_edge, fold (bimanual pinch), release_edge,
  smooth (flat hands), grasp_garment, hold_garment, stand_up, walk, place_garment (wardrobe),
  release_garment, settle
* ``fridge_cup``: reach_handle, grasp_handle (power), open_door, release_handle (the door swings
  on), step_in, reach_cup, take_cup (power), retract_cup, step_to_door, reach_door, close_door
  (pulling the door edge while stepping aside), release_door (it swings shut), walk, place_cup,
  release_cup, settle
* ``walk``: walk, look_around (relaxed hands, arm swing)

Everything is expressed in the world frame of :mod:`reach.synth.rooms` (metres, z up). Hand
orientation: ``global_orient`` is the world rotation of MANO's canonical hand frame of that side
(see :mod:`reach.synth.grasps`), ``hand_pose`` is MANO's flat-hand-mean articulation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from reach.body.skeleton import (
    JOINT_NAMES,
    POSTURE_FIELDS,
    BodyGeometry,
    BodyState,
    _gait_feet,
    arm_ik,
    body_geometry,
    chest_camera_poses,
    chest_rig,
    pose_trunk,
    posture_bend,
    posture_kneel,
    posture_sit,
    posture_stand,
    rot_z,
    solve_arms,
)
from reach.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from reach.synth import grasps as G
from reach.synth.people import Subject
from reach.synth.rooms import Room, box_contains, yaw_matrix

__all__ = [
    "ACTIVITIES",
    "HandTrack",
    "ObjectTrack",
    "TakeMotion",
    "simulate_take",
    "min_jerk",
    "PathPlanner",
]

#: Activity names accepted by :func:`simulate_take`.
ACTIVITIES: tuple[str, ...] = (
    "take_book_read_sofa", "wipe_table", "change_channel", "fold_clothes", "fridge_cup", "walk",
)  # fmt: skip

SIDES = ("left", "right")


def min_jerk(s) -> np.ndarray:
    """Minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def _window(tau, D, f0, f1) -> np.ndarray:
    if f1 <= f0:
        return (tau >= f0 * D - 1e-12).astype(np.float64)
    return min_jerk((tau / D - f0) / (f1 - f0))


def _T(R, p) -> np.ndarray:
    T = np.zeros(np.broadcast_shapes(np.shape(R)[:-2], np.shape(p)[:-1]) + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def _inv(T) -> np.ndarray:
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    return _T(R, -np.einsum("...ij,...j->...i", R, T[..., :3, 3]))


def _rot_axis(axis, angle) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    return axis_angle_to_matrix(np.asarray(axis, dtype=np.float64) * a[..., None])


def _slerp_R(R0, R1, w) -> np.ndarray:
    """Per-frame geodesic interpolation ``R0 (n,3,3) -> R1 (n,3,3)`` by ``w (n,)``."""
    d = matrix_to_axis_angle(np.swapaxes(R0, -1, -2) @ R1)
    return R0 @ axis_angle_to_matrix(d * w[:, None])


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


# --------------------------------------------------------------------------------------------
# path planning
# --------------------------------------------------------------------------------------------


class PathPlanner:
    """Grid shortest paths on the room floor avoiding furniture footprints grown by
    ``clearance`` (m) and the walls; 8-connected grid of ``res`` m cells."""

    def __init__(self, room: Room, clearance: float = 0.32, res: float = 0.1):
        self.room, self.res, self.clearance = room, float(res), float(clearance)
        sx, sy = float(room.size[0]), float(room.size[1])
        self.nx, self.ny = int(np.ceil(sx / res)), int(np.ceil(sy / res))
        xs = (np.arange(self.nx) + 0.5) * res
        ys = (np.arange(self.ny) + 0.5) * res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        self.centres = np.stack([X, Y], -1)
        free = (clearance < X) & (sx - clearance > X) & (clearance < Y) & (sy - clearance > Y)
        self.boxes = [b for b in room.boxes if b.centre[2] - b.size[2] / 2 < 1.2]
        pts = np.concatenate([self.centres, np.full(X.shape + (1,), 0.5)], -1)
        for b in self.boxes:
            loc = (pts - b.centre) @ b.R
            inside = np.all(np.abs(loc[..., :2]) <= b.size[:2] / 2 + clearance, axis=-1)
            free &= ~inside
        self.free = free
        idx = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        rows, cols, w = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = idx[max(0, -dx) : self.nx - max(0, dx), max(0, -dy) : self.ny - max(0, dy)]
            b = idx[max(0, dx) : self.nx - max(0, -dx) or None, max(0, dy) : self.ny - max(0, -dy) or None]
            fa = free.reshape(-1)[a.reshape(-1)]
            fb = free.reshape(-1)[b.reshape(-1)]
            ok = fa & fb
            rows.append(a.reshape(-1)[ok])
            cols.append(b.reshape(-1)[ok])
            w.append(np.full(ok.sum(), np.hypot(dx, dy) * res))
        r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        n = self.nx * self.ny
        self.graph = coo_matrix((np.r_[ww, ww], (np.r_[r, c], np.r_[c, r])), shape=(n, n)).tocsr()

    def _cell(self, xy):
        i = int(np.clip(xy[0] / self.res, 0, self.nx - 1))
        j = int(np.clip(xy[1] / self.res, 0, self.ny - 1))
        return i, j

    def nearest_free(self, xy) -> np.ndarray:
        d = np.linalg.norm(self.centres - np.asarray(xy)[:2], axis=-1)
        d[~self.free] = np.inf
        k = np.unravel_index(np.argmin(d), d.shape)
        return self.centres[k]

    def is_free(self, xy) -> bool:
        return bool(self.free[self._cell(xy)])

    def _visible(self, a, b) -> bool:
        n = int(np.ceil(np.linalg.norm(b - a) / (self.res * 0.5))) + 1
        return all(self.free[self._cell(a + s * (b - a))] for s in np.linspace(0, 1, n))

    def path(self, start, goal) -> np.ndarray:
        """Waypoints ``(N, 2)`` from ``start (2,)`` to ``goal (2,)`` (m)."""
        start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
        s0 = start if self.is_free(start) else self.nearest_free(start)
        g0 = goal if self.is_free(goal) else self.nearest_free(goal)
        si, gi = self._cell(s0), self._cell(g0)
        a = si[0] * self.ny + si[1]
        b = gi[0] * self.ny + gi[1]
        _, pred = dijkstra(self.graph, indices=a, return_predecessors=True)
        cells = [b]
        while cells[-1] != a and pred[cells[-1]] >= 0:
            cells.append(pred[cells[-1]])
        if cells[-1] != a:  # unreachable: go straight
            pts = [start, goal]
        else:
            cells = cells[::-1]
            cpts = [self.centres[c // self.ny, c % self.ny] for c in cells]
            cpts[0], cpts[-1] = s0, g0
            # string pulling
            out = [cpts[0]]
            i = 0
            while i < len(cpts) - 1:
                j = len(cpts) - 1
                while j > i + 1 and not self._visible(cpts[i], cpts[j]):
                    j -= 1
                out.append(cpts[j])
                i = j
            pts = [start] + out[1:-1] + [goal] if len(out) > 2 else [start, goal]
            if not np.allclose(s0, start):
                pts.insert(1, s0)
            if not np.allclose(g0, goal):
                pts.insert(len(pts) - 1, g0)
        P = np.array(pts)
        keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-6]
        return P[keep]


def _chaikin(P: np.ndarray, iters: int = 2) -> np.ndarray:
    for _ in range(iters):
        if len(P) < 3:
            return P
        Q = [P[0]]
        for a, b in zip(P[:-1], P[1:]):
            Q += [0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b]
        Q.append(P[-1])
        P = np.array(Q)
        P = np.delete(P, [1, len(P) - 2], axis=0)
    return P


# --------------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# script representation
# --------------------------------------------------------------------------------------------


@dataclass
class _HandSpec:
    """mode: 'relaxed' | 'world' | 'anchor' | 'path' | 'object' (see _eval_hand)."""

    mode: str
    wrist: np.ndarray | None = None
    R: np.ndarray | None = None
    anchor: str = "pelvis"
    fn: Callable | None = None
    obj: str | None = None
    T_obj_wrist: np.ndarray | None = None
    swivel: float = 0.3
    contact_point: np.ndarray | None = None


@dataclass
class _ObjSpec:
    """mode: 'static' (pose) | 'hand' (side, T_wrist_obj) | 'path' (fn(tau) -> (n,4,4)) |
    'hold_last' (static at the pose it had at the end of the previous phase)."""

    mode: str
    pose: np.ndarray | None = None
    side: str | None = None
    T_wrist_obj: np.ndarray | None = None
    fn: Callable | None = None


@dataclass
class _Phase:
    activity: str
    name: str
    n: int
    root_xy: np.ndarray
    yaw: np.ndarray
    posture: np.ndarray
    gait_phase: np.ndarray
    gait_amp: np.ndarray
    hands: dict
    hand_blend: dict
    grasp: dict
    grasp_blend: dict
    grasp_mod: dict
    contact: dict
    objects: dict


# --------------------------------------------------------------------------------------------
# builder
# --------------------------------------------------------------------------------------------


class _Builder:
    REACH = 0.9  # fraction of the arm length used for targets

    def __init__(self, room: Room, subject: Subject, fps: float, rng: np.random.Generator):
        self.room, self.subject, self.fps, self.rng = room, subject, float(fps), rng
        self.skel = subject.skeleton()
        self.H = self.skel.height
        self.L = subject.hand_length_m
        self.dom, self.non = subject.dominant, subject.non_dominant
        self.planner = PathPlanner(room)
        self.phases: list[_Phase] = []
        self.n_total = 0
        # state
        start = self.planner.nearest_free(room.centre[:2] + rng.uniform(-1.5, 1.5, 2))
        self.xy = np.array(start, dtype=np.float64)
        self.yaw = float(rng.uniform(-np.pi, np.pi))
        self.posture = posture_stand(self.skel)
        self.gait = float(rng.uniform(0, 2 * np.pi))
        self.hand = {s: _HandSpec("relaxed", swivel=0.1) for s in SIDES}
        self.grasp = {s: ("relaxed", None) for s in SIDES}
        self.contact = {s: False for s in SIDES}
        self.props = {p.name: p for p in room.props}
        self.prop_pose = {p.name: p.pose.copy() for p in room.props}
        self.obj = {p.name: _ObjSpec("static", pose=p.pose.copy()) for p in room.props}
        self.used: set[str] = set()

    # ---------------------------------------------------------------- timing helpers
    def dur(self, base: float, jitter: float = 0.12) -> float:
        return float(base * self.subject.tempo * np.exp(self.rng.normal(0.0, jitter)))

    def _n(self, duration: float) -> int:
        return max(1, int(round(duration * self.fps)))

    # ---------------------------------------------------------------- root trajectories
    def _root_const(self, n):
        return (
            np.repeat(self.xy[None], n, 0),
            np.full(n, self.yaw),
            np.repeat(self.posture[None], n, 0),
            np.full(n, self.gait),
            np.zeros(n),
        )

    def _root_blend(self, n, posture=None, yaw=None, xy=None, f=(0.0, 1.0), step=0.0):
        s = (np.arange(n) + 1) / n
        w = _window(s, 1.0, *f)
        xy0, yaw0, p0 = self.xy, self.yaw, self.posture
        xy1 = xy0 if xy is None else np.asarray(xy, float)
        yaw1 = yaw0 if yaw is None else yaw0 + _wrap(float(yaw) - yaw0)
        p1 = p0 if posture is None else posture
        rxy = xy0 + w[:, None] * (xy1 - xy0)
        ryaw = yaw0 + w * (yaw1 - yaw0)
        rp = p0 + w[:, None] * (p1 - p0)
        # stepping in place while turning
        amp = step * np.sin(np.pi * s) if step > 0 else np.zeros(n)
        cycles = abs(yaw1 - yaw0) / np.pi + float(np.linalg.norm(xy1 - xy0)) / (0.8 * self.H)
        gp = self.gait + 2 * np.pi * s * cycles * (1.0 if step > 0 else 0.0)
        self.xy, self.yaw, self.posture = xy1.copy(), float(_wrap(yaw1)), p1.copy()
        self.gait = float(gp[-1])
        return rxy, ryaw, rp, gp, amp

    # ---------------------------------------------------------------- phases
    def phase(
        self,
        activity,
        name,
        duration,
        root=None,
        hands=None,
        hand_blend=None,
        grasps=None,
        grasp_blend=None,
        grasp_mod=None,
        contact=None,
    ):
        n = self._n(duration)
        if root is None:
            root = self._root_const(n)
        elif callable(root):
            root = root(n)
        hands = hands or {}
        new_hands = {s: hands.get(s, self.hand[s]) for s in SIDES}
        hb = {s: (hand_blend or {}).get(s, (0.0, 1.0)) for s in SIDES}
        grasps = grasps or {}
        new_grasp = {s: grasps.get(s, self.grasp[s]) for s in SIDES}
        gb = {s: (grasp_blend or {}).get(s, (0.0, 0.6)) for s in SIDES}
        gm = {s: (grasp_mod or {}).get(s) for s in SIDES}
        con = {s: (contact or {}).get(s, self.contact[s]) for s in SIDES}
        ph = _Phase(
            activity=activity,
            name=name,
            n=n,
            root_xy=root[0],
            yaw=root[1],
            posture=root[2],
            gait_phase=root[3],
            gait_amp=root[4],
            hands=new_hands,
            hand_blend=hb,
            grasp=new_grasp,
            grasp_blend=gb,
            grasp_mod=gm,
            contact=con,
            objects=dict(self.obj),
        )
        self.phases.append(ph)
        self.n_total += n
        self.hand, self.grasp, self.contact = new_hands, new_grasp, con
        return ph

    # ---------------------------------------------------------------- hand specs
    def relaxed(self, swivel=0.1):
        return _HandSpec("relaxed", swivel=swivel)

    def world(self, side, grip, R, grasp, diameter=None, swivel=0.3, contact=True):
        off = G.hand_to_world(R, side, G.grip_offset(grasp, self.L, diameter))
        return _HandSpec(
            "world",
            wrist=np.asarray(grip, float) - off,
            R=R,
            swivel=swivel,
            contact_point=np.asarray(grip, float) if contact else None,
        )

    def anchor(self, side, local, distal, volar, anchor="pelvis", swivel=0.3, fn=None):
        R_local = G.hand_rotation(side, np.asarray(distal, float), np.asarray(volar, float))
        return _HandSpec("anchor", wrist=np.asarray(local, float), R=R_local, anchor=anchor, swivel=swivel, fn=fn)

    def carry(self, side, height=0.10, fwd=0.17, lat=0.10, swivel=0.25):
        s = 1.0 if side == "left" else -1.0
        H = self.H
        return self.anchor(
            side, (fwd * H, s * lat * H, height * H), (1.0, -s * 0.25, 0.15), (0, -s, 0.0), swivel=swivel
        )

    def on_object(self, side, obj, grip_obj, distal_obj, volar_obj, grasp, diameter=None, swivel=0.3):
        R = G.hand_rotation(side, np.asarray(distal_obj, float), np.asarray(volar_obj, float))
        off = G.hand_to_world(R, side, G.grip_offset(grasp, self.L, diameter))
        T = _T(R, np.asarray(grip_obj, float) - off)
        return _HandSpec("object", obj=obj, T_obj_wrist=T, swivel=swivel)

    # ---------------------------------------------------------------- comfort
    def comfort(self, side, R, wrist, pivot, axis, limit, xy, yaw, posture, swivel):
        """Rotate a hand pose ``(R, wrist)`` about the world ``axis`` through ``pivot`` (by at
        most ``limit`` rad) so that the fingers line up with the forearm that the arm IK gives
        at the planned root/posture (a neutral wrist). Returns ``(R, wrist)``."""
        st = self.trunk_at(xy, yaw, posture)
        sh = st.joint(f"{side[0]}_shoulder")
        cR = st.frame("chest")
        a = _unit(np.asarray(axis, float))
        total = 0.0
        R, wrist = np.array(R, float), np.array(wrist, float)
        pivot = np.asarray(pivot, float)
        for _ in range(3):
            ik = arm_ik(self.skel, sh, cR, side, wrist[None], np.array([swivel]))
            fd = _unit(ik["end"][0] - ik["mid"][0])
            d = G.hand_to_world(R, side, np.array([1.0, 0, 0]))
            d0 = d - np.dot(d, a) * a
            f0 = fd - np.dot(fd, a) * a
            if np.linalg.norm(d0) < 1e-6 or np.linalg.norm(f0) < 1e-6:
                break
            th = float(np.arctan2(np.dot(a, np.cross(d0, f0)), np.dot(d0, f0)))
            th = float(np.clip(total + th, -limit, limit)) - total
            Rot = _rot_axis(a, np.array(th))
            R = Rot @ R
            wrist = pivot + Rot @ (wrist - pivot)
            total += th
        return R, wrist

    def comfort_spec(self, spec: _HandSpec, side, axis, limit, xy, yaw, posture, pivot=None):
        """:meth:`comfort` for a 'world' spec (pivot: its contact point) or an 'anchor' spec
        (evaluated at the planned pose and converted back to the anchor frame)."""
        if spec.mode == "world":
            pv = spec.contact_point if pivot is None else pivot
            pv = spec.wrist if pv is None else pv
            R, w = self.comfort(side, spec.R, spec.wrist, pv, axis, limit, xy, yaw, posture, spec.swivel)
            return _HandSpec("world", wrist=w, R=R, swivel=spec.swivel, contact_point=spec.contact_point)
        if spec.mode == "anchor":
            st = self.trunk_at(xy, yaw, posture)
            o = st.joint(spec.anchor)[0]
            Rh = rot_z(np.array(yaw))
            w0 = o + Rh @ spec.wrist
            R, w = self.comfort(
                side, Rh @ spec.R, w0, w0, Rh @ np.asarray(axis, float), limit, xy, yaw, posture, spec.swivel
            )
            return _HandSpec(
                "anchor", wrist=Rh.T @ (w - o), R=Rh.T @ R, anchor=spec.anchor, swivel=spec.swivel, fn=spec.fn
            )
        raise ValueError(spec.mode)

    def comfort_path(self, fn, side, axis, limit, xy, yaw, posture, swivel):
        """Wrap a hand path ``fn(tau) -> (wrist, R, grip)`` so that, frame by frame, the hand
        turns about ``axis`` (world (3,) or a callable ``tau -> (n, 3)``) through the grip
        point by at most ``limit`` to line the fingers up with the forearm of the arm IK at the
        planned pose."""
        if not callable(xy):
            st = self.trunk_at(xy, yaw, posture)
            sh0, cR0 = st.joint(f"{side[0]}_shoulder")[0], st.frame("chest")[0]

        def wrapped(tau):
            w, R, cp = fn(tau)
            n = len(tau)
            if callable(xy):  # moving root: ``xy(tau) -> (n, 2)``
                st = pose_trunk(self.skel, xy(tau), np.full(n, yaw), np.repeat(np.atleast_2d(posture), n, 0))
                sh, cR = st.joint(f"{side[0]}_shoulder"), st.frame("chest")
            else:
                sh, cR = np.repeat(sh0[None], n, 0), np.repeat(cR0[None], n, 0)
            a = axis(tau) if callable(axis) else np.repeat(_unit(np.asarray(axis, float))[None], n, 0)
            total = np.zeros(n)
            for _ in range(2):
                ik = arm_ik(self.skel, sh, cR, side, w, np.full(n, swivel))
                fd = _unit(ik["end"] - ik["mid"])
                d = G.hand_to_world(R, side, np.array([1.0, 0, 0]))
                d0 = d - np.sum(d * a, -1, keepdims=True) * a
                f0 = fd - np.sum(fd * a, -1, keepdims=True) * a
                th = np.arctan2(np.sum(a * np.cross(d0, f0), -1), np.sum(d0 * f0, -1))
                th = np.where((np.linalg.norm(d0, axis=-1) > 1e-6) & (np.linalg.norm(f0, axis=-1) > 1e-6), th, 0.0)
                th = np.clip(total + th, -limit, limit) - total
                Rot = axis_angle_to_matrix(a * th[:, None])
                R = Rot @ R
                w = cp + np.einsum("nij,nj->ni", Rot, w - cp)
                total += th
            return w, R, cp

        return wrapped

    def wrist_angle(self, side, R, wrist, xy, yaw, posture, swivel):
        """Angle (rad) between the fingers and the forearm for a hand pose at the planned pose,
        and the reach ratio (shoulder-wrist distance / arm length)."""
        st = self.trunk_at(xy, yaw, posture)
        sh = st.joint(f"{side[0]}_shoulder")
        ik = arm_ik(self.skel, sh, st.frame("chest"), side, np.asarray(wrist, float)[None], np.array([swivel]))
        fd = _unit(ik["end"][0] - ik["mid"][0])
        d = G.hand_to_world(R, side, np.array([1.0, 0, 0]))
        return float(np.arccos(np.clip(d @ fd, -1, 1))), float(np.linalg.norm(wrist - sh[0]) / self.skel.arm_length)

    def comfort_place(self, name, side, T_place, xy, yaw, posture, swivel=0.3, limit=np.pi):
        """Hand spec placing attached ``name`` at ``T_place`` turned about the vertical through
        the object's centre for a comfortable wrist. Returns ``(spec, T_place_turned)``."""
        sp = self.place_spec(name, side, T_place, swivel=swivel)
        c = T_place[:3, 3]
        R, _ = self.comfort(side, sp.R, sp.wrist, c, np.array([0, 0, 1.0]), limit, xy, yaw, posture, swivel)
        Rot = R @ sp.R.T
        Tn = _T(Rot @ T_place[:3, :3], c)
        return self.place_spec(name, side, Tn, swivel=swivel), Tn

    # ---------------------------------------------------------------- objects
    def attach(self, name, side, spec: _HandSpec):
        Tw = _T(spec.R, spec.wrist)
        self.obj[name] = _ObjSpec("hand", side=side, T_wrist_obj=_inv(Tw) @ self.prop_pose[name])

    def detach(self, name, pose_expected):
        self.obj[name] = _ObjSpec("hold_last")
        self.prop_pose[name] = pose_expected

    def held_pose(self, name, wrist_spec: _HandSpec):
        """Expected pose of an attached object when its hand is at ``wrist_spec`` (world)."""
        return _T(wrist_spec.R, wrist_spec.wrist) @ self.obj[name].T_wrist_obj

    def place_spec(self, name, side, T_place, swivel=0.3):
        """World hand spec that puts attached object ``name`` at ``T_place``; its contact point
        is where the hand's current grasp holds the object."""
        Tw = T_place @ _inv(self.obj[name].T_wrist_obj)
        grasp, param = self.grasp[side]
        off = G.grip_offset(grasp, self.L, param if grasp == "power" else None)
        return _HandSpec(
            "world",
            wrist=Tw[:3, 3],
            R=Tw[:3, :3],
            swivel=swivel,
            contact_point=Tw[:3, 3] + G.hand_to_world(Tw[:3, :3], side, off),
        )

    # ---------------------------------------------------------------- body queries
    def trunk_at(self, xy, yaw, postures) -> BodyState:
        P = np.atleast_2d(postures)
        n = P.shape[0]
        return pose_trunk(self.skel, np.repeat(np.asarray(xy, float)[None], n, 0), np.full(n, yaw), P)

    def _blocked(self, pts) -> np.ndarray:
        out = np.zeros(pts.shape[:-1], dtype=bool)
        for b in self.planner.boxes + [b for b in self.room.boxes if b.centre[2] - b.size[2] / 2 >= 1.2]:
            out |= box_contains(b, pts, 0.04)
        return out

    def solve_reach(
        self,
        base_xy,
        yaw,
        reqs,
        kind="bend",
        shifts=(0.0,),
        lateral=0.0,
        pitch_range=(0.0, 1.0),
        reach=None,
        front=None,
    ):
        """Choose root position and posture so that every ``(side, wrist_target)`` in ``reqs``
        is within ``reach`` (default REACH) x arm length of its shoulder and the
        pelvis/chest/head stay out of the furniture. ``shifts``: candidate offsets (m) along the
        heading, tried in order; the first feasible one with the smallest bend/kneel parameter
        wins. ``front``: if given, every target must also lie at least that fraction of the arm
        length ahead of its shoulder. Returns ``(root_xy, posture, feasible)``."""
        reach = self.REACH if reach is None else reach
        f = np.array([np.cos(yaw), np.sin(yaw)])
        left = np.array([-np.sin(yaw), np.cos(yaw)])
        cands = np.linspace(pitch_range[0], pitch_range[1], 15)
        if kind == "bend":
            Ps = np.stack([posture_bend(self.skel, c) for c in cands])
        elif kind == "kneel":
            Ps = np.stack(
                [
                    posture_kneel(self.skel, c, sb)
                    for sb in (0.2, 0.45, 0.7, 0.95)
                    for c in np.linspace(pitch_range[0], pitch_range[1], 8)
                ]
            )
        elif kind == "stand":
            Ps = posture_stand(self.skel)[None]
        else:
            raise ValueError(kind)
        best = None
        for sh in shifts:
            xy = np.asarray(base_xy, float) + sh * f + lateral * left
            st = self.trunk_at(xy, yaw, Ps)
            worst = np.zeros(len(Ps))
            close = np.full(len(Ps), np.inf)
            for side, tgt in reqs:
                sj = st.joint(f"{side[0]}_shoulder")
                ratio = np.linalg.norm(tgt - sj, axis=-1) / self.skel.arm_length
                worst = np.maximum(worst, ratio)
                close = np.minimum(close, ratio)
                if front is not None:
                    ahead = ((tgt - sj)[:, :2] @ f) / self.skel.arm_length
                    worst = np.maximum(worst, np.where(ahead < front, reach + 0.01 + front - ahead, 0.0))
            body = np.stack([st.joint("pelvis"), st.joint("chest"), st.joint("head")], 1)
            clash = self._blocked(body).any(axis=1) | (close < 0.4)
            ok = (worst <= reach) & ~clash
            if ok.any():
                k = int(np.argmax(ok))
                return xy, Ps[k], True
            k = int(np.argmin(worst + 10 * clash))
            score = worst[k] + 10 * clash[k]
            if best is None or score < best[0]:
                best = (score, xy, Ps[k])
        return best[1], best[2], False

    def look(self, posture, xy, yaw, point) -> np.ndarray:
        """Posture with head pitch/yaw set to look at ``point``."""
        st = self.trunk_at(xy, yaw, posture)
        head = st.joint("head")[0]
        d = np.asarray(point, float) - head
        gaze_pitch = np.arctan2(-d[2], np.hypot(d[0], d[1]))
        gaze_yaw = np.arctan2(d[1], d[0])
        p = posture.copy()
        tp = p[POSTURE_FIELDS["trunk_pitch"]][0]
        p[POSTURE_FIELDS["head_pitch"]] = np.clip(gaze_pitch - tp, -0.6, 0.8)
        p[POSTURE_FIELDS["head_yaw"]] = np.clip(_wrap(gaze_yaw - yaw - p[POSTURE_FIELDS["trunk_yaw"]][0]), -1.0, 1.0)
        return p

    # ---------------------------------------------------------------- locomotion
    def walk_to(self, activity, goal_xy, goal_yaw):
        goal_xy = np.asarray(goal_xy, float)
        for s in SIDES:  # a hand fixed in the world cannot come along
            if self.hand[s].mode in ("world", "path") and self.obj_carried_by(s) is None:
                self.phase(
                    activity,
                    "release",
                    self.dur(0.4),
                    hands={s: self.relaxed()},
                    grasps={s: ("relaxed", None)},
                    contact={s: False},
                )
        stand = posture_stand(self.skel)
        if np.abs(self.posture - stand).max() > 1e-6:
            self.phase(activity, "straighten", self.dur(0.8), root=lambda n: self._root_blend(n, posture=stand))
        P = self.planner.path(self.xy, goal_xy)
        P = _chaikin(P, 2)
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        L = float(seg.sum())
        if L < 0.15:
            if abs(_wrap(goal_yaw - self.yaw)) > 0.1 or L > 1e-3:
                self.turn(activity, goal_yaw, xy=goal_xy)
            return
        d0 = P[1] - P[0]
        y_t0 = float(np.arctan2(d0[1], d0[0]))
        if abs(_wrap(y_t0 - self.yaw)) > 0.5:  # turn on the spot towards the path first
            self.turn(activity, y_t0)
        v = self.subject.walk_speed * float(np.exp(self.rng.normal(0, 0.06)))
        r = 0.6
        D = max(L / v + r, 2 * r)
        n = self._n(D)
        t = (np.arange(n) + 1) / self.fps
        Dn = n / self.fps
        prof = min_jerk(t / r) * min_jerk((Dn - t) / r + 1.0 / self.fps / r)
        s = np.cumsum(prof)
        s = s / s[-1] * L
        cum = np.r_[0.0, np.cumsum(seg)]

        def at(sv):
            sv = np.clip(sv, 0, L)
            i = np.clip(np.searchsorted(cum, sv, side="right") - 1, 0, len(seg) - 1)
            u = (sv - cum[i]) / np.maximum(seg[i], 1e-9)
            return P[i] + u[:, None] * (P[i + 1] - P[i])

        xy = at(s)
        ahead = at(s + 0.35)
        dirv = ahead - xy
        last = P[-1] - P[-2]
        dirv[np.linalg.norm(dirv, axis=1) < 1e-6] = last
        tyaw = np.unwrap(np.arctan2(dirv[:, 1], dirv[:, 0]))
        tyaw = tyaw - 2 * np.pi * np.round((tyaw[0] - self.yaw) / (2 * np.pi))
        y0 = self.yaw
        late_turn = abs(_wrap(goal_yaw - tyaw[-1])) > 0.6
        yend = tyaw[-1] + (0.0 if late_turn else _wrap(goal_yaw - tyaw[-1]))
        w0 = min_jerk(t / 0.6)
        w1 = min_jerk((t - (Dn - 0.9)) / 0.9)
        yaw = (1 - w0) * y0 + w0 * tyaw
        yaw = (1 - w1) * yaw + w1 * yend
        step = 2 * 0.40 * self.H  # stride length of the gait model
        gp = self.gait + 2 * np.pi * s / step
        amp = np.clip(prof, 0, 1)
        post = np.repeat(self.posture[None], n, 0)
        self.phase(
            activity,
            "walk",
            Dn,
            root=(xy, yaw, post, gp, amp),
            hands={
                s_: (self.hand[s_] if self.hand[s_].mode in ("anchor", "object", "relaxed") else self.relaxed())
                for s_ in SIDES
            },
        )
        self.xy, self.yaw, self.gait = xy[-1].copy(), float(_wrap(yaw[-1])), float(gp[-1])
        if late_turn:
            self.turn(activity, goal_yaw)

    def turn(self, activity, yaw, xy=None):
        """Turn on the spot (small steps) to heading ``yaw``, optionally shuffling to ``xy``."""
        dy = abs(_wrap(yaw - self.yaw))
        self.phase(
            activity, "turn", self.dur(0.35 + dy / 1.8), root=lambda n: self._root_blend(n, yaw=yaw, xy=xy, step=0.25)
        )

    def obj_carried_by(self, side):
        for k, o in self.obj.items():
            if o.mode == "hand" and o.side == side:
                return k
        return None

    def settle(self, activity, duration=0.8):
        """Straighten up with both hands relaxed (end of an activity)."""
        hands = {s: self.relaxed() for s in SIDES if self.obj_carried_by(s) is None and self.hand[s].mode != "object"}
        self.phase(
            activity,
            "settle",
            self.dur(duration),
            root=lambda n: self._root_blend(n, posture=posture_stand(self.skel)),
            hands=hands,
            grasps={s: ("relaxed", None) for s in hands},
            contact={s: False for s in hands},
        )

    # ---------------------------------------------------------------- helpers
    def free_prop(self, kind, exclude=()):
        names = [n for n, p in self.props.items() if p.kind == kind and n not in self.used and n not in exclude]
        return names

    def heading_to(self, src_xy, dst_xy) -> float:
        d = np.asarray(dst_xy, float)[:2] - np.asarray(src_xy, float)[:2]
        return float(np.arctan2(d[1], d[0]))


# --------------------------------------------------------------------------------------------
# activities
# --------------------------------------------------------------------------------------------


def _act_take_book(b: _Builder) -> bool:
    A = "take_book_read_sofa"
    books = b.free_prop("book")
    if not books:
        return False
    name = books[int(b.rng.integers(len(books)))]
    b.used.add(name)
    dom, non = b.dom, b.non
    T = b.prop_pose[name]
    size = b.props[name].size
    Rb, cb = T[:3, :3], T[:3, 3]
    front = Rb[:, 1]
    grip = cb + Rb @ np.array([0.0, size[1] / 2 - 0.035, 0.03])
    # pinch across the thickness near the spine: fingers into the shelf beside the book,
    # palm facing the book's side, thumb up
    cands = [G.hand_rotation(dom, -front, sg * Rb[:, 0]) for sg in (1.0, -1.0)]
    Rh = max(cands, key=lambda R: G.hand_to_world(R, dom, np.array([0, 0, 1.0]))[2])
    spec = b.world(dom, grip, Rh, "precision", swivel=0.25)
    yaw = b.heading_to(cb + front, cb)
    sgn = 1.0 if dom == "right" else -1.0
    base = cb[:2] + front[:2] * 0.62
    for _ in range(2):  # reach, then turn the hand about the palm normal to suit the forearm
        xy, post, _ = b.solve_reach(
            base, yaw, [(dom, spec.wrist)], kind="bend", shifts=np.linspace(0, 0.3, 7), lateral=sgn * 0.14
        )
        spec = b.comfort_spec(spec, dom, Rb[:, 0], 0.9, xy, yaw, post)
    post = b.look(post, xy, yaw, grip)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_book",
        b.dur(1.1),
        root=lambda n: b._root_blend(n, posture=post, f=(0.0, 0.8)),
        hands={dom: spec},
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0.3, 0.9)},
        contact={dom: False},
    )
    b.phase(
        A,
        "grasp_book",
        b.dur(0.5),
        hands={dom: spec},
        hand_blend={dom: (0, 0)},
        grasps={dom: ("precision", None)},
        grasp_blend={dom: (0.0, 0.6)},
        contact={dom: True},
    )
    b.attach(name, dom, spec)
    carry = b.carry(dom, height=0.11, fwd=0.17, lat=0.10)
    b.phase(
        A,
        "pull_book",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel), f=(0.2, 1.0)),
        hands={dom: carry},
    )
    # walk to the sofa
    sofa = b.room.of_kind("sofa")[0]
    seats = [t for t in sofa.targets.values() if t.kind == "seat"]
    seat = seats[int(b.rng.integers(len(seats)))]
    fwd = np.array([np.cos(seat.yaw), np.sin(seat.yaw)])
    root = seat.position[:2] + fwd * (0.96 * b.skel.thigh + 0.02 * b.H)
    b.walk_to(A, root, seat.yaw)
    sit = posture_sit(b.skel, seat.position[2] + 0.055 * b.H, lean=-0.08)
    b.phase(A, "sit_down", b.dur(1.5), root=lambda n: b._root_blend(n, posture=sit))
    # open and read
    s_d = 1.0 if dom == "left" else -1.0
    H = b.H
    sit_read = sit.copy()
    sit_read[POSTURE_FIELDS["trunk_pitch"]] = 0.12
    sit_read[POSTURE_FIELDS["head_pitch"]] = 0.45
    # the book in front of the chest, covers facing the eyes, spine on the dominant side
    beta = np.deg2rad(55.0)
    xb = np.array([-np.cos(beta), 0.0, np.sin(beta)])
    yb = np.array([0.0, s_d, 0.0])
    Rb_read = np.stack([xb, yb, np.cross(xb, yb)], axis=1)
    Tb_read = _T(Rb_read, np.array([0.17 * H, 0.0, -0.09 * H]))  # chest-anchored heading frame
    Tw_read = Tb_read @ _inv(b.obj[name].T_wrist_obj)
    read_pose = _HandSpec("anchor", wrist=Tw_read[:3, 3], R=Tw_read[:3, :3], anchor="chest", swivel=0.1)
    # turn the book in its plane (about the cover normal) to suit the holding wrist
    st_r = b.trunk_at(b.xy, b.yaw, sit_read)
    Rh_r = rot_z(np.array(b.yaw))
    o_r = st_r.joint("chest")[0]
    cb_w = o_r + Rh_r @ Tb_read[:3, 3]
    Rw_, ww_ = b.comfort(
        dom, Rh_r @ read_pose.R, o_r + Rh_r @ read_pose.wrist, cb_w, Rh_r @ xb, 1.0, b.xy, b.yaw, sit_read, 0.1
    )
    read_pose = _HandSpec("anchor", wrist=Rh_r.T @ (ww_ - o_r), R=Rh_r.T @ Rw_, anchor="chest", swivel=0.1)
    bd = size[1]
    grip_o = np.array([0.0, -bd / 2 + 0.025, 0.0])  # the fore-edge, gripped by the other hand
    other = b.on_object(non, name, grip_o, (0, 0, 1.0), (0, 1.0, 0), "book", swivel=0.1)
    T_dom = _T(Rh_r @ read_pose.R, st_r.joint("chest")[0] + Rh_r @ read_pose.wrist)
    T_book = T_dom @ b.obj[name].T_wrist_obj
    Tw = T_book @ other.T_obj_wrist
    Rn_, wn_ = b.comfort(
        non,
        Tw[:3, :3],
        Tw[:3, 3],
        T_book[:3, :3] @ grip_o + T_book[:3, 3],
        T_book[:3, 1],
        1.3,
        b.xy,
        b.yaw,
        sit_read,
        0.1,
    )
    other = _HandSpec("object", obj=name, T_obj_wrist=_inv(T_book) @ _T(Rn_, wn_), swivel=0.1)
    b.phase(
        A,
        "open_book",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=sit_read),
        hands={dom: read_pose, non: other},
        hand_blend={non: (0.15, 1.0)},
        grasps={dom: ("book", None), non: ("book", None)},
        grasp_blend={non: (0.4, 1.0), dom: (0.2, 0.8)},
        contact={non: False},
    )
    amp = np.array([0.012, 0.01, 0.015]) * H / 1.7
    freq = b.rng.uniform(0.15, 0.3, 3)
    ph0 = b.rng.uniform(0, 2 * np.pi, 3)
    base_local = read_pose.wrist.copy()

    def sway(tau):
        return base_local + amp * np.sin(2 * np.pi * freq * tau[:, None] + ph0)

    read_sway = _HandSpec("anchor", wrist=base_local, R=read_pose.R, anchor="chest", swivel=0.1, fn=sway)
    b.phase(
        A,
        "read",
        b.dur(float(b.rng.uniform(5.0, 9.0)), 0.05),
        hands={dom: read_sway},
        hand_blend={dom: (0, 0)},
        contact={non: True},
    )
    s_n = 1.0 if non == "left" else -1.0
    lap = b.anchor(non, (0.15 * H, s_n * 0.075 * H, 0.035 * H), (1.0, 0, -0.2), (0, 0, -1.0), swivel=0.1)
    lap = b.comfort_spec(lap, non, (0, 0, -1.0), 1.0, b.xy, b.yaw, sit)
    b.phase(
        A,
        "close_book",
        b.dur(0.9),
        hands={non: lap},
        grasps={non: ("relaxed", None)},
        grasp_blend={non: (0.0, 0.5)},
        contact={non: False},
    )
    # put the book on the seat beside, lying flat (cover down), turned to suit the wrist
    side_dir = np.array([-np.sin(seat.yaw), np.cos(seat.yaw)]) * s_d
    lean = sit.copy()
    lean[POSTURE_FIELDS["trunk_yaw"]] = s_d * 0.4
    lean[POSTURE_FIELDS["trunk_pitch"]] = 0.35
    best = None
    spots = [np.r_[seat.position[:2] + side_dir * lat, seat.position[2]] for lat in (0.3, 0.38, 0.46)]
    for bx in sofa.boxes:  # the armrest on the dominant side, if there is one
        if (
            "_arm_" in bx.name
            and np.dot(bx.centre[:2] - seat.position[:2], side_dir) > 0
            and np.linalg.norm(bx.centre[:2] - seat.position[:2]) < 0.7
        ):
            spots.append(np.r_[bx.centre[:2] + 0.05 * fwd, bx.centre[2] + bx.size[2] / 2])
    for p0 in spots:
        for flip in (1.0, -1.0):  # book x (cover normal) up or down
            Rp = yaw_matrix(seat.yaw) @ np.array([[0, 0, flip], [0, 1.0, 0], [-flip, 0, 0]]).T
            p = p0 + np.array([0, 0, size[0] / 2 + 0.002])
            sp, Tp = b.comfort_place(name, dom, _T(Rp, p), b.xy, b.yaw, lean)
            ang, reach = b.wrist_angle(dom, sp.R, sp.wrist, b.xy, b.yaw, lean, sp.swivel)
            cost = ang + 5 * max(reach - 0.9, 0)
            if best is None or cost < best[0]:
                best = (cost, sp, Tp)
    _, place, Tp = best
    b.phase(
        A,
        "place_book",
        b.dur(1.1),
        root=lambda n: b._root_blend(n, posture=lean),
        hands={dom: place},
        contact={dom: True},
    )
    b.detach(name, Tp)
    b.phase(
        A,
        "release_book",
        b.dur(0.5),
        hands={dom: b.relaxed()},
        grasps={dom: ("relaxed", None)},
        contact={dom: False},
        root=lambda n: b._root_blend(n, posture=sit),
    )
    b.phase(
        A,
        "stand_up",
        b.dur(1.5),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)),
        hands={non: b.relaxed()},
    )
    return True


def _act_wipe(b: _Builder) -> bool:
    A = "wipe_table"
    table = b.room.of_kind("dining_table")[0]
    if "cloth" not in b.props:
        return False
    dom, non = b.dom, b.non
    area = table.targets["wipe_area"]
    Tc = b.prop_pose["cloth"]
    cloth_c = Tc[:3, 3]
    top_z = area.position[2]
    yaw = table.targets["stand"].yaw
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    left = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    palm_z = top_z + 0.012 + 0.004
    r = float(b.rng.uniform(0.07, 0.12))
    period = float(b.rng.uniform(1.0, 1.4)) * b.subject.tempo
    direction = 1.0 if b.rng.random() < 0.5 else -1.0
    drift = float(b.rng.uniform(-0.04, 0.04))
    duration = b.dur(float(b.rng.uniform(4.0, 7.0)), 0.05)
    # keep the wiping inside the area: centre one radius from the cloth, towards the area centre
    to_c = area.position[:2] - cloth_c[:2]
    u = to_c / max(np.linalg.norm(to_c), 1e-6)
    centre0 = np.r_[cloth_c[:2] + u * r, palm_z]
    ext = area.extent
    loc = (centre0 - area.position) @ np.c_[left, fwd, [0, 0, 1.0]]
    loc[0] = np.clip(loc[0], -ext[0] + r, ext[0] - r)
    loc[1] = np.clip(loc[1], -ext[1] + r * 0.5, ext[1] - r * 0.5)
    centre0 = area.position + loc[0] * left + loc[1] * fwd
    centre0[2] = palm_z
    phi0 = float(np.arctan2(*(cloth_c[:2] - centre0[:2])[::-1]))
    start = centre0 + r * np.array([np.cos(phi0), np.sin(phi0), 0.0])
    Rflat = G.hand_rotation(dom, fwd + 0.0 * left, [0, 0, -1.0])

    def wipe_pts(tau):
        ph = phi0 + direction * 2 * np.pi * tau / period
        c = centre0 + drift * tau[:, None] * left
        ramp = min_jerk(tau / 0.5)[:, None]
        p = c + r * np.stack([np.cos(ph), np.sin(ph), np.zeros_like(ph)], -1)
        return start + ramp * (p - start)

    def wipe_fn(tau):
        p = wipe_pts(tau)
        wig = 0.15 * np.sin(2 * np.pi * tau / period)
        R = rot_z(wig) @ Rflat
        off = G.hand_to_world(R, dom, G.grip_offset("flat", b.L))
        return p - off, R, p

    grasp_spec = b.world(dom, start, Rflat, "flat", swivel=0.5)
    s_n = 1.0 if non == "left" else -1.0
    s_d = -s_n
    edge = table.targets["stand"].position + 0.4 * fwd  # middle of the near table edge
    lat_c = float(np.dot(centre0 - edge, left))
    person_lat = lat_c - s_d * 0.09 * b.H  # dominant shoulder in line with the circle
    base = edge[:2] + person_lat * left[:2] - 0.30 * fwd[:2]
    rest_p = edge + (person_lat + s_n * 0.24) * left + 0.14 * fwd
    rest_p[2] = top_z + 0.002
    Rn = G.hand_rotation(non, fwd - 0.3 * s_n * left, [0, 0, -1.0])
    rest = b.world(non, rest_p, Rn, "flat", swivel=0.4)
    samples = np.linspace(0, duration, 24)
    up = np.array([0, 0, 1.0])
    for it in range(2):
        wr, _, _ = wipe_fn(samples)
        reqs = [(dom, w) for w in wr] + [(non, rest.wrist), (dom, grasp_spec.wrist)]
        xy, post, _ = b.solve_reach(
            base, yaw, reqs, kind="bend", shifts=np.linspace(0, 0.12, 4), pitch_range=(0.0, 0.7)
        )
        if it == 0:  # turn both flat hands about the vertical to suit the forearms
            grasp_spec = b.comfort_spec(grasp_spec, dom, up, 0.8, xy, yaw, post)
            Rflat = grasp_spec.R
            rest = b.comfort_spec(rest, non, up, 0.8, xy, yaw, post)
    post = b.look(post, xy, yaw, centre0)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_cloth",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=post, f=(0, 0.8)),
        hands={dom: grasp_spec, non: rest},
        hand_blend={non: (0.2, 1.0)},
        grasps={dom: ("open", None), non: ("flat", None)},
        grasp_blend={dom: (0.3, 0.9), non: (0.4, 1.0)},
        contact={dom: False, non: False},
    )
    b.phase(
        A,
        "grasp_cloth",
        b.dur(0.4),
        hand_blend={dom: (0, 0), non: (0, 0)},
        grasps={dom: ("flat", None)},
        grasp_blend={dom: (0.0, 0.7)},
        contact={dom: True, non: True},
    )
    b.attach("cloth", dom, grasp_spec)
    wipe = _HandSpec("path", fn=wipe_fn, swivel=0.5)
    b.phase(A, "wipe", duration, hands={dom: wipe}, hand_blend={dom: (0, 0)})
    w_end, R_end, _ = wipe_fn(np.array([b.phases[-1].n / b.fps]))
    end_spec = _HandSpec("world", wrist=w_end[0], R=R_end[0])
    b.detach("cloth", b.held_pose("cloth", end_spec))
    lift = _HandSpec("world", wrist=w_end[0] + np.array([0, 0, 0.08]), R=R_end[0], swivel=0.4)
    b.phase(A, "release_cloth", b.dur(0.6), hands={dom: lift}, grasps={dom: ("relaxed", None)}, contact={dom: False})
    b.settle(A, 1.0)
    return True


def _act_channel(b: _Builder) -> bool:
    A = "change_channel"
    if "remote" not in b.props:
        return False
    dom = b.dom
    table = b.room.of_kind("low_table")[0]
    tv = b.room.of_kind("tv")[0].targets["screen"]
    Tr = b.prop_pose["remote"]
    Rr, cr = Tr[:3, :3], Tr[:3, 3]
    # stand at one of the table's four sides, the free one nearest to the person
    Rt = yaw_matrix(table.yaw)
    cands = []
    for lx, ly, d in (
        (1, 0, table.size[0] / 2),
        (-1, 0, table.size[0] / 2),
        (0, 1, table.size[1] / 2),
        (0, -1, table.size[1] / 2),
    ):
        n = Rt @ np.array([lx, ly, 0.0])
        p = table.centre[:2] + n[:2] * (d + 0.45)
        if b.planner.is_free(p) or b.planner.is_free(p + n[:2] * 0.15):
            inset = d - float(np.dot(cr[:2] - table.centre[:2], n[:2]))  # remote to this edge
            cands.append((inset + 0.1 * np.linalg.norm(p - b.xy), p, n))
    if not cands:
        return False
    cands.sort(key=lambda c: c[0])
    _, p0, n = cands[0]
    yaw = b.heading_to(p0, cr)
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    axis = Rr[:, 1] if np.dot(Rr[:, 1], fwd) >= 0 else -Rr[:, 1]
    Rh = G.hand_rotation(dom, axis - 0.35 * np.array([0, 0, 1.0]), [0, 0, -1.0])
    grip = cr + np.array([0, 0, 0.011])
    spec = b.world(dom, grip, Rh, "remote", swivel=0.35)
    for it in range(2):
        xy, post, _ = b.solve_reach(
            p0,
            yaw,
            [(dom, spec.wrist)],
            kind="bend",
            shifts=np.linspace(0, 0.4, 9),
            lateral=(0.12 if dom == "right" else -0.12),
        )
        if it == 0:
            spec = b.comfort_spec(spec, dom, np.array([0, 0, 1.0]), 0.6, xy, yaw, post)
    post = b.look(post, xy, yaw, grip)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_remote",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=post, f=(0, 0.85)),
        hands={dom: spec},
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0.3, 0.9)},
        contact={dom: False},
    )
    b.phase(
        A,
        "grasp_remote",
        b.dur(0.45),
        hand_blend={dom: (0, 0)},
        grasps={dom: ("remote", 0.0)},
        grasp_blend={dom: (0.0, 0.6)},
        contact={dom: True},
    )
    b.attach("remote", dom, spec)
    hold = b.carry(dom, height=0.14, fwd=0.16, lat=0.09)
    b.phase(
        A, "lift_remote", b.dur(1.0), root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)), hands={dom: hold}
    )
    tv_yaw = b.heading_to(b.xy, tv.position)
    b.phase(
        A,
        "turn_to_tv",
        b.dur(0.35 + abs(_wrap(tv_yaw - b.yaw)) / 1.8),
        root=lambda n: b._root_blend(n, yaw=tv_yaw, step=0.25),
    )
    st = b.trunk_at(b.xy, b.yaw, b.posture)
    sh = st.joint(f"{dom[0]}_shoulder")[0]
    aim = _unit(tv.position - sh)
    aim = _unit(aim + np.array([0, 0, -0.25]))
    wrist = sh + aim * 0.8 * b.skel.arm_length
    left = np.array([-np.sin(b.yaw), np.cos(b.yaw), 0.0])
    s_d = 1.0 if dom == "left" else -1.0
    Rp = G.hand_rotation(dom, tv.position - wrist, np.array([0, 0, -1.0]) - 0.5 * s_d * left)
    point = _HandSpec("world", wrist=wrist, R=Rp, swivel=0.2)
    look = b.look(b.posture, b.xy, b.yaw, tv.position)
    b.phase(A, "point_remote", b.dur(0.8), root=lambda n: b._root_blend(n, posture=look), hands={dom: point})
    n_press = int(b.rng.integers(2, 6))
    per = float(b.rng.uniform(0.45, 0.7))
    delta = G.grasp_anatomical("remote", 1.0) - G.grasp_anatomical("remote", 0.0)

    def press(tau):
        k = np.clip(tau / per, 0, n_press)
        frac = k - np.floor(k)
        bump = np.where(k < n_press, np.sin(np.pi * np.clip(frac / 0.6, 0, 1)) ** 2, 0.0)
        return bump[:, None, None] * delta

    b.phase(A, "press", per * n_press + b.dur(0.4), hand_blend={dom: (0, 0)}, grasp_mod={dom: press})
    b.phase(
        A, "lower_remote", b.dur(0.8), hands={dom: hold}, root=lambda n: b._root_blend(n, posture=posture_stand(b.skel))
    )
    back_yaw = b.heading_to(b.xy, cr)
    b.phase(
        A,
        "turn_back",
        b.dur(0.35 + abs(_wrap(back_yaw - b.yaw)) / 1.8),
        root=lambda n: b._root_blend(n, yaw=back_yaw, step=0.25),
    )
    put = b.place_spec("remote", dom, Tr, swivel=0.35)
    _, post2, _ = b.solve_reach(b.xy, b.yaw, [(dom, put.wrist)], kind="bend")
    put, Tr = b.comfort_place("remote", dom, Tr, b.xy, b.yaw, post2, swivel=0.35, limit=0.6)
    _, post2, _ = b.solve_reach(b.xy, b.yaw, [(dom, put.wrist)], kind="bend")
    post2 = b.look(post2, b.xy, b.yaw, cr)
    b.phase(
        A,
        "put_remote",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.85)),
        hands={dom: put},
        contact={dom: True},
    )
    b.detach("remote", Tr)
    b.phase(
        A,
        "release_remote",
        b.dur(0.4),
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0, 0.8)},
        contact={dom: False},
        hands={dom: _HandSpec("world", wrist=put.wrist + [0, 0, 0.05], R=put.R, swivel=0.35)},
    )
    b.settle(A, 1.0)
    return True


def _act_fold(b: _Builder) -> bool:
    A = "fold_clothes"
    bases = list(b.free_prop("garment"))
    if not bases:
        return False
    name = bases[int(b.rng.integers(len(bases)))]
    flap = name + "_flap"
    b.used.update({name, flap})
    dom, non = b.dom, b.non
    Tb, Tf = b.prop_pose[name], b.prop_pose[flap]
    Rg = Tb[:3, :3]
    W, Dh, th = b.props[name].size  # half-garment size (W, D/2, th)
    fold_c = (Tb[:3, 3] + Tf[:3, 3]) / 2  # the fold line centre (on the floor)
    yaw = float(np.arctan2(Rg[1, 1], Rg[0, 1]))  # the person faces +y of the garment
    fwd = Rg[:, 1]
    xg = Rg[:, 0]
    pivot = fold_c + np.array([0, 0, th / 2])
    # flap edge corners in the flap frame (near edge, top face)
    s_d = 1.0 if dom == "left" else -1.0
    ylocal = np.array([-np.sin(yaw), np.cos(yaw), 0.0])  # person's left
    sx_dom = np.sign(np.dot(ylocal, xg)) * s_d  # x_g sign of the dominant hand's corner

    def flap_pose(alpha):
        Ra = _rot_axis(xg, -np.asarray(alpha))
        rel = Tf[:3, 3] - pivot
        P = pivot + np.einsum("nij,j->ni", Ra, rel)
        return _T(Ra @ Tf[:3, :3], P)

    dur_fold = b.dur(1.8)

    def alpha_of(tau):
        return np.pi * min_jerk(tau / dur_fold)

    corner = {}
    for side, sx in ((dom, sx_dom), (non, -sx_dom)):
        corner[side] = np.array([sx * (W / 2 - 0.06), -Dh / 2 + 0.02, th / 2])
    R0 = {s: G.hand_rotation(s, fwd - 0.6 * np.array([0, 0, 1.0]), [0, 0, -1.0]) for s in SIDES}

    def fold_fn(side):
        def fn(tau):
            a = alpha_of(tau)
            Tfl = flap_pose(a)
            p = Tfl[:, :3, :3] @ corner[side] + Tfl[:, :3, 3]
            R = _rot_axis(xg, -0.55 * a) @ R0[side]
            off = G.hand_to_world(R, side, G.grip_offset("pinch", b.L))
            return p - off, R, p

        return fn

    samples = np.linspace(0, dur_fold, 9)
    base = fold_c[:2] - fwd[:2] * 0.55
    up = np.array([0, 0, 1.0])
    raw = {s: fold_fn(s) for s in SIDES}
    fns = dict(raw)
    for _ in range(2):
        reqs = []
        for s in SIDES:
            w, _, _ = fns[s](samples)
            reqs += [(s, x) for x in w]
        xy, post, _ = b.solve_reach(
            base, yaw, reqs, kind="kneel", shifts=np.linspace(-0.1, 0.3, 9), pitch_range=(0.7, 1.55), reach=0.97
        )
        # the pinching hands may turn about the vertical and pitch about the edge line
        fns = {
            s: b.comfort_path(b.comfort_path(raw[s], s, up, 0.7, xy, yaw, post, 0.6), s, xg, 1.2, xy, yaw, post, 0.6)
            for s in SIDES
        }
    start = {s: fns[s](np.array([0.0])) for s in SIDES}
    grab = {
        s: _HandSpec("world", wrist=start[s][0][0], R=start[s][1][0], swivel=0.6, contact_point=start[s][2][0])
        for s in SIDES
    }
    post = b.look(post, xy, yaw, fold_c)
    b.walk_to(A, xy, yaw)
    b.phase(A, "kneel_down", b.dur(1.8), root=lambda n: b._root_blend(n, posture=post))
    b.phase(
        A,
        "reach_garment",
        b.dur(1.0),
        hands=dict(grab),
        grasps={s: ("open", None) for s in SIDES},
        grasp_blend={s: (0.3, 0.9) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(
        A,
        "pinch_edge",
        b.dur(0.4),
        hand_blend={s: (0, 0) for s in SIDES},
        grasps={s: ("pinch", None) for s in SIDES},
        grasp_blend={s: (0, 0.7) for s in SIDES},
        contact={s: True for s in SIDES},
    )
    fold_specs = {s: _HandSpec("path", fn=fns[s], swivel=0.6) for s in SIDES}
    b.obj[flap] = _ObjSpec("path", fn=lambda tau: flap_pose(alpha_of(tau)))
    b.phase(A, "fold", dur_fold, hands=fold_specs, hand_blend={s: (0, 0) for s in SIDES})
    Tflap_end = flap_pose(np.array([np.pi]))[0]
    b.obj[flap] = _ObjSpec("static", pose=Tflap_end)
    b.prop_pose[flap] = Tflap_end
    # smooth the folded garment with flat hands
    top_z = fold_c[2] + 1.5 * th + 0.002
    Rfl = {
        s: b.comfort(
            s,
            G.hand_rotation(s, fwd, [0, 0, -1.0]),
            fold_c + [0, 0, 0.05],
            fold_c,
            np.array([0, 0, 1.0]),
            0.8,
            b.xy,
            b.yaw,
            b.posture,
            0.6,
        )[0]
        for s in SIDES
    }
    cen = fold_c + fwd * (Dh / 2)

    def smooth_fn(side, sx):
        def fn(tau):
            u = 0.5 - 0.5 * np.cos(2 * np.pi * tau / 0.9)
            p = cen[None] + (sx * (0.06 + 0.12 * u))[:, None] * xg
            p[:, 2] = top_z
            R = np.repeat(Rfl[side][None], len(tau), 0)
            off = G.hand_to_world(R, side, G.grip_offset("flat", b.L))
            return p - off, R, p

        return fn

    sm = {s: _HandSpec("path", fn=smooth_fn(s, sx), swivel=0.6) for s, sx in ((dom, sx_dom), (non, -sx_dom))}
    smooth_start = {s: sm[s].fn(np.array([0.0])) for s in SIDES}
    pre = {
        s: _HandSpec("world", wrist=smooth_start[s][0][0] + [0, 0, 0.03], R=smooth_start[s][1][0], swivel=0.6)
        for s in SIDES
    }
    b.obj[flap] = _ObjSpec("hold_last")
    b.phase(
        A,
        "release_edge",
        b.dur(0.6),
        hands=pre,
        grasps={s: ("flat", None) for s in SIDES},
        grasp_blend={s: (0, 0.8) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(
        A,
        "smooth",
        b.dur(1.8, 0.05),
        hands=sm,
        hand_blend={s: (0, 0.15) for s in SIDES},
        contact={s: True for s in SIDES},
    )
    # pick up the folded stack by its near (fold-line) corners
    pick = {}
    for side, sx in ((dom, sx_dom), (non, -sx_dom)):
        p = fold_c + xg * sx * (W / 2 - 0.06) + fwd * 0.03
        p[2] = fold_c[2] + 1.5 * th
        pk = b.world(side, p, R0[side], "pinch", swivel=0.6)
        pk = b.comfort_spec(pk, side, up, 0.7, b.xy, b.yaw, b.posture)
        pick[side] = b.comfort_spec(pk, side, xg, 1.2, b.xy, b.yaw, b.posture)
    b.phase(
        A,
        "grasp_garment",
        b.dur(0.8),
        hands=pick,
        grasps={s: ("pinch", None) for s in SIDES},
        grasp_blend={s: (0.3, 1.0) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(A, "hold_garment", b.dur(0.3), hand_blend={s: (0, 0) for s in SIDES}, contact={s: True for s in SIDES})
    b.attach(name, dom, pick[dom])
    b.attach(flap, dom, pick[dom])
    T_base = b.prop_pose[name]
    non_rel = _inv(T_base) @ _T(pick[non].R, pick[non].wrist)
    follow = _HandSpec("object", obj=name, T_obj_wrist=non_rel, swivel=0.4)
    carry = b.anchor(dom, (0.2 * b.H, s_d * 0.08 * b.H, 0.12 * b.H), (1.0, 0.0, -0.6), (0, 0, -1.0), swivel=0.4)
    b.phase(
        A,
        "stand_up",
        b.dur(1.8),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)),
        hands={dom: carry, non: follow},
        hand_blend={non: (0, 0)},
    )
    # put it into the wardrobe
    ward = b.room.of_kind("wardrobe")[0]
    shelf = ward.targets["shelf"]
    wyaw = shelf.yaw
    Rw = yaw_matrix(wyaw - np.pi / 2)  # garment +y along the person's heading
    half = b.props[name].size
    p_base = shelf.position + Rw @ np.array([0, half[1] / 2 - 0.02, 0]) + np.array([0, 0, half[2] / 2 + 0.003])
    T_place_base = _T(Rw, p_base)
    place = b.place_spec(name, dom, T_place_base, swivel=0.4)
    T_place_flap = T_place_base @ (_inv(T_base) @ b.prop_pose[flap])
    non_target = T_place_base @ non_rel
    base_xy = shelf.position[:2] + shelf.normal[:2] * 0.55
    xy2, post2, _ = b.solve_reach(
        base_xy,
        wyaw,
        [(dom, place.wrist), (non, non_target[:3, 3])],
        kind="bend",
        shifts=np.linspace(0, 0.3, 7),
        pitch_range=(0.0, 0.5),
    )
    # the supporting hand may turn about the vertical through its pinch point
    nspec = _HandSpec("world", wrist=non_target[:3, 3], R=non_target[:3, :3], swivel=0.4)
    n_grip = nspec.wrist + G.hand_to_world(nspec.R, non, G.grip_offset("pinch", b.L))
    nspec = b.comfort_spec(nspec, non, up, 0.9, xy2, wyaw, post2, pivot=n_grip)
    non_target = _T(nspec.R, nspec.wrist)
    follow2 = _HandSpec("object", obj=name, T_obj_wrist=_inv(T_place_base) @ non_target, swivel=0.4)
    post2 = b.look(post2, xy2, wyaw, shelf.position)
    b.walk_to(A, xy2, wyaw)
    b.phase(
        A,
        "place_garment",
        b.dur(1.3),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.8)),
        hands={dom: place, non: follow2},
        contact={dom: True},
    )
    b.detach(name, T_place_base)
    b.detach(flap, T_place_flap)
    up = {
        dom: _HandSpec("world", wrist=place.wrist + [0, 0, 0.06], R=place.R, swivel=0.4),
        non: _HandSpec("world", wrist=non_target[:3, 3] + [0, 0, 0.06], R=non_target[:3, :3], swivel=0.4),
    }
    b.phase(
        A,
        "release_garment",
        b.dur(0.5),
        hands=up,
        hand_blend={s: (0, 1) for s in SIDES},
        grasps={s: ("open", None) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.settle(A, 1.0)
    return True


def _act_fridge(b: _Builder) -> bool:
    """Pull the fridge door open by its handle (right hand) and let it swing wide, step in,
    take a cup (left hand), pull the door back by its free edge while stepping aside, let it
    swing shut, and put the cup on the dining table."""
    A = "fridge_cup"
    fridge = b.room.of_kind("fridge")[0]
    cups = b.free_prop("cup")
    door_name, handle_name = f"{fridge.name}_door", f"{fridge.name}_handle"
    if not cups or door_name not in b.props:
        return False
    cup = cups[int(b.rng.integers(len(cups)))]
    b.used.add(cup)
    hand_h, hand_c = "right", "left"  # the door is hinged on the right
    door = b.props[door_name]
    hinge, axis = door.hinge_point, door.hinge_axis
    Td0, Th0 = b.prop_pose[door_name], b.prop_pose[handle_name]
    th_pull = float(np.deg2rad(b.rng.uniform(38, 48)))  # pulled by the handle ...
    th_full = float(np.deg2rad(b.rng.uniform(95, 105)))  # ... then it swings on
    th_let = float(np.deg2rad(b.rng.uniform(55, 62)))  # pulled back by the edge, then it shuts
    yaw = fridge.targets["handle"].yaw
    front = fridge.targets["handle"].normal
    f2 = np.array([np.cos(yaw), np.sin(yaw)])
    left2 = np.array([-np.sin(yaw), np.cos(yaw)])
    up = np.array([0, 0, 1.0])

    def hinge_T(theta):
        R = _rot_axis(axis, np.asarray(theta))
        return _T(R, hinge - np.einsum("nij,j->ni", R, hinge))

    def door_obj(ta, tb, D, T0):
        return lambda tau: hinge_T(ta + (tb - ta) * min_jerk(tau / D)) @ T0

    def set_door(fn_or_theta):
        for nm, T0 in ((door_name, Td0), (handle_name, Th0)):
            if callable(fn_or_theta):
                b.obj[nm] = _ObjSpec("path", fn=fn_or_theta(T0))
            else:
                b.obj[nm] = _ObjSpec("static", pose=hinge_T(np.array([fn_or_theta]))[0] @ T0)

    def grip_path(p0, R0, diameter, ta, tb, D):
        """Hand holding a door point ``p0`` (closed-door world coords) while it turns."""

        def fn(tau):
            th = ta + (tb - ta) * min_jerk(tau / D)
            M = hinge_T(th)
            cp = M[:, :3, :3] @ p0 + M[:, :3, 3]
            R = _rot_axis(axis, th) @ R0
            return cp - G.hand_to_world(R, hand_h, G.grip_offset("power", b.L, diameter)), R, cp

        return fn

    # 1. stand back a little, pull the handle
    grip0 = Th0[:3, 3]
    Rg = G.hand_rotation(hand_h, -front, np.cross(up, -front))  # thumb up, fingers behind the bar
    raw_pull = lambda D: grip_path(grip0, Rg, 0.024, 0.0, th_pull, D)  # noqa: E731
    pull = raw_pull
    base = fridge.centre[:2] + front[:2] * (fridge.size[1] / 2 + 0.55)
    for _ in range(2):
        wr, _, _ = pull(1.0)(np.linspace(0, 1, 7))
        for lat in (0.15, 0.25, 0.05, 0.35):
            xyA, postA, ok = b.solve_reach(
                base,
                yaw,
                [(hand_h, w) for w in wr],
                kind="bend",
                shifts=np.linspace(-0.15, 0.3, 10),
                lateral=lat,
                pitch_range=(0.0, 0.5),
                front=0.05,
            )
            if ok:
                break
        pull = (lambda xy_, p_: lambda D: b.comfort_path(raw_pull(D), hand_h, up, 1.0, xy_, yaw, p_, 0.35))(xyA, postA)
    w0, R0, c0 = pull(1.0)(np.array([0.0]))
    grasp0 = _HandSpec("world", wrist=w0[0], R=R0[0], swivel=0.35, contact_point=c0[0])
    b.walk_to(A, xyA, yaw)
    b.phase(
        A,
        "reach_handle",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=b.look(postA, xyA, yaw, grip0), f=(0, 0.8)),
        hands={hand_h: grasp0},
        grasps={hand_h: ("open", None)},
        grasp_blend={hand_h: (0.3, 0.9)},
        contact={hand_h: False},
    )
    b.phase(
        A,
        "grasp_handle",
        b.dur(0.4),
        hand_blend={hand_h: (0, 0)},
        grasps={hand_h: ("power", 0.024)},
        grasp_blend={hand_h: (0, 0.7)},
        contact={hand_h: True},
    )
    dur = b.dur(0.9)
    set_door(lambda T0: door_obj(0.0, th_pull, dur, T0))
    b.phase(
        A, "open_door", dur, hands={hand_h: _HandSpec("path", fn=pull(dur), swivel=0.35)}, hand_blend={hand_h: (0, 0)}
    )
    dur = b.dur(0.8)
    set_door(lambda T0: door_obj(th_pull, th_full, dur, T0))
    b.phase(
        A,
        "release_handle",
        dur,
        hands={hand_h: b.relaxed()},
        grasps={hand_h: ("relaxed", None)},
        contact={hand_h: False},
    )
    set_door(th_full)
    # 2. step in, take a cup
    Tc = b.prop_pose[cup]
    cc = Tc[:3, 3]
    cup_spec = b.world(
        hand_c, cc, G.hand_rotation(hand_c, -front, np.cross(-front, up)), "power", diameter=0.08, swivel=0.3
    )
    edge0 = Td0 @ np.array([door.size[0] / 2 - 0.015, 0.0, 1.05 - Td0[2, 3], 1.0])  # free edge, closed
    Redge = G.hand_rotation(hand_h, -Td0[:3, 0], -Td0[:3, 1])  # fingers round the edge
    raw_close = lambda D: grip_path(edge0[:3], Redge, 0.05, th_full, th_let, D)  # noqa: E731
    baseB = fridge.centre[:2] + front[:2] * (fridge.size[1] / 2 + 0.4)
    for it in range(2):
        xyB, postB, _ = b.solve_reach(
            baseB,
            yaw,
            [(hand_c, cup_spec.wrist)],
            kind="bend",
            shifts=np.linspace(-0.1, 0.25, 8),
            lateral=0.1,
            pitch_range=(0.0, 0.6),
        )
        if it == 0:
            cup_spec = b.comfort_spec(cup_spec, hand_c, up, 1.2, xyB, yaw, postB)
    b.phase(
        A,
        "step_in",
        b.dur(0.5 + np.linalg.norm(xyB - b.xy) / 0.6),
        root=lambda n: b._root_blend(n, xy=xyB, posture=b.look(postB, xyB, yaw, cc), step=0.3),
    )
    b.phase(
        A,
        "reach_cup",
        b.dur(1.0),
        hands={hand_c: cup_spec},
        grasps={hand_c: ("open", None)},
        grasp_blend={hand_c: (0.3, 0.9)},
        contact={hand_c: False},
    )
    b.phase(
        A,
        "take_cup",
        b.dur(0.45),
        hand_blend={hand_c: (0, 0)},
        grasps={hand_c: ("power", 0.08)},
        grasp_blend={hand_c: (0, 0.7)},
        contact={hand_c: True},
    )
    b.attach(cup, hand_c, cup_spec)
    b.phase(A, "retract_cup", b.dur(0.9), hands={hand_c: b.carry(hand_c, height=0.16, fwd=0.17, lat=0.08)})
    # 3. step to the door's free edge, pull it back while stepping aside, let it swing shut
    stand = posture_stand(b.skel)
    we, _, _ = raw_close(1.0)(np.array([0.0, 1.0]))
    xyD, _, _ = b.solve_reach(
        baseB, yaw, [(hand_h, we[0])], kind="stand", shifts=np.linspace(-0.2, 0.3, 11), lateral=-0.1
    )
    best = None
    for dl in (0.3, 0.45, 0.6):
        for db in (0.2, 0.35, 0.5):
            xyC = xyD + dl * left2 - db * f2
            st = b.trunk_at(xyC, yaw, stand)
            r = np.linalg.norm(we[1] - st.joint("r_shoulder")[0]) / b.skel.arm_length
            if best is None or abs(r - 0.75) < best[0]:
                best = (abs(r - 0.75), xyC)
    xyC = best[1]
    b.phase(
        A,
        "step_to_door",
        b.dur(0.5 + np.linalg.norm(xyD - b.xy) / 0.6),
        root=lambda n: b._root_blend(n, xy=xyD, posture=stand, step=0.3),
    )
    close = b.comfort_path(raw_close(1.0), hand_h, up, np.pi, xyD, yaw, stand, 0.35)
    wc, Rc_, cc_ = close(np.array([0.0]))
    b.phase(
        A,
        "reach_door",
        b.dur(0.9),
        hands={hand_h: _HandSpec("world", wrist=wc[0], R=Rc_[0], swivel=0.35, contact_point=cc_[0])},
        grasps={hand_h: ("power", 0.05)},
        grasp_blend={hand_h: (0.5, 1.0)},
        contact={hand_h: False},
    )
    dur = b.dur(1.1)
    set_door(lambda T0: door_obj(th_full, th_let, dur, T0))
    n_c = b._n(dur)
    root_xy = (lambda D_: lambda tau: xyD + min_jerk(tau / D_)[:, None] * (xyC - xyD))(n_c / b.fps)
    closing = b.comfort_path(raw_close(dur), hand_h, up, np.pi, root_xy, yaw, stand, 0.35)
    b.phase(
        A,
        "close_door",
        dur,
        root=lambda n: b._root_blend(n, xy=xyC, posture=posture_stand(b.skel), step=0.3),
        hands={hand_h: _HandSpec("path", fn=closing, swivel=0.35)},
        hand_blend={hand_h: (0, 0)},
        contact={hand_h: True},
    )
    dur = b.dur(0.7)
    set_door(lambda T0: door_obj(th_let, 0.0, dur, T0))
    b.phase(
        A, "release_door", dur, hands={hand_h: b.relaxed()}, grasps={hand_h: ("relaxed", None)}, contact={hand_h: False}
    )
    set_door(0.0)
    # put the cup on the dining table
    table = b.room.of_kind("dining_table")[0]
    tgt = table.targets["cup_place"]
    tyaw = table.targets["stand"].yaw
    Tplace = _T(Tc[:3, :3], tgt.position + np.array([0, 0, 0.051]))
    place = b.place_spec(cup, hand_c, Tplace, swivel=0.3)
    base = tgt.position[:2] + tgt.normal[:2] * 0.5
    s_c = 1.0 if hand_c == "left" else -1.0
    for it in range(2):
        xy2, post2, _ = b.solve_reach(
            base, tyaw, [(hand_c, place.wrist)], kind="bend", shifts=np.linspace(0, 0.25, 6), lateral=-s_c * 0.12
        )
        if it == 0:
            place, Tplace = b.comfort_place(cup, hand_c, Tplace, xy2, tyaw, post2)
    post2 = b.look(post2, xy2, tyaw, tgt.position)
    b.walk_to(A, xy2, tyaw)
    b.phase(
        A,
        "place_cup",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.8)),
        hands={hand_c: place},
        contact={hand_c: True},
    )
    b.detach(cup, Tplace)
    b.phase(
        A,
        "release_cup",
        b.dur(0.4),
        grasps={hand_c: ("open", None)},
        grasp_blend={hand_c: (0, 0.8)},
        contact={hand_c: False},
        hands={hand_c: _HandSpec("world", wrist=place.wrist + [0, 0, 0.04], R=place.R, swivel=0.3)},
    )
    b.settle(A, 0.9)
    return True


def _act_walk(b: _Builder) -> bool:
    A = "walk"
    free = b.planner.centres[b.planner.free]
    for _ in range(int(b.rng.integers(2, 4))):
        d = np.linalg.norm(free - b.xy, axis=1)
        pool = free[d > 1.5] if np.any(d > 1.5) else free
        goal = pool[int(b.rng.integers(len(pool)))]
        gyaw = b.heading_to(b.xy, goal) + float(b.rng.normal(0, 0.5))
        b.walk_to(A, goal, gyaw)
        look = b.posture.copy()
        look[POSTURE_FIELDS["head_yaw"]] = float(b.rng.uniform(-0.8, 0.8))
        look[POSTURE_FIELDS["head_pitch"]] = float(b.rng.uniform(-0.2, 0.3))
        b.phase(
            A,
            "look_around",
            b.dur(float(b.rng.uniform(0.6, 1.5))),
            root=lambda n, look=look: b._root_blend(n, posture=look),
        )
        b.phase(A, "look_around", b.dur(0.5), root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)))
    return True


_ACTS = {
    "take_book_read_sofa": _act_take_book, "wipe_table": _act_wipe, "change_channel": _act_channel,
    "fold_clothes": _act_fold, "fridge_cup": _act_fridge, "walk": _act_walk,
}  # fmt: skip


# --------------------------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------------------------


class _Evaluator:
    def __init__(self, b: _Builder):
        self.b = b
        self.skel = b.skel
        self.prev = {s: _HandSpec("relaxed", swivel=0.1) for s in SIDES}
        self.prev_used = {s: None for s in SIDES}
        self.last_target = {}
        self.last_anat = {s: None for s in SIDES}
        self.last_label = {s: "relaxed" for s in SIDES}
        self.last_grasp = {s: ("relaxed", None) for s in SIDES}
        self.last_obj = {n: p.pose.copy() for n, p in b.props.items()}
        self.style = G.subject_hand_style(np.random.default_rng(b.subject.seed))

    def grasp_template(self, name, param):
        g = G.grasp_anatomical(name, param, self.b.L)
        if name not in ("flat", "open"):
            g = g * np.array([self.style["gain"], 1.0, 1.0])
        return G.clip_to_limits(g + self.style["offset"])

    def _relaxed(self, st: BodyState, side, gp, ga):
        """Relaxed hand: hanging beside the body (swinging with the gait) when standing, resting
        palm-down on the thigh when the pelvis is low (sitting, kneeling, deep bends)."""
        H = self.skel.height
        s = side[0]
        sh = st.joint(f"{s}_shoulder")
        Rh = rot_z(st.heading)
        _, swing = _gait_feet(self.skel, gp, ga)
        other = "r" if s == "l" else "l"
        ang = 0.06 + 0.32 * swing[other]
        sg = 1.0 if side == "left" else -1.0
        Lr = 0.965 * self.skel.arm_length
        loc = np.stack([Lr * np.sin(ang), np.full_like(ang, sg * 0.018 * H), -Lr * np.cos(ang)], -1)
        w = sh + np.einsum("tij,tj->ti", Rh, loc)
        w[:, 2] = np.maximum(w[:, 2], 0.12)
        distal = _unit(w - sh + np.einsum("tij,j->ti", Rh, np.array([0.05, 0, 0])))
        volar = np.einsum("tij,j->ti", Rh, np.array([0.1, -sg, 0.0]))
        R = G.hand_rotation(side, distal, volar)
        drop = self.skel.standing_pelvis_z - st.joint("pelvis")[:, 2]
        lap = min_jerk((drop - 0.03 * H) / (0.15 * H))
        if np.any(lap > 0):
            hip, knee = st.joint(f"{s}_hip"), st.joint(f"{s}_knee")
            r = self.skel.capsule_radii[self.skel.capsule_names.index(f"{s}_thigh")]
            along = _unit(knee - hip)
            top = _unit(np.array([0, 0, 1.0]) - np.sum(along * [0, 0, 1.0], -1, keepdims=True) * along)
            palm = hip + 0.6 * (knee - hip) + top * (r + 0.015)
            R_lap = G.hand_rotation(side, along, -top)
            w_lap = palm - G.hand_to_world(R_lap, side, G.grip_offset("flat", self.b.L))
            w = (1 - lap[:, None]) * w + lap[:, None] * w_lap
            R = _slerp_R(R, R_lap, lap)
        return w, R

    def eval_spec(self, spec: _HandSpec, side, st, tau, ph, objs):
        n = len(tau)
        cp = None
        if spec.mode == "relaxed":
            w, R = self._relaxed(st, side, ph.gait_phase, ph.gait_amp)
        elif spec.mode == "world":
            w = np.repeat(spec.wrist[None], n, 0)
            R = np.repeat(spec.R[None], n, 0)
            if spec.contact_point is not None:
                cp = np.repeat(spec.contact_point[None], n, 0)
        elif spec.mode == "anchor":
            o = st.joint(spec.anchor)
            Rh = rot_z(st.heading)
            loc = spec.fn(tau) if spec.fn is not None else np.repeat(spec.wrist[None], n, 0)
            w = o + np.einsum("tij,tj->ti", Rh, loc)
            R = Rh @ spec.R
        elif spec.mode == "path":
            w, R, cp = spec.fn(tau)
        elif spec.mode == "object":
            To = objs[spec.obj]
            Tw = To @ spec.T_obj_wrist
            w, R = Tw[:, :3, 3], Tw[:, :3, :3]
        else:
            raise ValueError(spec.mode)
        return w, R, cp

    def run(self):
        b = self.b
        out = {k: [] for k in ("act", "phase", "xy", "yaw")}
        hands = {s: {k: [] for k in ("wrist", "R", "anat", "label", "contact", "cp", "tw")} for s in SIDES}
        objs_out = {n: {"pose": [], "holder": []} for n in b.props}
        states = []
        for ph in b.phases:
            n = ph.n
            tau = (np.arange(n) + 1) / b.fps
            D = n / b.fps
            st = pose_trunk(self.skel, ph.root_xy, ph.yaw, ph.posture, ph.gait_phase, ph.gait_amp)
            objs = {}
            for name, spec in ph.objects.items():
                if spec.mode == "static":
                    objs[name] = np.repeat(spec.pose[None], n, 0)
                elif spec.mode == "hold_last":
                    objs[name] = np.repeat(self.last_obj[name][None], n, 0)
                elif spec.mode == "path":
                    objs[name] = spec.fn(tau)
            carriers = {spec.side for spec in ph.objects.values() if spec.mode == "hand"}
            order = sorted(SIDES, key=lambda s: 0 if s in carriers else 1)
            targets, swivels, Rs, cps, done = {}, {}, {}, {}, {}
            for side in order:
                spec = ph.hands[side]
                w1, R1, cp1 = self.eval_spec(spec, side, st, tau, ph, objs)
                if spec is self.prev_used[side]:
                    wgt = np.ones(n)
                else:
                    f0, f1 = ph.hand_blend[side]
                    wgt = _window(tau, D, f0, f1)
                if np.all(wgt >= 1.0):
                    w, R, sw = w1, R1, np.full(n, spec.swivel)
                else:
                    w0, R0, _ = self.eval_spec(self.prev[side], side, st, tau, ph, objs)
                    w = (1 - wgt[:, None]) * w0 + wgt[:, None] * w1
                    R = _slerp_R(R0, R1, wgt)
                    sw = (1 - wgt) * self.prev[side].swivel + wgt * spec.swivel
                ik = arm_ik(self.skel, st.joint(f"{side[0]}_shoulder"), st.frame("chest"), side, w, sw)
                fd = _unit(ik["end"] - ik["mid"])
                R = self._clamp_wrist(R, side, fd)
                targets[side], swivels[side], Rs[side] = w, sw, R
                complete = wgt >= 1.0 - 1e-9
                done[side] = complete
                cps[side] = cp1 if (cp1 is not None and ph.contact[side]) else None
                # objects carried by this hand
                Twr = _T(R, ik["end"])
                for name, ospec in ph.objects.items():
                    if ospec.mode == "hand" and ospec.side == side:
                        objs[name] = Twr @ ospec.T_wrist_obj
                self.last_target[side] = w[-1].copy()
            st = solve_arms(st, targets, swivels)
            states.append(st)
            for side in SIDES:
                hs = hands[side]
                wr = st.joint(f"{side[0]}_wrist")
                hs["wrist"].append(wr)
                hs["R"].append(Rs[side])
                anat, labels = self._grasp(ph, side, tau, D)
                hs["anat"].append(anat)
                hs["label"].append(labels)
                hs["contact"].append(np.full(n, bool(ph.contact[side])))
                if cps[side] is not None:
                    m = done[side][:, None]
                    hs["cp"].append(np.where(m, cps[side], np.nan))
                    hs["tw"].append(np.where(m, targets[side], np.nan))
                else:
                    hs["cp"].append(np.full((n, 3), np.nan))
                    hs["tw"].append(np.full((n, 3), np.nan))
                # freeze for the next phase
                spec = ph.hands[side]
                if spec.mode in ("relaxed", "anchor"):
                    self.prev[side] = spec
                else:
                    self.prev[side] = _HandSpec(
                        "world", wrist=self.last_target[side], R=Rs[side][-1], swivel=spec.swivel
                    )
                self.prev_used[side] = spec
            for name in b.props:
                P = objs[name]
                objs_out[name]["pose"].append(P)
                spec = ph.objects[name]
                objs_out[name]["holder"].append(np.full(n, spec.side if spec.mode == "hand" else "", dtype="<U5"))
                self.last_obj[name] = P[-1].copy()
            out["act"].append(np.full(n, ph.activity, dtype="<U24"))
            out["phase"].append(np.full(n, ph.name, dtype="<U24"))
            out["xy"].append(ph.root_xy)
            out["yaw"].append(ph.yaw)
        return states, hands, objs_out, out

    def _clamp_wrist(self, R, side, forearm_dir, max_angle=1.3):
        distal = G.hand_to_world(R, side, np.array([1.0, 0, 0]))
        c = np.clip(np.sum(distal * forearm_dir, -1), -1, 1)
        ang = np.arccos(c)
        excess = np.maximum(ang - max_angle, 0.0)
        if not np.any(excess > 0):
            return R
        ax = np.cross(distal, forearm_dir)
        nrm = np.linalg.norm(ax, axis=-1, keepdims=True)
        ax = np.where(nrm > 1e-9, ax / np.maximum(nrm, 1e-12), 0.0)
        return axis_angle_to_matrix(ax * excess[:, None]) @ R

    def _grasp(self, ph, side, tau, D):
        name, param = ph.grasp[side]
        to = self.grasp_template(name, param)
        if self.last_anat[side] is None:
            self.last_anat[side] = self.grasp_template("relaxed", None)
        f0, f1 = ph.grasp_blend[side]
        same = (name, param) == self.last_grasp[side]
        wgt = np.ones(len(tau)) if same else _window(tau, D, f0, f1)
        anat = (1 - wgt)[:, None, None] * self.last_anat[side] + wgt[:, None, None] * to
        prev_label = self.last_label[side]
        labels = np.where(wgt >= 0.5, name, prev_label).astype("<U12")
        self.last_anat[side] = anat[-1].copy()
        self.last_label[side] = str(labels[-1])
        self.last_grasp[side] = (name, param)
        mod = ph.grasp_mod[side]
        if mod is not None:
            anat = anat + mod(tau)
        return anat, labels


def _cat(xs):
    return np.concatenate(xs, axis=0)


def simulate_take(
    room: Room,
    subject: Subject,
    activity_names,
    fps: float = 30.0,
    duration_s: float | None = None,
    n_frames: int | None = None,
    rng: np.random.Generator | None = None,
    window: str = "start",
) -> TakeMotion:
    """Simulate one take of ``subject`` in ``room`` performing ``activity_names`` (names from
    :data:`ACTIVITIES`, cycled until the take is long enough) at ``fps``.

    Exactly one of ``duration_s`` (s) / ``n_frames`` may be given; without either the take
    is as long as one pass through the activities. ``window`` says which part of the simulated
    activities a shorter take records: ``"start"`` their beginning (the walk towards the first
    object, mostly), ``"active"`` the stretch with the most finger motion within at least one
    whole pass (grasps forming and releasing; what a short demo take should show). ``rng``
    (``numpy.random.Generator``) drives all randomness; the same seed gives identical arrays.
    Returns a :class:`TakeMotion`.
    """
    if window not in ("start", "active"):
        raise ValueError(f"window: expected 'start' or 'active', got {window!r}")
    names = [activity_names] if isinstance(activity_names, str) else list(activity_names)
    if not names:
        raise ValueError("activity_names: expected at least one activity")
    bad = [a for a in names if a not in _ACTS]
    if bad:
        raise ValueError(f"activity_names: unknown {bad}; expected names from {ACTIVITIES}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number, got {fps}")
    if duration_s is not None and n_frames is not None:
        raise ValueError("give duration_s or n_frames, not both")
    if rng is None:
        rng = np.random.default_rng(0)
    want = None
    if duration_s is not None:
        if not duration_s > 0:
            raise ValueError(f"duration_s: expected > 0, got {duration_s}")
        want = int(round(duration_s * fps))
    if n_frames is not None:
        if int(n_frames) < 1:
            raise ValueError(f"n_frames: expected >= 1, got {n_frames}")
        want = int(n_frames)
    b = _Builder(room, subject, fps, rng)
    k = 0
    failures = 0
    while True:
        act = names[k % len(names)]
        ok = _ACTS[act](b)
        failures = 0 if ok else failures + 1
        if not ok and failures >= len(names):
            _act_walk(b)
            failures = 0
        k += 1
        if want is None and k >= len(names):
            break
        if want is not None and b.n_total >= want and (window == "start" or k >= len(names)):
            break
    ev = _Evaluator(b)
    states, hands, objs_out, out = ev.run()
    T = b.n_total if want is None else want
    s0 = 0
    if window == "active" and b.n_total > T:
        motion = sum(np.abs(np.diff(_cat(hands[side]["anat"]), axis=0)).sum(axis=(1, 2)) for side in SIDES)
        csum = np.concatenate([[0.0], np.cumsum(motion)])
        s0 = int(np.argmax(csum[T - 1 :] - csum[: len(csum) - T + 1]))  # window [s0, s0 + T) moves the most
    sl = slice(s0, s0 + T)
    J = _cat([s.joints for s in states])[sl]
    Rj = _cat([s.rotations for s in states])[sl]
    full = BodyState(
        skeleton=b.skel,
        joints=J,
        rotations=Rj,
        local=_cat([s.local for s in states])[sl],
        root_R=_cat([s.root_R for s in states])[sl],
        root_t=_cat([s.root_t for s in states])[sl],
        heading=_cat([s.heading for s in states])[sl],
    )
    geo = body_geometry(full)
    cl, cr = chest_camera_poses(full)
    # hand articulation: smooth per-take noise, clip to limits
    noise_rng = np.random.default_rng(rng.integers(2**63 - 1))
    tracks = {}
    for side in SIDES:
        hs = hands[side]
        anat = _cat(hs["anat"])[sl]
        noise = noise_rng.normal(0, 1, anat.shape)
        noise = gaussian_filter1d(noise, sigma=max(0.2 * fps, 1.0), axis=0, mode="nearest")
        noise *= 0.03 / max(noise.std(), 1e-9)
        anat = G.clip_to_limits(anat + noise * np.array([1.0, 0.5, 0.3]))
        R = _cat(hs["R"])[sl]
        tracks[side] = HandTrack(
            side=side,
            global_orient=matrix_to_axis_angle(R),
            hand_pose=G.anatomical_to_hand_pose(anat, side),
            betas=np.asarray(subject.betas, dtype=np.float64).copy(),
            wrist=_cat(hs["wrist"])[sl],
            grasp_label=_cat(hs["label"])[sl],
            contact=_cat(hs["contact"])[sl],
            contact_point=_cat(hs["cp"])[sl],
            target_wrist=_cat(hs["tw"])[sl],
            hand_length=subject.hand_length_m,
        )
    objects = []
    for name, p in b.props.items():
        pose = _cat(objs_out[name]["pose"])[sl]
        objects.append(
            ObjectTrack(
                name=name,
                kind=p.kind,
                shape=p.shape,
                size=p.size.copy(),
                sizes=np.repeat(p.size[None], T, 0),
                pose=pose,
                holder=_cat(objs_out[name]["holder"])[sl],
                material=p.material,
            )
        )
    return TakeMotion(
        fps=float(fps),
        time=np.arange(T) / float(fps),
        joint_names=JOINT_NAMES,
        body_joints=J,
        body_rotations=Rj,
        geometry=geo,
        hands=tracks,
        activity=_cat(out["act"])[sl],
        phase=_cat(out["phase"])[sl],
        objects=objects,
        cam_from_world_left=cl,
        cam_from_world_right=cr,
        right_from_left=chest_rig(b.skel),
        root_xy=_cat(out["xy"])[sl],
        heading=_cat(out["yaw"])[sl],
        subject_id=subject.subject_id,
        room_name=room.name,
    )
