"""``reach synth``: render the synthetic twin of the REACH capture.

For every take: a subject performs activities in a room (:mod:`reach.synth.activities`), the
room cameras and the two chest fisheye cameras record it on their own clocks with a strobe
before and after (:mod:`reach.synth.timing`), and the take is written in the capture layout
(:mod:`reach.io.capture`) under ``captures/<take_id>/``. The ground truth goes to
``truth/<take_id>/`` — read only by evaluation stages:

- ``hands/``   (shards) the motion grid: time, per hand MANO params + 21 joints, grasp, contact,
  activity, phase; body joints.
- ``frames/``  (shards) per recorded frame of every camera: content time, chest camera pose,
  per-hand visible / unoccluded pixel counts, projected hand width (px), distance (m).
- ``clocks.json`` per camera clock (start, drift, dropped frames), strobe flash times, and the
  frames each flash touches.

The motion is simulated on a grid four times finer than the cameras' frame rate; every
camera frame is rendered at its own true content time with positions interpolated linearly
on that grid (rotations of chest cameras by slerp), and the truth records what was rendered.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.geometry.cameras import PinholeCamera
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import (
    Calibration,
    ChestCameraCalib,
    ChestRig,
    MarkerBoard,
    RoomCameraCalib,
    StrobeInfo,
    SubjectInfo,
    TakeInfo,
    write_capture_metadata,
)
from reach.io.pool import process_map
from reach.io.shards import ShardWriter
from reach.io.video import VideoWriter
from reach.params import SplitParams, SynthParams
from reach.render import Hits, StaticLayer, render, render_dynamic_hits, render_static
from reach.render.post import to_uint8_bgr
from reach.render.scene import Label, Scene
from reach.synth import activities as act
from reach.synth.assemble import (
    MARKER_DICTIONARY,
    body_primitives,
    chest_camera,
    hand_face_parts,
    hand_mesh_primitives,
    hand_primitives,
    object_primitives,
    room_camera,
    room_scene,
)
from reach.synth.hand_prior import broad_hand_poses
from reach.synth.people import Subject, make_subjects
from reach.synth.rooms import Room, make_rooms, markers_in_view, select_cameras
from reach.synth.timing import Strobe, sample_clock
from reach.synth.truth import interp_weights

SIM_OVERSAMPLE = 4
SIDES = ("left", "right")


@dataclass(frozen=True)
class TakePlan:
    """What one take is: who, where, doing what, and its seed."""

    take_id: str
    room_index: int
    subject_index: int
    activities: tuple[str, ...]
    seed: int


def plan_takes(cfg: SynthParams, seed: int) -> list[TakePlan]:
    """Deterministic take list: subjects alternate between the rooms, and the takes of each
    room rotate through :data:`~reach.synth.activities.ACTIVITIES`.

    The rotation (not a random draw) is what gives every split a spread of activities: with
    one activity per take, a random draw can give the few test subjects nothing but walking,
    whose hands stay relaxed, and a test on which the training set's mean pose is all but
    unbeatable. Room ``r`` starts its rotation ``r * len(ACTIVITIES) // len(rooms)`` activities
    further on, so that the two rooms do not pair up the same activities with the same subjects
    (a room does not see only half of them). A take of ``activities_per_take`` activities takes
    that many consecutive ones from its starting point (all of them, each once, at most).
    """
    rng = np.random.default_rng([seed, 1])
    names = act.ACTIVITIES
    n_rooms = len(cfg.rooms)
    m = min(cfg.activities_per_take, len(names))
    in_room = [0] * n_rooms  # takes planned so far per room
    plans = []
    for s in range(cfg.n_subjects):
        for k in range(cfg.takes_per_subject):
            room_index = (s + k) % n_rooms
            start = in_room[room_index] + room_index * len(names) // n_rooms
            in_room[room_index] += 1
            chosen = tuple(names[(start + q) % len(names)] for q in range(m))
            plans.append(TakePlan(f"take_s{s:02d}_{k:02d}", room_index, s, chosen, int(rng.integers(2**31))))
    return plans


class _PoseTrack:
    """Rigid poses (T, 4, 4) on the motion grid, interpolated by quaternion nlerp + lerp (the
    grid is fine enough that nlerp and slerp differ by far less than a millidegree)."""

    def __init__(self, poses: np.ndarray):
        q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()  # (T, 4) xyzw
        flip = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
        q[1:] *= flip[:, None]  # one hemisphere along the track
        self.q, self.p = q, poses[:, :3, 3]

    def at(self, i: int, j: int, w: float) -> np.ndarray:
        q = (1 - w) * self.q[i] + w * self.q[j]
        out = np.eye(4)
        out[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
        out[:3, 3] = (1 - w) * self.p[i] + w * self.p[j]
        return out


class _Sensor:
    """Per-camera sensor: strobe row gains, then read + signal-dependent noise drawn from a bank
    of pre-sampled fields (drawing fresh normals per frame costs more than rendering one).

    A room camera's frame differs from its static layer only where the dynamic scene wrote a
    pixel: where no flash lights a row, the rest of the image is the layer's with the frame's
    noise field, so it is encoded once per field (:meth:`over_static`), with the same values.
    """

    def __init__(self, rng: np.random.Generator, height: int, width: int, sigma: float, bank: int = 8):
        self.rng, self.sigma = rng, sigma
        self.bank = rng.standard_normal((bank, height, width, 3), dtype=np.float32) if sigma > 0 else None
        self._static: dict[tuple[int, bool], np.ndarray] = {}

    def _encode(self, color: np.ndarray, gain: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """``color (H, W, 3)`` times ``gain`` (broadcast to it), plus noise, to uint8 BGR."""
        img = color * gain.astype(np.float32)
        if noise is not None:
            img = img + self.sigma * (0.5 + np.sqrt(np.clip(img, 0, None))) * noise
        return to_uint8_bgr(img)

    def _field(self) -> tuple[tuple[int, bool], np.ndarray | None]:
        """This frame's noise field (one draw per frame) and its key."""
        if self.bank is None:
            return (0, False), None
        index, flip = int(self.rng.integers(len(self.bank))), bool(self.rng.random() < 0.5)
        return (index, flip), (self.bank[index][::-1] if flip else self.bank[index])

    def __call__(self, color: np.ndarray, row_gain: np.ndarray) -> np.ndarray:
        """``color (H, W, 3)`` linear -> uint8 BGR, rows scaled by ``row_gain (H,)``."""
        _, noise = self._field()
        return self._encode(color, row_gain[:, None, None], noise)

    def over_static(self, static: np.ndarray, row_gain: np.ndarray, hits: Hits) -> np.ndarray:
        """The frame that is ``static (H, W, 3)`` linear except at ``hits`` (a dynamic scene's
        pixels, :func:`~reach.render.raycast.render_dynamic_hits`) -> uint8 BGR, as
        :meth:`__call__` of the composited frame gives it."""
        key, noise = self._field()
        gain = row_gain[:, None, None]
        if np.any(row_gain != 1.0):
            color = static.copy()
            color.reshape(-1, 3)[hits.pixels] = hits.color
            return self._encode(color, gain, noise)
        if key not in self._static:
            self._static[key] = self._encode(static, gain, noise)
        out = self._static[key].copy()
        if len(hits.pixels):  # every gain is 1 here: the changed pixels as one (1, M, 3) image
            ys, xs = np.divmod(hits.pixels, static.shape[1])
            sub = None if noise is None else noise[ys, xs][None]
            out[ys, xs] = self._encode(hits.color[None], np.ones(1), sub)[0]
        return out


