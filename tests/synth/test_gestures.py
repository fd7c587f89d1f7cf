"""The free-hand gesture stream and the motion statistics of the twin."""

from __future__ import annotations

import collections
import json

import numpy as np
import pytest

from reach.io.capture import find_captures, load_capture
from reach.io.shards import read_arrays
from reach.split import assign_splits
from reach.synth import grasps as G
from reach.synth.activities.gestures import FREE_HAND_LABELS, FreeHand, context_weights
from reach.synth.stats import motion_stats, twin_stats


def _stream(seed=0, prefs_seed=0, tempo=1.0, fps=30.0, n=3000, context="stand"):
    prefs = FreeHand.person_prefs(np.random.default_rng(prefs_seed))
    return FreeHand(np.random.default_rng(seed), prefs, tempo, fps).take(n, context)


def test_every_label_has_a_template_within_the_joint_limits():
    assert set(FREE_HAND_LABELS) <= set(G.GRASP_NAMES)
    assert len(set(G.GRASP_NAMES)) == len(G.GRASP_NAMES)
    for name in G.GRASP_NAMES:
        g = G.grasp_anatomical(name)
        assert np.all(g >= G.JOINT_LIMITS[..., 0]) and np.all(g <= G.JOINT_LIMITS[..., 1]), name
    for alts in G.GRASP_VARIANTS.values():
        assert len({G.grasp_anatomical(a).tobytes() for a in alts}) == len(alts)  # variants differ


@pytest.mark.parametrize("tempo", [0.85, 1.2])
def test_the_stream_is_continuous_and_moves(tempo):
    a, labels = _stream(tempo=tempo)
    assert a.shape == (3000, 15, 3) and labels.shape == (3000,)
    assert np.isin(labels, FREE_HAND_LABELS).all()
    step = np.degrees(np.abs(np.diff(a, axis=0)))
    assert step.max() < 25.0  # < 750 deg/s at 30 fps: no jumps, also not between segments
    assert len(set(labels)) >= 10  # a hundred seconds of gesturing visits most keyposes
    spread = np.degrees(np.sqrt(((a - a.mean(0)) ** 2).sum(-1).mean(0))).mean()
    assert spread > 15.0


def test_state_carries_over_between_calls():
    prefs = FreeHand.person_prefs(np.random.default_rng(1))
    whole = FreeHand(np.random.default_rng(2), prefs, 1.0, 30.0).take(400, "sit")
    hand = FreeHand(np.random.default_rng(2), prefs, 1.0, 30.0)
    parts = [hand.take(n, "sit") for n in (1, 150, 49, 200)]
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole[0])
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), whole[1])


def test_the_body_context_and_the_person_shape_the_choice():
    def shares(**kw):
        labels = np.concatenate([_stream(seed=s, n=3000, **kw)[1] for s in range(4)])
        c = collections.Counter(labels)
        return {k: c[k] / len(labels) for k in FREE_HAND_LABELS}

    walk, sit, stand = (shares(context=c) for c in ("walk", "sit", "stand"))
    assert sit["typing"] > 2 * stand["typing"] > 0 and walk["typing"] < sit["typing"] / 3
    assert walk["relaxed"] + walk["half_fist"] > 2 * (stand["relaxed"] + stand["half_fist"])
    a, b = shares(prefs_seed=1), shares(prefs_seed=2)
    assert sum(abs(a[k] - b[k]) for k in a) > 0.3  # two people, two repertoires
    with pytest.raises(ValueError, match="context"):
        context_weights("jog")


def _naive_pa_mm(pred, gt):
    """PA-MPJPE of one (21, 3) pair by SVD, the textbook way (mm)."""
    mp, mg = pred.mean(0), gt.mean(0)
    p, g = pred - mp, gt - mg
    U, S, Vt = np.linalg.svd(g.T @ p)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / (p**2).sum()
    return 1000 * np.linalg.norm(s * p @ R.T + mg - gt, axis=1).mean()


