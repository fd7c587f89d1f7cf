"""Geometry: camera models, rotations, similarity alignment, triangulation.

Camera frame OpenCV (x right, y down, z forward); extrinsics cam_from_world (``x_cam = R x + t``);
pixels with integer coordinates at pixel centres; quaternions XYZW; 6D = first two columns of R.
Every function takes numpy arrays or torch tensors and returns the same kind.
"""

from reach.geometry.align import (
    DegenerateAlignmentError,
    RotationErrorStats,
    Similarity,
    apply_similarity,
    ate_rmse,
    paper_translation,
    rotation_errors,
    similarity_from_paper,
    umeyama,
)
from reach.geometry.cameras import (
    FisheyeCamera,
    PinholeCamera,
    distort_radtan,
    fisheye_distort,
    fisheye_max_theta,
    fisheye_theta,
    fisheye_theta_d,
    fisheye_undistort,
    radtan_max_radius,
    rays_in_reference,
    undistort_radtan,
)
from reach.geometry.rotations import (
    axis_angle_to_matrix,
    chordal_l2_mean,
    geodesic_angle,
    matrix_to_6d,
    matrix_to_axis_angle,
    matrix_to_quat,
    mirror_axis_angle,
    mirror_rotation,
    quat_to_matrix,
    sixd_to_matrix,
    weighted_rotation_average_6d,
)
from reach.geometry.triangulate import ray_distances, triangulate_pixels_dlt, triangulate_rays_dlt

__all__ = [
    "DegenerateAlignmentError",
    "FisheyeCamera",
    "PinholeCamera",
    "RotationErrorStats",
    "Similarity",
    "apply_similarity",
    "ate_rmse",
    "axis_angle_to_matrix",
    "chordal_l2_mean",
    "distort_radtan",
    "fisheye_distort",
    "fisheye_max_theta",
    "fisheye_theta",
    "fisheye_theta_d",
    "fisheye_undistort",
    "geodesic_angle",
    "matrix_to_6d",
    "matrix_to_axis_angle",
    "matrix_to_quat",
    "mirror_axis_angle",
    "mirror_rotation",
    "paper_translation",
    "quat_to_matrix",
    "radtan_max_radius",
    "ray_distances",
    "rays_in_reference",
    "rotation_errors",
    "similarity_from_paper",
    "sixd_to_matrix",
    "triangulate_pixels_dlt",
    "triangulate_rays_dlt",
    "umeyama",
    "undistort_radtan",
    "weighted_rotation_average_6d",
]
