"""Tests of the twin's rooms: layouts, surfaces, props, ceiling markers, camera mounts."""

import cv2
import numpy as np
import pytest

from reach.synth import rooms as R
from reach.synth.activities import PathPlanner

ROOMS = R.make_rooms(seed=0)


def _K(w=1280, h=960, hfov_deg=90.0):
    f = (w / 2) / np.tan(np.deg2rad(hfov_deg) / 2)
    return np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]]), (w, h)


def _project(R_, t, X, K):
    uv, _ = cv2.projectPoints(np.asarray(X, np.float64).reshape(-1, 1, 3), cv2.Rodrigues(R_)[0], t, K, None)
    return uv.reshape(-1, 2)


def test_two_rooms_of_about_60_m2_with_different_layouts():
    assert len(ROOMS) >= 2
    for r in ROOMS:
        assert 55.0 <= r.area <= 65.0
        assert 2.4 <= r.size[2] <= 2.7
    a, b = ROOMS[0], ROOMS[1]
    assert a.name != b.name and not np.allclose(a.size, b.size)
    # same furniture kinds, different places
    for kind in ("bookshelf", "sofa", "dining_table", "fridge", "wardrobe", "tv", "low_table"):
        ca, cb = a.of_kind(kind)[0].centre, b.of_kind(kind)[0].centre
        assert np.linalg.norm(ca - cb) > 1.0, kind
    assert {m.material for m in a.surfaces} != {m.material for m in b.surfaces}


