"""``reach evaluate``: exact scores for exact predictions, per-clip means, the flat summary."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import torch

from reach import evaluation as E
from reach import prediction as P
from reach.geometry.rotations import axis_angle_to_matrix
from reach.io.shards import ShardWriter
from reach.tokens.dataset import load_tokens


def _truth_predictions(take) -> P.Predictions:
    lab = take.labels
    return P.Predictions(
        hand_pose=lab["label_hand_pose"].double().numpy(),
        betas=lab["label_betas"].double().numpy(),
        O_world=axis_angle_to_matrix(lab["label_global_orient"].double()).numpy(),
        wrist=lab["label_joints"][:, :, 0].double().numpy(),
        cameras=[0, 1],
    )


def test_the_truth_scores_zero(tokenised):
    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    df = E.score_take(_truth_predictions(take), take, root / "truth", tmp / "sync", root / "captures")
    assert len(df) == 2 * take.n_frames and set(df["hand"]) == {"left", "right"}
    # the labels are the truth's parameters interpolated at the frame times (float32), the truth's
    # joints are interpolated joints: the two differ by a fraction of a millimetre between samples
    for m, tol in (
        ("pa_mpjpe_mm", 0.5),
        ("mpjpe_mm", 0.5),
        ("wrist_mm", 0.05),
        ("joint_angle_deg", 0.01),
        ("global_orient_deg", 0.05),
        ("accel_mm_s2", 100.0),
    ):
        v = df[m].to_numpy(float)
        assert np.nanmax(v) < tol, m
    assert set(df["bin"]) <= {"near", "medium", "distant"}


def test_a_wrong_pose_is_scored_against_the_truth(tokenised):
    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    p = _truth_predictions(take)
    p.hand_pose = p.hand_pose + 0.3
    p.wrist = p.wrist + np.array([0.0, 0.0, 0.1])
    df = E.score_take(p, take, root / "truth", tmp / "sync", root / "captures")
    assert df["pa_mpjpe_mm"].mean() > 1.0 and df["joint_angle_deg"].min() > 5.0
    assert df["wrist_mm"].to_numpy() == pytest.approx(100.0, abs=0.1)


def test_mean_pose_predictor(tokenised):
    root, tmp, out, _, _ = tokenised
    train = load_tokens(out, ("train",))
    mean = P.mean_pose_model(train)
    lab = train[0].labels
    assert np.allclose(mean["hand_pose"][1], lab["label_hand_pose"][:, 1].double().mean(0).numpy(), atol=1e-6)
    R = mean["O_world"]
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-6)
    # placed at the annotation's hand keypoints; binned by the cameras the other models are scored from
    take = load_tokens(out, ("test",))[0]
    ann = tmp / "ann_for_mean_pose" / take.take / "hands"
    hands = np.random.default_rng(0).normal(size=(take.n_frames, 2, 3))
    with ShardWriter(ann) as w:
        w.write({"ref_frame": take.ref_frame, "left_hand_keypoint": hands[:, 0], "right_hand_keypoint": hands[:, 1]})
    pred = P.predict_mean_pose(mean, take, tmp / "ann_for_mean_pose", n_cameras=2)
    assert pred.cameras == P.eval_cameras(take, 2).tolist()
    assert np.allclose(pred.wrist, hands)


def test_per_clip_means_match_a_naive_loop():
    rng = np.random.default_rng(0)
    rows = []
    for take in ("a", "b"):
        for f in range(31):
            for hand in ("left", "right"):
                rows.append(
                    {
                        "take": take,
                        "time_ref": 10.0 + f / 15,
                        "hand": hand,
                        "distance_m": 3 + rng.random(),
                        **{m: rng.random() for m in E.METRICS},
                    }
                )
    df = pd.DataFrame(rows)
    clips = E.per_clip(df, 1.0)
    for (take, clip), g in clips.groupby(["take", "clip"]):
        sel = [r for r in rows if r["take"] == take and int((r["time_ref"] - 10.0) // 1.0) == clip]
        assert int(g["n"].iloc[0]) == len(sel)
        for m in E.METRICS:
            assert g[m].iloc[0] == pytest.approx(np.mean([r[m] for r in sel]))
    assert sorted(clips["clip"].unique()) == [0, 1, 2]  # 31 frames at 15 FPS: clips of 15, 15, 1 frames


def test_summary_has_the_same_flat_keys_for_every_model(tmp_path):
    df = pd.DataFrame(
        {
            "take": "a",
            "time_ref": np.arange(8) / 4,
            "hand": "left",
            "distance_m": [2, 3, 5, 6, 7, 9, 9, 9],
            **{m: np.arange(8, dtype=float) for m in E.METRICS},
        }
    )
    df["bin"] = pd.cut(df["distance_m"], [0, 4, 8, np.inf], labels=["near", "medium", "distant"], right=False).astype(
        str
    )
    s = E.write_evaluation("x", df, 1.0, tmp_path / "eval", tmp_path / "x.json")
    saved = json.loads((tmp_path / "x.json").read_text())
    assert "model" not in saved and saved["n_samples"] == 8 and saved["n_clips"] == 2 and saved["wrist_share"] == 1.0
    for m in E.METRICS:
        assert saved[m] == pytest.approx(3.5) and saved[f"{m}_std"] == pytest.approx(np.std(np.arange(8)))
        assert saved[f"{m}_median"] == pytest.approx(3.5)
    skewed = df.assign(wrist_mm=[1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 9000.0])  # one wrist metres away
    summary = E.summarize(skewed, E.per_clip(skewed))
    assert summary["wrist_mm_median"] == pytest.approx(2.5) and summary["wrist_mm"] == pytest.approx(9016 / 8)
    assert saved["pa_mpjpe_mm_near"] == pytest.approx(0.5) and saved["n_distant"] == 3
    assert saved["pa_mpjpe_mm_distant"] == pytest.approx(6.0)
    assert (tmp_path / "eval" / "per_clip.parquet").is_file() and s["model"] == "x"
    empty = df.assign(bin="near")
    assert E.summarize(empty, E.per_clip(empty))["pa_mpjpe_mm_distant"] is None
    # with the distance breakdown's rows, the bins are theirs and everything else the headline's
    per_camera = pd.concat([df.assign(bin="distant", pa_mpjpe_mm=10.0), df.assign(bin="near", pa_mpjpe_mm=1.0)])
    b = E.summarize(df, E.per_clip(df), per_camera)
    assert b["n_distant"] == 8 and b["n_near"] == 8 and b["n_medium"] == 0 and b["pa_mpjpe_mm_medium"] is None
    assert b["pa_mpjpe_mm_distant"] == 10.0 and b["pa_mpjpe_mm"] == pytest.approx(3.5) and b["n_samples"] == 8


def test_single_view_scores_are_averaged_over_the_views(tokenised):
    """Two per-view predictions: each metric is the mean of the two views' own scores, per frame
    and hand (a naive loop over the rows), and the distance the mean of their distances."""
    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    a, b = _truth_predictions(take), _truth_predictions(take)
    a.cameras, b.cameras = [0], [1]
    b.hand_pose = b.hand_pose + 0.2
    b.wrist = b.wrist + 0.05
    df = E.score_views([a, b], take, root / "truth", tmp / "sync", root / "captures")
    da = E.score_take(a, take, root / "truth", tmp / "sync", root / "captures")
    db = E.score_take(b, take, root / "truth", tmp / "sync", root / "captures")
    assert len(df) == len(da)
    for i in range(len(df)):
        r = df.iloc[i]
        ra = da[(da["ref_frame"] == r["ref_frame"]) & (da["hand"] == r["hand"])].iloc[0]
        rb = db[(db["ref_frame"] == r["ref_frame"]) & (db["hand"] == r["hand"])].iloc[0]
        for m in ("pa_mpjpe_mm", "joint_angle_deg", "wrist_mm", "distance_m"):
            assert r[m] == pytest.approx((ra[m] + rb[m]) / 2), m
    assert set(df.columns) == set(da.columns) - {"camera"}  # a view set's rows name no one camera


def test_prediction_records_hold_world_joints_and_truth(tokenised):
    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    p = _truth_predictions(take)
    rec = E.prediction_record([p], take, root / "truth", tmp / "sync", root / "captures")
    F, C = take.n_frames, len(take.cameras)
    assert rec["joints"].shape == (1, F, 2, 21, 3) and rec["gt_joints"].shape == (F, 2, 21, 3)
    assert rec["views"].tolist() == [[0, 1]] and rec["video_frame"].shape == (F, C)
    assert np.abs(rec["joints"][0] - rec["gt_joints"]).max() < 2e-3  # the truth's parameters → the truth's joints
    assert np.allclose(rec["joints_rel"][0], rec["joints"][0] - rec["joints"][0, :, :, :1])


def test_predictions_are_posed_with_the_labels_hand_model(tokenised, tmp_path):
    """With MANO as the labels' hand model (HaMeR's θ/β), the scored joints are MANO's: the
    records hold exactly the MANO layer's joints of the predicted parameters, and the scores move."""
    from body.mano_fixture import write_mano_dir

    from reach.body.hand import HandLayer
    from reach.body.hand_model import HandModel
    from reach.body.mano import load_mano
    from reach.geometry.rotations import matrix_to_axis_angle

    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    p = _truth_predictions(take)
    mano = HandModel(write_mano_dir(tmp_path / "mano"))
    rec = E.prediction_record([p], take, root / "truth", tmp / "sync", root / "captures", mano)
    for h, side in enumerate(("left", "right")):
        layer = HandLayer(
            load_mano(mano.mano_dir / f"MANO_{side.upper()}.pkl"), flat_hand_mean=True, dtype=torch.float64
        )
        J = layer(
            matrix_to_axis_angle(torch.as_tensor(p.O_world[:, h])),
            torch.as_tensor(p.hand_pose[:, h]),
            torch.as_tensor(p.betas[:, h]),
        ).joints.numpy()
        assert np.allclose(rec["joints_rel"][0, :, h], J - J[:, :1], atol=1e-9)
    reach = E.score_take(p, take, root / "truth", tmp / "sync", root / "captures")
    other = E.score_take(p, take, root / "truth", tmp / "sync", root / "captures", mano)
    assert other["mpjpe_mm"].min() > 10 * reach["mpjpe_mm"].max()  # a random MANO is not the twin's hand
    assert np.allclose(other["joint_angle_deg"], reach["joint_angle_deg"])  # θ itself is scored as it is


