"""The take simulator: :class:`_Evaluator` turns the builder's phases into per-frame body
states, hand poses and grasps, and object poses; :func:`simulate_take` runs the scripts for
a take and assembles its :class:`~reach.synth.activities.tracks.TakeMotion`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.ndimage import gaussian_filter1d

from reach.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from reach.synth import grasps as G
from reach.synth.activities.builder import SIDES, _Builder, _HandSpec
from reach.synth.activities.gestures import FreeHand
from reach.synth.activities.scripts import _ACTS, ACTIVITIES, _act_walk
from reach.synth.activities.tracks import HandTrack, ObjectTrack, TakeMotion
from reach.synth.activities.transforms import _T, _slerp_R, _unit, _window, min_jerk
from reach.synth.people import Subject
from reach.synth.rooms import Room
from reach.synth.skeleton import (
    JOINT_NAMES,
    BodyState,
    _gait_feet,
    arm_ik,
    body_geometry,
    chest_camera_poses,
    chest_rig,
    pose_trunk,
    rot_z,
    solve_arms,
)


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
        free_rng = np.random.default_rng([b.subject.seed, 7])
        prefs = FreeHand.person_prefs(free_rng)  # one person, the same tastes in both hands
        self.free = {s: FreeHand(np.random.default_rng([b.subject.seed, 8, i]), prefs, b.subject.tempo, b.fps)
                     for i, s in enumerate(SIDES)}  # fmt: skip

    def styled(self, g):
        """The person's style on template angles ``(..., 15, 3)``: flexion gain, offset, limits."""
        return G.clip_to_limits(g * np.array([self.style["gain"], 1.0, 1.0]) + self.style["offset"])

    def grasp_template(self, name, param):
        g = G.grasp_anatomical(name, param, self.b.L)
        if name in ("flat", "open"):  # flat on a surface / pre-shaped: no gain
            return G.clip_to_limits(g + self.style["offset"])
        return self.styled(g)

    def _context(self, ph, st: BodyState) -> str:
        """What the body is doing in phase ``ph``: 'walk', 'sit' (pelvis low) or 'stand'."""
        if float(np.mean(ph.gait_amp)) > 0.05:
            return "walk"
        drop = self.skel.standing_pelvis_z - st.joint("pelvis")[:, 2]
        return "sit" if float(np.mean(drop)) > 0.1 * self.skel.height else "stand"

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
            context = self._context(ph, st)
            for side in SIDES:
                hs = hands[side]
                wr = st.joint(f"{side[0]}_wrist")
                hs["wrist"].append(wr)
                hs["R"].append(Rs[side])
                anat, labels = self._grasp(ph, side, tau, D, context)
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

    def _grasp(self, ph, side, tau, D, context):
        """Anatomical angles ``(n, 15, 3)`` and labels ``(n,)`` of ``side``'s hand in phase
        ``ph``: a task grasp (the person's variant of it, :data:`~reach.synth.grasps.
        GRASP_VARIANTS`) blended in over ``ph.grasp_blend``, or, for a free hand (the scripts'
        'relaxed' out of contact), the person's gesture stream in this ``context``."""
        name, param = ph.grasp[side]
        if name == "relaxed" and not ph.contact[side]:
            stream, label = self.free[side].take(len(tau), context)
            to = self.styled(stream)
        else:
            label = self.style["variants"].get(name, name)
            to = self.grasp_template(label, param)
        if self.last_anat[side] is None:
            self.last_anat[side] = self.grasp_template("relaxed", None)
        f0, f1 = ph.grasp_blend[side]
        same = (name, param) == self.last_grasp[side]
        wgt = np.ones(len(tau)) if same else _window(tau, D, f0, f1)
        anat = (1 - wgt)[:, None, None] * self.last_anat[side] + wgt[:, None, None] * to
        prev_label = self.last_label[side]
        labels = np.where(wgt >= 0.5, label, prev_label).astype("<U24")
        self.last_anat[side] = anat[-1].copy()
        self.last_label[side] = str(labels[-1])
        self.last_grasp[side] = (name, param)
        mod = ph.grasp_mod[side]
        if mod is not None:
            anat = anat + mod(tau)
        return anat, labels


