"""Chest camera trajectories: interpolation, alignment of SfM to markers, fusion, the stage."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reach.annotate import chest_pose as cp
from reach.annotate.chest_pose import (
    align_model,
    drop_contradicted,
    fuse_trajectory,
    keyframe_indices,
    pose_at,
    refine_pose_graph,
    trajectory_errors,
)
from reach.annotate.markers import MarkerReads, predict_markers, solve_pnp_rays
from reach.artifacts.chest_pose import POSE_COLUMNS
from reach.geometry.align import Similarity, paper_translation
from reach.geometry.cameras import FisheyeCamera
from reach.geometry.rotations import geodesic_angle
from reach.io.capture import load_capture
from reach.io.errors import CaptureError
from reach.io.shards import read_arrays
from reach.params import ChestPoseParams
from reach.stages.chest_pose import pose_takes


@pytest.fixture(scope="module")
def take(twin_take) -> Path:
    """The default twin's take (``tests/conftest.py``'s ``twin_take``: reading on the sofa)."""
    return twin_take[0]


def compose(R_wc: np.ndarray, c: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ c
    return T


def centre(T: np.ndarray) -> np.ndarray:
    return -T[:3, :3].T @ T[:3, 3]


def walk(n: int = 45, fps: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    """A walking chest camera: nearly straight line, vertical bobbing, swaying yaw; (N, 4, 4), times."""
    t = np.arange(n) / fps
    base = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera axes in world: x, y = -z, z = +y
    poses = []
    for tk in t:
        c = np.array([0.2 + 0.9 * tk, 0.5 + 0.02 * np.sin(3 * tk), 1.35 + 0.02 * np.sin(12 * tk)])
        R_wc = Rotation.from_euler("zx", [-90 + 8 * np.sin(4 * tk), 12.0], degrees=True).as_matrix() @ base
        poses.append(compose(R_wc, c))
    return np.stack(poses), t


def ceiling_board(height: float = 2.6, size: float = 0.4) -> dict[int, np.ndarray]:
    out, h = {}, size / 2
    for k in range(25):
        cx, cy = -1.0 + 1.1 * (k % 5), -1.7 + 1.1 * (k // 5)
        out[k] = np.array(
            [[cx - h, cy - h, height], [cx + h, cy - h, height], [cx + h, cy + h, height], [cx - h, cy + h, height]]
        )
    return out


def fisheye() -> FisheyeCamera:
    K = np.array([[117.3, 0, 191.5], [0, 117.3, 191.5], [0, 0, 1.0]])
    return FisheyeCamera(384, 384, K, np.array([0.03, -0.006, 0.0015, -0.0002]), max_theta=np.radians(87.5))


def synthetic_reads(poses: np.ndarray, board: dict, noise_deg: float, rng) -> list[MarkerReads]:
    """Exact corner rays of the markers in view, each rotated by a random angle ~ noise_deg."""
    cam = fisheye()
    out = []
    for T in poses:
        pred = predict_markers(T, cam, board)
        ids = np.array(sorted(pred), np.int64)
        rays = np.stack([pred[int(i)] for i in ids]) if len(ids) else np.zeros((0, 4, 3))
        if len(ids):
            rot = Rotation.from_rotvec(rng.normal(scale=np.radians(noise_deg), size=(rays.size // 3, 3)))
            rays = rot.apply(rays.reshape(-1, 3)).reshape(rays.shape)
        out.append(MarkerReads(ids, rays, cam.project_cam(rays)))
    return out


def marker_poses(reads: list[MarkerReads], board: dict) -> list:
    cam = fisheye()
    return [
        solve_pnp_rays(r.rays, np.stack([board[int(i)] for i in r.ids]), r.ids, cam) if len(r) else None for r in reads
    ]


def to_sfm(poses: np.ndarray, sim: Similarity) -> np.ndarray:
    """World poses seen in an SfM frame related to the world by x_world = s R x_sfm + t."""
    out = []
    for T in poses:
        R_wc, c = T[:3, :3].T, centre(T)
        out.append(compose(sim.R.T @ R_wc, sim.R.T @ (c - sim.t) / sim.s))
    return np.stack(out)


def errors(est: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos = np.array([np.linalg.norm(centre(a) - centre(b)) for a, b in zip(est, ref)])
    ang = np.array([np.degrees(Rotation.from_matrix(a[:3, :3] @ b[:3, :3].T).magnitude()) for a, b in zip(est, ref)])
    return pos, ang


# --------------------------------------------------------------------------------------------
# pose_at, keyframes, trajectory_errors


def test_pose_at_is_exact_for_constant_rate_motion():
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    times = np.array([0.0, 0.1, 0.25, 0.4])
    poses = np.stack(
        [compose(Rotation.from_rotvec(axis * 2.0 * t).as_matrix(), np.array([1.0, 2.0, 0.5]) * t) for t in times]
    )
    query = np.array([-0.05, 0.0, 0.05, 0.1, 0.2, 0.39, 0.41])
    out = pose_at(poses, times, query)
    for q, T in zip(query, out):
        if q < 0 or q > 0.4:
            assert np.isnan(T).all()
        else:
            ref = compose(Rotation.from_rotvec(axis * 2.0 * q).as_matrix(), np.array([1.0, 2.0, 0.5]) * q)
            np.testing.assert_allclose(T, ref, atol=1e-12)
    np.testing.assert_array_equal(out[3], poses[1])  # a sample time returns the sample exactly


def test_pose_at_skips_nan_samples_and_respects_max_gap():
    times = np.arange(5) * 0.1
    poses = np.stack([compose(np.eye(3), np.array([t, 0, 0])) for t in times])
    poses[2] = np.nan
    out = pose_at(poses, times, np.array([0.2, 0.15]))
    np.testing.assert_allclose(centre(out[0]), [0.2, 0, 0], atol=1e-12)  # bridged 0.1 -> 0.3
    assert np.isnan(pose_at(poses, times, np.array([0.2]), max_gap=0.15)).all()
    assert np.isfinite(pose_at(poses, times, np.array([0.05]), max_gap=0.15)).all()


def test_pose_at_rejects_bad_input():
    with pytest.raises(ValueError, match="poses"):
        pose_at(np.zeros((3, 3, 4)), np.arange(3.0), np.zeros(1))
    with pytest.raises(ValueError, match="times"):
        pose_at(np.tile(np.eye(4), (3, 1, 1)), np.arange(4.0), np.zeros(1))
    with pytest.raises(ValueError, match="increasing"):
        pose_at(np.tile(np.eye(4), (3, 1, 1)), np.array([0.0, 0.2, 0.1]), np.zeros(1))


def test_carried_corrections_follow_the_keyframes_exactly():
    """A pose graph that moves every keyframe by one world-side transform ``C`` moves the tracked
    frames by ``C`` too; a correction growing linearly (a world translation ``k v``) is
    interpolated exactly by frame, and frames beyond the keyframes take the nearest one's."""
    poses, _ = walk(13)
    aligned = {k: poses[k] for k in range(13)}
    keys = [2, 5, 8, 11]
    C = compose(Rotation.from_rotvec([0.01, -0.02, 0.015]).as_matrix(), np.array([0.03, -0.01, 0.02]))
    out = cp.carry_corrections(aligned, {k: aligned[k] @ C for k in keys})
    assert sorted(out) == list(range(13))
    for k in range(13):
        np.testing.assert_allclose(out[k], aligned[k] @ C, atol=1e-12)
    v = np.array([0.002, -0.001, 0.0005])
    shift = lambda k: compose(np.eye(3), -k * v)  # noqa: E731 — C_k = [I | k v]
    out = cp.carry_corrections(aligned, {k: aligned[k] @ shift(k) for k in keys})
    for k in range(13):
        expect = aligned[k] @ shift(min(max(k, 2), 11))
        np.testing.assert_allclose(out[k], expect, atol=1e-12)
    assert cp.carry_corrections(aligned, {}) == aligned