@dataclass(frozen=True)
class _RoomView:
    """A room camera's rays (world frame: ``origin (3,)``, ``dirs (H, W, 3)``) and its render
    of the static room."""

    origin: np.ndarray
    dirs: np.ndarray
    layer: StaticLayer

    @property
    def nbytes(self) -> int:
        arrays = [self.dirs, self.layer.albedo, self.layer.point]
        arrays += [getattr(self.layer.result, k) for k in ("color", "t", "label", "instance", "normal")]
        return sum(a.nbytes for a in arrays) + 3 * self.layer.result.t.nbytes  # + the ray tiles


class _RoomViews:
    """The room cameras' static renders, kept for the next takes in the same room (a room and
    its camera installation are the same in every take: the render is too). Least recently
    used first out once they hold more than ``budget_bytes`` (the newest always stays)."""

    def __init__(self, budget_bytes: int = 2 << 30):
        self.budget = budget_bytes
        self._views: dict[tuple, _RoomView] = {}

    def get(self, room: Room, cam: PinholeCamera) -> _RoomView:
        """``cam``'s view of ``room``'s static scene (:func:`room_scene`), rendered on first use."""
        key = (room.name, room.seed, room.layout, cam.width, cam.height, cam.K.tobytes(), cam.dist.tobytes())
        key += (cam.R.tobytes(), cam.t.tobytes())
        view = self._views.pop(key, None)
        if view is None:
            origin, dirs = cam.pixel_grid_rays_world()
            view = _RoomView(origin, dirs, render_static(room_scene(room), origin, dirs))
        self._views[key] = view
        while len(self._views) > 1 and sum(v.nbytes for v in self._views.values()) > self.budget:
            del self._views[next(iter(self._views))]
        return view