def test_reference_views_put_each_camera_first_once(tokenised):
    """One view set per camera, that camera first, then the others by how often they see the
    person (ties by id): a naive loop over the cameras' counts."""
    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    seen = take.views["view_ok"].float().sum(0).tolist()
    C = len(take.cameras)
    for n in (1, 2, 3, C + 2):
        sets = P.reference_views(take, n)
        assert [int(s[0]) for s in sets] == list(range(C))
        for s in sets:
            assert len(s) == min(n, C) and len(set(s.tolist())) == len(s)
            rest = [o for o in range(C) if o != s[0]]
            best = sorted(rest, key=lambda o: (-seen[o], o))
            assert s[1:].tolist() == best[: len(s) - 1]


def test_the_distance_breakdown_bins_by_the_reference_camera(tokenised, tmp_path):
    """``distance_to="reference"`` measures from the hand's true wrist to the first camera only
    (its centre from the capture's calibration), ``"mean"`` averages over the cameras; the
    breakdown's rows (``per_camera.parquet``) hold every camera of the take once per (frame,
    hand), and the metrics' bin counts are theirs."""
    from reach.artifacts.sync import read_time_model
    from reach.io.capture import load_capture
    from reach.tokens.labels import labels_from_truth

    root, tmp, out, _, _ = tokenised
    (take,) = load_tokens(out, ("test",))
    cap = load_capture(root / "captures" / take.take, check_videos=False)
    ref = read_time_model(tmp / "sync", take.take)["reference"]
    wrist = labels_from_truth(root / "truth", take.take, ref, take.time_ref)["label_joints"][:, :, 0]  # (F, 2, 3)
    centre = {c: cap.room_camera(c).center for c in take.cameras}
    p = _truth_predictions(take)
    p.cameras = [1, 0]
    by_ref = E.score_take(p, take, root / "truth", tmp / "sync", root / "captures", distance_to="reference")
    by_mean = E.score_take(p, take, root / "truth", tmp / "sync", root / "captures")
    for h, side in enumerate(("left", "right")):
        d1 = np.linalg.norm(wrist[:, h] - centre[take.cameras[1]], axis=-1)
        d0 = np.linalg.norm(wrist[:, h] - centre[take.cameras[0]], axis=-1)
        np.testing.assert_allclose(by_ref[by_ref["hand"] == side]["distance_m"], d1, rtol=1e-5)
        np.testing.assert_allclose(by_mean[by_mean["hand"] == side]["distance_m"], (d0 + d1) / 2, rtol=1e-5)
    assert set(by_ref["camera"]) == {take.cameras[1]}
    with pytest.raises(ValueError, match="distance_to"):
        E.score_take(p, take, root / "truth", tmp / "sync", root / "captures", distance_to="nearest")
    by_camera = [
        [dataclasses.replace(_truth_predictions(take), cameras=v.tolist()) for v in P.reference_views(take, 2)]
    ]
    s = E.evaluate_predictions(
        "truth", [[_truth_predictions(take)]], by_camera, [take], root / "truth", tmp / "sync", root / "captures",
        1.0, tmp_path / "eval", tmp_path / "truth.json",
    )  # fmt: skip
    rows = pd.read_parquet(tmp_path / "eval" / "per_camera.parquet")
    assert len(rows) == len(take.cameras) * 2 * take.n_frames
    assert sorted(rows["camera"].unique()) == sorted(take.cameras)
    assert s["n_near"] + s["n_medium"] + s["n_distant"] == len(rows) and s["n_samples"] == 2 * take.n_frames
