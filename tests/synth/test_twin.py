"""The synthetic twin, end to end on a tiny take: what is rendered agrees with the ground truth.

These are the checks that make every later result mean something: hands are where the truth
says, the chest cameras can be localised from the ceiling markers they see, the strobe is in
the frames the truth lists, and a seed fixes the videos.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from reach.geometry import virtual
from reach.io.capture import load_capture
from reach.io.shards import read_arrays
from reach.io.video import iter_frames
from reach.params import parse_params
from reach.render.post import to_uint8_bgr
from reach.render.raycast import render
from reach.render.scene import Label, Scene
from reach.synth.assemble import chest_camera, room_camera
from reach.synth.people import make_subjects
from reach.synth.rooms import select_cameras
from reach.synth.twin import SIDES, _rooms, _Take, plan_takes, write_take

TINY = {
    "n_subjects": 2,
    "activities_per_take": 1,
    "duration_s": 1.0,
    "fps": 10.0,
    "room_width": 320,
    "room_height": 240,
    "chest_size": 256,
    "strobe_lead_s": 0.8,
}


def _cfg(**over):
    return parse_params({"synth": {**TINY, **over}}).synth


@pytest.fixture(scope="module")
def take():
    # the take's beginning (walking, hands free, ceiling in view): these tests check the renderer's
    # geometry, where a held object within 3 cm of a finger would count as an occluder
    cfg = _cfg(duration_s=6.0, window="start")
    plan = dataclasses.replace(plan_takes(cfg, 0)[0], activities=("walk",))
    return _Take(plan, cfg, _rooms(cfg, 0)[plan.room_index], make_subjects(cfg.n_subjects, 0)[plan.subject_index])


@pytest.fixture(scope="module")
def mesh_take(take):
    """The same take with ``synth.hands: mesh``."""
    cfg = dataclasses.replace(take.cfg, hands="mesh")
    return _Take(take.plan, cfg, take.room, take.subject)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    cfg = _cfg(drop_rate=0.1)
    out = tmp_path_factory.mktemp("twin")
    plan = plan_takes(cfg, 0)[0]
    room, subject = _rooms(cfg, 0)[plan.room_index], make_subjects(cfg.n_subjects, 0)[plan.subject_index]
    write_take(plan, cfg, room, subject, out / "captures", out / "truth")
    return cfg, plan, room, subject, out


@pytest.mark.parametrize("surface", ["take", "mesh_take"])
def test_projected_truth_joints_fall_inside_the_rendered_hand_labels(request, surface):
    """≥ 95 % of the unoccluded ground-truth joints project onto that hand's label (the label is
    sampled by the camera ray through the joint's exact projection: at 640x480 a finger is about a
    pixel wide, so a rounded pixel centre would test the rounding, not the geometry), whether the
    hands are capsules or the hand model's mesh."""
    take = request.getfixturevalue(surface)
    kinds = {p.kind for p in take.state(1.0).hand_scene["left"].primitives}
    assert kinds == ({"triangles"} if surface == "mesh_take" else {"capsules"})
    scene_static = take.static
    cams = [room_camera(m, 640, 480) for m in select_cameras(take.room, 4)]
    inside = total = 0
    for t in np.linspace(0.2, take.duration - 0.2, 6):
        st = take.state(float(t))
        scene = Scene([*scene_static.primitives, *st.scene.primitives], lights=scene_static.lights)
        for cam in cams:
            for side, label in (("left", Label.LEFT_HAND), ("right", Label.RIGHT_HAND)):
                joints = st.hand_joints[side]
                uv, valid = cam.project(joints, return_valid=True)
                px = uv[valid]
                ok = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height)
                j, px = joints[valid][ok], px[ok]
                if len(j) == 0:
                    continue
                _, dirs = cam.pixel_rays_world(px)
                res = render(scene, cam.center, dirs)
                dist = np.linalg.norm(j - cam.center, axis=1)
                unoccluded = res.t > dist - 0.03  # the hit is on this joint's own finger/palm capsule
                inside += int((res.label[unoccluded] == label).sum())
                total += int(unoccluded.sum())
    assert total > 100
    assert inside / total >= 0.95, f"{inside}/{total} visible joints inside their hand's label"


