"""Chest fisheye camera trajectories in the world frame (``reach chest-pose``).

The paper (appendix "Camera Pose Estimation by Markers and SLAM") combines two trajectories per
chest camera: marker poses ``P^M_i`` from the calibrated ceiling ArUco markers (accurate in the
world frame but noisy, and missing when markers are occluded or the person bends), and a dense
SLAM trajectory ``P^S_i`` (smooth, robust to occlusion, but in its own frame and scale). Here
ORB-SLAM3 is replaced by pycolmap incremental SfM on the chest frames. Per camera:

1. **Markers** on every frame (:func:`reach.annotate.markers.estimate_marker_pose`): reads
   (unit corner rays) and a PnP pose where one solves.
2. **SfM** on every ``keyframe_stride``-th frame and the last — and every frame with a marker
   pose where those hold fewer than ``min_align_frames`` (the alignment's seeds: a camera that
   sees the markers on a few frames only needs those registered): SIFT (CPU), sequential
   matching (loop detection off), incremental mapping with the calibrated ``OPENCV_FISHEYE``
   intrinsics held fixed and relaxed registration thresholds; a second, denser pass around
   keyframes that stay unregistered. SfM may split into several models; each is aligned on
   its own. **Tracking** (``track_frames``): every other frame between two registered keyframes
   is localised in the map (PnP on its SIFT matches to their 3D points, :func:`_localise`), as
   a SLAM system tracks every frame; on the twin the slerp between keyframes is off by 0.5
   degrees (median) on those frames, the localised poses by as little as the keyframes.
3. **Alignment** of each model to the world, the paper's
   ``argmin_{R,t,s} sum_i |t^M_i - s (R t^S_i + t)|^2`` with ``P_i = (R R^S_i, s (R t^S_i + t))``
   (``t^M``, ``t^S``: camera centres; ``R^S_i``: camera-to-world rotations), i.e. Umeyama's
   ``t' = s t`` (:func:`reach.geometry.align.paper_translation`). Solved robustly in two steps:
   an initial estimate with outlier rejection (rotation from the marker/SfM orientation pairs,
   scale and translation from the centres), then a refinement of the 7 parameters that
   minimises the angular error of *every marker corner read* in the model's frames through the
   aligned SfM poses (robust soft-L1 loss). Why not Umeyama on the centres alone: a walking
   take's chest trajectory is nearly a line (principal spreads 5.9 : 0.09 : 0.05 m on the twin),
   which leaves the rotation about it undetermined — 2.2 degrees off on ``take_s01_00`` with
   exact centres. The orientations and the corner rays pin it down (0.07 degrees). Umeyama still
   measures the SfM trajectory's shape (``trajectory_errors``' ``ate_sim3_mm``).
4. **Pose graph** (``pose_graph=True``, beyond the paper): a rigid similarity cannot undo SfM
   drift, so every aligned keyframe pose is then refined against its marker rays while
   consecutive keyframes keep the SfM relative motion (:func:`refine_pose_graph`); the tracked
   frames follow the corrections of the keyframes around them (:func:`carry_corrections`). On the twin's
   20 chest videos (keyframes): mean ATE 11.8 -> 9.3 mm, worst 41 -> 19 mm (the sofa take, whose
   SfM orientation drifts by 0.7 degrees between the stretches that see markers). Before it, the
   aligned keyframes that their own frame's markers contradict are dropped
   (:func:`drop_contradicted`: a model whose tail broke off passes the median test of step 3),
   and a graph that fits the markers worse than the rigid alignment is discarded.
5. **Fusion** into one pose per video frame, with a ``source``:
   ``sfm`` (registered keyframe or tracked frame of an aligned model), ``interp`` (slerp of the rotation and
   linear interpolation of the centre between the nearest posed frames, at most
   ``max_interp_gap`` frames apart; SfM neighbours first), ``pnp`` (marker pose with at least
   ``min_pnp_markers`` markers, used where SfM does not reach) or ``none`` (NaN pose).
6. **Rig** (``rig_fill``, beyond the paper): a frame that steps 1-5 leave unposed takes the
   other chest camera's pose at the same instant through the calibrated rig ``right_from_left``
   (:func:`fill_from_rig`; source ``rig``) — one camera may face a wall or the fridge while
   the other sees the ceiling. The two cameras run on their own clocks (different start times
   and dropped frames), so frame ``k`` of the left video is not frame ``k`` of the right one: the
   rig applies on the synchronised time base of ``reach sync``, and only across gaps of the
   other camera's trajectory of at most ``max_interp_gap`` frames.

Outputs of :func:`run_chest_pose` per take: ``<out>/<take_id>/poses/`` (shards, one row per
frame of both chest videos; columns in :data:`reach.artifacts.chest_pose.POSE_COLUMNS`) and ``<out>/<take_id>/summary.json``.
Units: metres, radians, seconds inside; degrees/pixels/millimetres in the summary.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation, Slerp

from reach.annotate.markers import MarkerPose, MarkerReads, estimate_marker_pose, make_detector
from reach.geometry.align import ate_rmse, umeyama
from reach.geometry.rotations import chordal_l2_mean, geodesic_angle
from reach.io.capture import ChestCameraCalib, MarkerBoard
from reach.io.errors import CaptureError
from reach.io.video import iter_frames
from reach.params import ChestPoseParams

__all__ = [
    "SOURCES",
    "ChestPoseParams",
    "ModelAlignment",
    "ChestTrajectory",
    "read_gray_frames",
    "keyframe_indices",
    "sfm_trajectories",
    "align_model",
    "refine_pose_graph",
    "drop_contradicted",
    "fuse_trajectory",
    "pose_at",
    "trajectory_errors",
    "estimate_chest_trajectory",
    "carry_corrections",
    "fill_from_rig",
    "marker_gap_s",
]

log = logging.getLogger(__name__)

SOURCES = ("sfm", "interp", "pnp", "rig", "none")


@dataclass(frozen=True)
class ModelAlignment:
    """One SfM model aligned to the world: ``x_world = s R x_sfm + t`` (Umeyama form; the paper's
    translation is ``t / s``).

    Attributes:
        s, R (3, 3), t (3,) [m]: the similarity.
        n_frames: frames with a marker pose that seeded it; n_reads: marker reads in the refinement
            (inliers); rms_deg: their RMS corner angle error [deg]; centre_rms_m: RMS distance
            between the aligned SfM centres and the marker PnP centres [m].
    """

    s: float
    R: np.ndarray
    t: np.ndarray
    n_frames: int
    n_reads: int
    rms_deg: float
    centre_rms_m: float

    def apply(self, sfm_cam_from_world: np.ndarray) -> np.ndarray:
        """World cam_from_world ``(..., 4, 4)`` from SfM cam_from_world ``(..., 4, 4)``: rotation
        ``R^S R^T``, centre ``s R c^S + t``."""
        T = np.asarray(sfm_cam_from_world, np.float64)
        return _compose(self.R @ np.swapaxes(T[..., :3, :3], -1, -2), self.s * _centres(T) @ self.R.T + self.t)


class CameraNotPosed(CaptureError):
    """A chest video that cannot be posed at all (no markers seen, or no frame posed). The stage
    records such a camera as failed (all poses NaN, ``status: failed`` with the reason in the
    summary) and goes on: the person may have looked down for a whole short take."""


@dataclass
class ChestTrajectory:
    """Per-frame result for one chest video (arrays of length N = frame count).

    Attributes:
        cam_from_world: ``(N, 4, 4)`` (NaN where ``source == "none"``); source: ``(N,)`` str;
        sfm_model: ``(N,)`` int64 model index or -1; n_markers: ``(N,)``; reproj_err_px,
        marker_err_deg: ``(N,)`` final-pose error against the frame's marker reads (NaN: none);
        summary: JSON-able dict (counts per source, SfM models, alignments, timings).
    """

    cam_from_world: np.ndarray
    source: np.ndarray
    sfm_model: np.ndarray
    n_markers: np.ndarray
    reproj_err_px: np.ndarray
    marker_err_deg: np.ndarray
    summary: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# small pose helpers


def _centres(T: np.ndarray) -> np.ndarray:
    """Camera centres ``(..., 3)`` of cam_from_world ``(..., 4, 4)``."""
    return -np.einsum("...ji,...j->...i", T[..., :3, :3], T[..., :3, 3])


def _compose(R_wc: np.ndarray, c: np.ndarray) -> np.ndarray:
    """cam_from_world ``(..., 4, 4)`` from camera-to-world rotations ``(..., 3, 3)`` and centres ``(..., 3)``."""
    out = np.zeros(R_wc.shape[:-2] + (4, 4))
    R_cw = np.swapaxes(R_wc, -1, -2)
    out[..., :3, :3] = R_cw
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R_cw, c)
    out[..., 3, 3] = 1.0
    return out


def _check_poses(poses: np.ndarray, name: str) -> np.ndarray:
    poses = np.asarray(poses, np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"{name}: expected shape (N, 4, 4), got {poses.shape}")
    return poses


def pose_at(poses: np.ndarray, times: np.ndarray, query: np.ndarray, max_gap: float | None = None) -> np.ndarray:
    """Interpolate cam_from_world poses at query times: slerp of the rotation and linear
    interpolation of the camera centre between the two bracketing samples with a finite pose.

    Args:
        poses: ``(N, 4, 4)`` cam_from_world [m]; rows with NaN are ignored.
        times: ``(N,)`` strictly increasing sample times [s] (e.g. ``t_ref = A k / fps + B``).
        query: ``(M,)`` times [s].
        max_gap: bracketing samples farther apart than this [s] give NaN (None: no limit).
    Returns:
        ``(M, 4, 4)``; NaN outside the span of the finite samples or across a too-long gap. A
        query equal to a sample time returns that sample exactly.
    """
    poses = _check_poses(poses, "poses")
    times = np.asarray(times, np.float64)
    query = np.asarray(query, np.float64)
    if times.shape != (poses.shape[0],):
        raise ValueError(f"times: expected shape ({poses.shape[0]},) like poses, got {times.shape}")
    if query.ndim != 1:
        raise ValueError(f"query: expected shape (M,), got {query.shape}")
    if times.size > 1 and not (np.diff(times) > 0).all():
        raise ValueError("times: expected strictly increasing sample times")
    ok = np.isfinite(poses).all(axis=(1, 2)) & np.isfinite(times)
    out = np.full((query.shape[0], 4, 4), np.nan)
    P, tt = poses[ok], times[ok]
    if P.shape[0] == 0:
        return out
    hi = np.searchsorted(tt, query, side="left")
    exact = (hi < tt.size) & (tt[np.minimum(hi, tt.size - 1)] == query)
    out[exact] = P[hi[exact]]
    inside = ~exact & (hi > 0) & (hi < tt.size) & np.isfinite(query)
    if max_gap is not None:
        gap = tt[np.minimum(hi, tt.size - 1)] - tt[np.maximum(hi - 1, 0)]
        inside &= gap <= max_gap
    if not inside.any() or P.shape[0] < 2:
        return out
    R_wc = np.swapaxes(P[:, :3, :3], -1, -2)
    slerp = Slerp(tt, Rotation.from_matrix(R_wc))
    q = query[inside]
    i1 = hi[inside]
    w = (q - tt[i1 - 1]) / (tt[i1] - tt[i1 - 1])
    C = _centres(P)
    c = (1 - w)[:, None] * C[i1 - 1] + w[:, None] * C[i1]
    out[inside] = _compose(slerp(q).as_matrix(), c)
    return out


def trajectory_errors(est: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Accuracy of an estimated chest trajectory against the truth (evaluation only).

    Args:
        est, truth: ``(N, 4, 4)`` cam_from_world [m] of the same frames; frames where either is
            NaN are left out.
    Returns:
        ``ate_mm``: RMSE of the camera centres, no re-alignment [mm]; ``rot_deg_median`` /
        ``rot_deg_mean``: geodesic angle between the rotations [deg]; ``ate_sim3_mm``: ATE after
        the best similarity of the centres (Umeyama, evo's ``-as``; NaN when the centres are
        degenerate), i.e. the trajectory's shape error alone; ``n``: frames compared.
    """
    est = _check_poses(est, "est")
    truth = _check_poses(truth, "truth")
    if est.shape != truth.shape:
        raise ValueError(f"est, truth: shapes differ, {est.shape} vs {truth.shape}")
    ok = np.isfinite(est).all(axis=(1, 2)) & np.isfinite(truth).all(axis=(1, 2))
    nan = float("nan")
    if not ok.any():
        return {"ate_mm": nan, "rot_deg_median": nan, "rot_deg_mean": nan, "ate_sim3_mm": nan, "n": 0}
    E, T = est[ok], truth[ok]
    ce, ct = _centres(E), _centres(T)
    ang = np.degrees(geodesic_angle(E[:, :3, :3], T[:, :3, :3]))
    sim = umeyama(ce, ct, on_degenerate="nan") if ce.shape[0] >= 3 else None
    ate_sim3 = nan if sim is None or not np.isfinite(sim.s) else float(ate_rmse(sim.apply(ce), ct)) * 1000
    return {
        "ate_mm": float(ate_rmse(ce, ct)) * 1000,
        "rot_deg_median": float(np.median(ang)),
        "rot_deg_mean": float(np.mean(ang)),
        "ate_sim3_mm": ate_sim3,
        "n": int(ok.sum()),
    }