#: This process's room views (each synth worker keeps its own).
_ROOM_VIEWS = _RoomViews()


# --------------------------------------------------------------------------------------------
# One take
# --------------------------------------------------------------------------------------------


@dataclass
class _State:
    """Everything dynamic at one instant, ready for the renderer."""

    scene: Scene  # person + hands + props
    hand_joints: dict  # side -> (21, 3)
    hand_scene: dict  # side -> Scene of that hand alone
    chest: dict  # side -> (4, 4) cam_from_world


class _HandMesh(NamedTuple):
    """One hand's mesh over a take: ``vertices (T, V, 3)`` float32 world metres on the fine
    grid, ``faces (F, 3)``, ``parts (F,)`` (:func:`reach.synth.assemble.hand_face_parts`)."""

    vertices: np.ndarray
    faces: np.ndarray
    parts: np.ndarray


class _Take:
    """A simulated take: its motion on the fine grid, posed hands, the static room."""

    def __init__(self, plan: TakePlan, cfg: SynthParams, room: Room, subject: Subject):
        self.plan, self.cfg, self.room, self.subject = plan, cfg, room, subject
        self.rng = np.random.default_rng([plan.seed, 3])
        self.duration = cfg.duration_s + 2 * cfg.strobe_lead_s
        sim_fps = cfg.fps * SIM_OVERSAMPLE
        n = int(np.ceil((self.duration + cfg.max_start_offset_s + 1.0) * sim_fps))
        self.strobe = Strobe.bracketing(self.duration, cfg.strobe_lead_s)
        motion_from_true = cfg.max_start_offset_s + 0.5  # motion time of true time 0 (self.grid)
        self.motion = act.simulate_take(
            room,
            subject,
            plan.activities,
            fps=sim_fps,
            n_frames=n,
            rng=np.random.default_rng([plan.seed, 2]),
            window=cfg.window,
            protocol_spans_s=tuple((a + motion_from_true, b + motion_from_true) for a, b in self.strobe.bursts()),
            protocol_ok=None if cfg.markers_at_strobe == 0 else self._sees_ceiling,
        )
        if cfg.hand_poses == "broad":
            for i, side in enumerate(SIDES):
                h = self.motion.hands[side]
                rng = np.random.default_rng([plan.seed, 9, i])
                h.hand_pose, h.grasp_label = broad_hand_poses(
                    rng, len(h.hand_pose), sim_fps, side, subject.hand_length_m
                )
        self.grid = np.asarray(self.motion.time, float) - motion_from_true
        self.betas = self.hand_betas(subject)
        posed = {side: self._pose_hand(side) for side in SIDES}
        self.hand_joints = {side: joints for side, (joints, _) in posed.items()}
        self.hand_meshes = {side: mesh for side, (_, mesh) in posed.items()}  # None for capsule hands
        self.static = room_scene(room)
        self.object_tracks = [_PoseTrack(o.pose) for o in self.motion.objects]
        self.chest_tracks = {
            "left": _PoseTrack(self.motion.cam_from_world_left),
            "right": _PoseTrack(self.motion.cam_from_world_right),
        }

    def _sees_ceiling(self, cam_from_world_left: np.ndarray, cam_from_world_right: np.ndarray) -> np.ndarray:
        """``(T,)``: a chest camera sees at least ``markers_at_strobe`` ceiling markers (the
        capture protocol, :class:`reach.params.SynthParams`)."""
        half = self.cfg.chest_fov_deg / 2
        seen = [markers_in_view(self.room, T, half).sum(axis=1) for T in (cam_from_world_left, cam_from_world_right)]
        return np.maximum(*seen) >= self.cfg.markers_at_strobe

    @staticmethod
    def hand_betas(subject: Subject) -> np.ndarray:
        """The subject's shape coefficients without the overall-size mode β0: the hand's size is
        the measured ``hand_length_m`` / ``hand_width_m`` (as the paper scales its hands)."""
        betas = np.asarray(subject.betas, float).copy()
        betas[0] = 0.0
        return betas

    def _pose_hand(self, side: str) -> tuple[np.ndarray, _HandMesh | None]:
        """The hand on the fine grid: joints ``(T, 21, 3)`` world metres and, for
        ``synth.hands: mesh``, its posed mesh (else None)."""
        h = self.motion.hands[side]
        model = build_reach_hand(side, self.subject.hand_length_m, self.subject.hand_width_m)
        layer = HandLayer(model, flat_hand_mean=True, dtype=torch.float64)
        T = len(self.grid)
        with torch.no_grad():
            res = layer(
                torch.as_tensor(h.global_orient),
                torch.as_tensor(h.hand_pose),
                torch.as_tensor(np.broadcast_to(self.betas, (T, 10)).copy()),
                torch.as_tensor(h.wrist),
            )
        if self.cfg.hands != "mesh":
            return res.joints.numpy(), None
        return res.joints.numpy(), _HandMesh(
            res.vertices.numpy().astype(np.float32), model.faces, hand_face_parts(model)
        )

    def state(self, t: float) -> _State:
        (i,), (j,), (w,) = (np.atleast_1d(x) for x in interp_weights(self.grid, t))
        m, g = self.motion, self.motion.geometry
        lerp = lambda arr: (1 - w) * arr[i] + w * arr[j]  # noqa: E731
        prims = body_primitives(
            lerp(g.capsules_a),
            lerp(g.capsules_b),
            g.radii,
            g.capsule_names,
            lerp(g.ellipsoid_centres),
            g.ellipsoid_axes[i if w < 0.5 else j],
            g.ellipsoid_radii,
            g.ellipsoid_names,
            self.subject,
        )
        hand_scene, hand_joints = {}, {}
        for side in SIDES:
            joints = lerp(self.hand_joints[side])
            skin = tuple(self.subject.skin_rgb)
            mesh = self.hand_meshes[side]
            if mesh is None:
                hand = hand_primitives(joints, side, self.subject.hand_width_m, skin)
            else:
                hand = hand_mesh_primitives(lerp(mesh.vertices), mesh.faces, mesh.parts, side, skin)
            prims.append(hand)
            hand_joints[side] = joints
            hand_scene[side] = Scene([hand], lights=self.static.lights, ambient=self.static.ambient)
        objs = m.objects
        if objs:
            poses = np.stack([track.at(i, j, w) for track in self.object_tracks])
            prims += object_primitives(
                [o.shape for o in objs], np.stack([lerp(o.sizes) for o in objs]), poses, [o.material for o in objs]
            )
        chest = {side: track.at(i, j, w) for side, track in self.chest_tracks.items()}
        scene = Scene(prims, lights=self.static.lights, ambient=self.static.ambient, id_offset=100_000)
        return _State(scene, hand_joints, hand_scene, chest)