def test_rooms_are_deterministic_in_seed_and_layout():
    r1, r2, r3 = R.make_room(0, 5), R.make_room(0, 5), R.make_room(0, 6)
    c1 = np.stack([b.centre for b in r1.boxes])
    np.testing.assert_array_equal(c1, np.stack([b.centre for b in r2.boxes]))
    assert [m.marker_id for m in r1.markers] == [m.marker_id for m in r2.markers]
    assert [m.marker_id for m in r1.markers] != [m.marker_id for m in r3.markers]
    with pytest.raises(ValueError, match="layout"):
        R.make_room(7)


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_furniture_is_inside_the_room_and_has_targets(room):
    sx, sy, h = room.size
    for b in room.boxes:
        c = b.corners()
        assert c[:, 0].min() > -1e-6 and c[:, 0].max() < sx + 1e-6, b.name
        assert c[:, 1].min() > -1e-6 and c[:, 1].max() < sy + 1e-6, b.name
        assert c[:, 2].min() > -1e-6 and c[:, 2].max() < h, b.name
        assert b.material in R.MATERIAL_COLOURS, b.material
    kinds = {t.kind for t in room.targets()}
    assert {
        "book_slot",
        "seat",
        "wipe_area",
        "remote_rest",
        "screen",
        "handle",
        "cup_slot",
        "shelf",
        "fold_spot",
    } <= kinds
    for f in room.furniture:
        for t in f.targets.values():
            assert np.linalg.norm(t.normal) == pytest.approx(1.0)
    # every prop rests on something: its bottom lies on a box top or the floor/rug
    tops = [b.centre[2] + b.size[2] / 2 for b in room.boxes] + [0.0, 0.004]
    for p in room.props:
        if p.kind in ("door", "handle"):
            continue
        half_h = p.size[2] / 2
        bottom = p.pose[2, 3] - half_h
        assert min(abs(bottom - t) for t in tops) < 0.003, p.name
    # each garment lies as two adjacent halves
    for k in range(2):
        a, b = (next(p for p in room.props if p.name == n) for n in (f"garment_{k}", f"garment_{k}_flap"))
        assert np.linalg.norm(a.pose[:3, 3] - b.pose[:3, 3]) == pytest.approx(a.size[1], abs=1e-9)


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_shell_quads_face_into_the_room_and_wind_counter_clockwise(room):
    c = np.array([room.size[0] / 2, room.size[1] / 2, room.size[2] / 2])
    for q in room.surfaces:
        n = np.cross(q.corners[1] - q.corners[0], q.corners[3] - q.corners[0])
        n = n / np.linalg.norm(n)
        np.testing.assert_allclose(n, q.normal, atol=1e-12)
        assert (c - q.corners[0]) @ q.normal > 0
        assert q.material in R.MATERIAL_COLOURS


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_sixteen_camera_mounts_look_at_the_room_centre(room):
    assert len(room.cameras) == 16
    assert len({c.name for c in room.cameras}) == 16
    kinds = [c.kind for c in room.cameras]
    assert kinds[:4] == ["ceiling_corner"] * 4
    assert kinds.count("wall") == 8
    K, (w, h) = _K()
    for c in room.cameras:
        np.testing.assert_allclose(c.R @ c.R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(c.R) == pytest.approx(1.0)
        np.testing.assert_allclose(c.R @ c.position + c.t, 0.0, atol=1e-12)
        uv_aim = _project(c.R, c.t, c.look_at, K)[0]
        np.testing.assert_allclose(uv_aim, [w / 2, h / 2], atol=1e-6)
        uv = _project(c.R, c.t, room.centre, K)[0]
        assert np.linalg.norm(uv - [w / 2, h / 2]) < 0.2 * w, c.name  # centre region in view
        assert (c.R @ room.centre + c.t)[2] > 2.0  # in front, metres away
        assert not any(R.box_contains(b, c.position) for b in room.boxes), c.name
        if c.kind == "wall":
            assert 0.9 <= c.position[2] <= 1.4
        else:
            assert c.position[2] > room.size[2] - 0.2
        # image "up" is world up: the point above the aim projects above it
        assert _project(c.R, c.t, c.look_at + [0, 0, 0.5], K)[0, 1] < h / 2
    sel = R.select_cameras(room)
    assert [c.kind for c in sel] == ["ceiling_corner"] * 4
    assert [c.name for c in R.select_cameras(room, names=["cam09", "cam00"])] == ["cam09", "cam00"]
    assert len(R.select_cameras(room, n=2)) == 2
    with pytest.raises(ValueError, match="names"):
        R.select_cameras(room, names=["nope"])
    with pytest.raises(ValueError, match="n:"):
        R.select_cameras(room, n=0)


def test_look_at_rejects_degenerate_input():
    with pytest.raises(ValueError, match="coincide"):
        R.look_at([1, 1, 1], [1, 1, 1])
    with pytest.raises(ValueError, match="parallel"):
        R.look_at([0, 0, 0], [0, 0, 3])
    with pytest.raises(ValueError, match="eye"):
        R.look_at([0, 0], [0, 0, 3])


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_ceiling_markers_unique_ids_on_the_ceiling(room):
    ids = [m.marker_id for m in room.markers]
    assert 20 <= len(ids) <= 30 and len(set(ids)) == len(ids) and all(0 <= i < 50 for i in ids)
    for m in room.markers:
        assert 0.3 <= m.size <= 0.5  # large enough for a 175-degree chest fisheye to read
        np.testing.assert_allclose(m.corners[:, 2], room.size[2] - 0.001)
        edges = np.linalg.norm(np.roll(m.corners, -1, 0) - m.corners, axis=1)
        np.testing.assert_allclose(edges, m.size, atol=1e-12)
        Rm = m.R_world_from_marker
        np.testing.assert_allclose(Rm[:, 2], [0, 0, -1], atol=1e-12)  # facing down into the room
        s2 = m.size / 2
        obj = np.array([[-s2, s2, 0], [s2, s2, 0], [s2, -s2, 0], [-s2, -s2, 0]])  # OpenCV order
        np.testing.assert_allclose(m.centre + obj @ Rm.T, m.corners, atol=1e-12)
    c = np.stack([m.centre[:2] for m in room.markers])
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(len(c)) * 9
    assert d.min() > np.sqrt(2) * max(m.size for m in room.markers)  # no overlaps, whatever the yaw


def _upward_camera(centre_xy, height, roll):
    """OpenCV camera at (x, y, height) looking straight up, rolled about its axis."""
    Rz = np.array([[np.cos(roll), -np.sin(roll), 0], [np.sin(roll), np.cos(roll), 0], [0, 0, 1.0]])
    Rcw = Rz @ np.eye(3)  # cam z = world +z (up); cam x, y span the ceiling plane
    eye = np.array([centre_xy[0], centre_xy[1], height])
    return Rcw, -Rcw @ eye


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_marker_corner_order_matches_opencv_detection_from_below(room):
    """Render each of a few markers into an upward-looking camera at its documented world
    corners; OpenCV must detect its id with corners in the same order (TL, TR, BR, BL),
    and that polygon is clockwise on the screen (positive shoelace area, y down)."""
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    det = cv2.aruco.ArucoDetector(dic, cv2.aruco.DetectorParameters())
    K = np.array([[700.0, 0, 480], [0, 700.0, 360], [0, 0, 1]])
    rng = np.random.default_rng(1)
    for m in room.markers[:6]:
        Rcw, t = _upward_camera(m.centre[:2] + rng.uniform(-0.2, 0.2, 2), 1.3, rng.uniform(-np.pi, np.pi))
        uv = _project(Rcw, t, m.corners, K)
        x, y = uv[:, 0], uv[:, 1]
        area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        assert area > 0
        bmp = cv2.aruco.generateImageMarker(dic, m.marker_id, 240)
        src = np.array([[0, 0], [240, 0], [240, 240], [0, 240]], np.float32)  # TL, TR, BR, BL
        H = cv2.getPerspectiveTransform(src, uv.astype(np.float32))
        img = cv2.warpPerspective(bmp, H, (960, 720), borderValue=255, flags=cv2.INTER_LINEAR)
        corners, ids, _ = det.detectMarkers(img)
        assert ids is not None and m.marker_id in ids.ravel()
        k = list(ids.ravel()).index(m.marker_id)
        np.testing.assert_allclose(corners[k].reshape(4, 2), uv, atol=2.0)
        # and OpenCV's square-marker PnP on those corners (exact ones here) returns the
        # documented marker frame R_world_from_marker
        s2 = m.size / 2
        obj = np.array([[-s2, s2, 0], [s2, s2, 0], [s2, -s2, 0], [-s2, -s2, 0]])
        ok, rvec, tvec = cv2.solvePnP(obj, uv.reshape(4, 1, 2), K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        assert ok
        np.testing.assert_allclose(cv2.Rodrigues(rvec)[0], Rcw @ m.R_world_from_marker, atol=1e-6)
        np.testing.assert_allclose(tvec.ravel(), Rcw @ m.centre + t, atol=1e-6)


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_lights_and_walkable_floor(room):
    lamps = [l_ for l_ in room.lights if l_.kind == "ceiling_lamp"]
    assert len(lamps) >= 2 and all(l_.position[2] < room.size[2] for l_ in lamps)
    planner = PathPlanner(room)
    free = planner.free.mean()
    assert 0.25 < free < 0.9
    # every stand-like target can be reached from the room centre on a path avoiding furniture
    for t in room.targets("stand") + room.targets("seat"):
        goal = t.position[:2] + t.normal[:2] * (0.45 if t.kind == "seat" else 0.0)
        P = planner.path(room.centre[:2], goal)
        np.testing.assert_allclose(P[-1], goal)
        for a, b in zip(P[1:-2], P[2:-1]):
            for s in np.linspace(0, 1, 10):
                q = np.r_[a + s * (b - a), 0.5]
                assert not any(R.box_contains(bx, q, 0.25) for bx in planner.boxes)


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_markers_keep_away_from_the_walls_and_corner_cameras(room):
    """The paper's ceiling markers are barely visible from the room cameras."""
    c = np.stack([m.centre for m in room.markers])
    assert c[:, 0].min() > 1.0 and c[:, 1].min() > 1.0
    assert (room.size[0] - c[:, 0]).min() > 1.0 and (room.size[1] - c[:, 1]).min() > 1.0
    corners = [cam.position for cam in room.cameras if cam.kind == "ceiling_corner"]
    assert min(np.linalg.norm(c - p, axis=1).min() for p in corners) > 1.3
