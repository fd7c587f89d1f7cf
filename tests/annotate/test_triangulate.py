"""Triangulation stage: keypoint interpolation vs a naive loop, and a tiny twin with known joints."""

from __future__ import annotations

import numpy as np
import pytest

from reach.annotate.triangulate import interpolate_keypoints, triangulate_take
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
    root, _ = tiny_twin
    out = tmp_path_factory.mktemp("sync")
    sync_takes(sorted((root / "captures").iterdir()), out, SyncParams(workers=1))
    return root, out


def _oracle_body2d(root, take, outlier_share, rng, noise_px=0.5):
    """body2d rows made from the truth's projected joints (+ ``noise_px`` noise), a share of them moved
    far away with full confidence (outlier detections)."""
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
    root, sync_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, outliers, np.random.default_rng(1), noise_px)
    opts = TriangulateParams(rolling_shutter=False, min_views=2)  # the twin renders frames at one instant
    cols = triangulate_take(root / "captures" / take, sync_dir, body2d, opts)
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
    root, sync_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, 0.0, np.random.default_rng(2), 0.0)
    cams = sorted(set(body2d["camera"]))
    assert len(cams) >= 3
    hidden = np.isin(body2d["camera"], cams[2:])
    body2d["keypoints"][hidden, 9] = [np.nan, np.nan, 0.0]  # the left wrist: only cameras 0 and 1 see it
    cap_dir = root / "captures" / take
    strict, loose = (triangulate_take(cap_dir, sync_dir, body2d, TriangulateParams(min_views=n)) for n in (3, 2))
    assert not strict["joint_ok"][:, 9].any()
    assert loose["joint_ok"][:, 9].mean() > 0.9 and (loose["joint_views"][loose["joint_ok"][:, 9], 9] == 2).all()
    assert strict["joint_ok"][:, 10].mean() > 0.9  # the right wrist is still seen by every camera


def test_more_min_views_than_synchronised_cameras_is_a_clear_error(synced):
    root, sync_dir = synced
    take = sorted((root / "captures").iterdir())[0].name
    body2d = _oracle_body2d(root, take, 0.0, np.random.default_rng(3), 0.0)
    with pytest.raises(CaptureError, match=r"time_model\.json.*needs 4 \(triangulate\.min_views\)"):
        triangulate_take(root / "captures" / take, sync_dir, body2d, TriangulateParams(min_views=4))


@pytest.mark.parametrize("bad", [1, 0, 2.5, True])
def test_min_views_must_be_an_int_of_at_least_two(bad):
    with pytest.raises(ParamsError, match=r"triangulate\.min_views"):
        parse_params({"triangulate": {"min_views": bad}})
