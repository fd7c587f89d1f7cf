"""The twin's capture protocol: a take's window lets a chest camera see the ceiling markers
through one strobe burst. Geometry against hand-placed cameras and a rendered frame; window
choice against a naive loop and on the default twin's fridge take, which is blind without it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from reach.annotate.markers import detect_markers, make_detector
from reach.params import load_params
from reach.render.post import to_uint8_bgr
from reach.render.raycast import render
from reach.render.scene import Scene
from reach.synth.activities.simulate import window_starts_holding
from reach.synth.assemble import chest_camera
from reach.synth.people import make_subjects
from reach.synth.rooms import make_room, markers_in_view
from reach.synth.timing import Strobe
from reach.synth.twin import SIDES, _rooms, _Take, plan_takes


def _looking(centre, forward, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """cam_from_world (4, 4) of an OpenCV camera at ``centre`` looking along ``forward``."""
    z = np.asarray(forward, float) / np.linalg.norm(forward)
    helper = np.asarray(up, float) if abs(np.dot(up, z)) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, helper)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z])
    T[:3, 3] = -T[:3, :3] @ np.asarray(centre, float)
    return T


def test_window_starts_holding_matches_a_naive_loop():
    rng = np.random.default_rng(0)
    for _ in range(20):
        ok = rng.random(120) < 0.8
        length, fps = int(rng.integers(10, 60)), 30.0
        spans = ((0.1, 0.3), (float(rng.uniform(0.4, 1.5)), float(rng.uniform(1.5, 2.5))))
        got = window_starts_holding(ok, length, fps, spans)
        want = []
        for s0 in range(len(ok) - length + 1):
            holds = False
            for a, b in spans:
                lo = min(max(int(np.floor(a * fps)), 0), length - 1)
                hi = min(max(int(np.ceil(b * fps)), lo), length - 1)
                holds |= all(ok[s0 + f] for f in range(lo, hi + 1))
            want.append(holds)
        assert got.tolist() == want


def test_strobe_bursts_group_flashes_by_their_gaps():
    s = Strobe(times_s=(0.4, 0.65, 3.2, 3.45), duration_s=0.004)
    assert s.bursts() == ((0.4, 0.654), (3.2, 3.454))
    assert Strobe(times_s=(1.0,)).bursts() == ((1.0, 1.004),) and Strobe(times_s=()).bursts() == ()


def test_markers_in_view_by_geometry():
    room = make_room(0, 0)
    c = np.array([room.size[0] / 2, room.size[1] / 2, 1.3])
    up = markers_in_view(room, _looking(c, [0.0, 0.0, 1.0])[None], 87.5)[0]
    down = markers_in_view(room, _looking(c, [0.0, 0.0, -1.0])[None], 87.5)[0]
    assert up.sum() >= 6 and not down.any()
    # a narrower lens sees fewer; every marker it sees, the wide one sees too
    narrow = markers_in_view(room, _looking(c, [0.0, 0.0, 1.0])[None], 40.0)[0]
    assert narrow.sum() < up.sum() and not (narrow & ~up).any()
    # from inside a piece of furniture nothing is seen
    box = max(room.boxes, key=lambda b: float(np.prod(b.size)))
    assert not markers_in_view(room, _looking(box.centre, [0.0, 0.0, 1.0])[None], 87.5).any()


def test_markers_seen_by_geometry_are_read_in_the_rendered_chest_frame():
    """At the twin's 384-px chest size, the detector reads most markers the geometry calls
    readable and none outside the lens or behind furniture (the person can hide more; the
    geometry ignores her): both chest cameras of the first three default takes at each burst."""
    cfg = load_params(Path("params.yaml")).synth
    rooms, subjects = _rooms(cfg, 0), make_subjects(cfg.n_subjects, 0)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    detector, refiner = make_detector(dictionary), make_detector(dictionary, refine=True)
    predicted = read = 0
    for plan in plan_takes(cfg, 0)[:3]:
        take = _Take(plan, cfg, rooms[plan.room_index], subjects[plan.subject_index])
        corners = {m.marker_id: m.corners for m in take.room.markers}
        for a, _ in take.strobe.bursts():
            st = take.state(a)
            for side in SIDES:
                pose = st.chest[side]
                cam = chest_camera(cfg.chest_size, cfg.chest_fov_deg, pose[:3, :3], pose[:3, 3])
                o, d = cam.pixel_grid_rays_world()
                scene = Scene(
                    [*take.static.primitives, *st.scene.primitives],
                    lights=take.static.lights,
                    ambient=take.static.ambient,
                )
                gray = cv2.cvtColor(to_uint8_bgr(render(scene, o, d).color), cv2.COLOR_BGR2GRAY)
                ids = set(detect_markers(gray, cam, detector, refiner, set(corners)).ids.tolist())
                half = cfg.chest_fov_deg / 2
                anywhere = markers_in_view(take.room, pose[None], half, margin_deg=0.0, min_size_rad=0.0)[0]
                assert ids <= {m.marker_id for m, s in zip(take.room.markers, anywhere) if s}, (plan.take_id, side)
                readable = markers_in_view(take.room, pose[None], half)[0]
                wanted = {m.marker_id for m, s in zip(take.room.markers, readable) if s}
                predicted += len(wanted)
                read += len(wanted & ids)
    assert predicted >= 15 and read >= 0.6 * predicted, (read, predicted)


def test_the_fridge_take_faces_the_room_for_a_strobe_burst():
    """take_s03_00 of the default twin with one activity a take (fridge_cup): without the
    protocol its most moving window stands at the open fridge throughout, where no chest camera
    sees a marker; with it, a chest camera sees three or more through a whole burst."""
    cfg = dataclasses.replace(load_params(Path("params.yaml")).synth, activities_per_take=1)
    plan = next(p for p in plan_takes(cfg, 0) if p.take_id == "take_s03_00")
    assert plan.activities == ("fridge_cup",)
    room, subject = _rooms(cfg, 0)[plan.room_index], make_subjects(cfg.n_subjects, 0)[plan.subject_index]

    def burst_counts(c) -> list[int]:
        take = _Take(plan, c, room, subject)
        m, fps = take.motion, take.motion.fps
        seen = np.maximum(
            *(
                markers_in_view(room, T, c.chest_fov_deg / 2).sum(1)
                for T in (m.cam_from_world_left, m.cam_from_world_right)
            )
        )
        shift = c.max_start_offset_s + 0.5  # motion time of the take's time 0
        return [
            int(seen[int(np.floor((a + shift) * fps)) : int(np.ceil((b + shift) * fps)) + 1].min())
            for a, b in take.strobe.bursts()
        ]

    assert max(burst_counts(cfg)) >= cfg.markers_at_strobe == 3
    assert max(burst_counts(dataclasses.replace(cfg, markers_at_strobe=0))) == 0