def test_keyframes_cover_both_ends():
    assert keyframe_indices(10, 3).tolist() == [0, 3, 6, 9]
    assert keyframe_indices(11, 3).tolist() == [0, 3, 6, 9, 10]
    assert keyframe_indices(1, 3).tolist() == [0]


def test_trajectory_errors_on_known_offsets():
    poses, _ = walk(20)
    shifted = poses.copy()
    for T in shifted:  # centre moved 10 mm along world x, rotation turned 2 degrees
        c = centre(T) + [0.01, 0, 0]
        R_wc = T[:3, :3].T @ Rotation.from_euler("y", 2.0, degrees=True).as_matrix()
        T[:] = compose(R_wc, c)
    e = trajectory_errors(shifted, poses)
    assert abs(e["ate_mm"] - 10.0) < 1e-6 and e["ate_sim3_mm"] < 1e-6 and e["n"] == 20
    assert abs(e["rot_deg_median"] - 2.0) < 1e-6 and abs(e["rot_deg_mean"] - 2.0) < 1e-6
    shifted[3] = np.nan
    assert trajectory_errors(shifted, poses)["n"] == 19
    with pytest.raises(ValueError, match="est"):
        trajectory_errors(np.zeros((3, 4)), poses)


# --------------------------------------------------------------------------------------------
# alignment and fusion on known synthetic geometry


