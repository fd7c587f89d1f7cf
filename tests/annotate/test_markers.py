"""Ceiling-marker reads and PnP on chest fisheye frames (reach.annotate.markers)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reach.annotate.markers import (
    crop_view,
    detect_markers,
    estimate_marker_pose,
    make_detector,
    predict_markers,
    solve_pnp_rays,
)
from reach.geometry import virtual
from reach.geometry.cameras import FisheyeCamera

D = np.array([0.03, -0.006, 0.0015, -0.0002])


def fisheye(size: int = 384, R=np.eye(3), t=np.zeros(3)) -> FisheyeCamera:
    f = (size / 2) / 1.637  # the twin's 175-degree lens: the image circle fills the frame
    K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1.0]])
    return FisheyeCamera(size, size, K, D, R, t, max_theta=np.radians(87.5))


def ceiling_board(height: float = 2.6, size: float = 0.4, n: int = 4, spacing: float = 1.2) -> dict[int, np.ndarray]:
    """Markers on the ceiling z = height, facing down; corners TL, TR, BR, BL as seen from below."""
    out = {}
    for k in range(n * n):
        cx, cy = (k % n - (n - 1) / 2) * spacing + 1.0, (k // n - (n - 1) / 2) * spacing + 2.0
        h = size / 2
        # looking up (normal -z), image x = +x world, image y (down) = +y world when viewed from below
        out[k] = np.array(
            [[cx - h, cy - h, height], [cx + h, cy - h, height], [cx + h, cy + h, height], [cx - h, cy + h, height]]
        )
    return out


def chest_pose(yaw_deg: float = 30.0, pitch_deg: float = 10.0, centre=(0.5, 1.0, 1.3)) -> np.ndarray:
    """cam_from_world of a camera looking horizontally (pitched up), like a chest camera."""
    # camera z forward = world +y rotated by yaw about z, then pitched up; camera y down = world -z
    base = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # rows: cam axes in world (x, y=-z, z=+y)
    R_wc = (
        Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
        @ base.T
        @ Rotation.from_euler("x", pitch_deg, degrees=True).as_matrix()
    )
    T = np.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ np.asarray(centre)
    return T


def pose_errors(T: np.ndarray, T_ref: np.ndarray) -> tuple[float, float]:
    ang = np.degrees(Rotation.from_matrix(T[:3, :3] @ T_ref[:3, :3].T).magnitude())
    c, c_ref = -T[:3, :3].T @ T[:3, 3], -T_ref[:3, :3].T @ T_ref[:3, 3]
    return float(ang), float(np.linalg.norm(c - c_ref))


def visible(T: np.ndarray, cam: FisheyeCamera, board: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ids, exact pixels (n, 4, 2), world corners of the markers whose corners project into the image."""
    posed = cam.with_pose(T[:3, :3], T[:3, 3])
    ids, px, world = [], [], []
    for mid, c in board.items():
        uv, ok = posed.project(c, return_valid=True)
        if ok.all() and posed.in_image(uv).all():
            ids.append(mid)
            px.append(uv)
            world.append(c)
    return np.array(ids), np.stack(px), np.stack(world)


def test_pnp_on_projected_corners_recovers_the_pose():
    """Render-free: exact fisheye projections of the calibrated corners (+0.2 px noise) -> rays
    through the model's inverse -> PnP gives the pose back (exactly without noise)."""
    cam, board = fisheye(), ceiling_board()
    rng = np.random.default_rng(0)
    for yaw, pitch in [(0, 0), (30, 10), (-70, 25), (150, 5)]:
        T = chest_pose(yaw, pitch)
        ids, px, world = visible(T, cam, board)
        assert len(ids) >= 3
        rays = cam.pixel_rays_cam(px)
        exact = solve_pnp_rays(rays, world, ids, cam)
        ang, pos = pose_errors(exact.cam_from_world, T)
        assert ang < 1e-6 and pos < 1e-6 and exact.reproj_err_px < 1e-5, (yaw, pitch, ang, pos)
        noisy = solve_pnp_rays(cam.pixel_rays_cam(px + rng.normal(scale=0.2, size=px.shape)), world, ids, cam)
        ang, pos = pose_errors(noisy.cam_from_world, T)
        assert ang < 0.5 and pos < 0.03, (yaw, pitch, ang, pos)
        assert 0.05 < noisy.reproj_err_px < 0.5 and noisy.n_markers == len(ids)


def test_pnp_drops_one_misread_marker():
    cam, board = fisheye(), ceiling_board()
    T = chest_pose(30, 10)
    ids, px, world = visible(T, cam, board)
    rays = cam.pixel_rays_cam(px)
    bad = rays.copy()
    bad[1] = Rotation.from_euler("x", 4, degrees=True).apply(bad[1])  # one marker read 4 degrees off
    naive = solve_pnp_rays(bad, world, ids, cam, max_err_deg=180.0)
    robust = solve_pnp_rays(bad, world, ids, cam, max_err_deg=1.0)
    assert ids[1] in naive.ids and ids[1] not in robust.ids and robust.n_markers == len(ids) - 1
    assert pose_errors(naive.cam_from_world, T)[0] > 0.2
    ang, pos = pose_errors(robust.cam_from_world, T)
    assert ang < 1e-6 and pos < 1e-6


def test_pnp_rejects_bad_shapes():
    with pytest.raises(ValueError, match="rays"):
        solve_pnp_rays(np.zeros((2, 3, 3)), np.zeros((2, 3, 3)), np.arange(2))
    with pytest.raises(ValueError, match="world"):
        solve_pnp_rays(np.ones((2, 4, 3)), np.zeros((3, 4, 3)), np.arange(2))
    with pytest.raises(ValueError, match="ids"):
        solve_pnp_rays(np.ones((2, 4, 3)), np.zeros((2, 4, 3)), np.arange(3))