def _cat(xs):
    return np.concatenate(xs, axis=0)


def window_starts_holding(
    ok: np.ndarray, length: int, fps: float, spans_s: tuple[tuple[float, float], ...]
) -> np.ndarray:
    """Which starts ``s0`` of a ``length``-frame window (``(T - length + 1,)`` bool) have
    ``ok (T,)`` (per frame at ``fps``) hold on every frame of at least one span ``(start, end)``
    (s from the window's first frame)."""
    failing = np.concatenate([[0], np.cumsum(~ok)])
    n_starts = len(ok) - length + 1
    s0 = np.arange(n_starts)
    allowed = np.zeros(n_starts, bool)
    for a, b in spans_s:
        lo = min(max(int(np.floor(a * fps)), 0), length - 1)
        hi = min(max(int(np.ceil(b * fps)), lo), length - 1)
        allowed |= failing[s0 + hi + 1] - failing[s0 + lo] == 0
    return allowed


def simulate_take(
    room: Room,
    subject: Subject,
    activity_names,
    fps: float = 30.0,
    duration_s: float | None = None,
    n_frames: int | None = None,
    rng: np.random.Generator | None = None,
    window: str = "start",
    protocol_spans_s: tuple[tuple[float, float], ...] = (),
    protocol_ok: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> TakeMotion:
    """Simulate one take of ``subject`` in ``room`` performing ``activity_names`` (names from
    :data:`ACTIVITIES`, cycled until the take is long enough) at ``fps``.

    Exactly one of ``duration_s`` (s) / ``n_frames`` may be given; without either the take
    is as long as one pass through the activities. ``window`` says which part of the simulated
    activities a shorter take records: ``"start"`` their beginning (the walk towards the first
    object, mostly), ``"active"`` the stretch with the most finger motion within at least one
    whole pass (grasps forming and releasing; what a short demo take should show). With
    ``protocol_ok`` — ``(cam_from_world_left, cam_from_world_right)`` ``(T, 4, 4)`` of the whole
    pass → ``(T,)`` bool, e.g. "the chest cameras see the ceiling markers" — the ``"active"``
    window is the most moving one in which ``protocol_ok`` holds on every frame of at least one
    span of ``protocol_spans_s`` (``(start, end)`` s from the window's first frame: the strobe
    bursts, so that the capture protocol's "face the room for the strobe" holds once per take);
    where no window allows it, the most moving one. ``rng``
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
    whole = BodyState(
        skeleton=b.skel,
        joints=_cat([s.joints for s in states]),
        rotations=_cat([s.rotations for s in states]),
        local=_cat([s.local for s in states]),
        root_R=_cat([s.root_R for s in states]),
        root_t=_cat([s.root_t for s in states]),
        heading=_cat([s.heading for s in states]),
    )
    cl, cr = chest_camera_poses(whole)
    if window == "active" and b.n_total > T:
        motion = sum(np.abs(np.diff(_cat(hands[side]["anat"]), axis=0)).sum(axis=(1, 2)) for side in SIDES)
        csum = np.concatenate([[0.0], np.cumsum(motion)])
        score = csum[T - 1 :] - csum[: len(csum) - T + 1]  # per start s0: the motion in [s0, s0 + T)
        if protocol_ok is not None and protocol_spans_s:
            allowed = window_starts_holding(np.asarray(protocol_ok(cl, cr), bool), T, fps, protocol_spans_s)
            if allowed.any():
                score = np.where(allowed, score, -np.inf)
        s0 = int(np.argmax(score))
    sl = slice(s0, s0 + T)
    full = BodyState(
        skeleton=b.skel,
        joints=whole.joints[sl],
        rotations=whole.rotations[sl],
        local=whole.local[sl],
        root_R=whole.root_R[sl],
        root_t=whole.root_t[sl],
        heading=whole.heading[sl],
    )
    J = full.joints
    geo = body_geometry(full)
    cl, cr = cl[sl], cr[sl]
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
        body_rotations=full.rotations,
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