INJECTED = Similarity(
    0.37, Rotation.from_euler("xyz", [20, -35, 110], degrees=True).as_matrix(), np.array([1.5, -0.8, 0.3])
)


def test_alignment_recovers_an_injected_similarity():
    """SfM poses = truth seen through a known similarity; marker reads with 0.15-degree noise and
    three grossly wrong marker poses. The alignment recovers s, R and the paper's t = t'/s, and
    the composed poses P_i = (R R^S_i, s (R t^S_i + t)) are the truth."""
    rng = np.random.default_rng(3)
    truth, _ = walk()
    board = ceiling_board()
    reads = synthetic_reads(truth, board, 0.15, rng)
    mps = marker_poses(reads, board)
    for f in (4, 17, 30):  # outliers: marker poses 0.5 m off
        mps[f] = type(mps[f])(compose(np.eye(3), centre(truth[f]) + 0.5), mps[f].ids, 0.0, 0.0)
    sfm = dict(enumerate(to_sfm(truth, INJECTED)))
    al = align_model(sfm, reads, mps, board, ChestPoseParams())
    assert al is not None
    assert abs(al.s / INJECTED.s - 1) < 2e-3
    assert np.degrees(Rotation.from_matrix(al.R @ INJECTED.R.T).magnitude()) < 0.05
    t_paper = paper_translation(Similarity(np.float64(al.s), al.R, al.t))
    np.testing.assert_allclose(t_paper, INJECTED.t / INJECTED.s, atol=5e-3 / INJECTED.s)
    # the paper's composition, written out independently of ModelAlignment.apply
    for f, T_s in sfm.items():
        R_wc = al.R @ T_s[:3, :3].T
        c = al.s * (al.R @ centre(T_s) + t_paper)
        pos, ang = errors(compose(R_wc, c)[None], truth[f][None])
        assert pos[0] < 0.005 and ang[0] < 0.05
    np.testing.assert_allclose(
        al.apply(np.stack(list(sfm.values()))),
        np.stack([compose(al.R @ T[:3, :3].T, al.s * (al.R @ centre(T) + t_paper)) for T in sfm.values()]),
        atol=1e-12,
    )
    assert al.rms_deg < 0.3 and al.n_frames <= len(truth) - 3


def test_pose_graph_undoes_sfm_orientation_drift():
    """SfM orientations drift by up to 1 degree along the take and markers are seen only in its
    first and last stretch: a rigid alignment leaves degree-level rotation errors; the pose
    graph brings the trajectory back within a fraction of that."""
    rng = np.random.default_rng(5)
    truth, times = walk()
    board = ceiling_board()
    reads = synthetic_reads(truth, board, 0.15, rng)
    for f in range(12, 33):
        reads[f] = MarkerReads(np.zeros(0, np.int64), np.zeros((0, 4, 3)), np.zeros((0, 4, 2)))
    mps = marker_poses(reads, board)
    keyframes = keyframe_indices(len(truth), 3)
    sfm, c_prev, c_drift = {}, None, None
    for f, T in zip(keyframes, to_sfm(truth[keyframes], INJECTED)):
        # drift: the SfM frame turns slowly (1 degree over the take); the trajectory bends with it
        drift = Rotation.from_rotvec(np.radians(1.0) * f / len(truth) * np.array([0.6, 0.0, 0.8])).as_matrix()
        c = centre(T)
        c_drift = c if c_prev is None else c_drift + drift @ (c - c_prev)
        c_prev = c
        sfm[int(f)] = compose(drift @ T[:3, :3].T, c_drift)
    opts = ChestPoseParams()
    al = align_model(sfm, reads, mps, board, opts)
    rigid = np.stack([al.apply(sfm[int(f)]) for f in keyframes])
    graph, stats = refine_pose_graph(sfm, al, reads, board, opts)
    graph = np.stack([graph[int(f)] for f in keyframes])
    pos_r, ang_r = errors(rigid, truth[keyframes])
    pos_g, ang_g = errors(graph, truth[keyframes])
    assert ang_r.max() > 0.4 and ang_g.max() < 0.5 * ang_r.max(), (ang_r.max(), ang_g.max())
    assert np.sqrt((pos_g**2).mean()) < 0.01
    assert stats["marker_rms_deg"] < 0.3 and abs(stats["scale_change"] - 1) < 0.01


