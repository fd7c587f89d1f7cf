"""Ceiling ArUco markers in chest fisheye frames: detection, re-reading, and camera pose (PnP).

Pipeline for one frame (``estimate_marker_pose``):

1. **Detect** on the raw fisheye image with ``cv2.aruco.ArucoDetector`` (OpenCV 5.x API,
   default parameters; see :func:`make_detector`). Detecting on a rectified image loses the
   markers near the lens' edge, so the raw image is used.
2. **Re-read** every detected marker in a virtual pinhole view aimed at it
   (:mod:`reach.geometry.virtual`) that the marker fills about half of, at ``upsample`` view
   pixels per raw pixel: straight edges again, so ArUco's quad fit and contour corner
   refinement are unbiased. On the twin's 384 px chest frames the re-read corners are 0.16
   degrees off (median of each marker's worst corner; 0.35 for raw reads).
3. **PnP** from the corner rays (camera frame, unit vectors) to the calibrated world corners:
   the rays are expressed in a frame aimed at their mean direction (so the normalised points
   of a 175-degree lens stay well-conditioned), solved with ``SOLVEPNP_SQPNP`` and refined by
   least squares on the angles between the rays and the directions to the corners. With three
   or more markers the worst marker is dropped while its angular error exceeds ``max_err_deg``
   (robust to one misread marker).
4. **Predict and re-read** (``predict=True``): with that first pose every other calibrated
   marker that should be in view is projected, and a virtual view aimed at its prediction is
   searched for it (markers too compressed near the rim to be found in step 1 are readable
   there); PnP is solved again on all reads.

Units: metres, radians inside (errors reported in pixels and degrees). Camera frame OpenCV
(x right, y down, z forward); poses are ``cam_from_world`` (4, 4): ``x_cam = R x_world + t``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from reach.geometry import virtual
from reach.geometry.cameras import FisheyeCamera

__all__ = [
    "VIEW_SIZE_RANGE",
    "PREDICT_MIN_SIDE_PX",
    "MarkerReads",
    "MarkerPose",
    "make_detector",
    "crop_view",
    "detect_markers",
    "reread_marker",
    "solve_pnp_rays",
    "predict_markers",
    "estimate_marker_pose",
]

VIEW_SIZE_RANGE = (128, 256)
"""smallest and largest side [px] of a re-read view (see :func:`reread_marker`)."""
PREDICT_MIN_SIDE_PX = 7.0
"""predicted markers with a shorter projected side are not searched for: on the twin's 384 px
chest frames 1 of 92 such re-reads succeeded (19 % at 7-10 px, 85 % above 15 px)."""


@dataclass(frozen=True)
class MarkerReads:
    """Markers read in one camera frame.

    Attributes:
        ids: ``(n,)`` int64 marker ids (unique).
        rays: ``(n, 4, 3)`` unit corner rays in the camera frame, detector order TL, TR, BR, BL.
        pixels: ``(n, 4, 2)`` the same corners as raw fisheye pixels.
    """

    ids: np.ndarray
    rays: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])


@dataclass(frozen=True)
class MarkerPose:
    """A camera pose from marker corners.

    Attributes:
        cam_from_world: ``(4, 4)`` float64, metres.
        ids: ``(n,)`` int64 ids of the markers used (the inliers).
        reproj_err_px: RMS distance [px] between the read corners and the calibrated corners
            projected through the pose and the fisheye model.
        reproj_err_deg: RMS angle [deg] between the read corner rays and the rays to the
            calibrated corners.
    """

    cam_from_world: np.ndarray
    ids: np.ndarray
    reproj_err_px: float
    reproj_err_deg: float

    @property
    def n_markers(self) -> int:
        return int(self.ids.shape[0])


def make_detector(dictionary: cv2.aruco.Dictionary, refine: bool = False) -> cv2.aruco.ArucoDetector:
    """ArUco detector for chest frames.

    ``refine=False``: the raw fisheye frame, default parameters (a lower
    ``minMarkerDistanceRate`` reports some markers twice there, as inner and outer contour).
    ``refine=True``: the virtual re-read views, with ``minMarkerDistanceRate=0.01`` (OpenCV >=
    4.12 misses markers in tight crops with the defaults) and contour-based corner refinement
    (lines fitted to the marker's edges, straight in these views): on the twin's 384 px chest
    frames each marker's worst corner ray is 0.16 degrees off (median; 0.25 at the 90th
    percentile) against 0.36 with ``CORNER_REFINE_SUBPIX``; on crisp 1024 px renders the two are
    alike (0.10 and 0.16 degrees).
    """
    params = cv2.aruco.DetectorParameters()
    if refine:
        params.minMarkerDistanceRate = 0.01
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
    return cv2.aruco.ArucoDetector(dictionary, params)


def _check_gray(gray: np.ndarray, camera: FisheyeCamera) -> None:
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f"gray: expected a (H, W) uint8 image, got shape {gray.shape} dtype {gray.dtype}")
    if gray.shape != (camera.height, camera.width):
        raise ValueError(f"gray: expected shape ({camera.height}, {camera.width}) like the camera, got {gray.shape}")


def _half_angle(rays: np.ndarray) -> tuple[np.ndarray, float]:
    """Mean direction (3,) of corner rays (4, 3) and the largest angle [deg] of a corner from it."""
    centre = rays.mean(axis=0)
    centre = centre / np.linalg.norm(centre)
    return centre, float(np.degrees(np.arccos(np.clip(rays @ centre, -1.0, 1.0)).max()))


def crop_view(gray: np.ndarray, camera: FisheyeCamera, view: virtual.VirtualView) -> np.ndarray:
    """``reach.geometry.virtual.crop`` for a fisheye camera, through ``cv2.fisheye``'s remap map
    (25x faster; equal to 1e-4 px where the view's rays are in front of the camera). Rays beyond
    the lens' edge (``camera.max_theta``) come out black, like ``virtual.crop``.

    Returns: ``(view.size, view.size)`` uint8.
    """
    n = view.size
    mx, my = cv2.fisheye.initUndistortRectifyMap(camera.K, camera.D, view.R, view.K, (n, n), cv2.CV_32FC1)
    xu = (np.arange(n) - view.K[0, 2]) / view.K[0, 0]  # normalised view coordinates of columns / rows
    yv = (np.arange(n) - view.K[1, 2]) / view.K[1, 1]
    # cos of each view ray's angle off the real camera's axis: (R^T x)_z / |x|
    z = (view.R[0, 2] * xu[None, :] + view.R[1, 2] * yv[:, None] + view.R[2, 2]) / np.sqrt(
        xu[None, :] ** 2 + yv[:, None] ** 2 + 1.0
    )
    outside = z <= np.cos(camera.max_theta)
    mx[outside] = -1.0
    my[outside] = -1.0
    return cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def reread_marker(
    gray: np.ndarray,
    camera: FisheyeCamera,
    detector: cv2.aruco.ArucoDetector,
    marker_id: int,
    direction: np.ndarray,
    half_deg: float,
    upsample: float = 4.0,
) -> np.ndarray | None:
    """Read marker ``marker_id`` in a virtual pinhole view aimed along ``direction``.

    Args:
        gray: ``(H, W)`` uint8 fisheye frame of ``camera``.
        detector: a detector with corner refinement (:func:`make_detector` ``refine=True``).
        direction: ``(3,)`` ray (camera frame) towards the marker's centre.
        half_deg: angle [deg] from ``direction`` to the marker's farthest corner; the view spans
            four times that (the marker fills about half of it), at most 120 degrees.
        upsample: view pixels per raw pixel (at the lens' centre); the view's side is kept within
            :data:`VIEW_SIZE_RANGE`. Contour refinement is off by a fraction of a *view* pixel, so
            views coarser than the frame lose accuracy (1024 px twin frames: 0.15 degrees median
            corner error in 160 px views, 0.095 in 256 px ones); in views of 320 px and more
            ArUco's thresholds (adaptive windows up to 23 px) misplace large markers (a 60 px
            marker of a 384 px frame read 1.7 degrees off).
    Returns:
        ``(4, 3)`` unit corner rays in the camera frame, or None when the marker is not found.
    """
    fov = float(min(4.0 * half_deg, 120.0))
    lo, hi = VIEW_SIZE_RANGE
    size = int(np.clip(round(upsample * camera.K[0, 0] * np.radians(fov)), lo, hi))  # raw px across ~ f * fov
    view = virtual.aim(direction, fov_deg=fov, size=size)
    corners, ids, _ = detector.detectMarkers(crop_view(gray, camera, view))
    found = _unique_detections(corners, ids).get(int(marker_id))
    return None if found is None else view.rays_cam(found)


def detect_markers(
    gray: np.ndarray,
    camera: FisheyeCamera,
    detector: cv2.aruco.ArucoDetector,
    refiner: cv2.aruco.ArucoDetector | None = None,
    known_ids: set[int] | None = None,
    upsample: float = 4.0,
) -> MarkerReads:
    """Detect markers in a raw fisheye frame and re-read each in a virtual view.

    Args:
        gray: ``(H, W)`` uint8 frame of ``camera`` (its pose is not used).
        detector: raw-image detector (:func:`make_detector`).
        refiner: refining detector for the virtual re-read; None keeps the raw reads.
        known_ids: only these ids are kept (e.g. the calibrated board); None keeps all.
        upsample: see :func:`reread_marker`.
    Returns:
        :class:`MarkerReads`. A marker with a corner beyond the lens' edge or lost in its re-read
        is left out; an id detected at two places (a misread) too, while two overlapping
        detections of one id (one marker's inner and outer contour) count once, as the larger.
    """
    _check_gray(gray, camera)
    corners, ids, _ = detector.detectMarkers(gray)
    out_ids, out_rays = [], []
    for mid, c in _unique_detections(corners, ids).items():
        if known_ids is not None and mid not in known_ids:
            continue
        rays = camera.pixel_rays_cam(c)
        if not np.isfinite(rays).all():
            continue
        if refiner is not None:
            centre, half = _half_angle(rays)
            rays = reread_marker(gray, camera, refiner, mid, centre, half, upsample)
            if rays is None:
                continue
        out_ids.append(mid)
        out_rays.append(rays)
    return _reads(camera, out_ids, out_rays)


def _unique_detections(corners, ids) -> dict[int, np.ndarray]:
    """id -> (4, 2) float64 corners of ``detectMarkers`` output, one detection per id (see
    :func:`detect_markers`)."""
    by_id: dict[int, list[np.ndarray]] = {}
    for c, mid in zip(corners, [] if ids is None else ids.ravel()):
        by_id.setdefault(int(mid), []).append(c.reshape(4, 2).astype(np.float64))
    out = {}
    for mid, quads in by_id.items():
        sizes = [float(np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1).mean()) for q in quads]
        best = quads[int(np.argmax(sizes))]
        if all(np.linalg.norm(q.mean(0) - best.mean(0)) < 0.5 * max(sizes) for q in quads):
            out[mid] = best
    return out


def _reads(camera: FisheyeCamera, ids: list[int], rays: list[np.ndarray]) -> MarkerReads:
    if not ids:
        return MarkerReads(np.zeros(0, np.int64), np.zeros((0, 4, 3)), np.zeros((0, 4, 2)))
    r = np.stack(rays)
    order = np.argsort(ids)
    r = r[order]
    return MarkerReads(np.asarray(ids, np.int64)[order], r, camera.project_cam(r))


def _aim_rotation(direction: np.ndarray) -> np.ndarray:
    """A rotation (aimed_from_cam) whose z axis is ``direction`` (3,)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _ray_residuals(x: np.ndarray, rays: np.ndarray, world: np.ndarray) -> np.ndarray:
    """(unit direction to each world point under pose x = (rotvec, t)) - ray, flattened (3N,)."""
    d = world @ Rotation.from_rotvec(x[:3]).as_matrix().T + x[3:]
    return (d / np.linalg.norm(d, axis=1, keepdims=True) - rays).ravel()


def _pnp(rays: np.ndarray, world: np.ndarray) -> np.ndarray | None:
    """cam_from_world (4, 4) from unit rays (N, 3) to world points (N, 3), N >= 4; None on failure.

    SQPnP on the normalised points of a frame aimed at the rays' mean direction, then
    Gauss-Newton on the angles between rays and directions. (Refining the reprojection error in
    the normalised plane instead, as ``cv2.solvePnPRefineLM`` does, weights a ray 75 degrees off
    the axis 200 times more than one on it, and made 1024 px poses up to 1.6 degrees worse.)
    """
    A = _aim_rotation(rays.mean(axis=0))
    r = rays @ A.T
    if (r[:, 2] <= 1e-3).any():
        return None
    img = np.ascontiguousarray(r[:, :2] / r[:, 2:3])
    obj = np.ascontiguousarray(world, dtype=np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return None
    R0 = A.T @ cv2.Rodrigues(rvec)[0]
    x0 = np.concatenate([Rotation.from_matrix(R0).as_rotvec(), A.T @ tvec.ravel()])
    x = least_squares(_ray_residuals, x0, args=(rays, world), method="lm").x
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix()
    T[:3, 3] = x[3:]
    return T


def _ray_errors_deg(T: np.ndarray, rays: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Angle [deg] between each ray (N, 3) and the direction to its world point (N, 3) under T."""
    Xc = world @ T[:3, :3].T + T[:3, 3]
    Xc /= np.linalg.norm(Xc, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((Xc * rays).sum(-1), -1.0, 1.0)))


def solve_pnp_rays(
    rays: np.ndarray,
    world: np.ndarray,
    ids: np.ndarray,
    camera: FisheyeCamera | None = None,
    max_err_deg: float = 1.0,
) -> MarkerPose | None:
    """Camera pose from marker corner rays and their calibrated world corners.

    Args:
        rays: ``(n, 4, 3)`` unit corner rays in the camera frame (n >= 1 markers).
        world: ``(n, 4, 3)`` calibrated world corners [m], same order.
        ids: ``(n,)`` marker ids.
        camera: the fisheye camera (for ``reproj_err_px``; NaN without it).
        max_err_deg: with three or more markers, the marker with the largest RMS angular error is
            dropped while that error exceeds this [deg] (and at least two markers remain).
    Returns:
        :class:`MarkerPose`, or None if the solver fails or a corner ends up behind the camera.
    """
    rays = np.asarray(rays, np.float64)
    world = np.asarray(world, np.float64)
    ids = np.asarray(ids, np.int64)
    if rays.ndim != 3 or rays.shape[1:] != (4, 3) or rays.shape[0] < 1:
        raise ValueError(f"rays: expected shape (n >= 1, 4, 3), got {rays.shape}")
    if world.shape != rays.shape:
        raise ValueError(f"world: expected shape {rays.shape} like rays, got {world.shape}")
    if ids.shape != rays.shape[:1]:
        raise ValueError(f"ids: expected shape ({rays.shape[0]},), got {ids.shape}")
    keep = np.arange(rays.shape[0])
    while True:
        T = _pnp(rays[keep].reshape(-1, 3), world[keep].reshape(-1, 3))
        if T is None:
            return None
        err = _ray_errors_deg(T, rays[keep].reshape(-1, 3), world[keep].reshape(-1, 3)).reshape(-1, 4)
        per_marker = np.sqrt((err**2).mean(axis=1))
        worst = int(np.argmax(per_marker))
        if keep.size < 3 or per_marker[worst] <= max_err_deg:
            break
        keep = np.delete(keep, worst)
    Xc = world[keep].reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
    if (np.linalg.norm(Xc, axis=1) <= 0).any() or not np.isfinite(T).all():
        return None
    px = float("nan")
    if camera is not None:
        uv = camera.project_cam(Xc)
        obs = camera.project_cam(rays[keep].reshape(-1, 3))
        px = float(np.sqrt(np.nanmean(((uv - obs) ** 2).sum(-1)))) if np.isfinite(uv).all() else float("nan")
    return MarkerPose(T, ids[keep].copy(), px, float(np.sqrt((err**2).mean())))


def predict_markers(
    cam_from_world: np.ndarray,
    camera: FisheyeCamera,
    corners: Mapping[int, np.ndarray],
    margin_deg: float = 1.0,
    min_side_px: float = 0.0,
) -> dict[int, np.ndarray]:
    """Calibrated markers whose four corners fall inside the lens circle (``margin_deg`` from its
    edge) and in the image, facing the camera, with every side of the projected quad at least
    ``min_side_px`` pixels long, under pose ``cam_from_world`` (4, 4).

    Returns: id -> ``(4, 3)`` predicted unit corner rays in the camera frame.
    """
    R, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    limit = np.cos(camera.max_theta - np.radians(margin_deg))
    out = {}
    for mid, c in corners.items():
        Xc = c @ R.T + t
        normal = np.cross(c[1] - c[0], c[0] - c[3])
        if np.dot(normal, -R.T @ t - c[0]) <= 0:  # the camera is behind the printed face
            continue
        rays = Xc / np.linalg.norm(Xc, axis=1, keepdims=True)
        if (rays[:, 2] < limit).any():
            continue
        uv = camera.project_cam(rays)
        if not camera.in_image(uv).all() or np.linalg.norm(uv - np.roll(uv, -1, axis=0), axis=1).min() < min_side_px:
            continue
        out[int(mid)] = rays
    return out


def estimate_marker_pose(
    gray: np.ndarray,
    camera: FisheyeCamera,
    corners: Mapping[int, np.ndarray],
    detector: cv2.aruco.ArucoDetector,
    refiner: cv2.aruco.ArucoDetector,
    upsample: float = 4.0,
    max_err_deg: float = 1.0,
    predict: bool = True,
) -> tuple[MarkerReads, MarkerPose | None]:
    """Read the markers of one frame and solve the camera pose (module docstring, steps 1-4).

    Args:
        gray: ``(H, W)`` uint8 fisheye frame of ``camera``.
        corners: calibrated marker id -> ``(4, 3)`` world corners [m] (``MarkerBoard.corners``).
        detector, refiner: :func:`make_detector` without / with corner refinement.
        upsample, max_err_deg: see :func:`reread_marker` and :func:`solve_pnp_rays`.
        predict: re-read the markers that the first pose predicts in view.
    Returns:
        ``(reads, pose)``: all markers read, and the pose from the inliers among them (None when
        no marker was read or PnP failed).
    """
    reads = detect_markers(gray, camera, detector, refiner, set(corners), upsample)
    if len(reads) == 0:
        return reads, None

    def solve(r: MarkerReads) -> MarkerPose | None:
        world = np.stack([corners[int(i)] for i in r.ids])
        return solve_pnp_rays(r.rays, world, r.ids, camera, max_err_deg)

    pose = solve(reads)
    if pose is None or not predict:
        return reads, pose
    ids, rays = list(reads.ids.tolist()), list(reads.rays)
    for mid, pred in predict_markers(pose.cam_from_world, camera, corners, min_side_px=PREDICT_MIN_SIDE_PX).items():
        if mid in ids:
            continue
        centre, half = _half_angle(pred)
        r = reread_marker(gray, camera, refiner, mid, centre, half, upsample)
        if r is not None:  # found in a view aimed at its prediction: within 2 half-angles of it
            ids.append(mid)
            rays.append(r)
    if len(ids) == len(reads):
        return reads, pose
    reads = _reads(camera, ids, rays)
    return reads, solve(reads) or pose
