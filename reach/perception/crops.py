"""Hand crops as virtual pinhole cameras (the paper's ``R^C_i``), for chest fisheyes and room cameras.

Every crop is a :class:`reach.geometry.virtual.VirtualView`: a pinhole camera sharing the real
camera's centre, rotated by ``R`` (virtual_from_cam) so that its optical axis is the ray through the
crop centre, with a field of view chosen from the box (paper: "a virtual camera that is
undistorted, targeted at the center of the bounding box, and has the same FoV as the longer side
of the bounding box"). The crop is sampled through the real camera's exact forward model, so the
same code serves the 175° chest fisheyes and the distorted room pinholes, and an orientation ``O``
estimated in the crop frame is ``Rᵀ · O`` in the camera frame for both
(:func:`crop_to_camera_rotation`).

Pixels: OpenCV convention (integer coordinates are pixel centres). Boxes are ``(x0, y0, x1, y1)``
in real-image pixels. Frames: OpenCV camera frames (x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from reach.geometry.virtual import VirtualView, aim

__all__ = [
    "chest_hand_view",
    "room_hand_view",
    "crop_maps",
    "make_crops",
    "crop_to_camera_rotation",
    "camera_to_crop_rotation",
]

_MAX_FOV_DEG = 178.0


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def _box_view(camera, box_xyxy, size: int, scale: float) -> VirtualView:
    """The virtual view aimed at the box centre whose FoV covers its longer side (× ``scale``).

    The FoV is ``scale`` × twice the larger of the two angles between the centre ray and the rays
    through the ends of the box's longer side (through the centre): for a symmetric lens this is the
    angle the longer side subtends, and off-axis in a fisheye it still covers both ends.
    """
    box = np.asarray(box_xyxy, float)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= box[0] or box[3] <= box[1]:
        raise ValueError(f"box_xyxy: expected finite (x0, y0, x1, y1) with x1 > x0 and y1 > y0, got {box_xyxy}")
    if not (isinstance(size, (int, np.integer)) and size >= 2):
        raise ValueError(f"size: expected an integer crop size >= 2 px, got {size!r}")
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale: expected a positive finite FoV factor, got {scale!r}")
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    if box[2] - box[0] >= box[3] - box[1]:
        ends = [[box[0], cy], [box[2], cy]]
    else:
        ends = [[cx, box[1]], [cx, box[3]]]
    rays = np.asarray(camera.pixel_rays_cam(np.array([[cx, cy], *ends])), float)
    if not np.all(np.isfinite(rays[0])):
        raise ValueError(
            f"box_xyxy: the box centre ({cx:.1f}, {cy:.1f}) px is outside the camera's valid field of view"
        )
    half = [_angle(rays[0], r) for r in rays[1:] if np.all(np.isfinite(r))]
    if not half:
        raise ValueError(f"box_xyxy: both ends of the box {box.tolist()} are outside the camera's valid field of view")
    fov = min(np.degrees(2 * max(half)) * scale, _MAX_FOV_DEG)
    return aim(rays[0], fov, int(size))


def chest_hand_view(fisheye_cam, box_xyxy, size: int, scale: float = 1.0) -> VirtualView:
    """Virtual pinhole view of a hand box in a chest fisheye frame.

    Args:
        fisheye_cam: the chest camera (``reach.geometry.cameras.FisheyeCamera``; any camera model
            of that module works).
        box_xyxy: ``(4,)`` hand box ``(x0, y0, x1, y1)`` in fisheye pixels.
        size: crop side in pixels (square).
        scale: FoV factor applied to the angle the box's longer side subtends (> 1 adds context).
    Returns:
        :class:`VirtualView` aimed at the ray through the box centre, ``size`` × ``size`` px, its y
        axis as close to the camera's y (image down) as the aim allows. FoV capped at 178°.
    Raises:
        ValueError: malformed box/size/scale, or the box centre outside the lens.
    """
    return _box_view(fisheye_cam, box_xyxy, size, scale)


def room_hand_view(pinhole_cam, center_px, side_px: float, size: int) -> VirtualView:
    """Virtual pinhole view of a square region of a room camera frame.

    Args:
        pinhole_cam: the room camera (``reach.geometry.cameras.PinholeCamera`` with distortion).
        center_px: ``(2,)`` region centre ``(u, v)`` in (distorted) image pixels.
        side_px: side of the square region in image pixels (REACH tokens: half the person's
            projected height).
        size: crop side in pixels.
    Returns:
        :class:`VirtualView` aimed at the ray through ``center_px`` whose FoV is the angle the
        region's side subtends there (same rule as :func:`chest_hand_view`), undistorted.
    """
    c = np.asarray(center_px, float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"center_px: expected a finite (2,) pixel, got {center_px}")
    if not (np.isfinite(side_px) and side_px > 0):
        raise ValueError(f"side_px: expected a positive region side in pixels, got {side_px!r}")
    h = side_px / 2
    return _box_view(pinhole_cam, (c[0] - h, c[1] - h, c[0] + h, c[1] + h), size, 1.0)


def crop_maps(camera, views: Sequence[VirtualView]) -> np.ndarray:
    """``(N, S, S, 2)`` float32 ``cv2.remap`` maps: for each crop pixel of the N ``views`` (all of
    size S), the real-image pixel of ``camera`` its ray falls on (-1 where the camera cannot see
    it). They depend on the camera and the views only, so a fixed set of views of one camera
    (:func:`reach.perception.backends.fisheye_tiles`) computes them once."""
    views = list(views)
    sizes = {v.size for v in views}
    if len(sizes) != 1:
        raise ValueError(f"views: expected one crop size, got sizes {sorted(sizes)}")
    s = sizes.pop()
    v, u = np.mgrid[0:s, 0:s].astype(float)
    uv = np.stack([u, v], axis=-1)
    rays = np.stack([view.rays_cam(uv) for view in views])  # (N, S, S, 3)
    return np.nan_to_num(np.asarray(camera.project_cam(rays)), nan=-1.0).astype(np.float32)


def make_crops(
    image: np.ndarray,
    camera,
    views: Sequence[VirtualView],
    interpolation: int = cv2.INTER_LINEAR,
    maps: np.ndarray | None = None,
) -> np.ndarray:
    """Resample one image into several virtual views of the same size.

    Args:
        image: ``(H, W, 3)`` uint8 frame of ``camera`` (BGR as decoded).
        camera: its ``reach.geometry.cameras`` model (pose irrelevant: views live in its frame).
        views: N views, all with the same ``size`` S.
        maps: :func:`crop_maps` of ``camera`` and ``views`` when the caller keeps them (computed
            here otherwise).
    Returns:
        ``(N, S, S, 3)`` uint8; pixels whose ray the camera cannot see are black. Identical to
        :func:`reach.geometry.virtual.crop` per view (one projection call for all views).
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"image: expected (H, W, 3) uint8, got {img.shape} {img.dtype}")
    if (img.shape[1], img.shape[0]) != (camera.width, camera.height):
        raise ValueError(
            f"image: {img.shape[1]}x{img.shape[0]} does not match the camera's {camera.width}x{camera.height}"
        )
    views = list(views)
    if not views:
        return np.zeros((0, 0, 0, 3), np.uint8)
    if maps is None:
        maps = crop_maps(camera, views)
    if maps.shape[:3] != (len(views), views[0].size, views[0].size):
        raise ValueError(f"maps: expected ({len(views)}, {views[0].size}, {views[0].size}, 2), got {maps.shape}")
    out = np.empty((*maps.shape[:3], 3), np.uint8)
    for i in range(len(views)):
        out[i] = cv2.remap(
            img, maps[i, ..., 0], maps[i, ..., 1], interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
    return out


def crop_to_camera_rotation(view: VirtualView, O_crop: np.ndarray) -> np.ndarray:
    """Orientation ``(..., 3, 3)`` in the crop's (virtual) frame → real camera frame: ``Rᵀ · O``."""
    O = np.asarray(O_crop, float)
    if O.shape[-2:] != (3, 3):
        raise ValueError(f"O_crop: expected shape (..., 3, 3), got {O.shape}")
    return view.R.T @ O


def camera_to_crop_rotation(view: VirtualView, O_cam: np.ndarray) -> np.ndarray:
    """Orientation ``(..., 3, 3)`` in the real camera frame → crop frame: ``R · O``."""
    O = np.asarray(O_cam, float)
    if O.shape[-2:] != (3, 3):
        raise ValueError(f"O_cam: expected shape (..., 3, 3), got {O.shape}")
    return view.R @ O
