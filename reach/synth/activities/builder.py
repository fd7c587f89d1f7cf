"""The phase builder of the activity scripts: hand and object specs, :class:`_Phase` (one
stretch of a take with its root, posture, hand, grasp, contact and object plans) and
:class:`_Builder`, which the scripts drive to append phases (walking, turning, reaching,
placing, comfortable wrists) while it tracks the subject's state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from reach.geometry.rotations import axis_angle_to_matrix
from reach.synth import grasps as G
from reach.synth.activities.planner import PathPlanner, _chaikin
from reach.synth.activities.transforms import _T, _inv, _rot_axis, _unit, _window, _wrap, min_jerk
from reach.synth.people import Subject
from reach.synth.rooms import Room, box_contains
from reach.synth.skeleton import (
    POSTURE_FIELDS,
    BodyState,
    arm_ik,
    pose_trunk,
    posture_bend,
    posture_kneel,
    posture_stand,
    rot_z,
)

SIDES = ("left", "right")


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