def _roi(cam, points: np.ndarray, pad_m: float):
    """Pixel box (x0, y0, x1, y1) holding ``points (P, 3)`` grown by ``pad_m`` (m) at their
    nearest depth, clipped to the image; None where a point is behind the camera."""
    uv, valid = cam.project(points, return_valid=True)
    if not valid.all():
        return None
    depth = cam.world_to_cam(points)[:, 2]
    pad = pad_m * cam.K[0, 0] / max(depth.min(), 0.3)
    x0, y0 = np.floor(uv.min(0) - pad).astype(int)
    x1, y1 = np.ceil(uv.max(0) + pad).astype(int)
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, cam.width), min(y1, cam.height)
    if x1 <= x0 or y1 <= y0:
        return (0, 0, 1, 1)
    return (int(x0), int(y0), int(x1), int(y1))


def _hand_visibility(cam, labels: np.ndarray, state: _State, dirs, origin) -> dict:
    """Per hand: visible pixels in the frame's ``labels (H, W)`` (:data:`DYNAMIC_LABELS` classes),
    pixels the hand covers when nothing occludes it, its size in the image (largest extent of
    the projected joints, px) and its distance (m)."""
    out = {}
    for side, label in (("left", Label.LEFT_HAND), ("right", Label.RIGHT_HAND)):
        j = state.hand_joints[side]
        roi = _roi(cam, j, pad_m=0.03)
        dist = float(np.linalg.norm(j.mean(0) - cam.center))
        if roi is None:
            out[side] = (0, 0, np.nan, dist)
            continue
        x0, y0, x1, y1 = roi
        sub = np.ascontiguousarray(dirs[y0:y1, x0:x1])
        alone = render(state.hand_scene[side], origin, sub)
        full = int((alone.label == label).sum())
        visible = int((labels[y0:y1, x0:x1] == DYNAMIC_LABELS[label]).sum())
        uv = cam.project(j)
        span = float(np.max(np.ptp(uv, axis=0))) if np.isfinite(uv).all() else np.nan
        out[side] = (visible, full, span, dist)
    return out


