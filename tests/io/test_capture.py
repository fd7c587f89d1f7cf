"""Capture layout: a valid tiny take loads; each kind of broken input names its file and field."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from tiny_capture import CEILING, FPS, K_SMALL, H, N, W, ceiling_marker, look_at, make_metadata, make_take, write_video

from reach.io.capture import (
    MarkerBoard,
    RoomCameraCalib,
    SubjectInfo,
    find_captures,
    load_capture,
    read_json,
    write_capture_metadata,
)
from reach.io.errors import CaptureError


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    return make_take(tmp_path_factory.mktemp("template") / "t000")


@pytest.fixture
def take_dir(template: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "t000"
    shutil.copytree(template, dst)
    return dst


def edit_json(path: Path, fn) -> None:
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


def expect_error(take_dir: Path, file: str, field: str | None, match: str, **kw) -> CaptureError:
    with pytest.raises(CaptureError) as e:
        load_capture(take_dir, **kw)
    msg = str(e.value)
    assert "\n" not in msg
    assert e.value.path == take_dir / file, msg
    assert msg.startswith(str(take_dir / file) + ": "), msg
    if field is not None:
        assert e.value.field == field, msg
        assert f"field '{field}'" in msg
    assert re.search(match, msg), msg
    return e.value


# ---------------------------------------------------------------------------------- valid


def test_valid_capture_loads(take_dir: Path):
    cap = load_capture(take_dir)
    assert cap.root == take_dir
    assert cap.room_camera_ids == ["cam00", "cam01"]
    assert cap.room_videos["cam01"] == take_dir / "room" / "cam01.mp4"
    assert cap.chest_videos["right"] == take_dir / "chest" / "right.mp4"
    assert {c: i.frame_count for c, i in cap.room_video_info.items()} == {"cam00": N, "cam01": N}
    assert cap.chest_video_info["left"].width == W
    assert cap.take.fps == FPS and cap.take.strobe.n_flashes_end == 3
    assert cap.take.activities == ("reach_shelf", "wipe_table")
    assert cap.subject.sex == "female" and cap.subject.build is None
    np.testing.assert_array_equal(cap.calibration.markers.ids, [3, 5])
    calib, take, subject = make_metadata()
    assert cap.calibration.to_dict() == calib.to_dict()
    assert cap.take.to_dict() == take.to_dict()
    assert cap.subject.to_dict() == subject.to_dict()
    # the camera centre is where look_at put it
    np.testing.assert_allclose(cap.calibration.room_cameras["cam00"].center, [2.0, 0.0, CEILING - 0.1], atol=1e-12)
    # arrays are read-only (frozen)
    with pytest.raises(ValueError):
        cap.calibration.room_cameras["cam00"].K[0, 0] = 1.0


def test_written_json_is_sorted_and_strict(take_dir: Path):
    text = (take_dir / "calibration.json").read_text()
    d = json.loads(text)
    assert list(d) == sorted(d)
    assert d["markers"]["corners"]["3"][0] == [0.425, 0.425, CEILING]
    assert d["chest_rig"]["right_from_left"]["t"] == [-0.12, 0.0, 0.01]


def test_check_videos_false_skips_decoding(take_dir: Path):
    p = take_dir / "room" / "cam00.mp4"
    p.write_bytes(p.read_bytes()[:100])
    cap = load_capture(take_dir, check_videos=False)
    assert cap.room_video_info is None
    expect_error(take_dir, "room/cam00.mp4", None, "cannot open video")


def test_chest_rig_composition():
    calib, _, _ = make_metadata()
    rig = calib.chest_rig
    R_l, t_l = look_at([0.3, -0.2, 1.3], [1.0, 0.5, 0.9])
    R_r, t_r = rig.right_from_world(R_l, t_l)
    x_world = np.array([0.7, 0.1, 1.1])
    # independent route: world -> left -> right
    np.testing.assert_allclose(R_r @ x_world + t_r, rig.R @ (R_l @ x_world + t_l) + rig.t, atol=1e-12)
    x_left = np.array([0.2, -0.4, 1.5])
    np.testing.assert_allclose(
        rig.matrix() @ np.append(x_left, 1.0), np.append(rig.R @ x_left + rig.t, 1.0), atol=1e-12
    )


def test_to_camera_uses_geometry_classes(take_dir: Path):
    cameras = pytest.importorskip("reach.geometry.cameras")
    cap = load_capture(take_dir, check_videos=False)
    cam = cap.room_camera("cam01")
    assert isinstance(cam, cameras.PinholeCamera)
    np.testing.assert_array_equal(cam.K, cap.calibration.room_cameras["cam01"].K)
    fish = cap.chest_camera("left")
    assert isinstance(fish, cameras.FisheyeCamera)
    np.testing.assert_array_equal(fish.R, np.eye(3))
    with pytest.raises(KeyError, match="cam07"):
        cap.room_camera("cam07")


def test_marker_corner_order_matches_aruco_detector():
    """The documented order/normal convention is what cv2.aruco detects: warp a generated marker
    into a camera below the ceiling at the projections of TL, TR, BR, BL; the detector must find
    the id and report its corners at those projections in that order."""
    s = 0.3
    board = MarkerBoard("DICT_4X4_50", s, {7: ceiling_marker(0.1, -0.05, s)})
    corners = board.corners[7]
    np.testing.assert_allclose(board.normal(7), [0, 0, -1])  # printed face looks down into the room
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    R, t = np.eye(3), np.array([0.0, 0.0, -1.0])  # at z=1 m looking straight up (x right, y = world y)
    R = R @ cv2.Rodrigues(np.array([0.15, -0.1, 0.3]))[0]  # a tilted, rotated view
    t = -R @ np.array([0.0, 0.0, 1.0])
    proj, _ = cv2.projectPoints(corners, cv2.Rodrigues(R)[0], t, K, None)
    proj = proj.reshape(4, 2)
    d = board.aruco_dictionary()
    side = 120
    marker = cv2.aruco.generateImageMarker(d, 7, side)
    src = np.array([[0, 0], [side, 0], [side, side], [0, side]], np.float32)
    Hm = cv2.getPerspectiveTransform(src, proj.astype(np.float32))
    img = cv2.warpPerspective(marker, Hm, (640, 480), borderValue=255)
    found, ids, _ = cv2.aruco.ArucoDetector(d, cv2.aruco.DetectorParameters()).detectMarkers(img)
    assert ids is not None and ids.ravel().tolist() == [7]
    np.testing.assert_allclose(found[0].reshape(4, 2), proj, atol=2.0)
    # the mirrored order (looking at the back of the marker) must not be what we document
    assert np.abs(found[0].reshape(4, 2) - proj[[0, 3, 2, 1]]).max() > 20


def test_find_captures(tmp_path: Path):
    root = tmp_path / "captures"
    for rel in ("room1/t002", "room0/t001", "room0/t000", ".room0.tmp-abc/t009"):
        (root / rel).mkdir(parents=True)
        (root / rel / "take.json").write_text("{}")
    (root / "room0" / "t000" / "nested").mkdir()
    (root / "room0" / "t000" / "nested" / "take.json").write_text("{}")
    (root / "empty").mkdir()
    assert find_captures(root) == [root / "room0/t000", root / "room0/t001", root / "room1/t002"]
    with pytest.raises(CaptureError, match="does not exist"):
        find_captures(tmp_path / "nope")


def test_write_capture_metadata_refuses_mismatched_subject(tmp_path: Path):
    calib, take, _ = make_metadata()
    with pytest.raises(ValueError, match="subject_id"):
        write_capture_metadata(tmp_path / "x", calib, take, SubjectInfo("s02", 1.8, 0.19, 0.09))
    assert not (tmp_path / "x" / "calibration.json").exists()


def test_construction_validates():
    with pytest.raises(ValueError, match=r"field 'R': not orthonormal"):
        RoomCameraCalib("c", W, H, K_SMALL, np.zeros(5), np.diag([1.0, 1.0, 1.001]), np.zeros(3))
    with pytest.raises(ValueError, match=r"field 'dist': expected shape \(5,\), got \(4,\)"):
        RoomCameraCalib("c", W, H, K_SMALL, np.zeros(4), np.eye(3), np.zeros(3))


# ---------------------------------------------------------------------------------- broken inputs


def test_missing_calibration(take_dir: Path):
    (take_dir / "calibration.json").unlink()
    expect_error(take_dir, "calibration.json", None, "file missing")


def test_missing_video(take_dir: Path):
    (take_dir / "room" / "cam01.mp4").unlink()
    expect_error(take_dir, "room/cam01.mp4", None, r"video file missing for room camera 'cam01'.*room_cameras\.cam01")


def test_missing_chest_video(take_dir: Path):
    (take_dir / "chest" / "left.mp4").unlink()
    expect_error(take_dir, "chest/left.mp4", None, "chest camera 'left'")


def test_truncated_video(take_dir: Path):
    p = take_dir / "room" / "cam00.mp4"
    data = p.read_bytes()
    p.write_bytes(data[: len(data) * 2 // 3])
    expect_error(take_dir, "room/cam00.mp4", None, "cannot open video")


def test_non_orthonormal_R(take_dir: Path):
    def fn(d):
        d["room_cameras"]["cam01"]["R"][0][0] += 1e-3

    edit_json(take_dir / "calibration.json", fn)
    expect_error(take_dir, "calibration.json", "room_cameras.cam01.R", r"not orthonormal")


def test_reflection_R(take_dir: Path):
    def fn(d):
        d["room_cameras"]["cam00"]["R"][2] = [-v for v in d["room_cameras"]["cam00"]["R"][2]]

    edit_json(take_dir / "calibration.json", fn)
    expect_error(take_dir, "calibration.json", "room_cameras.cam00.R", r"determinant is -1\.0+.*reflection")


def test_chest_rig_R_checked(take_dir: Path):
    edit_json(
        take_dir / "calibration.json",
        lambda d: d["chest_rig"]["right_from_left"].update(R=[[1, 0, 0], [0, 1, 0], [0, 0.1, 1]]),
    )
    expect_error(take_dir, "calibration.json", "chest_rig.right_from_left.R", "not orthonormal")


def test_wrong_K_shape(take_dir: Path):
    edit_json(
        take_dir / "calibration.json",
        lambda d: d["room_cameras"]["cam01"].update(K=[[30, 0, 16, 0], [0, 30, 12, 0], [0, 0, 1, 0]]),
    )
    e = expect_error(take_dir, "calibration.json", "room_cameras.cam01.K", r"expected shape \(3, 3\), got \(3, 4\)")
    assert str(e) == f"{take_dir / 'calibration.json'}: field 'room_cameras.cam01.K': expected shape (3, 3), got (3, 4)"


def test_nan_in_K(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["room_cameras"]["cam00"]["K"][0].__setitem__(0, float("nan")))
    assert "NaN" in (take_dir / "calibration.json").read_text()
    expect_error(take_dir, "calibration.json", "room_cameras.cam00.K", "non-finite")


def test_bad_K_values(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["chest_cameras"]["right"]["K"][0].__setitem__(0, -5.0))
    expect_error(take_dir, "calibration.json", "chest_cameras.right.K", "focal lengths must be > 0")


def test_string_in_dist(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["room_cameras"]["cam00"]["dist"].__setitem__(1, "0.1"))
    expect_error(take_dir, "calibration.json", "room_cameras.cam00.dist", "expected numbers")


def test_duplicate_marker_ids(take_dir: Path):
    p = take_dir / "calibration.json"
    text = p.read_text()
    assert text.count('"5": [') == 1
    p.write_text(text.replace('"5": [', '"3": ['))
    expect_error(take_dir, "calibration.json", "markers.corners", r"duplicate key '3'")


def test_duplicate_room_camera_ids(take_dir: Path):
    p = take_dir / "calibration.json"
    p.write_text(p.read_text().replace('"cam01": {', '"cam00": {'))
    expect_error(take_dir, "calibration.json", "room_cameras", r"duplicate key 'cam00'")


def test_marker_id_outside_dictionary(take_dir: Path):
    p = take_dir / "calibration.json"
    p.write_text(p.read_text().replace('"5": [', '"50": ['))
    expect_error(take_dir, "calibration.json", "markers.corners.50", r"does not exist in DICT_4X4_50 \(ids 0\.\.49\)")


def test_marker_wrong_corner_order(take_dir: Path):
    def fn(d):
        c = d["markers"]["corners"]["3"]
        c[2], c[3] = c[3], c[2]

    edit_json(take_dir / "calibration.json", fn)
    expect_error(
        take_dir, "calibration.json", "markers.corners.3", r"do not form a 0\.15 m square in the order TL, TR, BR, BL"
    )


def test_unknown_aruco_dictionary(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["markers"].update(dictionary="DICT_4X4_51"))
    expect_error(take_dir, "calibration.json", "markers.dictionary", r"unknown ArUco dictionary \"DICT_4X4_51\"")


def test_marker_size_range(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["markers"].update(marker_size=150))
    expect_error(take_dir, "calibration.json", "markers.marker_size", r"out of range.*<= 2\.0")


def test_translation_in_millimetres(take_dir: Path):
    edit_json(
        take_dir / "calibration.json",
        lambda d: d["room_cameras"]["cam00"].update(t=[v * 1000 for v in d["room_cameras"]["cam00"]["t"]]),
    )
    expect_error(take_dir, "calibration.json", "room_cameras.cam00.t", "units must be metres")


def test_units_and_unknown_and_missing_fields(take_dir: Path):
    p = take_dir / "calibration.json"
    original = p.read_text()
    edit_json(p, lambda d: d.update(units="mm"))
    expect_error(take_dir, "calibration.json", "units", "metres")
    p.write_text(original)
    edit_json(p, lambda d: d["room_cameras"]["cam00"].update(dsit=[0, 0, 0, 0, 0]))
    expect_error(take_dir, "calibration.json", "room_cameras.cam00.dsit", "unknown field")
    p.write_text(original)
    edit_json(p, lambda d: d["chest_cameras"]["left"].pop("D"))
    expect_error(take_dir, "calibration.json", "chest_cameras.left.D", "missing required field")


def test_invalid_json_syntax(take_dir: Path):
    (take_dir / "take.json").write_text('{"take_id": "t000",\n "fps": 30,,}')
    expect_error(take_dir, "take.json", None, r"invalid JSON at line 2 column")


def test_image_size_mismatch(take_dir: Path):
    edit_json(take_dir / "calibration.json", lambda d: d["room_cameras"]["cam01"].update(image_size=[W, H + 2]))
    expect_error(
        take_dir,
        "room/cam01.mp4",
        "image_size",
        r"video is 32x24 but calibration.json room_cameras.cam01.image_size is \[32, 26\]",
    )


def test_fps_mismatch(take_dir: Path):
    write_video(take_dir / "room" / "cam01.mp4", fps=25.0)
    expect_error(take_dir, "room/cam01.mp4", "fps", r"25 fps but take.json fps is 30 \(must agree within 1 %\)")


def test_chest_fps_is_separate(take_dir: Path):
    for side in ("left", "right"):
        write_video(take_dir / "chest" / f"{side}.mp4", fps=60.0)
    expect_error(take_dir, "chest/left.mp4", "fps", "60 fps but take.json fps is 30")
    edit_json(take_dir / "take.json", lambda d: d.update(chest_fps=60.0))
    assert load_capture(take_dir).take.nominal_chest_fps == 60.0


def test_frame_count_spread(take_dir: Path):
    write_video(take_dir / "room" / "cam01.mp4", n=N + 8)
    e = expect_error(
        take_dir,
        "room",
        "frame_count",
        r"differ by 8 frames \(cam00: 10, cam01: 18\), more than max_frame_count_spread=5",
        max_frame_count_spread=5,
    )
    assert e.field == "frame_count"
    cap = load_capture(take_dir, max_frame_count_spread=8)
    assert cap.room_video_info["cam01"].frame_count == N + 8
    load_capture(take_dir)  # default: 5 s at 30 fps


def test_uncalibrated_extra_video(take_dir: Path):
    shutil.copy(take_dir / "room" / "cam00.mp4", take_dir / "room" / "cam05.mp4")
    expect_error(take_dir, "room/cam05.mp4", None, "room_cameras has no 'cam05'")


def test_subject_mismatch_and_ranges(take_dir: Path):
    p = take_dir / "subject.json"
    original = p.read_text()
    edit_json(p, lambda d: d.update(subject_id="s02"))
    expect_error(take_dir, "subject.json", "subject_id", "differs from take.json subject_id 's01'")
    p.write_text(original)
    edit_json(p, lambda d: d.update(height_m=172))
    expect_error(take_dir, "subject.json", "height_m", r"172\.0 is out of range")
    p.write_text(original)
    edit_json(p, lambda d: d.update(hand_length_m=0.29, height_m=0.9))
    expect_error(take_dir, "subject.json", "hand_length_m", r"% of height_m")
    p.write_text(original)
    edit_json(p, lambda d: d.update(sex="f"))
    expect_error(take_dir, "subject.json", "sex", "expected one of female, male, other")


def test_take_strobe_and_ids(take_dir: Path):
    p = take_dir / "take.json"
    original = p.read_text()
    edit_json(p, lambda d: d["strobe"].update(flash_period_s=0.05))
    expect_error(take_dir, "take.json", "strobe.flash_period_s", "must exceed flash_duration_s")
    p.write_text(original)
    edit_json(p, lambda d: d["strobe"].update(n_flashes_start=0))
    expect_error(take_dir, "take.json", "strobe.n_flashes_start", "out of range")
    p.write_text(original)
    edit_json(p, lambda d: d.update(take_id="t 0/0"))
    expect_error(take_dir, "take.json", "take_id", "expected an id")
    p.write_text(original)
    edit_json(p, lambda d: d.update(activities=["ok", 3]))
    expect_error(take_dir, "take.json", "activities[1]", "expected an id")


def test_read_json_nested_duplicate(tmp_path: Path):
    p = tmp_path / "x.json"
    p.write_text('{"a": [{"b": 1}, {"c": {"d": 1, "d": 2}}]}')
    with pytest.raises(CaptureError, match=r"field 'a\[1\]\.c': duplicate key 'd'"):
        read_json(p)
    p.write_text('{"a": [{"b": 1}, {"c": {"d": 1, "e": 2}}]}')
    assert read_json(p) == {"a": [{"b": 1}, {"c": {"d": 1, "e": 2}}]}


# ---------------------------------------------------------------------------------- identity


def test_take_id_must_name_its_folder(take_dir: Path):
    """Stages name their outputs by take_id: a take whose id is not its folder's name would write
    where another take's outputs go."""
    moved = take_dir.rename(take_dir.parent / "other_name")
    expect_error(
        moved, "take.json", "take_id", r"'t000' differs from the take's folder name 'other_name'", check_videos=False
    )


def test_a_linked_take_is_named_by_its_target(take_dir: Path):
    link = take_dir.parent / "link_to_t000"
    link.symlink_to(take_dir, target_is_directory=True)
    assert load_capture(link, check_videos=False).take.take_id == "t000"


@pytest.mark.parametrize("bad", ["t000\n", "t 000", "../t000", "t/000", "", ".hidden", "t;rm", "x" * 65])
def test_ids_match_in_full(take_dir: Path, bad: str):
    edit_json(take_dir / "take.json", lambda d: d.update(take_id=bad))
    expect_error(take_dir, "take.json", "take_id", "expected an id", check_videos=False)