def test_truth_hand_joints_are_the_hand_layer_at_the_truth_params(written):
    import torch

    from reach.body.hand import HandLayer
    from reach.body.hand_mesh import build_reach_hand

    cfg, plan, room, subject, out = written
    h = read_arrays(out / "truth" / plan.take_id / "hands")
    for side in SIDES:
        layer = HandLayer(
            build_reach_hand(side, subject.hand_length_m, subject.hand_width_m),
            flat_hand_mean=True,
            dtype=torch.float64,
        )
        sel = slice(0, None, 7)
        res = layer(*(torch.tensor(h[f"{side}_{k}"][sel]) for k in ("global_orient", "hand_pose", "betas", "transl")))
        np.testing.assert_allclose(res.joints.numpy(), h[f"{side}_joints"][sel], atol=1e-9)


def _marker_rays(gray: np.ndarray, cam, detector) -> dict[int, np.ndarray]:
    """Detect markers on the raw fisheye frame, then re-read each in an undistorted virtual view
    aimed at it (straight edges again, so ArUco's quad fit is unbiased); id -> (4, 3) rays."""
    corners, ids, _ = detector.detectMarkers(gray)
    out = {}
    if ids is None:
        return out
    for c, i in zip(corners, ids.ravel()):
        rays = cam.pixel_rays_cam(c.reshape(4, 2).astype(float))
        if not np.isfinite(rays).all():  # a corner on the image circle's rim, beyond the lens' edge
            continue
        centre = rays.mean(axis=0)
        half = np.degrees(np.max(np.arccos(np.clip(rays @ centre / np.linalg.norm(centre), -1, 1))))
        view = virtual.aim(centre, fov_deg=min(4 * half, 120.0), size=160)
        c2, ids2, _ = detector.detectMarkers(virtual.crop(gray, cam, view))
        if ids2 is not None and i in ids2.ravel():
            out[int(i)] = view.rays_cam(c2[list(ids2.ravel()).index(i)].reshape(4, 2).astype(float))
    return out