#: Rendered label -> the dynamic classes stored in ``truth/<take>/labels/``: 0 background (room,
#: furniture, markers), 1 body (the chest rig counts as body), 2 left hand, 3 right hand, 4 held object.
DYNAMIC_LABELS = np.zeros(max(Label) + 1, np.uint8)
DYNAMIC_LABELS[[Label.BODY, Label.LEFT_HAND, Label.RIGHT_HAND, Label.HELD_OBJECT, Label.RIG]] = [1, 2, 3, 4, 1]


def _label_writer(path: Path, height: int, width: int) -> ShardWriter:
    return ShardWriter(
        path,
        schema={"camera": ("str", ()), "frame": ("int64", ()), "label": ("uint8", (height, width))},
        max_rows_per_shard=256,
        metadata={"classes": ["background", "body", "left_hand", "right_hand", "held_object"]},
    )


def write_take(plan: TakePlan, cfg: SynthParams, room: Room, subject: Subject, captures: Path, truth: Path) -> dict:
    """Render and write one take.

    Besides the capture, the truth gets every written frame's label map (``labels/room`` and
    ``labels/chest``: :data:`DYNAMIC_LABELS` classes at full resolution): the supervision of the
    perception stand-ins' segmentation and detection heads, and the reference of their metrics.

    Returns ``{"take_id", "room", "subject", "timings": {camera: (frames, seconds)}}``.
    """
    take = _Take(plan, cfg, room, subject)
    rng = take.rng
    mounts = select_cameras(room, cfg.n_room_cameras)
    # a room's cameras are a fixed installation: each mount's intrinsics are drawn once per room
    # (seeded by the room and the mount), identical in every take recorded there
    mount_index = {c.name: k for k, c in enumerate(room.cameras)}
    room_cams = {
        m.name: room_camera(
            m, cfg.room_width, cfg.room_height, np.random.default_rng([room.seed, 7, room.layout, mount_index[m.name]])
        )
        for m in mounts
    }
    chest_cams = {side: chest_camera(cfg.chest_size, cfg.chest_fov_deg) for side in SIDES}
    clocks = {
        name: sample_clock(
            rng,
            fps=cfg.fps,
            duration_s=take.duration,
            max_start_offset_s=cfg.max_start_offset_s,
            max_drift_ppm=cfg.max_drift_ppm,
            drop_rate=cfg.drop_rate,
        )
        for name in [*room_cams, *(f"chest_{s}" for s in SIDES)]
    }
    frame_rows, timings = [], {}
    with atomic_dir(captures / plan.take_id) as cap_dir, atomic_dir(truth / plan.take_id) as truth_dir:
        (cap_dir / "room").mkdir()
        (cap_dir / "chest").mkdir()
        (truth_dir / "labels").mkdir()
        room_labels = _label_writer(truth_dir / "labels" / "room", cfg.room_height, cfg.room_width)
        chest_labels = _label_writer(truth_dir / "labels" / "chest", cfg.chest_size, cfg.chest_size)
        for name, cam in room_cams.items():
            t_cam = time.perf_counter()
            clock = clocks[name]
            view = _ROOM_VIEWS.get(room, cam)
            origin, dirs, layer = view.origin, view.dirs, view.layer
            gains = take.strobe.row_gains(clock, clock.frame_times(), cam.height)
            sensor = _Sensor(rng, cam.height, cam.width, cfg.noise_sigma)
            static_label = DYNAMIC_LABELS[layer.result.label]
            dropped = set(clock.dropped)
            with VideoWriter(cap_dir / "room" / f"{name}.mp4", cfg.fps, (cam.width, cam.height)) as video:
                for k, t in enumerate(clock.content_times()):
                    if k not in dropped:  # a dropped slot repeats the last image, as CFR encoders do
                        st = take.state(float(t))
                        # the whole view: held and placed props reach well beyond the person
                        hits = render_dynamic_hits(layer, st.scene)
                        image = sensor.over_static(layer.result.color, gains[k], hits)
                        label = static_label.copy()
                        label.reshape(-1)[hits.pixels] = DYNAMIC_LABELS[hits.label]
                        vis = _hand_visibility(cam, label, st, dirs, origin)
                    video.write(image)
                    room_labels.write({"camera": [name], "frame": [k], "label": label[None]})
                    frame_rows.append(_frame_row(name, k, t, vis, None))
            timings[name] = (clock.n_frames, time.perf_counter() - t_cam)
        for side, cam0 in chest_cams.items():
            t_cam = time.perf_counter()
            clock = clocks[f"chest_{side}"]
            dirs_cam = cam0.pixel_rays_cam(cam0.pixel_grid(1))
            gains = take.strobe.row_gains(clock, clock.frame_times(), cam0.height)
            sensor = _Sensor(rng, cam0.height, cam0.width, cfg.noise_sigma)
            dropped = set(clock.dropped)
            with VideoWriter(cap_dir / "chest" / f"{side}.mp4", cfg.fps, (cam0.width, cam0.height)) as video:
                for k, t in enumerate(clock.content_times()):
                    if k not in dropped:
                        st = take.state(float(t))
                        pose = st.chest[side]
                        R, tr = pose[:3, :3], pose[:3, 3]
                        dirs = dirs_cam @ R  # (R^T d) for every ray
                        res = render(
                            Scene(
                                [*take.static.primitives, *st.scene.primitives],
                                lights=take.static.lights,
                                ambient=take.static.ambient,
                            ),
                            -R.T @ tr,
                            dirs,
                        )
                        image = sensor(res.color, gains[k])
                        label = DYNAMIC_LABELS[res.label]
                        vis = {
                            s: (
                                int((label == c).sum()),
                                0,
                                np.nan,
                                float(np.linalg.norm(st.hand_joints[s].mean(0) + R.T @ tr)),
                            )
                            for s, c in (("left", 2), ("right", 3))
                        }
                    video.write(image)
                    chest_labels.write({"camera": [f"chest_{side}"], "frame": [k], "label": label[None]})
                    frame_rows.append(_frame_row(f"chest_{side}", k, t, vis, pose))
            timings[f"chest_{side}"] = (clock.n_frames, time.perf_counter() - t_cam)
        calib = Calibration(
            room_cameras={
                n: RoomCameraCalib(n, c.width, c.height, c.K, c.dist, c.R, c.t) for n, c in room_cams.items()
            },
            chest_cameras={
                s: ChestCameraCalib(s, c.width, c.height, c.K, c.D, cfg.chest_fov_deg) for s, c in chest_cams.items()
            },
            chest_rig=ChestRig(take.motion.right_from_left[:3, :3], take.motion.right_from_left[:3, 3]),
            markers=MarkerBoard(
                MARKER_DICTIONARY, float(room.markers[0].size), {int(m.marker_id): m.corners for m in room.markers}
            ),
        )
        info = TakeInfo(
            plan.take_id,
            room.name,
            subject.subject_id,
            cfg.fps,
            StrobeInfo(2, 2, take.strobe.duration_s, 0.25),
            activities=plan.activities,
        )
        write_capture_metadata(cap_dir, calib, info, SubjectInfo(**subject.to_subject_json()))
        room_labels.close()
        chest_labels.close()
        _write_truth(
            truth_dir, take, clocks, frame_rows, {**room_cams, **{f"chest_{s}": c for s, c in chest_cams.items()}}
        )
    return {"take_id": plan.take_id, "room": room.name, "subject": subject.subject_id, "timings": timings}