def test_keyframes_that_their_markers_contradict_are_dropped():
    """An SfM model whose last keyframes broke off (metres away): the alignment accepts it
    on its median agreement with the marker poses, and drop_contradicted removes exactly the
    broken keyframes, those with and without a marker pose alike (their rays disagree)."""
    rng = np.random.default_rng(7)
    truth, _ = walk()
    board = ceiling_board()
    reads = synthetic_reads(truth, board, 0.15, rng)
    mps = marker_poses(reads, board)
    sfm = dict(enumerate(to_sfm(truth, INJECTED)))
    broken = list(range(len(truth) - 3, len(truth)))
    for k, f in enumerate(broken):
        T = sfm[f].copy()
        T[:3, 3] += (k + 1) * 2.0 / INJECTED.s  # 2-6 m off once aligned
        sfm[f] = T
    mps[broken[0]] = None  # one broken keyframe without a marker pose: its rays still contradict it
    opts = ChestPoseParams()
    al = align_model(sfm, reads, mps, board, opts)
    assert al is not None  # the median hides the broken tail
    keep, dropped = drop_contradicted(sfm, al, reads, mps, board, fisheye(), opts)
    assert dropped == len(broken) and sorted(keep) == sorted(set(sfm) - set(broken))
    for f in keep:
        pos, ang = errors(al.apply(keep[f])[None], truth[f][None])
        assert pos[0] < 0.01 and ang[0] < 0.1


def test_alignment_refuses_too_few_marker_frames():
    rng = np.random.default_rng(0)
    truth, _ = walk(12)
    board = ceiling_board()
    reads = synthetic_reads(truth, board, 0.1, rng)
    mps = [None] * 12
    sfm = dict(enumerate(to_sfm(truth, INJECTED)))
    assert align_model(sfm, reads, mps, board, ChestPoseParams()) is None


def test_markers_hidden_for_a_stretch_are_filled_by_sfm_and_interpolation():
    rng = np.random.default_rng(1)
    truth, times = walk()
    board = ceiling_board()
    reads = synthetic_reads(truth, board, 0.15, rng)
    mps = marker_poses(reads, board)
    hidden = range(12, 24)  # markers occluded: no reads, no PnP
    for f in hidden:
        reads[f] = MarkerReads(np.zeros(0, np.int64), np.zeros((0, 4, 3)), np.zeros((0, 4, 2)))
        mps[f] = None
    opts = ChestPoseParams()
    keyframes = keyframe_indices(len(truth), opts.keyframe_stride)
    sfm = {int(f): T for f, T in zip(keyframes, to_sfm(truth[keyframes], INJECTED))}
    al = align_model(sfm, reads, mps, board, opts)
    world = {f: al.apply(T) for f, T in sfm.items()}
    poses, source, model = fuse_trajectory(times, [world], mps, opts.min_pnp_markers, opts.max_interp_gap)
    assert set(source[keyframes]) == {"sfm"} and (model[keyframes] == 0).all()
    assert set(np.delete(source, keyframes)) == {"interp"}
    pos, ang = errors(poses, truth)
    # interpolating across h = 3 frames (0.2 s) a sinusoid of amplitude A and rate w is off by at
    # most A (1 - cos(w h / 2)): the 2 cm bob at 12 rad/s and the 8-degree sway at 4 rad/s
    h = 3 / 15.0
    assert pos[list(hidden)].max() < 0.02 * (1 - np.cos(12 * h / 2)) + 0.002
    assert ang[list(hidden)].max() < 8.0 * (1 - np.cos(4 * h / 2)) + 0.1

    # without SfM: PnP where markers are read, interpolation across gaps of at most max_interp_gap
    poses, source, _ = fuse_trajectory(times, [], mps, opts.min_pnp_markers, max_interp_gap=13)
    assert set(source[list(hidden)]) == {"interp"} and (np.delete(source, list(hidden)) == "pnp").all()
    pos, _ = errors(poses, truth)
    assert pos[list(hidden)].max() < 0.05
    poses, source, _ = fuse_trajectory(times, [], mps, opts.min_pnp_markers, max_interp_gap=12)
    assert set(source[list(hidden)]) == {"none"} and np.isnan(poses[list(hidden)]).all()


# --------------------------------------------------------------------------------------------
# the stage on the twin, and its error paths


