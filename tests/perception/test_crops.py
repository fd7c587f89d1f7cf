"""Hand crops through virtual cameras: checked against OpenCV's own undistortion maps and projections."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reach.geometry.cameras import FisheyeCamera, PinholeCamera
from reach.perception.crops import (
    camera_to_crop_rotation,
    chest_hand_view,
    crop_maps,
    crop_to_camera_rotation,
    make_crops,
    room_hand_view,
)

S = 64


def _fisheye() -> FisheyeCamera:
    K = np.array([[70.0, 0.0, 127.5], [0.0, 70.0, 128.5], [0.0, 0.0, 1.0]])
    return FisheyeCamera(
        width=256, height=256, K=K, D=np.array([0.03, -0.01, 0.002, -0.0003]), max_theta=np.radians(87.5)
    )


def _pinhole() -> PinholeCamera:
    K = np.array([[420.0, 0.0, 322.0], [0.0, 418.0, 238.0], [0.0, 0.0, 1.0]])
    return PinholeCamera(width=640, height=480, K=K, dist=np.array([-0.18, 0.04, 0.001, -0.0008, 0.0]))


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    """Smooth random colour texture (bilinear sampling differences stay well below a grey level)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (h // 8, w // 8, 3)).astype(np.uint8)
    return cv2.GaussianBlur(cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC), (0, 0), 3)


def _reference_fisheye(image, cam, view):
    m1, m2 = cv2.fisheye.initUndistortRectifyMap(cam.K, cam.D, view.R, view.K, (view.size, view.size), cv2.CV_32FC1)
    return cv2.remap(image, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def _reference_pinhole(image, cam, view):
    m1, m2 = cv2.initUndistortRectifyMap(cam.K, cam.dist, view.R, view.K, (view.size, view.size), cv2.CV_32FC1)
    return cv2.remap(image, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


@pytest.mark.parametrize("box", [(100, 110, 140, 150), (30, 60, 80, 95), (170, 40, 210, 90)])
def test_chest_crop_equals_opencv_fisheye_undistortion(box):
    cam, image = _fisheye(), _texture(256, 256)
    view = chest_hand_view(cam, box, S, scale=1.3)
    ours = make_crops(image, cam, [view])[0].astype(float)
    ref = _reference_fisheye(image, cam, view).astype(float)
    v, u = np.mgrid[0:S, 0:S]
    rays = view.rays_cam(np.stack([u, v], axis=-1).astype(float))
    # OpenCV's fisheye model is only right up to ~87.5° off-axis (and knows no lens edge): compare there
    inside = np.degrees(np.arccos(rays[..., 2])) < 80
    assert inside.mean() > 0.3
    diff = np.abs(ours - ref)[inside]
    assert diff.mean() < 0.5 and diff.max() <= 3


def test_room_crop_equals_opencv_undistortion():
    cam, image = _pinhole(), _texture(480, 640, seed=1)
    for centre, side in (((320, 240), 80.0), ((80, 400), 60.0), ((590, 60), 100.0)):
        view = room_hand_view(cam, centre, side, S)
        ours = make_crops(image, cam, [view])[0].astype(float)
        ref = _reference_pinhole(image, cam, view).astype(float)
        assert np.abs(ours - ref).mean() < 0.5
        assert np.abs(ours - ref).max() <= 3


def _dot_centroid(crop: np.ndarray) -> np.ndarray:
    g = crop[..., 2].astype(float)
    w = np.where(g > 40, g, 0.0)
    v, u = np.mgrid[0 : crop.shape[0], 0 : crop.shape[1]]
    return np.array([(w * u).sum() / w.sum(), (w * v).sum() / w.sum()])


def _draw_dot(shape, uv) -> np.ndarray:
    image = np.zeros(shape, np.uint8)
    cv2.circle(image, (int(round(uv[0] * 16)), int(round(uv[1] * 16))), 2 * 16, (0, 0, 255), -1, cv2.LINE_AA, shift=4)
    return image


@pytest.mark.parametrize("kind", ["fisheye", "pinhole"])
def test_a_known_point_lands_where_project_cam_says(kind):
    """A dot drawn where OpenCV projects a 3D point shows up in the crop at ``view.project_cam``."""
    rng = np.random.default_rng(3)
    cam = _fisheye() if kind == "fisheye" else _pinhole()
    for _ in range(4):
        X = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4), 1.0]) * rng.uniform(0.5, 3.0)
        if kind == "fisheye":
            uv = cv2.fisheye.projectPoints(X[None, None], np.zeros(3), np.zeros(3), cam.K, cam.D)[0][0, 0]
        else:
            uv = cv2.projectPoints(X[None], np.zeros(3), np.zeros(3), cam.K, cam.dist)[0][0, 0]
        image = _draw_dot((cam.height, cam.width, 3), uv)
        # the box is off-centre on the dot, so the dot is not simply at the crop centre
        box = (uv[0] - 14, uv[1] - 20, uv[0] + 26, uv[1] + 16)
        view = (
            chest_hand_view(cam, box, S)
            if kind == "fisheye"
            else room_hand_view(cam, (box[0] + 20, box[1] + 18), 40, S)
        )
        crop = make_crops(image, cam, [view])[0]
        expected = view.project_cam(X)
        assert np.linalg.norm(_dot_centroid(crop) - expected) < 0.35
        ref = _reference_fisheye(image, cam, view) if kind == "fisheye" else _reference_pinhole(image, cam, view)
        assert np.linalg.norm(_dot_centroid(ref) - expected) < 0.35