def _frame_row(camera: str, k: int, t: float, vis: dict | None, pose: np.ndarray | None) -> dict:
    row = {
        "camera": camera,
        "frame": int(k),
        "time": float(t),
        "cam_from_world": (pose if pose is not None else np.full((4, 4), np.nan)).astype(np.float64),
    }
    for side in SIDES:
        v = vis[side] if vis else (0, 0, np.nan, np.nan)
        row[f"{side}_visible_px"], row[f"{side}_full_px"] = int(v[0]), int(v[1])
        row[f"{side}_span_px"], row[f"{side}_distance_m"] = float(v[2]), float(v[3])
    return row


def _write_truth(out: Path, take: _Take, clocks: dict, frame_rows: list, cameras: dict) -> None:
    m = take.motion
    cols = {
        "time": take.grid,
        "activity": np.asarray(m.activity, dtype=str),
        "phase": np.asarray(m.phase, dtype=str),
        "body_joints": m.body_joints,
    }
    for side in SIDES:
        h = m.hands[side]
        cols[f"{side}_global_orient"] = h.global_orient
        cols[f"{side}_hand_pose"] = h.hand_pose
        cols[f"{side}_betas"] = np.broadcast_to(take.betas, (len(take.grid), 10)).copy()
        cols[f"{side}_transl"] = h.wrist
        cols[f"{side}_joints"] = take.hand_joints[side]
        cols[f"{side}_grasp"] = np.asarray(h.grasp_label, dtype=str)
        cols[f"{side}_contact"] = np.asarray(h.contact, dtype=bool)
    with ShardWriter(out / "hands", metadata={"flat_hand_mean": True, "joint_order": "canonical21"}) as w:
        w.write(cols)
    rows = {k: [r[k] for r in frame_rows] for k in frame_rows[0]}
    rows["cam_from_world"] = np.stack(rows["cam_from_world"])
    with ShardWriter(out / "frames") as w:
        w.write({k: np.asarray(v) for k, v in rows.items()})
    height = {name: cam.height for name, cam in cameras.items()}
    write_json_atomic(
        out / "clocks.json",
        {
            "strobe": {"times_s": list(take.strobe.times_s), "duration_s": take.strobe.duration_s},
            "cameras": {
                name: {
                    **dataclasses.asdict(c),
                    "dropped": list(c.dropped),
                    "flash_frames": take.strobe.frames_touched(c, height[name]).tolist(),
                }
                for name, c in clocks.items()
            },
        },
    )