def test_crop_view_equals_virtual_crop():
    """The cv2.fisheye remap matches reach.geometry.virtual.crop (exact KB forward model)."""
    cam = fisheye()
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.integers(0, 256, (384, 384)).astype(np.uint8), (0, 0), 2)
    for direction, fov in [((0.0, 0.0, 1.0), 40.0), ((0.6, -0.7, 0.2), 25.0), ((0.0, -1.0, 0.05), 60.0)]:
        view = virtual.aim(np.array(direction), fov, 96)
        a, b = crop_view(img, cam, view).astype(int), virtual.crop(img, cam, view).astype(int)
        assert np.abs(a - b).max() <= 1, direction


def test_predict_markers_matches_projection():
    cam, board = fisheye(), ceiling_board()
    T = chest_pose(30, 10)
    ids, _, _ = visible(T, cam, board)
    pred = predict_markers(T, cam, board, margin_deg=0.0)
    assert sorted(pred) == sorted(ids.tolist())
    for mid, rays in pred.items():
        X = board[mid] @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(rays, X / np.linalg.norm(X, axis=1, keepdims=True), atol=1e-12)
    # seen from above the ceiling, every marker shows its back: none predicted
    above = chest_pose(0, -80, centre=(1.0, 2.0, 3.5))
    assert predict_markers(above, cam, board) == {}


def _generate_marker_frame(size: int = 768):
    """A synthetic fisheye frame of printed markers on a grey ceiling, rendered by inverse mapping
    (each pixel's ray hits the ceiling plane; the marker bitmap is sampled there)."""
    cam, board = fisheye(size), ceiling_board(size=0.5, n=3, spacing=1.4)
    T = chest_pose(10, 35, centre=(1.0, 1.0, 1.4))
    posed = cam.with_pose(T[:3, :3], T[:3, 3])
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    o, d = posed.pixel_grid_rays_world()
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = (2.6 - o[2]) / d[..., 2]
    P = o + lam[..., None] * d
    img = np.full((size, size), 160, np.uint8)
    bits = 120  # bitmap pixels per marker side
    for mid, c in board.items():
        bmp = cv2.aruco.generateImageMarker(dictionary, mid, bits)
        u = (P[..., 0] - c[0, 0]) / (c[1, 0] - c[0, 0])  # 0..1 from TL to TR
        v = (P[..., 1] - c[0, 1]) / (c[3, 1] - c[0, 1])  # 0..1 from TL to BL
        inside = (lam > 0) & (u >= 0) & (u < 1) & (v >= 0) & (v < 1)
        img[inside] = bmp[(v[inside] * bits).astype(int), (u[inside] * bits).astype(int)]
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    small = cv2.resize(img, (size // 2, size // 2), interpolation=cv2.INTER_AREA)
    return small, fisheye(size // 2), board, T


def test_detect_and_reread_on_a_synthetic_fisheye_frame():
    """End to end on a rendered frame: ids right, re-read rays within a few tenths of a degree of
    the true ones, and the pose within 1 degree / 5 cm."""
    gray, cam, board, T = _generate_marker_frame()
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    det, ref = make_detector(dictionary), make_detector(dictionary, refine=True)
    reads, pose = estimate_marker_pose(gray, cam, board, det, ref)
    ids, _, world = visible(T, cam, board)
    assert len(reads) >= 3 and set(reads.ids.tolist()) <= set(ids.tolist())
    for mid, rays in zip(reads.ids, reads.rays):
        X = board[int(mid)] @ T[:3, :3].T + T[:3, 3]
        true = X / np.linalg.norm(X, axis=1, keepdims=True)
        assert np.degrees(np.arccos(np.clip((rays * true).sum(-1), -1, 1))).max() < 0.5, mid
    ang, pos = pose_errors(pose.cam_from_world, T)
    assert ang < 1.0 and pos < 0.05, (ang, pos)


def test_marker_detection_regression_on_a_real_chest_frame(twin_take):
    """Frame 6 of the default twin's take_s00_00, left chest video: the ids read are the ones
    recorded when the twin last changed (OpenCV 5.1), all of them calibrated and truly in view."""
    from reach.io.capture import load_capture
    from reach.io.shards import read_arrays
    from reach.io.video import read_frames

    take, truth = twin_take
    cap = load_capture(take)
    board = cap.calibration.markers
    cam = cap.chest_camera("left")
    gray = cv2.cvtColor(read_frames(cap.chest_videos["left"], [FRAME])[0], cv2.COLOR_BGR2GRAY)
    det, ref = make_detector(board.aruco_dictionary()), make_detector(board.aruco_dictionary(), refine=True)
    raw = detect_markers(gray, cam, det, None, set(board.corners))
    reads, pose = estimate_marker_pose(gray, cam, board.corners, det, ref)
    frames = read_arrays(truth / "frames")
    row = np.flatnonzero((frames["camera"] == "chest_left") & (frames["frame"] == FRAME))[0]
    T = frames["cam_from_world"][row]
    in_view = set(predict_markers(T, cam, board.corners, margin_deg=0.0))
    assert raw.ids.tolist() == RAW_IDS
    assert reads.ids.tolist() == READ_IDS
    assert set(reads.ids.tolist()) <= in_view
    ang, pos = pose_errors(pose.cam_from_world, T)
    assert ang < 2.0 and pos < 0.1, (ang, pos)


FRAME = 6
RAW_IDS = [7, 20, 24, 42]  # found on the raw fisheye frame
READ_IDS = [7, 20, 22, 24, 42]  # after re-reading, 22 added by the predict step
