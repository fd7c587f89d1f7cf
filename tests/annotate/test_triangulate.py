"""Triangulation stage: keypoint interpolation vs a naive loop, and a tiny twin with known joints."""

from __future__ import annotations

import numpy as np
import pytest

from reach.annotate.triangulate import chest_left, interpolate_keypoints, triangulate_take
from reach.artifacts.chest_pose import write_chest_poses
from reach.artifacts.sync import read_time_model
from reach.body.coco import MIRROR, NAMES, left_axis
from reach.io.capture import load_capture
from reach.io.errors import CaptureError
from reach.io.shards import read_arrays
from reach.params import ParamsError, SyncParams, TriangulateParams, parse_params
from reach.stages.sync import sync_takes
from reach.synth.truth import interp_at


def test_interpolate_keypoints_matches_a_naive_loop_with_rolling_shutter():
    rng = np.random.default_rng(0)
    F, K, H, readout = 12, 3, 100, 0.04
    frames = np.arange(F)
    t_frame = 0.1 * frames + 0.013
    kp = np.concatenate([rng.uniform(0, 99, (F, K, 2)), rng.uniform(0.5, 1, (F, K, 1))], -1)
    query = np.array([0.05, 0.33, 0.571, 0.9, 1.2, 1.5])
    out = interpolate_keypoints(frames, kp, t_frame, {7}, query, H, readout)
    for q, row in zip(query, out):
        for j in range(K):
            t = t_frame + kp[:, j, 1] / H * readout
            i1 = int(np.clip(np.searchsorted(t, q), 1, F - 1))
            i0 = i1 - 1
            if not (t[0] <= q <= t[-1]) or 7 in (i0, i1) or (i0 == 6 and i1 == 8):
                assert row[j, 2] == 0 and np.isnan(row[j, 0])
                continue
            w = (q - t[i0]) / (t[i1] - t[i0])
            np.testing.assert_allclose(row[j, :2], (1 - w) * kp[i0, j, :2] + w * kp[i1, j, :2])
            assert row[j, 2] == min(kp[i0, j, 2], kp[i1, j, 2])


@pytest.fixture(scope="module")
def synced(tiny_twin, tmp_path_factory):
    """``(root, sync_dir, chest_dir)``: the tiny twin synchronised, and chest poses that are the
    truth's (what ``reach chest-pose`` estimates; only their sides matter here)."""
    root, _ = tiny_twin
    out = tmp_path_factory.mktemp("sync")
    takes = sorted((root / "captures").iterdir())
    sync_takes(takes, out, SyncParams(workers=1))
    chest = tmp_path_factory.mktemp("chest_pose")
    for take in takes:
        frames = read_arrays(root / "truth" / take.name / "frames")
        columns = {}
        for side in ("left", "right"):
            sel = frames["camera"] == f"chest_{side}"
            n = int(sel.sum())
            columns[side] = {
                "frame": frames["frame"][sel],
                "time": frames["time"][sel],
                "cam_from_world": frames["cam_from_world"][sel],
                "source": np.full(n, "pnp", dtype=object),
                "sfm_model": np.full(n, -1),
                "n_markers": np.full(n, 4),
                "reproj_err_px": np.zeros(n),
                "marker_err_deg": np.zeros(n),
                "marker_gap_s": np.zeros(n),
            }
        write_chest_poses(chest, take.name, columns, {})
    return root, out, chest


def _oracle_body2d(root, take, outlier_share, rng, noise_px=0.5, mirrored_share=0.0):
    """body2d rows made from the truth's projected joints (+ ``noise_px`` noise), a share of them moved
    far away with full confidence (outlier detections); in ``mirrored_share`` of the frames of each
    view every left and right keypoint trade names (a detector that sees the person from behind)."""
    cap = load_capture(root / "captures" / take)
    hands = read_arrays(root / "truth" / take / "hands", columns=["time", "body_joints"])
    frames = read_arrays(root / "truth" / take / "frames")
    cols = {k: [] for k in ("take", "camera", "frame", "keypoints", "region", "seg")}
    for cam_id in cap.room_camera_ids:
        cam = cap.room_camera(cam_id)
        sel = np.flatnonzero(frames["camera"] == cam_id)
        J = interp_at(hands["time"], hands["body_joints"], frames["time"][sel])[:, :17]
        uv = cam.project(J.reshape(-1, 3)).reshape(len(sel), 17, 2) + rng.normal(0, noise_px, (len(sel), 17, 2))
        bad = rng.random((len(sel), 17)) < outlier_share
        uv[bad] += rng.uniform(40, 80, (bad.sum(), 2)) * rng.choice([-1, 1], (bad.sum(), 2))
        mirrored = rng.random(len(sel)) < mirrored_share
        uv[mirrored] = uv[mirrored][:, list(MIRROR)]
        cols["take"] += [take] * len(sel)
        cols["camera"] += [cam_id] * len(sel)
        cols["frame"] += list(frames["frame"][sel])
        cols["keypoints"] += list(np.concatenate([uv, np.ones((len(sel), 17, 1))], -1))
        cols["region"] += [np.full(4, np.nan)] * len(sel)
        cols["seg"] += [np.zeros((4, 3), np.uint8)] * len(sel)
    return {k: np.asarray(v, dtype=object) if k in ("take", "camera") else np.asarray(v) for k, v in cols.items()}