# --------------------------------------------------------------------------------------------
# The whole twin
# --------------------------------------------------------------------------------------------


def _render_one(args) -> dict:
    plan, cfg, seed, captures, truth = args
    torch.set_num_threads(1)
    rooms = _rooms(cfg, seed)
    subjects = make_subjects(cfg.n_subjects, seed)
    return write_take(plan, cfg, rooms[plan.room_index], subjects[plan.subject_index], captures, truth)


def _rooms(cfg: SynthParams, seed: int) -> list[Room]:
    by_name = {r.name: r for r in make_rooms(seed)}
    unknown = [n for n in cfg.rooms if n not in by_name]
    if unknown:
        raise ValueError(f"synth.rooms: unknown room {unknown[0]!r} (known: {', '.join(by_name)})")
    return [by_name[n] for n in cfg.rooms]


def synthesize(
    cfg: SynthParams,
    seed: int,
    captures: Path,
    truth: Path,
    workers: int = 1,
    takes: Sequence[str] | None = None,
) -> list[dict]:
    """Render every take of the twin, or those of ``takes`` (take ids) only, into ``captures``
    and ``truth`` (both fully rewritten). A take is the same whichever others are rendered.

    Takes are independent and rendered by ``workers`` processes (one torch thread each).
    Returns one summary per take (see :func:`write_take`).

    Raises:
        ValueError: a room name of ``cfg`` or a take id of ``takes`` is unknown.
    """
    _rooms(cfg, seed)  # fail early on a bad room name
    plans = plan_takes(cfg, seed)
    if takes is not None:
        known = {p.take_id for p in plans}
        if unknown := [t for t in takes if t not in known]:
            raise ValueError(f"takes: unknown take {unknown[0]!r} (the twin has {', '.join(sorted(known))})")
        plans = [p for p in plans if p.take_id in set(takes)]
    with atomic_dir(captures) as cap_tmp, atomic_dir(truth) as truth_tmp:
        # by room: a worker then meets one room's takes in turn and renders its cameras' static
        # layers once (_ROOM_VIEWS); the takes themselves do not depend on the order
        ordered = sorted(plans, key=lambda p: (p.room_index, p.take_id))
        jobs = [(plan, cfg, seed, cap_tmp, truth_tmp) for plan in ordered]
        done = {s["take_id"]: s for s in process_map(_render_one, jobs, workers, "synth", "take")}
    return [done[p.take_id] for p in plans]