def _capture_copy(take: Path, tmp_path: Path, left=None) -> Path:
    """A copy of ``take`` with ``left(path)`` writing its left chest video."""
    dst = tmp_path / "captures" / take.name
    shutil.copytree(take, dst)
    if left is not None:
        left(dst / "chest" / "left.mp4")
    return dst


def test_unreadable_chest_video_is_a_capture_error(take, tmp_path):
    copy = _capture_copy(take, tmp_path, lambda p: p.write_bytes(b"not a video" * 100))
    with pytest.raises(CaptureError, match="left.mp4"):
        pose_takes([load_capture(copy)], tmp_path / "out", ChestPoseParams(workers=1))
    assert not (tmp_path / "out" / take.name).exists()


def test_a_camera_without_markers_is_an_error_of_that_camera_only(take, tmp_path):
    from reach.io.video import VideoWriter

    def blank(path: Path) -> None:
        with VideoWriter(path, 15.0, (384, 384)) as w:
            for k in range(20):
                w.write(np.full((384, 384, 3), 90 + k, np.uint8))

    copy = _capture_copy(take, tmp_path, blank)
    with pytest.raises(CaptureError, match=r"no ceiling markers seen in .*left\.mp4"):
        cp.estimate_chest_trajectory(
            copy / "chest" / "left.mp4", _calib(take, "left"), _board(take), None, 15.0, ChestPoseParams()
        )
    # the stage records the camera as failed (NaN poses, the reason in the summary) and poses the other one
    (written,) = pose_takes([load_capture(copy)], tmp_path / "out", ChestPoseParams(workers=1))
    summary = json.loads((written / "summary.json").read_text())["cameras"]
    assert summary["left"]["status"] == "failed" and "no ceiling markers" in summary["left"]["reason"]
    assert summary["right"]["status"] == "ok"
    poses = read_arrays(written / "poses")
    left = poses["camera"] == "left"
    assert left.sum() == 20 and np.isnan(poses["cam_from_world"][left]).all() and set(poses["source"][left]) == {"none"}
    assert np.isfinite(poses["cam_from_world"][~left]).all(axis=(1, 2)).mean() > 0.9


def _calib(take: Path, side: str):
    return load_capture(take, check_videos=False).calibration.chest_cameras[side]


def _board(take: Path):
    return load_capture(take, check_videos=False).calibration.markers


def _n_frames(take: Path, side: str) -> int:
    return load_capture(take).chest_video_info[side].frame_count


def _truth(take: Path, side: str) -> np.ndarray:
    """``(N, 4, 4)`` true cam_from_world of every frame of the take's ``side`` chest video."""
    n = _n_frames(take, side)
    fr = read_arrays(take.parent.parent / "truth" / take.name / "frames")
    sel = fr["camera"] == f"chest_{side}"
    T = np.full((n, 4, 4), np.nan)
    T[fr["frame"][sel]] = fr["cam_from_world"][sel]
    return T


def test_sfm_failure_falls_back_to_markers_and_says_so(take, monkeypatch):
    def fail(*args, **kwargs):
        raise RuntimeError("mapping exploded")

    monkeypatch.setattr(cp, "sfm_trajectories", fail)
    traj = cp.estimate_chest_trajectory(
        take / "chest" / "left.mp4", _calib(take, "left"), _board(take), None, 15.0, ChestPoseParams()
    )
    s = traj.summary["sfm"]
    assert not s["ok"] and "mapping exploded" in s["error"] and s["models"] == []
    assert set(traj.source) <= {"pnp", "interp", "none"} and (traj.source == "pnp").sum() > len(traj.source) // 2
    assert (traj.sfm_model == -1).all()
    e = trajectory_errors(traj.cam_from_world, _truth(take, "left"))
    assert e["ate_mm"] < 150 and e["rot_deg_median"] < 2.0

    with pytest.raises(CaptureError, match="no frame could be posed.*mapping exploded"):
        cp.estimate_chest_trajectory(
            take / "chest" / "left.mp4",
            _calib(take, "left"),
            _board(take),
            None,
            15.0,
            ChestPoseParams(min_pnp_markers=50),
        )