def _truth_at_reference_times(root, sync_dir, take, time_ref):
    """The truth's body joints (17) at reference-clock times (the reference camera's true clock)."""
    import json

    ref = json.loads((sync_dir / take / "time_model.json").read_text())["reference"]
    c = json.loads((root / "truth" / take / "clocks.json").read_text())["cameras"][ref]
    t_true = c["start_s"] + (1 + c["drift_ppm"] * 1e-6) * time_ref
    hands = read_arrays(root / "truth" / take / "hands", columns=["time", "body_joints"])
    return interp_at(hands["time"], hands["body_joints"], t_true)[:, :17]


@pytest.mark.parametrize(
    "noise_px, outliers, median_mm, ok_share", [(0.0, 0.0, 2.0, 0.97), (0.0, 0.2, 2.0, 0.7), (0.25, 0.2, 30.0, 0.7)]
)
def test_triangulation_recovers_the_truth_joints(synced, noise_px, outliers, median_mm, ok_share):
    """Exact 2D keypoints give the truth to < 2 mm (sync, interpolation and rays agree); 20 %
    outlier detections (moved 40-80 px, full confidence) are rejected. The tiny twin's 192 px
    cameras turn 0.25 px of noise into centimetres at room distances. It has 3 cameras, so an
    outlier in one view leaves two to agree: ``min_views=2``."""
    root, sync_dir, chest_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, outliers, np.random.default_rng(1), noise_px)
    opts = TriangulateParams(rolling_shutter=False, min_views=2)  # the twin renders frames at one instant
    cols = triangulate_take(root / "captures" / take, sync_dir, chest_dir, body2d, opts)
    truth = _truth_at_reference_times(root, sync_dir, take, cols["time_ref"])
    ok = cols["joint_ok"]
    err = np.linalg.norm(cols["joints"] - truth, axis=-1)[ok]
    # at the take's first and last reference frame the other cameras' clocks may not bracket the
    # reference time (no view to interpolate), so the share counts the frames in between
    inner = ok[1:-1]
    assert inner.mean() > ok_share and np.median(err) * 1000 < median_mm, (inner.mean(), np.median(err))
    assert np.isfinite(cols["joints_paper"]).all(-1).mean() > 0.5


def test_min_views_rejects_joints_seen_by_two_cameras_only(synced):
    """Two views cannot outvote a wrong detection, so by default (``min_views=3``) a joint that only
    two cameras see is not accepted; ``min_views=2`` accepts it from the same keypoints."""
    root, sync_dir, chest_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, 0.0, np.random.default_rng(2), 0.0)
    cams = sorted(set(body2d["camera"]))
    assert len(cams) >= 3
    hidden = np.isin(body2d["camera"], cams[2:])
    body2d["keypoints"][hidden, 9] = [np.nan, np.nan, 0.0]  # the left wrist: only cameras 0 and 1 see it
    cap_dir = root / "captures" / take
    strict, loose = (
        triangulate_take(cap_dir, sync_dir, chest_dir, body2d, TriangulateParams(min_views=n)) for n in (3, 2)
    )
    assert not strict["joint_ok"][:, 9].any()
    assert loose["joint_ok"][:, 9].mean() > 0.9 and (loose["joint_views"][loose["joint_ok"][:, 9], 9] == 2).all()
    assert strict["joint_ok"][:, 10].mean() > 0.9  # the right wrist is still seen by every camera


def test_more_min_views_than_synchronised_cameras_is_a_clear_error(synced):
    root, sync_dir, chest_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, 0.0, np.random.default_rng(3), 0.0)
    with pytest.raises(CaptureError, match=r"time_model\.json.*needs 4 \(triangulate\.min_views\)"):
        triangulate_take(root / "captures" / take, sync_dir, chest_dir, body2d, TriangulateParams(min_views=4))