def run_synth(
    cfg: SynthParams,
    split: SplitParams,
    seed: int,
    *,
    captures: Path,
    truth: Path,
    stats: Path,
    figure: Path,
    hands_figure: Path | None = None,
    workers: int = 1,
) -> None:
    """The ``synth`` stage: render the twin, then measure it (``split``: which subjects the
    mean-pose statistic trains and tests on) and draw its contact sheet (``figure``) and, if
    asked, its room-view hands by distance (``hands_figure``)."""
    from reach.split import assign_splits
    from reach.synth.stats import contact_sheet, hand_crops, motion_stats, twin_stats

    subjects = [s.subject_id for s in make_subjects(cfg.n_subjects, seed)]
    splits = assign_splits(subjects, split.n_val, split.n_test, method=split.method, seed=seed)  # fails before the work
    t0 = time.perf_counter()
    synthesize(cfg, seed, captures, truth, workers=workers)
    elapsed = time.perf_counter() - t0
    from reach.io.capture import find_captures

    takes = find_captures(captures)
    summary = twin_stats(takes, truth, splits) | motion_stats(takes, truth, splits)
    summary["synth_seconds"] = round(elapsed, 1)
    write_json_atomic(stats, summary)
    contact_sheet(takes[0], truth, figure)
    if hands_figure is not None:
        hand_crops(takes, truth, hands_figure)
    logging.getLogger(__name__).info(
        "%d takes, %d room + %d chest frames in %.0f s",
        summary["takes"],
        summary["room_frames"],
        summary["chest_frames"],
        elapsed,
    )