def test_fov_is_the_angle_of_the_longer_side():
    cam = _fisheye()
    c = cam.K[:2, 2]
    box = (c[0] - 20, c[1] - 8, c[0] + 20, c[1] + 8)  # centred on the axis, wider than high
    view = chest_hand_view(cam, box, S)
    ends = cam.pixel_rays_cam(np.array([[box[0], c[1]], [box[2], c[1]]]))
    u = view.project_cam(ends)[:, 0]
    np.testing.assert_allclose(u, [-0.5, S - 0.5], atol=1e-6)  # the ends land on the crop's outer edges
    wide = chest_hand_view(cam, box, S, scale=2.0)
    assert wide.K[0, 0] < view.K[0, 0]


def test_orientation_round_trip_and_consistency_with_projection():
    cam = _fisheye()
    view = chest_hand_view(cam, (30, 150, 90, 210), S)
    O_cam = Rotation.random(5, random_state=1).as_matrix()
    O_crop = camera_to_crop_rotation(view, O_cam)
    np.testing.assert_allclose(crop_to_camera_rotation(view, O_crop), O_cam, atol=1e-12)
    np.testing.assert_allclose(O_crop, view.R @ O_cam, atol=1e-12)
    # a rigid point set posed by O_cam at c projects like the same set posed by O_crop in the crop camera
    p = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.08, 0.0], [0.0, 0.0, 0.03]])
    centre = cam.pixel_rays_cam(np.array([60.0, 180.0])) * 0.5
    for O_c, O_v in zip(O_cam, O_crop):
        X_cam = p @ O_c.T + centre
        X_virtual = p @ O_v.T + view.R @ centre
        uv = (X_virtual[:, :2] / X_virtual[:, 2:]) * view.K[0, 0] + view.K[:2, 2]
        np.testing.assert_allclose(view.project_cam(X_cam), uv, atol=1e-9)


def test_make_crops_is_the_per_view_crop_and_validates():
    from reach.geometry.virtual import crop

    cam, image = _fisheye(), _texture(256, 256, seed=2)
    views = [chest_hand_view(cam, b, S) for b in ((100, 110, 140, 150), (40, 60, 90, 90))]
    batch = make_crops(image, cam, views)
    assert batch.shape == (2, S, S, 3) and batch.dtype == np.uint8
    for v, c in zip(views, batch):
        np.testing.assert_array_equal(c, crop(image, cam, v))
    with pytest.raises(ValueError, match="one crop size"):
        make_crops(image, cam, [views[0], chest_hand_view(cam, (100, 110, 140, 150), 32)])
    with pytest.raises(ValueError, match="does not match"):
        make_crops(image[:100], cam, views)
    with pytest.raises(ValueError, match="box_xyxy"):
        chest_hand_view(cam, (50, 50, 40, 60), S)
    with pytest.raises(ValueError, match="outside the camera"):
        chest_hand_view(cam, (-400, -400, -380, -380), S)  # far outside the lens circle


def test_kept_crop_maps_give_the_same_crops_and_wrong_ones_are_refused():
    """A caller that keeps :func:`crop_maps` (a fixed set of views of one camera) gets exactly the
    crops it would get without them, on any frame."""
    cam = _fisheye()
    views = [chest_hand_view(cam, b, S) for b in ((100, 110, 140, 150), (40, 60, 90, 90))]
    maps = crop_maps(cam, views)
    assert maps.shape == (2, S, S, 2) and maps.dtype == np.float32
    for seed in (3, 4):
        image = _texture(256, 256, seed=seed)
        np.testing.assert_array_equal(make_crops(image, cam, views, maps=maps), make_crops(image, cam, views))
    with pytest.raises(ValueError, match="maps: expected"):
        make_crops(_texture(256, 256), cam, views, maps=maps[:1])
