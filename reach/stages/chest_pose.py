"""``reach chest-pose``: world poses of both chest fisheyes of every take, every frame — ceiling
marker PnP + an SfM trajectory, similarity-aligned (:mod:`reach.annotate.chest_pose`), written
to ``pipeline/chest_pose/<take>/`` (:mod:`reach.artifacts.chest_pose`)."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from reach.annotate.chest_pose import (
    CameraNotPosed,
    ChestTrajectory,
    estimate_chest_trajectory,
    fill_from_rig,
    marker_gap_s,
)
from reach.artifacts.chest_pose import write_chest_poses
from reach.artifacts.sync import frame_times_ref, read_time_model
from reach.io.capture import CHEST_SIDES, Capture, check_unique_take_ids, find_captures, load_capture
from reach.io.pool import process_map
from reach.params import ChestPoseParams, Params

PARAMS = ("chest_pose",)

log = logging.getLogger(__name__)


def _one_camera(job: tuple[Capture, str, np.ndarray | None, ChestPoseParams]) -> tuple[str, str, ChestTrajectory]:
    import cv2
    import torch

    cap, side, times, p = job
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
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


def _columns(traj: ChestTrajectory, times: np.ndarray, gap_s: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "frame": np.arange(traj.source.shape[0], dtype=np.int64),
        "time": times,
        "cam_from_world": traj.cam_from_world,
        "source": traj.source.astype(object),
        "sfm_model": traj.sfm_model,
        "n_markers": traj.n_markers,
        "reproj_err_px": traj.reproj_err_px,
        "marker_err_deg": traj.marker_err_deg,
        "marker_gap_s": gap_s,
    }


def _marker_gaps(
    trajs: Mapping[str, ChestTrajectory], times: Mapping[str, np.ndarray], min_markers: int
) -> dict[str, np.ndarray]:
    """Per camera, each frame's :func:`reach.annotate.chest_pose.marker_gap_s` to its own
    marker-posed frames, or for a frame posed through the rig to the other camera's."""
    anchors = {s: times[s][trajs[s].n_markers >= min_markers] for s in CHEST_SIDES}
    out = {}
    for side, other in (("left", "right"), ("right", "left")):
        gap = marker_gap_s(times[side], anchors[side])
        rig = trajs[side].source == "rig"
        gap[rig] = marker_gap_s(times[side][rig], anchors[other])
        out[side] = gap
    return out


def pose_takes(
    captures: Sequence[Capture],
    out: Path,
    p: ChestPoseParams,
    frame_times: Mapping[str, Mapping[str, np.ndarray]] | None = None,
) -> list[Path]:
    """World poses of both chest cameras of every take of ``captures``, one job per chest video
    in ``p.workers`` processes (one thread each).

    Args:
        captures: the loaded takes (:func:`reach.io.capture.load_capture`, videos checked).
        out: output root; each ``<out>/<take_id>/`` is replaced atomically when both its cameras
            are done.
        p: the ``chest_pose`` params.
        frame_times: optional ``{take_id: {"left": (N,), "right": (N,)}}`` frame times [s] on a
            synchronised time base (e.g. ``reach sync``'s ``t_ref = A k / fps + B``); used for
            interpolation and written to the ``time`` column. Default ``k / chest_fps``. With
            both cameras' times and ``p.rig_fill``, each camera's unposed frames take the other's
            pose through the rig (:func:`reach.annotate.chest_pose.fill_from_rig`); a camera posed
            that way only has ``status`` ``rig`` (its own ``reason`` kept).
    Returns:
        The written take directories.
    Raises:
        CaptureError: a chest video is unreadable. A camera that sees no markers or
            cannot be posed at all is not an error of the stage: it is written as failed
            (:class:`CameraNotPosed`; NaN poses, ``summary.json`` ``cameras.<side>.status``).
    """
    options = {k: v for k, v in dataclasses.asdict(p).items() if k != "workers"}
    check_unique_take_ids([cap.root for cap in captures])
    times: dict[str, dict[str, np.ndarray]] = {}
    given: dict[str, dict[str, np.ndarray | None]] = {}
    rigs: dict[str, tuple[np.ndarray, float]] = {}  # take -> (right_from_left (4, 4), max gap s)
    for cap in captures:
        rigs[cap.take.take_id] = (cap.calibration.chest_rig.matrix(), p.max_interp_gap / cap.take.nominal_chest_fps)
        tid, ft = cap.take.take_id, (frame_times or {}).get(cap.take.take_id, {})
        given[tid] = {s: None if ft.get(s) is None else np.asarray(ft[s], np.float64) for s in CHEST_SIDES}
        times[tid] = {
            s: np.arange(cap.chest_video_info[s].frame_count) / cap.take.nominal_chest_fps
            if given[tid][s] is None
            else given[tid][s]
            for s in CHEST_SIDES
        }
    jobs = [(cap, s, given[cap.take.take_id][s], p) for cap in captures for s in CHEST_SIDES]
    done: dict[str, dict[str, ChestTrajectory]] = {tid: {} for tid in given}
    written = []
    for take_id, side, traj in process_map(_one_camera, jobs, p.workers, "chest-pose", "video"):
        done[take_id][side] = traj
        if len(done[take_id]) == len(CHEST_SIDES):
            trajs = done.pop(take_id)
            if p.rig_fill and all(given[take_id][s] is not None for s in CHEST_SIDES):
                trajs = _rig_filled(trajs, times[take_id], *rigs[take_id])
            summary = {"take_id": take_id, "options": options, "cameras": {s: trajs[s].summary for s in CHEST_SIDES}}
            gaps = _marker_gaps(trajs, times[take_id], p.min_pnp_markers)
            columns = {s: _columns(trajs[s], times[take_id][s], gaps[s]) for s in CHEST_SIDES}
            written.append(write_chest_poses(out, take_id, columns, summary))
    return written


def _rig_filled(
    trajs: Mapping[str, ChestTrajectory], times: Mapping[str, np.ndarray], right_from_left: np.ndarray, max_gap_s: float
) -> dict[str, ChestTrajectory]:
    own_from_other = {"right": right_from_left, "left": np.linalg.inv(right_from_left)}
    out = {}
    for side, other in (("left", "right"), ("right", "left")):
        t = fill_from_rig(trajs[side], times[side], trajs[other], times[other], own_from_other[side], max_gap_s)
        if t is not trajs[side] and t.summary.get("status") == "failed":
            t.summary["status"] = "rig"
        out[side] = t
    return out


def sync_frame_times(captures: Sequence[Capture], sync_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    """``{take_id: {side: (N,) t_ref}}`` of the chest cameras that ``reach sync`` placed (a
    camera it could not place is left out: its frames keep ``k / fps`` and no rig).

    Raises:
        CaptureError: a take's ``time_model.json`` is missing or unreadable (naming the file)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for cap in captures:
        model = read_time_model(sync_dir, cap.take.take_id)
        for side in CHEST_SIDES:
            if model["cameras"].get(f"chest_{side}", {}).get("status") == "ok":
                n = cap.chest_video_info[side].frame_count
                out.setdefault(cap.take.take_id, {})[side] = frame_times_ref(model, f"chest_{side}", np.arange(n))
    return out


def run(cfg: Params, captures: Path, sync_dir: Path, out: Path) -> list[Path]:
    """The stage: every take below ``captures``, on ``reach sync``'s time base."""
    takes = find_captures(captures)
    check_unique_take_ids(takes)
    caps = [load_capture(d) for d in takes]
    return pose_takes(caps, out, cfg.chest_pose, sync_frame_times(caps, sync_dir))