def test_unregistered_keyframes_trigger_a_dense_second_sfm_pass(take, monkeypatch):
    """First pass: the keyframes after frame 30 stay unregistered; the second pass is asked for
    every frame within one stride of them, and its larger model is used; both passes share one
    cache of the tracked frames' features."""
    truth = _truth(take, "left")
    n = len(truth)
    calls, caches = [], []

    def fake_sfm(frames, keyframes, calib, opts, track=None, features=None):
        calls.append(np.asarray(keyframes))
        caches.append(features)
        keep = keyframes if len(calls) > 1 else keyframes[keyframes <= 30]
        return [{int(f): truth[int(f)] for f in keep}]

    monkeypatch.setattr(cp, "sfm_trajectories", fake_sfm)
    traj = cp.estimate_chest_trajectory(
        take / "chest" / "left.mp4", _calib(take, "left"), _board(take), None, 15.0, ChestPoseParams(pose_graph=False)
    )
    first, second = calls
    assert isinstance(caches[0], dict) and caches[1] is caches[0]
    assert first.tolist() == keyframe_indices(n, 3).tolist()
    assert set(range(30, n)) <= set(second.tolist()) and set(first.tolist()) <= set(second.tolist())
    assert traj.summary["sfm"]["passes"] == 2 and traj.summary["sfm"]["keyframes"] == len(second)
    assert (traj.source[second] == "sfm").all()
    sfm = traj.source == "sfm"  # the fake SfM is exact: what is left is the alignment's error
    e = trajectory_errors(traj.cam_from_world[sfm], truth[sfm])
    assert e["ate_mm"] < 10 and e["rot_deg_median"] < 0.2  # measured: 5.6 mm, 0.11 degrees


def _left_times(take: Path) -> np.ndarray:
    """A synchronised time base for the left video: ``t_ref = A k / fps + B``."""
    return 0.25 + np.arange(_n_frames(take, "left")) * 1.0002 / 15.0


def test_frame_times_of_the_wrong_length_are_a_capture_error(take):
    n = _n_frames(take, "left")
    with pytest.raises(CaptureError, match=rf"left\.mp4: frame_times: expected {n}"):
        cp.estimate_chest_trajectory(
            take / "chest" / "left.mp4",
            _calib(take, "left"),
            _board(take),
            np.arange(n - 9) / 15.0,
            15.0,
            ChestPoseParams(),
        )


@pytest.fixture(scope="module")
def stage_out(take, tmp_path_factory):
    out = tmp_path_factory.mktemp("chest_pose")
    written = pose_takes(
        [load_capture(take)], out, ChestPoseParams(workers=1), frame_times={take.name: {"left": _left_times(take)}}
    )
    assert written == [out / take.name]
    return out / take.name


def test_stage_meets_the_accuracy_targets_on_a_real_take(take, stage_out):
    """The default twin's sofa take (measured: ATE 9.7 / 11.1 mm, rotation 0.19 / 0.21 degrees): ATE
    < 30 mm and rotation < 1 degree for both cameras, most frames localised in the SfM map."""
    rows = read_arrays(stage_out / "poses")
    for side in ("left", "right"):
        sel = rows["camera"] == side
        assert (rows["frame"][sel] == np.arange(sel.sum())).all()
        e = trajectory_errors(rows["cam_from_world"][sel], _truth(take, side))
        assert e["n"] == sel.sum(), f"{side}: only {e['n']} of {sel.sum()} frames posed"
        assert e["ate_mm"] < 30 and e["rot_deg_median"] < 1.0, (side, e)
        assert (rows["source"][sel] == "sfm").sum() >= 0.8 * sel.sum()


def test_tracked_frames_are_posed_better_than_the_slerp_of_their_keyframes(take, stage_out):
    """The frames between keyframes, localised in the map (``track_frames``), against the same
    frames interpolated between the keyframes (what ``track_frames=False`` gives them)."""
    rows = read_arrays(stage_out / "poses")
    summary = json.loads((stage_out / "summary.json").read_text())["cameras"]
    for side in ("left", "right"):
        sel = rows["camera"] == side
        est, truth = rows["cam_from_world"][sel], _truth(take, side)
        keys = keyframe_indices(len(est), 3)
        assert summary[side]["sfm"]["models"][0]["tracked"] >= 0.8 * (len(est) - len(keys))
        between = np.setdiff1d(np.arange(keys[0], keys[-1]), keys)
        slerp = pose_at(est[keys], keys.astype(float), between.astype(float))
        tracked = np.degrees(geodesic_angle(est[between][:, :3, :3], truth[between][:, :3, :3]))
        interpolated = np.degrees(geodesic_angle(slerp[:, :3, :3], truth[between][:, :3, :3]))
        assert tracked.mean() < interpolated.mean(), (side, tracked.mean(), interpolated.mean())
        turning = interpolated > 0.5  # where the chest turned between the keyframes (measured: 6 and 8 frames)
        assert turning.sum() >= 3 and (tracked[turning] < interpolated[turning]).all(), side
        assert np.median(tracked[turning]) < 0.5 * np.median(interpolated[turning]), side


