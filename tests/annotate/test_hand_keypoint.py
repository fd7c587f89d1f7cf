"""The hand keypoint's ratio, scored against the annotated mesh: known synthetic geometry, the
silhouettes rendered independently with OpenCV's projection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from reach.annotate.hand_keypoint import (
    SEG_CLASS,
    Silhouette,
    choose_ratio,
    room_silhouettes,
    silhouette_iou,
    silhouette_ious,
)
from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.geometry.cameras import PinholeCamera
from reach.perception import body_model as bm

CROP_HW = (96, 72)


def _look_at(eye: np.ndarray, target: np.ndarray) -> PinholeCamera:
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])  # rows: camera axes in the world (y down)
    K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])
    return PinholeCamera(width=320, height=240, K=K, dist=np.array([0.02, -0.01, 0, 0, 0]), R=R, t=-R @ eye)


def _annotated_mesh(seed: int) -> np.ndarray:
    """A posed right hand (V, 3) with its wrist at the origin, in a random world orientation."""
    layer = HandLayer(build_reach_hand("right", 0.18, 0.085), flat_hand_mean=True, dtype=torch.float64)
    rng = np.random.default_rng(seed)
    orient = torch.as_tensor(Rotation.random(random_state=seed).as_rotvec()[None])
    pose = torch.as_tensor(rng.normal(0, 0.25, (1, 45)))
    with torch.no_grad():
        return layer(orient, pose, torch.zeros(1, 10, dtype=torch.float64)).vertices[0].numpy()


def _opencv_silhouette(cam: PinholeCamera, vertices: np.ndarray) -> Silhouette:
    """The mesh's hull rasterised on the seg grid of a person crop around it, projected by OpenCV."""
    uv, _ = cv2.projectPoints(vertices, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.dist)
    uv = uv[:, 0]
    centre, half = uv.mean(0), 1.6 * np.abs(uv - uv.mean(0)).max()
    region = np.array([centre[0] - half * 0.75, centre[1] - half, centre[0] + half * 0.75, centre[1] + half])
    sx, sy = CROP_HW[1] / (region[2] - region[0]), CROP_HW[0] / (region[3] - region[1])
    crop = np.stack([(uv[:, 0] - region[0]) * sx - 0.5, (uv[:, 1] - region[1]) * sy - 0.5], 1)
    cell = (crop + 0.5) / bm.SEG_STRIDE - 0.5
    mask = np.zeros((CROP_HW[0] // bm.SEG_STRIDE, CROP_HW[1] // bm.SEG_STRIDE), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(cell * 16).astype(np.int32)), 1, cv2.LINE_8, shift=4)
    return Silhouette(cam, mask.astype(bool), region, CROP_HW)


@pytest.mark.parametrize("true_ratio", [0.65, 0.8, 0.95])
def test_the_ratio_that_puts_the_annotated_mesh_on_the_silhouettes_is_found(true_ratio):
    ratios = tuple(np.round(np.linspace(0.5, 1.0, 11), 3))
    rng = np.random.default_rng(1)
    elbows, wrists, meshes, views = [], [], [], []
    for k in range(4):
        elbow = np.array([0.0, 0.0, 1.0]) + rng.normal(0, 0.1, 3)
        wrist = elbow + np.array([0.26, 0.05, 0.02]) @ Rotation.random(random_state=k).as_matrix().T
        mesh = _annotated_mesh(k)
        at = mesh + elbow + true_ratio * (wrist - elbow)
        cams = [_look_at(np.array([2.0 * np.cos(a), 2.0 * np.sin(a), 2.2]), at.mean(0)) for a in (0.3, 2.2, 4.1)]
        elbows.append(elbow), wrists.append(wrist), meshes.append(mesh)
        views.append([_opencv_silhouette(c, at) for c in cams])
    ious = silhouette_ious(np.array(elbows), np.array(wrists), np.array(meshes), views, ratios)
    assert ious.shape == (len(ratios), 12)
    res = choose_ratio(ious, ratios)
    assert res["ratio"] == pytest.approx(true_ratio)
    assert res["views"] == 12 and max(res["iou"]) > 0.95
    best = int(np.argmax(res["iou"]))
    assert all(res["iou"][best] > v for i, v in enumerate(res["iou"]) if abs(i - best) >= 2)


def test_without_silhouettes_the_keypoint_is_the_wrist():
    ious = silhouette_ious(np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 5, 3)), [[], []], (0.5, 0.75, 1.0))
    assert ious.shape == (3, 0)
    assert choose_ratio(ious, (0.5, 0.75, 1.0)) == {
        "ratio": 1.0,
        "ratios": [0.5, 0.75, 1.0],
        "iou": [None, None, None],
        "views": 0,
    }
    empty = silhouette_ious(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 5, 3)), [], (0.5, 1.0))
    assert choose_ratio(empty, (0.5, 1.0))["ratio"] == 1.0


def test_the_ratio_pools_every_pair_it_is_given():
    """Pooled over hands and takes, each scored frame × view weighs the same: a hand scored in 2
    views cannot outvote one scored in 20."""
    few = np.array([[0.9, 0.9], [0.1, 0.1]])  # 2 pairs favour 0.6
    many = np.tile([[0.3], [0.5]], (1, 20))  # 20 pairs favour 1.0
    res = choose_ratio(np.concatenate([few, many], axis=1), (0.6, 1.0))
    assert res["ratio"] == 1.0 and res["views"] == 22
    assert res["iou"] == pytest.approx([(2 * 0.9 + 20 * 0.3) / 22, (2 * 0.1 + 20 * 0.5) / 22])
    with_nan = np.array([[np.nan, 0.4], [np.nan, 0.2]])  # a pair no candidate scored does not count
    assert choose_ratio(with_nan, (0.6, 1.0))["views"] == 1


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="silhouette_ious: expected elbow, wrist"):
        silhouette_ious(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 5, 3)), [[], []], (1.0,))


def test_a_mesh_behind_the_camera_scores_nan():
    cam = _look_at(np.array([2.0, 0.0, 1.0]), np.zeros(3))
    view = Silhouette(cam, np.ones((48, 36), bool), np.array([0.0, 0.0, 72.0, 96.0]), CROP_HW)
    assert np.isnan(silhouette_iou(np.array([[4.0, 0.0, 1.0], [4.1, 0.0, 1.0], [4.0, 0.1, 1.0]]), view))


def test_room_silhouettes_look_up_each_cameras_frame():
    seg = np.zeros((3, 4, 3), np.uint8)
    seg[0, 1, 1] = SEG_CLASS["right"]
    seg[1, 2, 2] = SEG_CLASS["left"]
    rows = {
        "frame": np.array([3, 5, 8]),
        "seg": seg,
        "region": np.array([[0.0, 0, 6, 8], [1.0, 1, 7, 9], [np.nan, 0, 6, 8]]),
    }
    cams = {"cam00": "A", "cam01": "B", "cam02": "C", "cam03": "D"}
    body2d = {"cam00": rows, "cam01": rows, "cam02": rows}  # cam03: no rows at all
    frames = {"cam00": 3, "cam01": 5, "cam02": 4, "cam03": 3}
    right = room_silhouettes("right", cams, frames, body2d, (8, 6))
    assert [v.camera for v in right] == ["A"]  # cam01's frame 5 holds a left hand only; 4 is not a row
    np.testing.assert_array_equal(right[0].region, rows["region"][0])
    assert [v.camera for v in room_silhouettes("left", cams, frames, body2d, (8, 6))] == ["B"]
    assert room_silhouettes("left", cams, {"cam00": 8, "cam01": -1}, body2d, (8, 6)) == []  # NaN region, no frame