@pytest.mark.parametrize("bad", [1, 0, 2.5, True])
def test_min_views_must_be_an_int_of_at_least_two(bad):
    with pytest.raises(ParamsError, match=r"triangulate\.min_views"):
        parse_params({"triangulate": {"min_views": bad}})


def _chest_dir_turned(chest_dir, take, out):
    """The chest poses of ``take`` with each camera turned 180 degrees about its optical axis (a
    harness worn upside down): their image x, and so the left they name, points the other way."""
    poses = read_arrays(chest_dir / take / "poses")
    turn = np.diag([-1.0, -1.0, 1.0, 1.0])
    columns = {}
    for side in ("left", "right"):
        sel = poses["camera"] == side
        columns[side] = {k: v[sel] for k, v in poses.items() if k != "camera"}
        columns[side]["cam_from_world"] = turn @ columns[side]["cam_from_world"]
    write_chest_poses(out, take, columns, {})
    return out


def test_chest_left_points_to_the_persons_left(synced):
    """The chest cameras' -x axes against the truth skeleton's shoulders, hips and ears."""
    root, sync_dir, chest_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    model = read_time_model(sync_dir, take)
    query = np.linspace(0.2, 1.5, 12)
    left = chest_left(chest_dir, take, model, query)
    truth = left_axis(_truth_at_reference_times(root, sync_dir, take, query))
    cos = np.sum(left * truth, 1) / np.linalg.norm(truth, axis=1)
    assert (cos > 0.9).all(), cos
    np.testing.assert_allclose(np.linalg.norm(left, axis=1), 1.0)
    far = chest_left(chest_dir, take, model, np.array([-5.0, 100.0]))  # no chest frame within 0.5 s
    assert np.isnan(far).all()


def test_left_axis_follows_the_labels():
    names = {n: i for i, n in enumerate(NAMES)}
    joints = np.zeros((3, 17, 3))
    for part, half_width in (("shoulder", 0.2), ("hip", 0.15), ("ear", 0.08)):
        joints[:, names[f"left_{part}"], 0] = half_width
        joints[:, names[f"right_{part}"], 0] = -half_width
    joints[1] = joints[1][list(MIRROR)]
    joints[2, [names["left_shoulder"], names["left_hip"], names["left_ear"]]] = np.nan
    axis = left_axis(joints)
    np.testing.assert_allclose(axis[0], [0.86, 0, 0])
    np.testing.assert_allclose(axis[1], [-0.86, 0, 0])
    assert np.isnan(axis[2]).all()


@pytest.mark.parametrize("resolve", [True, False])
def test_views_that_swap_left_and_right_are_put_back(synced, tmp_path, resolve):
    """In 30 % of each view's frames the detector names every side the other way round (so in
    some frames all three views do, which only the chest cameras can tell). Resolved, the joints
    are those of the same detections with their sides right; as detected, the wrists of many
    frames land on the wrong side or nowhere; and a chest harness worn upside down makes every
    left a right."""
    root, sync_dir, chest_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    cap_dir = root / "captures" / take
    opts = TriangulateParams(min_views=2, resolve_sides=resolve)
    right = triangulate_take(
        cap_dir, sync_dir, chest_dir, _oracle_body2d(root, take, 0.0, np.random.default_rng(4), 0.0), opts
    )
    body2d = _oracle_body2d(root, take, 0.0, np.random.default_rng(4), 0.0, mirrored_share=0.3)
    cols = triangulate_take(cap_dir, sync_dir, chest_dir, body2d, opts)
    wrists = [NAMES.index("left_wrist"), NAMES.index("right_wrist")]
    err = np.linalg.norm(cols["joints"] - right["joints"], axis=-1)[:, wrists]
    if resolve:
        np.testing.assert_allclose(cols["joints"], right["joints"], atol=1e-9)
        assert (cols["mirrored_views"][1:-1] > 0).mean() > 0.5
        turned = _chest_dir_turned(chest_dir, take, tmp_path / "turned")
        swapped = triangulate_take(cap_dir, sync_dir, turned, body2d, opts)
        np.testing.assert_allclose(swapped["joints"], cols["joints"][:, list(MIRROR)])
    else:
        assert (~(err < 0.01)).mean() > 0.3, (~(err < 0.01)).mean()
        assert (cols["mirrored_views"] == 0).all()