def test_stage_outputs_and_summary(take, stage_out):
    rows = read_arrays(stage_out / "poses")
    assert set(rows) == set(POSE_COLUMNS)
    assert rows["cam_from_world"].shape[1:] == (4, 4) and set(rows["source"]) <= set(cp.SOURCES)
    np.testing.assert_array_equal(rows["time"][rows["camera"] == "left"], _left_times(take))
    np.testing.assert_allclose(rows["time"][rows["camera"] == "right"], np.arange(_n_frames(take, "right")) / 15.0)
    ok = rows["n_markers"] > 0
    assert np.isfinite(rows["reproj_err_px"][ok]).all() and np.isnan(rows["reproj_err_px"][~ok]).all()
    assert np.nanmedian(rows["reproj_err_px"]) < 1.0
    summary = json.loads((stage_out / "summary.json").read_text())
    for side in ("left", "right"):
        s = summary["cameras"][side]
        n = int((rows["camera"] == side).sum())
        assert s["n_frames"] == n and sum(s["sources"].values()) == n
        assert s["sfm"]["ok"] and s["sfm"]["models"][0]["aligned"]
        m = s["sfm"]["models"][0]
        assert m["scale"] > 0 and len(m["t_paper"]) == 3 and m["marker_rms_deg"] < 0.5


# --------------------------------------------------------------------------------------------
# keyframes that hold the marker poses, the rig


def _fake_marker_frames(monkeypatch, tmp_path, posed: set[int], n: int = 12) -> list[np.ndarray]:
    """A blank ``n``-frame chest video whose frames ``posed`` read two markers and solve a pose
    (``estimate_marker_pose`` faked); returns the keyframes SfM is asked for (SfM fails, so the
    trajectory falls back to the marker poses)."""
    from reach.annotate.markers import MarkerPose
    from reach.io.capture import ChestCameraCalib, MarkerBoard
    from reach.io.video import VideoWriter

    video = tmp_path / "left.mp4"
    with VideoWriter(video, 15.0, (64, 64)) as w:
        for k in range(n):
            w.write(np.full((64, 64, 3), 80 + k, np.uint8))
    calls = iter(range(n))
    pose = compose(np.eye(3), np.array([1.0, 1.0, 1.3]))

    def fake_marker_pose(gray, camera, corners, *args, **kwargs):
        k = next(calls)
        if k not in posed:
            return MarkerReads(np.zeros(0, np.int64), np.zeros((0, 4, 3)), np.zeros((0, 4, 2))), None
        rays = np.tile(np.array([0.0, 0.0, 1.0]), (2, 4, 1))
        return MarkerReads(np.array([1, 2]), rays, np.zeros((2, 4, 2))), MarkerPose(pose, np.array([1, 2]), 0.1, 0.01)

    asked = []

    def failing_sfm(frames, keyframes, calib, opts, track=None, features=None):
        asked.append(np.asarray(keyframes))
        raise RuntimeError("no model")

    monkeypatch.setattr(cp, "estimate_marker_pose", fake_marker_pose)
    monkeypatch.setattr(cp, "sfm_trajectories", failing_sfm)
    K = np.array([[20.0, 0, 31.5], [0, 20.0, 31.5], [0, 0, 1]])
    calib = ChestCameraCalib("left", 64, 64, K, [0.0] * 4, 175.0)
    square = np.array([[0, 0, 2.6], [0.15, 0, 2.6], [0.15, 0.15, 2.6], [0, 0.15, 2.6]])
    board = MarkerBoard("DICT_4X4_50", 0.15, {1: square, 2: square + [1.0, 0, 0]})
    traj = cp.estimate_chest_trajectory(video, calib, board, None, 15.0, ChestPoseParams(min_align_frames=5))
    assert set(np.flatnonzero(traj.source == "pnp")) == posed
    return asked


def test_a_camera_seeing_markers_on_few_frames_maps_those_frames_too(monkeypatch, tmp_path):
    """Markers on frames 4 and 7 only, neither a stride keyframe (0, 3, 6, 9, 11): SfM is given
    them as well, or no model could be aligned to the markers."""
    (keyframes,) = _fake_marker_frames(monkeypatch, tmp_path, {4, 7})
    assert keyframes.tolist() == sorted({*keyframe_indices(12, 3).tolist(), 4, 7})