# --------------------------------------------------------------------------------------------
# frames and SfM


def read_gray_frames(video: str | PathLike[str]) -> np.ndarray:
    """All frames of ``video`` as grayscale ``(N, H, W)`` uint8.

    Raises:
        CaptureError: the video cannot be opened, decodes no frame, or a frame fails to decode.
    """
    frames = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for _, f in iter_frames(video)]
    if not frames:
        raise CaptureError(video, "video has no decodable frames")
    return np.stack(frames)


def keyframe_indices(n_frames: int, stride: int) -> np.ndarray:
    """Every ``stride``-th frame from 0, plus the last frame: ``(K,)`` int64 ascending."""
    if n_frames < 1 or stride < 1:
        raise ValueError(f"n_frames, stride: expected >= 1, got {n_frames}, {stride}")
    idx = np.arange(0, n_frames, stride, dtype=np.int64)
    return idx if idx[-1] == n_frames - 1 else np.append(idx, n_frames - 1)


@contextlib.contextmanager
def _quiet_colmap():
    import pycolmap

    old = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 2  # errors only (COLMAP logs every step at INFO)
    try:
        yield
    finally:
        pycolmap.logging.minloglevel = old


def sfm_trajectories(
    frames: np.ndarray,
    keyframes: np.ndarray,
    calib: ChestCameraCalib,
    opts: ChestPoseParams,
    track: np.ndarray | None = None,
    features: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[dict[int, np.ndarray]]:
    """pycolmap incremental SfM on ``frames[keyframes]`` (CPU, one thread), and the frames of
    ``track`` localised in its maps (:func:`_localise`).

    Args:
        frames: ``(N, H, W)`` uint8 grayscale chest frames.
        keyframes: ``(K,)`` frame indices to reconstruct.
        calib: the camera's calibrated Kannala-Brandt intrinsics (held fixed as ``OPENCV_FISHEYE``;
            COLMAP puts pixel centres at +0.5, so ``cx, cy`` are shifted by half a pixel).
        track: ``(M,)`` other frame indices to localise, or None.
        features: frame index -> its :func:`_features`, read and filled here: a second pass over
            the same frames reuses the first pass's extraction (None: a cache of this call's own).
    Returns:
        One dict per reconstructed model, largest first: frame index -> ``(4, 4)`` cam_from_world
        in that model's own frame and scale (its registered keyframes and the tracked frames it
        localised). Empty when mapping finds no model.
    """
    import pycolmap

    K, D = calib.K, calib.D
    h, w = frames.shape[1:]
    cam = calib.to_camera()
    v, u = np.mgrid[0:h, 0:w]
    z = cam.pixel_rays_cam(np.stack([u, v], -1).astype(np.float64))[..., 2]
    mask = np.nan_to_num(z, nan=-2.0) >= math.cos(cam.max_theta - math.radians(opts.lens_margin_deg))
    with tempfile.TemporaryDirectory(prefix="reach-sfm-") as tmp, _quiet_colmap():
        root = Path(tmp)
        images = root / "images"
        images.mkdir()
        names = {}
        for k in keyframes:
            name = f"{int(k):06d}.pgm"
            cv2.imwrite(str(images / name), frames[int(k)])
            names[name] = int(k)
        cv2.imwrite(str(root / "mask.pgm"), mask.astype(np.uint8) * 255)
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "OPENCV_FISHEYE"
        reader.camera_params = ",".join(repr(float(x)) for x in (K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5, *D))
        reader.camera_mask_path = str(root / "mask.pgm")
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.num_threads = 1
        extraction.sift.max_num_features = opts.max_features
        extraction.sift.first_octave = 0  # no 2x upsampling: 2x faster, same registration on 384 px frames
        db = root / "database.db"
        pycolmap.extract_features(
            db,
            images,
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        matching = pycolmap.FeatureMatchingOptions()
        matching.num_threads = 1
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = opts.overlap
        pairing.quadratic_overlap = False
        pairing.loop_detection = False
        verify = pycolmap.TwoViewGeometryOptions()
        # no stationary-match filter: it also drops every match of a camera that stands still
        # (bending over a table), which then never registers; the wearer's own body is rejected by
        # RANSAC instead
        verify.ransac.random_seed = opts.seed
        pycolmap.match_sequential(
            db,
            matching_options=matching,
            pairing_options=pairing,
            verification_options=verify,
            device=pycolmap.Device.cpu,
        )
        mapping = pycolmap.IncrementalPipelineOptions()
        mapping.num_threads = 1
        mapping.random_seed = opts.seed
        mapping.min_model_size = 3
        mapping.ba_refine_focal_length = False
        mapping.ba_refine_principal_point = False
        mapping.ba_refine_extra_params = False
        mapping.mapper.abs_pose_refine_focal_length = False
        mapping.mapper.abs_pose_refine_extra_params = False
        mapping.mapper.init_min_tri_angle = opts.init_min_tri_angle_deg
        # register with fewer 2D-3D inliers than COLMAP's defaults (30, 25 %, 15 matches): a
        # chest camera turning down to a table keeps only ~20 matches to the frames before
        mapping.min_num_matches = 10
        mapping.mapper.abs_pose_min_num_inliers = 12
        mapping.mapper.abs_pose_min_inlier_ratio = 0.1
        # one bundle-adjustment pass per step, capped: mapping 2.6x faster, same trajectories (+-0.8 mm)
        mapping.ba_global_max_refinements = 1
        mapping.ba_local_max_refinements = 1
        mapping.ba_global_max_num_iterations = 25
        mapping.ba_local_max_num_iterations = 15
        (root / "sparse").mkdir()
        recs = pycolmap.incremental_mapping(db, images, root / "sparse", options=mapping)
        models = []
        cache = {} if features is None else features
        for rec in recs.values():
            poses = {names[im.name]: _pose_of(im) for im in rec.images.values() if im.has_pose}
            if poses and track is not None and len(track):
                todo = [int(f) for f in track if int(f) not in cache]
                if todo:
                    extractor = pycolmap.FeatureExtractor.create(extraction, device=pycolmap.Device.cpu)
                    cache.update({f: _features(extractor, frames[f], mask) for f in todo})
                database = pycolmap.Database.open(db)
                try:
                    poses |= _localise(rec, database, names, {int(f): cache[int(f)] for f in track}, opts)
                finally:
                    database.close()
            if poses:
                models.append(poses)
    return sorted(models, key=len, reverse=True)


#: Tracking (:func:`_localise`): SIFT ratio test, the inliers a localised frame needs (count and
#: share of its 2D-3D matches), the RANSAC threshold [px], and the largest rotation [deg] by which
#: its pose may differ from the slerp of the keyframes around it.
TRACK_RATIO, TRACK_MIN_INLIERS, TRACK_MIN_INLIER_SHARE, TRACK_MAX_ERROR_PX, TRACK_MAX_TURN_DEG = 0.8, 20, 0.25, 4.0, 5.0


def _features(extractor, gray: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SIFT keypoints ``(P, 2)`` (COLMAP pixel convention, centres at +0.5) inside the lens
    ``mask (H, W)`` and their unit descriptors ``(P, 128)`` float32."""
    kps, desc = extractor.extract_from_uint8_array(np.ascontiguousarray(gray))
    xy = np.array([(k.x, k.y) for k in kps], np.float64).reshape(-1, 2)
    d = desc.data.astype(np.float32)
    h, w = mask.shape
    inside = mask[np.clip(xy[:, 1].astype(int), 0, h - 1), np.clip(xy[:, 0].astype(int), 0, w - 1)]
    d = d[inside] / np.maximum(np.linalg.norm(d[inside], axis=1, keepdims=True), 1e-9)
    return xy[inside], d


def _localise(
    rec, db, names: Mapping[str, int], features: Mapping[int, tuple[np.ndarray, np.ndarray]], opts: ChestPoseParams
) -> dict[int, np.ndarray]:
    """Track frames in one SfM map, as a SLAM system tracks every frame against its keyframes:
    each frame of ``features`` (frame -> its :func:`_features`) between two registered keyframes
    is matched (ratio test) to the 3D-point keypoints of the two keyframes before and after it,
    and posed by LO-RANSAC PnP + refinement on the map's fixed camera (``pycolmap``). A frame is
    kept with at least ``TRACK_MIN_INLIERS`` inliers making ``TRACK_MIN_INLIER_SHARE`` of its
    matches, and a rotation within ``TRACK_MAX_TURN_DEG`` of the keyframes' slerp.

    Why: between keyframes ``keyframe_stride`` frames apart a swaying chest turns by up to 8
    degrees per frame, and the slerp of the keyframes is off by 0.5 degrees (median) on the
    frames between them, 1.5 at worst, where the keyframes themselves are within 0.2.

    Returns:
        frame -> ``(4, 4)`` cam_from_world in the map's frame, for the frames localised.
    """
    import pycolmap

    kf = {names[im.name]: im for im in rec.images.values() if im.has_pose}
    order = np.array(sorted(kf), np.int64)
    if order.size < 2:
        return {}
    camera = rec.cameras[next(iter(kf.values())).camera_id]
    key_desc: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    est = pycolmap.AbsolutePoseEstimationOptions()
    est.ransac.max_error = TRACK_MAX_ERROR_PX
    est.ransac.random_seed = opts.seed
    ref = pycolmap.AbsolutePoseRefinementOptions()
    ref.refine_focal_length = False
    ref.refine_extra_params = False
    out: dict[int, np.ndarray] = {}
    for f, (xy, desc) in features.items():
        i = int(np.searchsorted(order, f))
        if i == 0 or i == order.size or f in kf:
            continue  # localise between keyframes only: outside them a map barely reaches
        p2, p3 = [], []
        used: set[int] = set()
        for k in order[max(i - 2, 0) : i + 2]:
            if int(k) not in key_desc:
                im = kf[int(k)]
                has = np.array([p.has_point3D() for p in im.points2D], bool)
                d = db.read_descriptors(im.image_id).data.astype(np.float32)[has]
                d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
                xyz = np.array([rec.points3D[p.point3D_id].xyz for p, h in zip(im.points2D, has) if h]).reshape(-1, 3)
                key_desc[int(k)] = (d, xyz)
            d, xyz = key_desc[int(k)]
            if len(d) < 2 or len(desc) < 2:
                continue
            for m, n in matcher.knnMatch(desc, d, k=2):
                if m.distance < TRACK_RATIO * n.distance and m.queryIdx not in used:
                    used.add(m.queryIdx)
                    p2.append(xy[m.queryIdx])
                    p3.append(xyz[m.trainIdx])
        if len(p2) < TRACK_MIN_INLIERS:
            continue
        res = pycolmap.estimate_and_refine_absolute_pose(np.array(p2), np.array(p3), camera, est, ref)
        if res is None or res["num_inliers"] < max(TRACK_MIN_INLIERS, TRACK_MIN_INLIER_SHARE * len(p2)):
            continue
        T = np.eye(4)
        T[:3, :] = res["cam_from_world"].matrix()
        a, b = (_pose_of(kf[int(order[j])]) for j in (i - 1, i))
        expect = pose_at(np.stack([a, b]), order[i - 1 : i + 1].astype(np.float64), np.array([float(f)]))[0]
        if np.degrees(geodesic_angle(T[:3, :3], expect[:3, :3])) <= TRACK_MAX_TURN_DEG:
            out[int(f)] = T
    return out


def _pose_of(image) -> np.ndarray:
    T = np.eye(4)
    T[:3, :] = image.cam_from_world().matrix()
    return T


# --------------------------------------------------------------------------------------------
# alignment


def _ray_residuals(
    x: np.ndarray, R0: np.ndarray, Rs: np.ndarray, cs: np.ndarray, rays: np.ndarray, world: np.ndarray
) -> np.ndarray:
    """Residuals (unit predicted ray - read ray) of every corner; x = (rotvec delta, log s, t)."""
    R = Rotation.from_rotvec(x[:3]).as_matrix() @ R0
    s, t = math.exp(x[3]), x[4:7]
    c = s * cs @ R.T + t  # (F, 3) aligned centres
    R_cw = Rs @ R.T  # (F, 3, 3)
    d = np.einsum("fij,fkj->fki", R_cw, world - c[:, None, :])  # (F, 4, 3)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return (d - rays).ravel()


def align_model(
    sfm: Mapping[int, np.ndarray],
    reads: Sequence[MarkerReads],
    marker_poses: Sequence[MarkerPose | None],
    corners: Mapping[int, np.ndarray],
    opts: ChestPoseParams,
) -> ModelAlignment | None:
    """Similarity taking one SfM model to the world (module docstring, step 3).

    Args:
        sfm: frame -> ``(4, 4)`` SfM cam_from_world (one model).
        reads, marker_poses: per video frame, the marker reads and the marker PnP pose (or None).
        corners: calibrated marker id -> ``(4, 3)`` world corners [m].
    Returns:
        :class:`ModelAlignment`, or None when fewer than ``opts.min_align_frames`` of the model's
        frames have a marker pose with ``opts.min_pnp_markers`` markers, the scale is not
        determined, or the aligned model disagrees with the marker poses by more than
        ``opts.max_model_disagreement_m``.
    """
    frames = np.array(sorted(sfm), dtype=np.int64)
    S = np.stack([sfm[int(f)] for f in frames])
    Rs, cs = S[:, :3, :3], _centres(S)
    seeds = [
        i
        for i, f in enumerate(frames)
        if marker_poses[f] is not None and marker_poses[f].n_markers >= opts.min_pnp_markers
    ]
    if len(seeds) < opts.min_align_frames:
        return None
    M = np.stack([marker_poses[frames[i]].cam_from_world for i in seeds])
    cm = _centres(M)
    # initial rotation: robust mean of R^M_wc (R^S_wc)^T = (R^M)^T R^S over the seed frames
    Q = np.swapaxes(M[:, :3, :3], -1, -2) @ Rs[seeds]
    keep = np.ones(len(seeds), bool)
    for _ in range(3):
        R0 = chordal_l2_mean(Q[keep])
        dev = np.degrees(geodesic_angle(np.broadcast_to(R0, Q.shape), Q))
        keep = dev <= max(3.0 * float(np.median(dev)), 2.0 * opts.max_marker_err_deg)
    # initial scale and translation with R0 fixed: cm ~ s R0 cs + t, trimmed
    a = cs[seeds] @ R0.T
    for _ in range(3):
        am, bm = a[keep].mean(0), cm[keep].mean(0)
        var = float(((a[keep] - am) ** 2).sum())
        if var <= 1e-12:
            return None
        s0 = float(((cm[keep] - bm) * (a[keep] - am)).sum()) / var
        if not s0 > 0:
            return None
        t0 = bm - s0 * am
        res = np.linalg.norm(cm - (s0 * a + t0), axis=1)
        keep = res <= max(3.0 * 1.4826 * float(np.median(res[keep])), 0.05)
        if keep.sum() < opts.min_align_frames:
            return None
    # refinement on every marker corner read in the model's frames
    rf = [(i, j) for i, f in enumerate(frames) for j in range(len(reads[f]))]
    if not rf:
        return None
    fi = np.array([i for i, _ in rf])
    rays = np.stack([reads[frames[i]].rays[j] for i, j in rf])
    world = np.stack([corners[int(reads[frames[i]].ids[j])] for i, j in rf])
    x = np.concatenate([np.zeros(3), [math.log(s0)], t0])
    scale = math.radians(opts.max_marker_err_deg) / 2
    use = np.ones(len(rf), bool)
    for _ in range(2):
        fit = least_squares(
            _ray_residuals,
            x,
            loss="soft_l1",
            f_scale=scale,
            x_scale="jac",
            args=(R0, Rs[fi[use]], cs[fi[use]], rays[use], world[use]),
        )
        x = fit.x
        r = _ray_residuals(x, R0, Rs[fi], cs[fi], rays, world).reshape(-1, 4, 3)
        err = np.degrees(np.sqrt((np.linalg.norm(r, axis=-1) ** 2).mean(-1)))  # per read, ~angle
        inl = err <= opts.max_marker_err_deg
        if (inl == use).all() or inl.sum() < 4:
            break
        use = inl
    R = Rotation.from_rotvec(x[:3]).as_matrix() @ R0
    s, t = math.exp(x[3]), x[4:7]
    sim = ModelAlignment(s, R, t, int(keep.sum()), int(use.sum()), float(np.sqrt((err[use] ** 2).mean())), 0.0)
    dist = np.linalg.norm(_centres(sim.apply(S[seeds])) - cm, axis=1)
    if float(np.median(dist)) > opts.max_model_disagreement_m:
        return None
    return ModelAlignment(s, R, t, sim.n_frames, sim.n_reads, sim.rms_deg, float(np.sqrt((dist**2).mean())))


#: An aligned keyframe is contradicted by its frame's markers beyond this many times
#: ``max_marker_err_deg`` (ray error) or ``max_model_disagreement_m`` (centre vs marker PnP).
CONTRADICTION_FACTOR = 5.0


def drop_contradicted(
    sfm: Mapping[int, np.ndarray],
    al: ModelAlignment,
    reads: Sequence[MarkerReads],
    marker_poses: Sequence[MarkerPose | None],
    corners: Mapping[int, np.ndarray],
    camera,
    opts: ChestPoseParams,
) -> tuple[dict[int, np.ndarray], int]:
    """The model's keyframes that the markers of their own frame do not contradict, and how
    many were dropped.

    :func:`align_model` accepts a model on its *median* agreement with the marker poses, so a
    model whose tail broke off (an SfM failure while the chest turns fast) keeps that tail: on
    the 20-person twin one chest camera's last frames came out 0.1–4 km away. A keyframe is
    dropped when, aligned, its centre is more than ``CONTRADICTION_FACTOR ×
    max_model_disagreement_m`` from its frame's marker PnP pose (``min_pnp_markers`` markers),
    or its frame's marker rays are off by more than ``CONTRADICTION_FACTOR ×
    max_marker_err_deg``; fusion then poses that frame from the markers or its neighbours.
    Keyframes whose frames see no marker are kept: nothing contradicts them.
    """
    keep, dropped = {}, 0
    for f, T in sfm.items():
        W = al.apply(T)
        mp = marker_poses[f]
        far = (
            mp is not None
            and mp.n_markers >= opts.min_pnp_markers
            and float(np.linalg.norm(_centres(W[None]) - _centres(mp.cam_from_world[None])))
            > CONTRADICTION_FACTOR * opts.max_model_disagreement_m
        )
        ray_deg = _marker_errors(W, reads[f], corners, camera)[1]
        if far or (np.isfinite(ray_deg) and ray_deg > CONTRADICTION_FACTOR * opts.max_marker_err_deg):
            dropped += 1
        else:
            keep[f] = T
    return keep, dropped


def refine_pose_graph(
    sfm: Mapping[int, np.ndarray],
    al: ModelAlignment,
    reads: Sequence[MarkerReads],
    corners: Mapping[int, np.ndarray],
    opts: ChestPoseParams,
) -> tuple[dict[int, np.ndarray], dict]:
    """Refine the aligned keyframe poses of one model against the marker rays (a pose graph).

    A rigid similarity cannot undo SfM drift: on the twin's sofa take the SfM orientations drift
    by 0.7 degrees between the stretches where markers are seen, and the far-off markers turn
    that into 36 mm of position error. Here every keyframe gets its own rotation and centre
    correction; the residuals are (i) the marker corner rays of the keyframes, weighted by
    ``1 / ray_sigma``, and (ii) the SfM relative motion between consecutive keyframes
    (rotation, and translation in the earlier camera's frame times the model's scale, refined as
    one extra parameter), weighted by ``1 / graph_rot_sigma`` and ``1 / graph_trans_sigma``. All
    residuals use a soft-L1 loss at 3 sigma.

    Args:
        sfm: frame -> SfM cam_from_world (4, 4) of the model; al: its alignment.
        reads: per video frame marker reads; corners: world marker corners.
    Returns:
        ``(poses, stats)``: frame -> world cam_from_world (4, 4) for the model's keyframes, and
        ``{"marker_rms_deg", "max_rot_change_deg", "max_pos_change_mm", "scale_change"}``.
    """
    from scipy.sparse import lil_matrix

    kf = np.array(sorted(sfm), dtype=np.int64)
    n_kf = kf.size
    S = np.stack([sfm[int(f)] for f in kf])
    W0 = al.apply(S)
    Rwc0, c0 = np.swapaxes(W0[:, :3, :3], -1, -2), _centres(W0)
    Rs, cs = S[:, :3, :3], _centres(S)
    rel_R = Rs[1:] @ np.swapaxes(Rs[:-1], -1, -2)  # camera k -> camera k+1
    rel_t = np.einsum("kij,kj->ki", Rs[:-1], cs[1:] - cs[:-1])  # in camera k, SfM units
    # marker reads of the keyframes (interpolated poses of the frames between them are off by up
    # to a degree while the chest sways, more than the reads' own error)
    rf = [(i, j) for i, f in enumerate(kf) for j in range(len(reads[f]))]
    if not rf or n_kf < 2:
        return {int(f): T for f, T in zip(kf, W0)}, {}
    ki = np.array([i for i, _ in rf])
    rays = np.stack([reads[kf[i]].rays[j] for i, j in rf])
    world = np.stack([corners[int(reads[kf[i]].ids[j])] for i, j in rf])
    s_ray = math.radians(opts.ray_sigma_deg)
    # the SfM relative motion drifts like a random walk: sigmas grow with sqrt(frames per step)
    step = np.sqrt(np.diff(kf) / opts.keyframe_stride)[:, None]
    s_rot = math.radians(opts.graph_rot_sigma_deg) * step
    s_t = opts.graph_trans_sigma_m * step

    def residuals(x: np.ndarray) -> np.ndarray:
        P = x[:-1].reshape(n_kf, 6)
        Rwc = Rotation.from_rotvec(P[:, :3]).as_matrix() @ Rwc0
        c = c0 + P[:, 3:]
        R_cw = np.swapaxes(Rwc, -1, -2)
        r_rot = Rotation.from_matrix(np.swapaxes(rel_R, -1, -2) @ R_cw[1:] @ Rwc[:-1]).as_rotvec() / s_rot
        r_t = (np.einsum("kij,kj->ki", R_cw[:-1], c[1:] - c[:-1]) - al.s * math.exp(x[-1]) * rel_t) / s_t
        d = np.einsum("fij,fkj->fki", R_cw[ki], world - c[ki][:, None, :])
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return np.concatenate([r_rot.ravel(), r_t.ravel(), ((d - rays) / s_ray).ravel()])

    n_par = 6 * n_kf + 1
    J = lil_matrix((6 * (n_kf - 1) + 12 * len(rf), n_par), dtype=np.int8)
    for k in range(n_kf - 1):
        for block in (slice(3 * k, 3 * k + 3), slice(3 * (n_kf - 1) + 3 * k, 3 * (n_kf - 1) + 3 * k + 3)):
            J[block, 6 * k : 6 * k + 12] = 1
        J[3 * (n_kf - 1) + 3 * k : 3 * (n_kf - 1) + 3 * k + 3, n_par - 1] = 1
    base = 6 * (n_kf - 1)
    for i, k in enumerate(ki):
        J[base + 12 * i : base + 12 * i + 12, 6 * k : 6 * k + 6] = 1
    fit = least_squares(residuals, np.zeros(n_par), jac_sparsity=J, loss="soft_l1", f_scale=3.0, x_scale="jac")
    P = fit.x[:-1].reshape(n_kf, 6)
    Rwc = Rotation.from_rotvec(P[:, :3]).as_matrix() @ Rwc0
    poses = _compose(Rwc, c0 + P[:, 3:])
    r = fit.fun[base:].reshape(-1, 4, 3) * s_ray
    stats = {
        "marker_rms_deg": float(np.degrees(np.sqrt((np.linalg.norm(r, axis=-1) ** 2).mean()))),
        "max_rot_change_deg": float(np.degrees(np.linalg.norm(P[:, :3], axis=1).max())),
        "max_pos_change_mm": float(np.linalg.norm(P[:, 3:], axis=1).max() * 1000),
        "scale_change": float(math.exp(fit.x[-1])),
    }
    return {int(f): T for f, T in zip(kf, poses)}, stats


def carry_corrections(aligned: Mapping[int, np.ndarray], refined: Mapping[int, np.ndarray]) -> dict[int, np.ndarray]:
    """Every frame of one model in the world after the pose graph moved its keyframes.

    Args:
        aligned: frame -> ``(4, 4)`` cam_from_world of the rigidly aligned model (keyframes and
            tracked frames).
        refined: frame -> ``(4, 4)`` the pose graph's cam_from_world of the keyframes (a subset
            of ``aligned``).
    Returns:
        frame -> cam_from_world: the refined keyframes as they are; any other frame ``W`` as
        ``W @ C``, where ``C`` is the world-side correction ``W_k^{-1} W'_k`` of the keyframes
        interpolated at that frame (slerp and linear, by frame index), the nearest keyframe's
        beyond the first or last.
    """
    if not refined:
        return dict(aligned)
    kf = np.array(sorted(refined), np.int64)
    C = np.stack([np.linalg.inv(aligned[int(f)]) @ refined[int(f)] for f in kf])
    rest = np.array(sorted(set(aligned) - set(refined)), np.int64)
    out = {int(f): refined[int(f)] for f in kf}
    if rest.size:
        q = np.clip(rest, kf[0], kf[-1]).astype(np.float64)
        for f, Cf in zip(rest, pose_at(C, kf.astype(np.float64), q)):
            out[int(f)] = aligned[int(f)] @ Cf
    return out


# --------------------------------------------------------------------------------------------
# fusion


def _marker_errors(T: np.ndarray, reads: MarkerReads, corners: Mapping[int, np.ndarray], camera) -> tuple[float, float]:
    """RMS corner error (px, deg) of pose T (4, 4) against one frame's reads; NaN when none."""
    if len(reads) == 0 or not np.isfinite(T).all():
        return float("nan"), float("nan")
    X = np.stack([corners[int(i)] for i in reads.ids]).reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
    d = X / np.linalg.norm(X, axis=1, keepdims=True)
    ang = np.arccos(np.clip((d * reads.rays.reshape(-1, 3)).sum(-1), -1.0, 1.0))
    uv = camera.project_cam(X)
    px = np.linalg.norm(uv - reads.pixels.reshape(-1, 2), axis=1)
    return float(np.sqrt(np.mean(px**2))), float(np.degrees(np.sqrt(np.mean(ang**2))))


def _bridged(have: np.ndarray, max_gap: int) -> np.ndarray:
    """Frames (M,) not in the sorted ``have`` (K,) lying between two of them at most ``max_gap`` apart."""
    if have.size < 2:
        return np.zeros(0, np.int64)
    todo = np.setdiff1d(np.arange(have[0], have[-1] + 1), have)
    hi = np.searchsorted(have, todo)
    return todo[have[hi] - have[hi - 1] <= max_gap]


def fuse_trajectory(
    times: np.ndarray,
    sfm_world: Sequence[Mapping[int, np.ndarray]],
    marker_poses: Sequence[MarkerPose | None],
    min_pnp_markers: int,
    max_interp_gap: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pose per frame from aligned SfM models, interpolation and marker poses.

    Args:
        times: ``(N,)`` strictly increasing frame times [s].
        sfm_world: per aligned model, frame -> world cam_from_world ``(4, 4)``; where models
            overlap, the earlier model wins.
        marker_poses: ``N`` marker poses (or None).
        min_pnp_markers: markers needed for a ``pnp`` frame.
        max_interp_gap: largest bracket (in frames) bridged by ``interp``.
    Returns:
        ``(cam_from_world (N, 4, 4), source (N,) str, sfm_model (N,) int64)``. Order of
        preference: ``sfm``; ``interp`` between SfM frames; ``pnp``; ``interp`` between any posed
        frames; ``none`` (NaN pose).
    """
    times = np.asarray(times, np.float64)
    n = times.shape[0]
    if len(marker_poses) != n:
        raise ValueError(f"marker_poses: expected {n} entries like times, got {len(marker_poses)}")
    poses = np.full((n, 4, 4), np.nan)
    source = np.full(n, "none", dtype=object)
    model = np.full(n, -1, np.int64)
    for m, world in reversed(list(enumerate(sfm_world))):
        for f, T in world.items():
            poses[f], source[f], model[f] = T, "sfm", m

    def interp_from(have: np.ndarray) -> None:
        idx = np.flatnonzero(have)
        q = _bridged(idx, max_interp_gap)
        q = q[source[q] == "none"]
        if q.size:
            poses[q] = pose_at(poses[idx], times[idx], times[q])
            source[q] = "interp"

    interp_from(source == "sfm")
    for f, mp in enumerate(marker_poses):
        if source[f] == "none" and mp is not None and mp.n_markers >= min_pnp_markers:
            poses[f], source[f] = mp.cam_from_world, "pnp"
    interp_from(source != "none")
    return poses, source.astype(str), model


# --------------------------------------------------------------------------------------------
# one camera, one stage


def estimate_chest_trajectory(
    video: str | PathLike[str],
    calib: ChestCameraCalib,
    board: MarkerBoard,
    times: np.ndarray | None,
    fps: float,
    opts: ChestPoseParams,
) -> ChestTrajectory:
    """Pose every frame of one chest video in the world frame (module docstring, steps 1-5).

    Args:
        video: the chest video (``chest/<side>.mp4``).
        calib: its calibrated intrinsics; board: the ceiling markers.
        times: ``(N,)`` frame times [s] (strictly increasing), or None for ``k / fps``.
        fps: nominal chest frame rate [Hz] (used when ``times`` is None).
    Raises:
        CaptureError: the video is unreadable; ``times`` has the wrong length; no ceiling marker is
            read in any frame; or no frame can be posed at all.
    """
    video = Path(video)
    t_start, cpu_start = time.perf_counter(), time.process_time()
    frames = read_gray_frames(video)
    n = frames.shape[0]
    if times is None:
        times = np.arange(n) / fps
    times = np.asarray(times, np.float64)
    if times.shape != (n,) or not np.isfinite(times).all() or (n > 1 and not (np.diff(times) > 0).all()):
        raise CaptureError(
            video,
            f"frame_times: expected {n} strictly increasing finite times (one per frame), got shape {times.shape}",
        )
    camera = calib.to_camera()
    dictionary = board.aruco_dictionary()
    detector, refiner = make_detector(dictionary), make_detector(dictionary, refine=True)
    reads, marker_poses = [], []
    for g in frames:
        r, p = estimate_marker_pose(g, camera, board.corners, detector, refiner, opts.upsample, opts.max_marker_err_deg)
        reads.append(r)
        marker_poses.append(p)
    n_markers = np.array([len(r) for r in reads], np.int64)
    if not n_markers.any():
        raise CameraNotPosed(
            video,
            f"no ceiling markers seen in {video} (dictionary {board.dictionary}, "
            f"{len(board.corners)} calibrated markers)",
        )
    t_markers = time.perf_counter()

    keyframes = keyframe_indices(n, opts.keyframe_stride)
    seeds = [i for i, p in enumerate(marker_poses) if p is not None and p.n_markers >= opts.min_pnp_markers]
    if np.isin(keyframes, seeds).sum() < opts.min_align_frames:  # too few to align: map the seeds too
        keyframes = np.union1d(keyframes, seeds).astype(np.int64)
    sfm_error, passes = None, 1
    others = lambda keys: np.setdiff1d(np.arange(n), keys) if opts.track_frames else None  # noqa: E731
    features: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # the tracked frames', shared by both passes
    try:
        models = sfm_trajectories(frames, keyframes, calib, opts, others(keyframes), features)
        missing = np.setdiff1d(keyframes, [f for m in models for f in m])
        if missing.size and opts.densify_missing:
            # a second pass with every frame around the unregistered keyframes: a chest camera that
            # turns fast (bending over a table) keeps too few matches at the keyframe stride
            near = (missing[:, None] + np.arange(-opts.keyframe_stride, opts.keyframe_stride + 1)).ravel()
            dense = np.union1d(keyframes, near[(near >= 0) & (near < n)])
            second = sfm_trajectories(frames, dense, calib, opts, others(dense), features)
            if len(np.intersect1d(keyframes, [f for m in second for f in m])) > keyframes.size - missing.size:
                models, keyframes, passes = second, dense, 2
    except Exception as err:  # noqa: BLE001 — pycolmap raises plain RuntimeErrors; fall back to markers (flagged)
        models, sfm_error = [], f"{type(err).__name__}: {err}"
    if not models and sfm_error is None:
        sfm_error = "incremental mapping found no model"
    t_sfm = time.perf_counter()

    aligned, model_info, keyset = [], [], set(keyframes.tolist())
    for poses in models:
        al = align_model(poses, reads, marker_poses, board.corners, opts)
        info = {"registered": len(poses), "aligned": al is not None}
        if al is not None:
            info.update(
                scale=al.s,
                R=al.R,
                t_paper=al.t / al.s,
                n_align_frames=al.n_frames,
                n_marker_reads=al.n_reads,
                marker_rms_deg=al.rms_deg,
                centre_rms_vs_pnp_mm=al.centre_rms_m * 1000,
            )
            poses, info["contradicted_keyframes"] = drop_contradicted(
                poses, al, reads, marker_poses, board.corners, camera, opts
            )
            world = {f: al.apply(T) for f, T in poses.items()}
            info["tracked"] = int(np.isin(list(poses), keyframes, invert=True).sum())
            key = {f: T for f, T in poses.items() if f in keyset}
            if opts.pose_graph and key:
                refined, info["pose_graph"] = refine_pose_graph(key, al, reads, board.corners, opts)
                # a graph that fits the markers worse than the rigid alignment has diverged: keep the alignment
                info["pose_graph"]["kept"] = info["pose_graph"].get("marker_rms_deg", 0.0) <= max(
                    3.0 * al.rms_deg, opts.max_marker_err_deg
                )
                if info["pose_graph"]["kept"]:
                    world = carry_corrections(world, refined)
            aligned.append(world)
        else:
            aligned.append({})
        model_info.append(info)
    if models and not any(aligned) and sfm_error is None:
        sfm_error = "no SfM model could be aligned to the markers"

    poses, source, sfm_model = fuse_trajectory(times, aligned, marker_poses, opts.min_pnp_markers, opts.max_interp_gap)
    if (source == "none").all():
        raise CameraNotPosed(
            video,
            f"no frame could be posed: markers read in {int((n_markers > 0).sum())} of {n} "
            f"frames, none with {opts.min_pnp_markers}+ markers, and no aligned SfM model"
            + (f" ({sfm_error})" if sfm_error else ""),
        )
    errs = np.array([_marker_errors(T, r, board.corners, camera) for T, r in zip(poses, reads)]).reshape(n, 2)
    summary = {
        "n_frames": n,
        "sources": {s: int((source == s).sum()) for s in SOURCES},
        "markers": {
            "frames_with_reads": int((n_markers > 0).sum()),
            "mean_reads": float(n_markers.mean()),
            "frames_with_pnp": int(sum(p is not None for p in marker_poses)),
        },
        "sfm": {
            "ok": sfm_error is None,
            "error": sfm_error,
            "keyframes": int(keyframes.size),
            "passes": passes,
            "registered": int(sum(len(m) for m in models)),
            "models": model_info,
        },
        "marker_err_deg_median": float(np.nanmedian(errs[:, 1])) if np.isfinite(errs[:, 1]).any() else None,
        "seconds": {
            "markers": t_markers - t_start,
            "sfm": t_sfm - t_markers,
            "total": time.perf_counter() - t_start,
            "cpu": time.process_time() - cpu_start,
        },  # one thread: cpu ~ wall time on an idle core
    }
    if sfm_error:
        log.warning("%s: SfM fell back to marker poses: %s", video, sfm_error)
    return ChestTrajectory(poses, source, sfm_model, n_markers, errs[:, 0], errs[:, 1], summary)


def marker_gap_s(times: np.ndarray, anchor_times: np.ndarray) -> np.ndarray:
    """The pose confidence of each frame: ``(N,)`` seconds from ``times (N,)`` to the nearest of
    ``anchor_times (M,)`` (the frames whose markers gave a pose); inf without any. Measured on
    the twin (``docs/findings.md``): the centre error grows from 8 mm on such frames to 18 mm
    0.2-0.5 s away, 32 mm at 0.5-1 s and 46 mm at 1-2 s (SfM drifts where markers are out of view)."""
    times = np.asarray(times, np.float64)
    anchors = np.sort(np.asarray(anchor_times, np.float64))
    if anchors.size == 0:
        return np.full(times.shape, np.inf)
    i = np.searchsorted(anchors, times)
    before = np.abs(times - anchors[np.maximum(i - 1, 0)])
    after = np.abs(anchors[np.minimum(i, anchors.size - 1)] - times)
    return np.minimum(before, after)


def fill_from_rig(
    traj: ChestTrajectory,
    times: np.ndarray,
    other: ChestTrajectory,
    other_times: np.ndarray,
    own_from_other: np.ndarray,
    max_gap_s: float,
) -> ChestTrajectory:
    """Pose the frames that ``traj`` leaves unposed (source ``none``) from the other chest
    camera of the rig (module docstring, step 6).

    Args:
        traj, other: the two chest cameras' trajectories; only ``other``'s own poses (not those
            it got from the rig) are used.
        times, other_times: ``(N,)`` / ``(M,)`` frame times [s] on one synchronised time base.
        own_from_other: ``(4, 4)`` rig transform, ``x_own = R x_other + t`` [m] (``right_from_left``
            for the right camera, its inverse for the left).
        max_gap_s: ``other``'s posed frames farther apart than this [s] are not interpolated across.
    Returns:
        ``traj`` with ``cam_from_world = own_from_other @ other's cam_from_world`` (interpolated at
        ``times``) and source ``rig`` on those frames, ``summary["sources"]`` recounted and
        ``summary["rig_frames"]`` their number; ``traj`` itself when none is filled.
    """
    own_from_other = np.asarray(own_from_other, np.float64)
    if own_from_other.shape != (4, 4) or not np.isfinite(own_from_other).all():
        raise ValueError(f"own_from_other: expected a finite (4, 4) transform, got shape {own_from_other.shape}")
    need = traj.source == "none"
    if not need.any():
        return traj
    own_poses = np.where((other.source == "rig")[:, None, None], np.nan, other.cam_from_world)
    at = pose_at(own_poses, other_times, np.asarray(times, np.float64)[need], max_gap=max_gap_s)
    got = np.isfinite(at).all(axis=(1, 2))
    if not got.any():
        return traj
    idx = np.flatnonzero(need)[got]
    poses, source = traj.cam_from_world.copy(), traj.source.copy()
    poses[idx] = own_from_other @ at[got]
    source[idx] = "rig"
    summary = dict(traj.summary)
    summary["sources"] = {s: int((source == s).sum()) for s in SOURCES}
    summary["rig_frames"] = int(idx.size)
    return dataclasses.replace(traj, cam_from_world=poses, source=source, summary=summary)