def test_chest_pose_from_detected_ceiling_markers(take):
    """cv2.aruco finds ceiling markers with the right ids in rendered chest frames, their corners'
    rays lie where the true chest pose puts them (median < 0.2°), and PnP on them recovers the
    true pose within 1° and 2 cm wherever five or more markers are seen.

    Markers are found on the raw fisheye image and re-read in a virtual pinhole view aimed at
    each (near the lens' edge a marker's sides are curved, which biases the quad fit of a
    raw-image read by a pixel). Frames are rendered at 1024 px; the paper's GoPros record 2.7k."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    corners_world = {m.marker_id: m.corners for m in take.room.markers}
    solved = 0
    for t in np.linspace(0.1, 1.5, 4):  # standing, before the first activity bends the body
        st = take.state(float(t))
        for side in SIDES:
            pose = st.chest[side]
            cam = chest_camera(1024, 175.0, pose[:3, :3], pose[:3, 3])
            o, d = cam.pixel_grid_rays_world()
            res = render(
                Scene(
                    [*take.static.primitives, *st.scene.primitives],
                    lights=take.static.lights,
                    ambient=take.static.ambient,
                ),
                o,
                d,
            )
            gray = cv2.cvtColor(to_uint8_bgr(res.color), cv2.COLOR_BGR2GRAY)
            rays = _marker_rays(gray, cam, det)
            assert set(rays) <= set(corners_world), f"unknown ids {set(rays) - set(corners_world)}"
            if len(rays) < 3:
                continue
            obj = np.concatenate([corners_world[i] for i in rays])
            r = np.concatenate(list(rays.values()))
            ok, rvec, tvec = cv2.solvePnP(obj, r[:, :2] / r[:, 2:3], np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP)
            assert ok
            R_est = cv2.Rodrigues(rvec)[0]
            ang = np.degrees(np.arccos(np.clip((np.trace(R_est.T @ pose[:3, :3]) - 1) / 2, -1, 1)))
            err = np.linalg.norm(-R_est.T @ tvec.ravel() + pose[:3, :3].T @ pose[:3, 3])
            # every corner's ray is where the true pose puts the marker's corner (the renderer's
            # geometry); the pose from a few clustered markers is ill-conditioned, so PnP's own
            # error is checked only where five or more markers spread over the ceiling
            true = obj @ pose[:3, :3].T + pose[:3, 3]
            cos = np.sum(
                true / np.linalg.norm(true, axis=1, keepdims=True) * r / np.linalg.norm(r, axis=1, keepdims=True), 1
            )
            corner_deg = np.degrees(np.arccos(np.clip(cos, -1, 1)))
            assert np.median(corner_deg) < 0.2 and corner_deg.max() < 1.0, f"t={t:.2f} {side}: corner rays {corner_deg}"
            if len(rays) >= 5:
                assert ang < 1.0, f"t={t:.2f} {side}: rotation error {ang:.2f} deg from {len(rays)} markers"
                assert err < 0.02, f"t={t:.2f} {side}: position error {err:.3f} m from {len(rays)} markers"
            solved += 1
    assert solved >= 4, f"only {solved} chest frames saw three or more markers"


def test_strobe_lights_exactly_the_frames_the_truth_lists(written):
    cfg, plan, room, subject, out = written
    cap = load_capture(out / "captures" / plan.take_id)
    clocks = json.loads((out / "truth" / plan.take_id / "clocks.json").read_text())["cameras"]
    videos = {**cap.room_videos, **{f"chest_{s}": p for s, p in cap.chest_videos.items()}}
    for name, path in videos.items():
        rows = np.array([np.median(f.mean(axis=2), axis=1) for _, f in iter_frames(path)])  # (K, H) row medians
        # brighter than the take's median frame in a band of rows (the room cameras are fixed; a
        # flash may light consecutive frames), or for the moving chest cameras, brighter than
        # both neighbouring frames
        if name.startswith("chest"):
            pad = np.concatenate([rows[:1], rows, rows[-1:]])
            jump = rows - np.maximum(pad[:-2], pad[2:])
        else:
            jump = rows - np.median(rows, axis=0)
        lit = np.flatnonzero((jump > 50).mean(axis=1) > 0.02)  # a flashed row gains ~100 levels; motion ~20
        flash = clocks[name]["flash_frames"]
        assert len(flash) >= 2, name  # 4 flashes; a dropped slot can swallow one
        # frames whose flashed rows are only a sliver may stay under the threshold; none may be extra
        assert set(lit.tolist()) <= set(flash), f"{name}: lit {lit.tolist()} vs truth {flash}"
        assert len(lit) >= len(flash) - 2, f"{name}: lit {lit.tolist()} vs truth {flash}"


def test_same_seed_same_videos(written, tmp_path):
    cfg, plan, room, subject, out = written
    write_take(plan, cfg, room, subject, tmp_path / "captures", tmp_path / "truth")
    for rel in ["room/cam00.mp4", "chest/left.mp4"]:
        a = [f for _, f in iter_frames(out / "captures" / plan.take_id / rel)]
        b = [f for _, f in iter_frames(tmp_path / "captures" / plan.take_id / rel)]
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b)), rel


def test_written_take_is_a_valid_capture_and_truth_is_complete(written):
    cfg, plan, room, subject, out = written
    cap = load_capture(out / "captures" / plan.take_id)
    assert cap.take.take_id == plan.take_id and len(cap.room_videos) == cfg.n_room_cameras
    frames = read_arrays(out / "truth" / plan.take_id / "frames")
    for cam, info in cap.room_video_info.items():
        assert (frames["camera"].astype(str) == cam).sum() == info.frame_count
    clocks = json.loads((out / "truth" / plan.take_id / "clocks.json").read_text())["cameras"]
    assert set(clocks) == {*cap.room_videos, "chest_left", "chest_right"}


def test_dropped_frames_repeat_the_previous_image(written):
    cfg, plan, room, subject, out = written
    clocks = json.loads((out / "truth" / plan.take_id / "clocks.json").read_text())["cameras"]
    cap = load_capture(out / "captures" / plan.take_id)
    checked = 0
    for name, path in cap.room_videos.items():
        frames = np.stack([f for _, f in iter_frames(path)]).astype(float)
        diffs = np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3))  # diffs[k - 1]: frame k vs k - 1
        dropped = clocks[name]["dropped"]
        others = np.delete(diffs, [d - 1 for d in dropped])
        for d in dropped:
            assert diffs[d - 1] < 0.2 * np.median(others), f"{name}: frame {d} is not a repeat"
            checked += 1
    assert checked >= 1


def test_label_maps_cover_every_written_frame_and_agree_with_the_video(written):
    """Every frame of every camera has its label map; a hand's label count is the truth's visible
    pixel count; and where the labels say "person", the video differs from the empty room."""
    cfg, plan, _, _, out = written
    frames = read_arrays(out / "truth" / plan.take_id / "frames")
    cap = load_capture(out / "captures" / plan.take_id)
    for group, shape in (("room", (cfg.room_height, cfg.room_width)), ("chest", (cfg.chest_size,) * 2)):
        lab = read_arrays(out / "truth" / plan.take_id / "labels" / group)
        assert lab["label"].shape[1:] == shape and lab["label"].dtype == np.uint8
        assert set(np.unique(lab["label"])) <= {0, 1, 2, 3, 4} and (lab["label"] == 1).any()
        key = {(c, int(f)): i for i, (c, f) in enumerate(zip(frames["camera"], frames["frame"]))}
        rows = np.array([key[(c, int(f))] for c, f in zip(lab["camera"], lab["frame"])])
        is_group = np.array([c.startswith("chest") for c in frames["camera"]]) == (group == "chest")
        assert sorted(rows) == sorted(np.flatnonzero(is_group))
        for side, cls in (("left", 2), ("right", 3)):
            np.testing.assert_array_equal((lab["label"] == cls).sum((1, 2)), frames[f"{side}_visible_px"][rows])
    lab = read_arrays(out / "truth" / plan.take_id / "labels" / "room")
    cam = cap.room_camera_ids[0]
    sel = np.flatnonzero(lab["camera"] == cam)
    video = np.stack([f for _, f in iter_frames(cap.room_videos[cam])]).astype(float)
    still = np.median(video, axis=0)
    diff = np.abs(video[lab["frame"][sel]] - still).max(-1)
    person = lab["label"][sel] > 0
    assert np.median(diff[person]) > 4 * np.median(diff[~person])


def test_takes_rotate_through_the_activities_in_each_room():
    from reach.synth.activities import ACTIVITIES

    cfg = parse_params({"synth": {"n_subjects": 12}}).synth
    plans = plan_takes(cfg, 0)
    for room in (0, 1):
        acts = [p.activities[0] for p in plans if p.room_index == room]
        assert len(acts) == 6 and sorted(acts) == sorted(ACTIVITIES), acts  # every activity once per room
    assert plans[0].activities != plans[1].activities  # the rooms start their rotations apart
    many = plan_takes(parse_params({"synth": {"n_subjects": 2, "activities_per_take": 6}}).synth, 0)
    assert all(sorted(p.activities) == sorted(ACTIVITIES) for p in many)


def test_a_rooms_cameras_are_the_same_in_every_take(tiny_twin):
    root, _ = tiny_twin
    by_room: dict[str, list] = {}
    for d in sorted((root / "captures").iterdir()):
        cap = load_capture(d, check_videos=False)
        by_room.setdefault(cap.take.room_id, []).append(cap.calibration.room_cameras)
    assert any(len(v) > 1 for v in by_room.values())
    for calibs in by_room.values():
        for other in calibs[1:]:
            assert {k: c.to_dict() for k, c in other.items()} == {k: c.to_dict() for k, c in calibs[0].items()}
    a, b = (v[0] for v in list(by_room.values())[:2])
    assert not np.allclose(a["cam00"].K, b["cam00"].K)  # rooms have their own cameras


def _assert_same_take(ours: Path, theirs: Path, take: str) -> None:
    """``ours/{captures,truth}/<take>`` and ``theirs/...`` hold the same files, byte for byte."""
    for kind in ("captures", "truth"):
        a_files = sorted(p for p in (ours / kind / take).rglob("*") if p.is_file())
        b_files = sorted(p for p in (theirs / kind / take).rglob("*") if p.is_file())
        assert [p.relative_to(ours / kind) for p in a_files] == [p.relative_to(theirs / kind) for p in b_files]
        for a, b in zip(a_files, b_files):
            assert a.read_bytes() == b.read_bytes(), a


def test_one_take_renders_as_it_does_among_all(tiny_twin, tmp_path):
    """``synthesize(takes=...)`` renders the named take byte for byte as the whole twin does (the
    accuracy tests rely on it), and an unknown take id is refused before any work."""
    from reach.synth.twin import synthesize

    root, cfg = tiny_twin
    take = sorted(p.name for p in (root / "captures").iterdir())[1]
    synthesize(cfg, 0, tmp_path / "captures", tmp_path / "truth", takes=[take])
    assert [p.name for p in (tmp_path / "captures").iterdir()] == [take]
    _assert_same_take(tmp_path, root, take)
    with pytest.raises(ValueError, match="takes: unknown take 'take_s99_00'"):
        synthesize(cfg, 0, tmp_path / "x", tmp_path / "y", takes=["take_s99_00"])
    assert not (tmp_path / "x").exists()


def test_the_sensor_encodes_a_frame_from_its_static_image_and_changes_as_from_the_whole_frame():
    """A room frame that differs from the static render only at scattered changed pixels (a
    person and props anywhere in the view) encodes to the same bytes through the cached static
    encoding as through the whole frame, flash rows and a frame with no change included."""
    from reach.render.raycast import Hits
    from reach.synth.twin import _Sensor

    h, w = 48, 64
    gen = np.random.default_rng(5)
    static = gen.uniform(0, 1, (h, w, 3)).astype(np.float32)
    cached, whole = (
        _Sensor(np.random.default_rng(1), h, w, 0.02, bank=3),
        _Sensor(np.random.default_rng(1), h, w, 0.02, bank=3),
    )
    for k in range(12):
        changed = gen.random((h, w)) < (0.0 if k == 5 else 0.2)  # scattered, no box holds them
        pixels = gen.permutation(np.flatnonzero(changed))  # in no particular order
        values = gen.uniform(0, 1.5, (len(pixels), 3)).astype(np.float32)
        color = static.copy()
        color.reshape(-1, 3)[pixels] = values
        zeros = np.zeros(len(pixels))
        hits = Hits(pixels, values, zeros, zeros, zeros, np.zeros((len(pixels), 3)))
        gain = np.ones(h)
        if k % 4 == 3:
            gain[10:20] = 5.0  # a flash lights these rows: the whole frame is encoded
        np.testing.assert_array_equal(cached.over_static(static, gain, hits), whole(color, gain))
    assert 0 < len(cached._static) <= 6  # (field, flip) pairs, each encoded once


def test_a_room_frames_labels_are_the_render_of_the_whole_scene(twin_take):
    """Every room camera's label map is the full render of the room with everything that moves
    at that frame's time, held and placed props included wherever they are in the view (a box
    around the person once cut a held object of ~2000 px out of take_s00_00's cam03)."""
    from reach.params import SynthParams
    from reach.synth.twin import DYNAMIC_LABELS

    take_dir, truth_dir = twin_take
    cfg = SynthParams()
    plan = next(p for p in plan_takes(cfg, 0) if p.take_id == take_dir.name)
    room, subject = _rooms(cfg, 0)[plan.room_index], make_subjects(cfg.n_subjects, 0)[plan.subject_index]
    take = _Take(plan, cfg, room, subject)
    cap = load_capture(take_dir, check_videos=False)
    frames, labels = read_arrays(truth_dir / "frames"), read_arrays(truth_dir / "labels" / "room")
    clocks = json.loads((truth_dir / "clocks.json").read_text())["cameras"]
    props = {}
    for cam_id in cap.room_camera_ids:
        dropped = set(clocks[cam_id]["dropped"])
        k = next(f for f in range(30, 10**6) if f not in dropped)  # mid-take, past the opening strobe
        t = float(frames["time"][(frames["camera"] == cam_id) & (frames["frame"] == k)][0])
        st = take.state(t)
        origin, dirs = cap.room_camera(cam_id).pixel_grid_rays_world()
        scene = Scene(
            [*take.static.primitives, *st.scene.primitives], lights=take.static.lights, ambient=take.static.ambient
        )
        full = render(scene, origin, dirs)
        stored = labels["label"][(labels["camera"] == cam_id) & (labels["frame"] == k)][0]
        np.testing.assert_array_equal(stored, DYNAMIC_LABELS[full.label], err_msg=f"{cam_id} frame {k}")
        props[cam_id] = int((stored == 4).sum())
    assert max(props.values()) > 500, props  # a held object the views must show