def test_a_camera_seeing_markers_on_enough_keyframes_keeps_the_stride(monkeypatch, tmp_path):
    (keyframes,) = _fake_marker_frames(monkeypatch, tmp_path, {0, 3, 4, 6, 9, 11})
    assert keyframes.tolist() == keyframe_indices(12, 3).tolist()


def _trajectory(poses: np.ndarray, source: np.ndarray, status: str = "ok") -> cp.ChestTrajectory:
    n = len(poses)
    poses = np.where((source == "none")[:, None, None], np.nan, poses)
    return cp.ChestTrajectory(
        poses, source.astype(object), np.full(n, -1), np.zeros(n, np.int64), np.full(n, np.nan), np.full(n, np.nan),
        {"status": status},
    )  # fmt: skip


def _rig_scene(n: int = 40):
    """A right chest camera turning at a constant rate about a fixed axis while its centre moves
    on a line (interpolation is exact), on its own clock 31 ms after the left one's, and the
    left camera rigidly beside it: (right_from_left, left truth, left times, right truth, right times)."""
    axis = np.array([0.2, -0.9, 0.4]) / np.linalg.norm([0.2, -0.9, 0.4])

    def right_at(t):
        return compose(
            Rotation.from_rotvec(axis * 1.5 * t).as_matrix(), np.array([0.5, 1.0, 1.3]) + np.array([0.8, 0.1, 0.0]) * t
        )

    right_from_left = np.eye(4)
    right_from_left[:3, :3] = Rotation.from_euler("xyz", [4.0, -70.0, 2.0], degrees=True).as_matrix()
    right_from_left[:3, 3] = [-0.12, 0.01, 0.03]
    t_left, t_right = np.arange(n) / 15.0, 0.031 + np.arange(n) / 15.0
    left = np.stack([np.linalg.inv(right_from_left) @ right_at(t) for t in t_left])
    right = np.stack([right_at(t) for t in t_right])
    return right_from_left, left, t_left, right, t_right


def test_rig_fills_the_unposed_frames_exactly_and_nothing_else():
    rfl, left, t_left, right, t_right = _rig_scene()
    src_left = np.array(["sfm"] * 40, object)
    src_left[10:21] = "none"
    src_left[30:36] = "none"
    src_right = np.array(["interp"] * 40, object)
    src_right[28:38] = "none"  # a gap longer than max_gap: left's frames 30-35 stay unposed
    src_right[5:8] = "rig"  # what the right camera got from the rig is not passed back
    own = _trajectory(left, src_left)
    filled = cp.fill_from_rig(own, t_left, _trajectory(right, src_right), t_right, np.linalg.inv(rfl), 0.2)
    assert (filled.source[10:21] == "rig").all() and (filled.source[30:36] == "none").all()
    np.testing.assert_allclose(filled.cam_from_world[10:21], left[10:21], atol=1e-9)
    keep = filled.source != "rig"
    np.testing.assert_array_equal(filled.cam_from_world[keep], own.cam_from_world[keep])  # NaN where unposed
    assert filled.summary["rig_frames"] == 11 and filled.summary["sources"]["none"] == 6
    assert own.summary == {"status": "ok"} and (own.source[10:21] == "none").all()  # the input is untouched

    # the right camera from the left one, through right_from_left itself (the left centre swings
    # about the right one's line on the rig's lever arm: interpolating it is off by < 1 mm)
    src_right = np.array(["sfm"] * 40, object)
    src_right[:6] = "none"
    filled = cp.fill_from_rig(
        _trajectory(right, src_right), t_right, _trajectory(left, np.array(["sfm"] * 40, object)), t_left, rfl, 0.2
    )
    pos, ang = errors(filled.cam_from_world[:6], right[:6])
    assert pos.max() < 1e-3 and ang.max() < 1e-6


def test_a_camera_posed_only_through_the_rig_says_so():
    from reach.stages.chest_pose import _rig_filled

    rfl, left, t_left, right, t_right = _rig_scene()
    trajs = {
        "left": _trajectory(left, np.array(["none"] * 40, object), status="failed"),
        "right": _trajectory(right, np.array(["sfm"] * 40, object)),
    }
    out = _rig_filled(trajs, {"left": t_left, "right": t_right}, rfl, 0.2)
    assert out["left"].summary["status"] == "rig" and out["right"] is trajs["right"]
    assert (out["left"].source[1:] == "rig").all() and out["left"].source[0] == "none"  # before right's first frame
    with pytest.raises(ValueError, match="own_from_other"):
        cp.fill_from_rig(trajs["left"], t_left, trajs["right"], t_right, np.eye(3), 0.2)