def test_motion_stats_against_a_frame_by_frame_count(tiny_twin):
    root, _ = tiny_twin
    takes = find_captures(root / "captures")
    subjects = [load_capture(t, check_videos=False).subject.subject_id for t in takes]
    splits = assign_splits(subjects, 1, 1)
    got = motion_stats(takes, root / "truth", splits)
    labels, local = [], {"train": [], "test": []}
    for take, subject in zip(takes, subjects):
        h = read_arrays(root / "truth" / take.name / "hands")
        for side in ("left", "right"):
            for t in range(len(h["time"])):
                labels.append(str(h[f"{side}_grasp"][t]))
                aa = h[f"{side}_global_orient"][t]
                angle = np.linalg.norm(aa)
                k = aa / angle
                K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
                R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K  # Rodrigues
                rel = (h[f"{side}_joints"][t] - h[f"{side}_transl"][t]) @ R
                if side == "left":
                    rel[:, 0] *= -1
                if splits[subject] in local:
                    local[splits[subject]].append(rel)
    top = collections.Counter(labels).most_common(1)[0][1] / len(labels)
    assert got["grasp_top_share"] == pytest.approx(top)
    assert got["grasp_labels"] == len(set(labels))
    mean = np.mean(local["train"], axis=0)
    want = np.mean([_naive_pa_mm(mean, gt) for gt in local["test"]])
    assert got["mean_pose_pa_mpjpe_test_mm"] == pytest.approx(want, rel=1e-6)
    assert 0 < got["hand_theta_spread_deg"] < 90


def test_twin_stats_hand_sizes_against_a_frame_by_frame_count(tiny_twin):
    """The hand sizes at the paper's distances and the test split's share of each distance bin,
    counted row by row from the truth's frame table."""
    root, _ = tiny_twin
    takes = find_captures(root / "captures")
    subjects = [load_capture(t, check_videos=False).subject.subject_id for t in takes]
    splits = assign_splits(subjects, 1, 1)
    got = twin_stats(takes, root / "truth", splits)
    at4, at8, test_dist = [], [], []
    for take, subject in zip(takes, subjects):
        fr = read_arrays(root / "truth" / take.name / "frames")
        for r in range(len(fr["camera"])):
            if str(fr["camera"][r]).startswith("chest_"):
                continue
            for side in ("left", "right"):
                span, dist = fr[f"{side}_span_px"][r], fr[f"{side}_distance_m"][r]
                if fr[f"{side}_full_px"][r] <= 0 or not np.isfinite(span):
                    continue
                if 3.5 <= dist < 4.5:
                    at4.append(span)
                if 7.0 <= dist < 9.0:
                    at8.append(span)
                if splits[subject] == "test":
                    test_dist.append(dist)
    assert got["hand_px_at_4m_count"] == len(at4) and got["hand_px_at_8m_count"] == len(at8)
    assert got["hand_px_at_4m_p50"] == (pytest.approx(np.median(at4)) if at4 else -1.0)
    assert got["hand_px_at_8m_p50"] == (pytest.approx(np.median(at8)) if at8 else -1.0)
    d = np.array(test_dist)
    assert d.size > 0
    shares = [got["test_share_near_lt4m"], got["test_share_medium_4to8m"], got["test_share_distant_gt8m"]]
    assert shares == pytest.approx([np.mean(d < 4), np.mean((d >= 4) & (d < 8)), np.mean(d >= 8)])
    assert sum(shares) == pytest.approx(1.0)


def test_the_hand_crop_panel_has_a_row_per_distance_bin(tiny_twin, tmp_path):
    """One row of ``per_bin`` enlarged full-resolution crops per distance bin; a bin with no
    (mostly visible, unflashed, not dropped) room-view hand in the twin stays blank."""
    import cv2

    from reach.synth.stats import DISTANCE_BINS, hand_crops

    root, _ = tiny_twin
    takes = find_captures(root / "captures")
    hand_crops(takes, root / "truth", tmp_path / "hands.png", per_bin=3, crop_px=40, zoom=2)
    img = cv2.imread(str(tmp_path / "hands.png"))
    assert img.shape == (3 * 80, 120 + 3 * 80, 3)
    dists = []
    for take in takes:
        fr = read_arrays(root / "truth" / take.name / "frames")
        clocks = json.loads((root / "truth" / take.name / "clocks.json").read_text())["cameras"]
        for r, camera in enumerate(fr["camera"].astype(str)):
            skip = {*clocks[camera]["flash_frames"], *clocks[camera]["dropped"]} if camera in clocks else set()
            if camera.startswith("chest_") or int(fr["frame"][r]) in skip:
                continue
            for side in ("left", "right"):
                full, vis = fr[f"{side}_full_px"][r], fr[f"{side}_visible_px"][r]
                if full > 0 and vis >= 0.8 * full:
                    dists.append(fr[f"{side}_distance_m"][r])
    d = np.array(dists)
    for row, (_, lo, hi) in enumerate(DISTANCE_BINS):
        tiles = img[row * 80 : (row + 1) * 80, 120:]
        assert (tiles.max() > 0) == bool(((d >= lo) & (d < hi)).any()), (lo, hi)