def test_a_rooms_static_render_serves_its_next_takes(tiny_twin, tmp_path, monkeypatch):
    """The room cameras' static layers rendered for one take serve the next take in the same room
    (each camera rendered once for both), which comes out byte for byte as a fresh render."""
    import reach.synth.twin as twin

    root, cfg = tiny_twin
    plans = plan_takes(cfg, 0)
    first, second = [p.take_id for p in plans if p.room_index == plans[0].room_index][:2]
    calls = []
    real = twin.render_static
    monkeypatch.setattr(twin, "render_static", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setattr(twin, "_ROOM_VIEWS", twin._RoomViews())
    twin.synthesize(cfg, 0, tmp_path / "captures", tmp_path / "truth", takes=[first, second])
    assert len(calls) == cfg.n_room_cameras
    _assert_same_take(tmp_path, root, second)
    small = twin._RoomViews(budget_bytes=1)  # over budget: only the newest view stays
    cam = room_camera(select_cameras(_rooms(cfg, 0)[0], 2)[0], 32, 24)
    other = room_camera(select_cameras(_rooms(cfg, 0)[0], 2)[1], 32, 24)
    a = small.get(_rooms(cfg, 0)[0], cam)
    assert small.get(_rooms(cfg, 0)[0], cam) is a
    small.get(_rooms(cfg, 0)[0], other)
    assert len(small._views) == 1 and small.get(_rooms(cfg, 0)[0], cam) is not a
