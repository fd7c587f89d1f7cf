"""``reach chest-pose``: world poses of both chest fisheyes of every take, every frame — ceiling
marker PnP + an SfM trajectory, similarity-aligned (:mod:`reach.annotate.chest_pose`), written
to ``pipeline/chest_pose/<take>/`` (:mod:`reach.artifacts.chest_pose`)."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reach.annotate.chest_pose import CameraNotPosed, ChestTrajectory, estimate_chest_trajectory
from reach.artifacts.chest_pose import write_chest_poses
from reach.io.capture import CHEST_SIDES, check_unique_take_ids, find_captures, load_capture
from reach.io.pool import process_map
from reach.params import ChestPoseParams, Params

PARAMS = ("chest_pose",)

log = logging.getLogger(__name__)


def _one_camera(job: tuple[Path, str, np.ndarray | None, ChestPoseParams]) -> tuple[str, str, ChestTrajectory]:
    import cv2
    import torch

    take_dir, side, times, p = job
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    cap = load_capture(take_dir)
    calib = cap.calibration
    try:
        traj = estimate_chest_trajectory(
            cap.chest_videos[side], calib.chest_cameras[side], calib.markers, times, cap.take.nominal_chest_fps, p
        )
    except CameraNotPosed as err:
        n = cap.chest_video_info[side].frame_count
        log.warning("%s", err)
        traj = ChestTrajectory(
            cam_from_world=np.full((n, 4, 4), np.nan),
            source=np.full(n, "none", dtype=object),
            sfm_model=np.full(n, -1, np.int64),
            n_markers=np.zeros(n, np.int64),
            reproj_err_px=np.full(n, np.nan),
            marker_err_deg=np.full(n, np.nan),
            summary={"status": "failed", "reason": str(err)},
        )
    else:
        traj.summary["status"] = "ok"
    return cap.take.take_id, side, traj


def _columns(traj: ChestTrajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "frame": np.arange(traj.source.shape[0], dtype=np.int64),
        "time": times,
        "cam_from_world": traj.cam_from_world,
        "source": traj.source.astype(object),
        "sfm_model": traj.sfm_model,
        "n_markers": traj.n_markers,
        "reproj_err_px": traj.reproj_err_px,
        "marker_err_deg": traj.marker_err_deg,
    }


def pose_takes(
    takes: list[Path], out: Path, p: ChestPoseParams, frame_times: Mapping[str, Mapping[str, np.ndarray]] | None = None
) -> list[Path]:
    """World poses of both chest cameras of every take of ``takes``, one job per chest video in
    ``p.workers`` processes (one thread each).

    Args:
        takes: take directories (``reach.io.capture`` layout).
        out: output root; each ``<out>/<take_id>/`` is replaced atomically when both its cameras
            are done.
        p: the ``chest_pose`` params.
        frame_times: optional ``{take_id: {"left": (N,), "right": (N,)}}`` frame times [s] on a
            synchronised time base (e.g. ``reach sync``'s ``t_ref = A k / fps + B``); used for
            interpolation and written to the ``time`` column. Default ``k / chest_fps``.
    Returns:
        The written take directories.
    Raises:
        CaptureError: a capture is invalid or a video unreadable. A camera that sees no markers or
            cannot be posed at all is not an error of the stage: it is written as failed
            (:class:`CameraNotPosed`; NaN poses, ``summary.json`` ``cameras.<side>.status``).
    """
    options = {k: v for k, v in dataclasses.asdict(p).items() if k != "workers"}
    check_unique_take_ids(takes)
    times: dict[str, dict[str, np.ndarray]] = {}
    given: dict[str, dict[str, np.ndarray | None]] = {}
    for take_dir in takes:
        cap = load_capture(take_dir)
        tid, ft = cap.take.take_id, (frame_times or {}).get(cap.take.take_id, {})
        given[tid] = {s: None if ft.get(s) is None else np.asarray(ft[s], np.float64) for s in CHEST_SIDES}
        times[tid] = {
            s: np.arange(cap.chest_video_info[s].frame_count) / cap.take.nominal_chest_fps
            if given[tid][s] is None
            else given[tid][s]
            for s in CHEST_SIDES
        }
    jobs = [(Path(d), s, given[t][s], p) for d, t in zip(takes, given) for s in CHEST_SIDES]
    done: dict[str, dict[str, ChestTrajectory]] = {tid: {} for tid in given}
    written = []
    for take_id, side, traj in process_map(_one_camera, jobs, p.workers, "chest-pose", "video"):
        done[take_id][side] = traj
        if len(done[take_id]) == len(CHEST_SIDES):
            trajs = done.pop(take_id)
            summary = {"take_id": take_id, "options": options, "cameras": {s: trajs[s].summary for s in CHEST_SIDES}}
            columns = {s: _columns(trajs[s], times[take_id][s]) for s in CHEST_SIDES}
            written.append(write_chest_poses(out, take_id, columns, summary))
    return written


def run(cfg: Params, captures: Path, out: Path) -> list[Path]:
    """The stage: every take below ``captures``."""
    return pose_takes(find_captures(captures), out, cfg.chest_pose)
