"""Virtual pinhole cameras aimed into a camera's view: undistorted crops of fisheye frames.

A virtual camera shares the real camera's centre; it is the rotation ``R`` (virtual_from_cam)
whose optical axis is a chosen ray, and a pinhole ``K`` whose field of view covers a chosen
angle. The crop is sampled through the real camera's exact forward model (any lens, any angle,
also beyond 90° off-axis, where ``cv2.fisheye.undistortPoints`` fails), so straight world lines
are straight in the crop. Used for hand crops of the chest views (the paper's virtual camera
``R^C_i``) and for reading ceiling markers near the fisheye's edge.

An orientation ``O`` estimated in the crop (virtual frame) is ``Rᵀ · O`` in the camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from reach.geometry.cameras import FisheyeCamera, PinholeCamera


@dataclass(frozen=True)
class VirtualView:
    """``R`` (3, 3) virtual_from_cam rotation; ``K`` (3, 3) pinhole intrinsics; ``size`` pixels
    (square crop)."""

    R: npt.NDArray[np.float64]
    K: npt.NDArray[np.float64]
    size: int

    def rays_cam(self, uv: np.ndarray) -> np.ndarray:
        """Crop pixels ``(..., 2)`` → unit rays ``(..., 3)`` in the real camera's frame."""
        uv = np.asarray(uv, float)
        if uv.shape[-1:] != (2,):
            raise ValueError(f"uv: expected shape (..., 2), got {uv.shape}")
        x: npt.NDArray[np.float64] = np.stack(
            [
                (uv[..., 0] - self.K[0, 2]) / self.K[0, 0],
                (uv[..., 1] - self.K[1, 2]) / self.K[1, 1],
                np.ones(uv.shape[:-1]),
            ],
            axis=-1,
        )
        d = x @ self.R  # R^T x for row vectors
        norm: npt.NDArray[np.float64] = np.linalg.norm(d, axis=-1, keepdims=True)
        return d / norm

    def project_cam(self, X_cam: np.ndarray) -> np.ndarray:
        """Points ``(..., 3)`` in the real camera's frame → crop pixels ``(..., 2)`` (NaN behind)."""
        v = np.asarray(X_cam, float) @ self.R.T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack(
                [
                    self.K[0, 0] * v[..., 0] / v[..., 2] + self.K[0, 2],
                    self.K[1, 1] * v[..., 1] / v[..., 2] + self.K[1, 2],
                ],
                axis=-1,
            )
        return np.where(v[..., 2:3] > 0, uv, np.nan)


def aim(direction: np.ndarray, fov_deg: float, size: int, up_hint: npt.ArrayLike = (0.0, 1.0, 0.0)) -> VirtualView:
    """A square virtual camera looking along ``direction`` (3,) (real camera frame) whose full
    field of view is ``fov_deg``; its y axis is as close to ``up_hint`` (default: the real
    camera's y, image down) as the aim allows."""
    z = np.asarray(direction, float)
    if z.shape != (3,) or not np.all(np.isfinite(z)) or np.linalg.norm(z) == 0:
        raise ValueError(f"direction: expected a finite non-zero (3,) vector, got {direction}")
    if not 0 < fov_deg < 179:
        raise ValueError(f"fov_deg: expected 0 < fov < 179, got {fov_deg}")
    z = z / np.linalg.norm(z)
    y = np.asarray(up_hint, float) - np.dot(up_hint, z) * z
    if np.linalg.norm(y) < 1e-6:  # looking along the hint: any perpendicular will do
        y = np.array([1.0, 0.0, 0.0]) - z[0] * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    f = (size / 2) / np.tan(np.radians(fov_deg) / 2)
    K = np.array([[f, 0.0, (size - 1) / 2], [0.0, f, (size - 1) / 2], [0.0, 0.0, 1.0]])
    return VirtualView(R=np.stack([x, y, z]), K=K, size=int(size))


def crop(
    image: np.ndarray, camera: PinholeCamera | FisheyeCamera, view: VirtualView, interpolation: int = cv2.INTER_LINEAR
) -> np.ndarray:
    """Resample ``image`` of ``camera`` (any ``reach.geometry.cameras`` model) into ``view``.

    Pixels whose ray the real camera cannot see are black.
    """
    v, u = np.mgrid[0 : view.size, 0 : view.size].astype(float)
    rays = view.rays_cam(np.stack([u, v], axis=-1))
    uv = camera.project_cam(rays)
    maps = np.nan_to_num(uv, nan=-1.0).astype(np.float32)
    return cv2.remap(image, maps[..., 0], maps[..., 1], interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
