"""ARCTIC's data as its documentation describes it (tests/arctic_docs.py, not REACH's twin) parses,
and the evaluation follows ARCTIC's protocol: the trimmed frames, the valid masks, the cropped
images' intrinsics, and MPJPE.ra as a plain loop over ARCTIC's rules computes it."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from arctic_docs import (
    CROPPED_VIEWS,
    IOI_OFFSET,
    SEQS,
    SUBJECT,
    VIEWS,
    H,
    T,
    W,
    naive_bounds_valid,
    naive_masks,
    naive_mpjpe_ra,
    naive_protocol_frames,
    write_documented_arctic,
)
from scipy.spatial.transform import Rotation

from reach.arctic import protocol as P
from reach.arctic import reader as A
from reach.arctic import zero_shot as Z
from reach.io.errors import CaptureError


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    root = tmp_path_factory.mktemp("arctic_docs") / "data"
    return root, write_documented_arctic(root)


@pytest.fixture
def copy(doc, tmp_path):
    dst = tmp_path / "data"
    shutil.copytree(doc[0], dst)
    return dst


def _one_line_error(fn, path, match):
    with pytest.raises(CaptureError, match=match) as err:
        fn()
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    return err.value


# ------------------------------------------------------------------------------ independent rules


# ---------------------------------------------------------------------------------- it parses


def test_the_documented_layout_parses(doc):
    root, written = doc
    misc = A.read_misc(root)
    m = misc[SUBJECT]
    assert m.ioi_offset == IOI_OFFSET
    assert m.image_size[0] == [2800, 2000] and all(type(x) is int for s in m.image_size for x in s)
    assert m.size(5) == (W, H)
    # world2cam as float32-rounded numbers: within the reader's tolerance, snapped for the cameras
    for v, cam in enumerate(A.arctic_cameras(m)):
        assert np.abs(cam.R - np.array(written["misc"][SUBJECT]["world2cam"][v])[:3, :3]).max() < 1e-5
        assert np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)
    assert A.list_sequences(root) == sorted((SUBJECT, s) for s in SEQS)
    for seq in SEQS:
        mano = A.read_mano(root, SUBJECT, seq)
        for side in A.SIDES:
            d = written[seq]["mano"][side]
            assert set(mano[side]) == {"rot", "pose", "trans", "shape"}
            assert mano[side]["pose"].shape == (T, 45)  # the left pose is a nested list in the file
            assert np.array_equal(mano[side]["pose"], np.asarray(d["pose"], np.float64))
            assert mano[side]["shape"].shape == (T, 10)
            assert np.allclose(mano[side]["shape"], np.broadcast_to(np.asarray(d["shape"]), (T, 10)))
        assert isinstance(written[seq]["mano"]["left"]["fitting_err"], list)
    assert "fitting_err" not in written["ketchup_grab_01"]["mano"]["right"]
    for seq, n_cols in (("box_grab_01", 10), ("box_use_01", 9)):
        proc = A.read_processed(root, SUBJECT, seq, T)
        cam = written[seq]["processed"]["cam_coord"]
        assert cam["is_valid"].shape == (T, n_cols)
        for k in ("is_valid", "left_valid", "right_valid"):
            got = getattr(proc, k)
            assert got.shape == (T, 9) and got.dtype == bool and np.array_equal(got, cam[k][:, :9] == 1)
        assert np.array_equal(proc.bbox, written[seq]["processed"]["bbox"][:, :9].astype(np.float64))
    assert [A.image_source(root, SUBJECT, s, VIEWS) for s in SEQS] == ["images", "cropped_images", "images"]
    full = A.read_frames(root, SUBJECT, "box_grab_01", 5, [0, T - 1], m)
    crop = A.read_frames(root, SUBJECT, "box_use_01", 5, [0, T - 1], m, "cropped_images")
    assert full.shape == (2, H, W, 3) and crop.shape == (2, 1000, 1000, 3)
    p = A.image_path(root, SUBJECT, "box_use_01", 1, 3, m, "cropped_images")
    assert p == root / "cropped_images" / SUBJECT / "box_use_01" / "1" / f"{3 + IOI_OFFSET:05d}.jpg"


def test_the_protocol_inputs_of_each_sequence(doc):
    root, _ = doc
    m = A.read_misc(root)[SUBJECT]
    expect = {"box_grab_01": "images", "box_use_01": "cropped_images", "ketchup_grab_01": "images"}
    for seq in SEQS:
        keep, proc, source = Z.sequence_protocol(root, SUBJECT, seq, m, T, VIEWS)
        assert keep.tolist() == naive_protocol_frames(T, IOI_OFFSET) == list(range(8, 12))
        assert source == expect[seq] and (proc is None) == (seq == "ketchup_grab_01")


def test_protocol_frames_follow_arctics_split():
    for n, off, trim in [(24, 2, 10), (100, 0, 10), (100, 7, 10), (30, 12, 10), (21, 0, 10), (20, 0, 10), (5, 1, 0)]:
        assert P.protocol_frames(n, off, trim).tolist() == naive_protocol_frames(n, off, trim), (n, off, trim)
    with pytest.raises(ValueError, match="trim"):
        P.protocol_frames(10, 0, -1)


# ----------------------------------------------------------------------- masks and intrinsics


def test_the_image_bounds_rule_is_arctics_hand_rule(doc):
    root, written = doc
    m = A.read_misc(root)[SUBJECT]
    J = A.gt_joints(A.read_mano(root, SUBJECT, "ketchup_grab_01"), A.hand_models())
    rng = np.random.default_rng(3)
    J = J + rng.normal(0, 0.4, (T, 2, 1, 3))  # move hands across the image borders and behind cameras
    hits = 0
    for v in range(1, 9):
        got = P.bounds_valid(J, m.world2cam[v - 1], m.K[v - 1], m.size(v))
        ref = naive_bounds_valid(J, m.world2cam[v - 1], m.K[v - 1], W, H)
        assert np.array_equal(got, ref), v
        hits += int(got.sum())
    assert 0 < hits < 8 * T * 2  # both outcomes occur


def test_cropped_intrinsics_follow_arctics_keypoint_transform(doc):
    """Projecting through a cropped camera = ARCTIC's transform_kp2d of the full-image projection."""
    root, written = doc
    m = A.read_misc(root)[SUBJECT]
    J = A.gt_joints(A.read_mano(root, SUBJECT, "box_use_01"), A.hand_models())
    bbox = written["box_use_01"]["processed"]["bbox"]
    for v in CROPPED_VIEWS:
        cams = A.crop_cameras(m, v, A.read_processed(root, SUBJECT, "box_use_01", T).bbox[:, v])
        assert len(cams) == T and all((c.width, c.height) == (1000, 1000) for c in cams)
        K = np.array(written["misc"][SUBJECT]["intris_mat"][v - 1])
        M = np.array(written["misc"][SUBJECT]["world2cam"][v - 1])
        for t in range(T):
            cx, cy, scale = (float(x) for x in bbox[t, v])
            s = 200 * scale
            factor = 1000 / (1.5 * s)
            for h in range(2):
                for j in (0, 7, 20):
                    x = M[:3, :3] @ J[t, h, j] + M[:3, 3]
                    u, w = (K @ x)[:2] / x[2]
                    ref = [(u - (cx - 1.5 / 2 * s)) * factor, (w - (cy - 1.5 / 2 * s)) * factor]
                    assert np.allclose(cams[t].project(J[t, h, j]), ref, atol=1e-6)
            assert np.abs(cams[t].R - M[:3, :3]).max() < 1e-5 and np.array_equal(cams[t].t, M[:3, 3])


def test_eval_masks_follow_arctics_valid_flags(doc):
    root, written = doc
    m = A.read_misc(root)[SUBJECT]
    hands = A.hand_models()
    for seq in SEQS:
        labels = A.gt_labels(A.read_mano(root, SUBJECT, seq), hands)
        keep, proc, _ = Z.sequence_protocol(root, SUBJECT, seq, m, T, VIEWS)
        got = Z.eval_masks(m, VIEWS, labels["label_joints"], keep, proc)
        ref = naive_masks(root, seq, written, labels["label_joints"])[keep]
        assert np.array_equal(got, ref), seq
    # the fixture's masks hold each case at the first protocol frames of box_grab_01
    proc = A.read_processed(root, SUBJECT, "box_grab_01", T)
    got = Z.eval_masks(m, VIEWS, np.full((T, 2, 21, 3), np.nan), np.arange(8, 11), proc)  # joints unused here
    assert got.tolist() == [[False, False], [False, False], [True, False]]


# ----------------------------------------------------------------------------------- MPJPE.ra


def _predictions(labels, rng):
    """Known predictions near the GT: world orientation, flat θ and β with noise."""
    F = len(labels["label_joints"])
    O = Rotation.from_rotvec((labels["label_global_orient"] + rng.normal(0, 0.05, (F, 2, 3))).reshape(-1, 3))
    return (
        O.as_matrix().reshape(F, 2, 3, 3),
        labels["label_hand_pose"] + rng.normal(0, 0.15, (F, 2, 45)),
        labels["label_betas"] + rng.normal(0, 0.3, labels["label_betas"].shape),
    )


def test_mpjpe_ra_matches_arctics_protocol_computed_independently(doc):
    root, written = doc
    m = A.read_misc(root)[SUBJECT]
    hands = A.hand_models()
    layers = Z.flat_layers(hands)
    rng = np.random.default_rng(11)
    preds, rows = {}, []
    unmasked = []
    for seq in SEQS:
        labels = A.gt_labels(A.read_mano(root, SUBJECT, seq), hands)
        keep, proc, _ = Z.sequence_protocol(root, SUBJECT, seq, m, T, VIEWS)
        kept = {k: v[keep] for k, v in labels.items()}
        preds[seq] = _predictions(kept, rng)
        valid = Z.eval_masks(m, VIEWS, labels["label_joints"], keep, proc)
        ra, _ = Z.frame_errors(*preds[seq], kept, layers, valid)
        rows += [((seq, int(f)), float(e)) for f, e in zip(keep, ra)]
        unmasked.append(Z.frame_errors(*preds[seq], kept, layers)[0])  # every hand of every protocol frame
    ref_rows, ref_mean, ref_n = naive_mpjpe_ra(root, written, preds, hands)
    assert [k for k, _ in rows] == list(ref_rows)
    for key, e in rows:
        assert (np.isnan(e) and np.isnan(ref_rows[key])) or e == pytest.approx(ref_rows[key], abs=1e-6), key
    import pandas as pd

    per_frame = pd.DataFrame({"mpjpe_ra_mm": [e for _, e in rows], "pa_mpjpe_mm": 0.0, "mean_pose_mpjpe_ra_mm": 0.0})
    s = Z.summarize(per_frame, len(SEQS), len(VIEWS), None)
    assert s["mpjpe_ra_mm"] == pytest.approx(ref_mean, abs=1e-6) and s["n_frames"] == ref_n
    assert ref_n < len(rows)  # masked frames are not scored ...
    assert abs(np.mean(np.concatenate(unmasked)) - ref_mean) > 1e-3  # ... and masking changes the number


# ---------------------------------------------------------------------------------- errors


def _write_processed(root, seq, fn):
    path = A.processed_path(root, SUBJECT, seq)
    d = np.load(path, allow_pickle=True).item()
    fn(d)
    np.save(path, d, allow_pickle=True)
    return path


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["cam_coord"].pop("left_valid"), r"field 'cam_coord.left_valid': missing required field"),
        (lambda d: d.pop("cam_coord"), r"field 'cam_coord': missing required field"),
        (lambda d: d.pop("bbox"), r"field 'bbox': missing required field"),
        (
            lambda d: d["cam_coord"].update(is_valid=d["cam_coord"]["is_valid"][1:]),
            r"field 'cam_coord.is_valid': expected shape \(24, views >= 9\).*got \(23, 10\)",
        ),
        (
            lambda d: d["cam_coord"].update(right_valid=d["cam_coord"]["right_valid"][:, :8]),
            r"cam_coord.right_valid.*got \(24, 8\)",
        ),
        (lambda d: d["cam_coord"]["is_valid"].__setitem__((3, 2), 2), r"cam_coord.is_valid.*0/1 values.*\[3, 2\]"),
        (lambda d: d["bbox"].__setitem__((4, 1, 0), np.nan), r"field 'bbox': contains non-finite"),
        (lambda d: d.update(bbox=d["bbox"][..., :2]), r"field 'bbox': expected shape \(24, views >= 9, 3\)"),
        (lambda d: d["bbox"].__setitem__((5, 3, 2), 0.0), r"field 'bbox': expected a positive scale.*frame 5, view 3"),
        (lambda d: d["cam_coord"].update(is_valid="yes"), r"cam_coord.is_valid.*expected a numeric array, got str"),
    ],
)
def test_malformed_processed_sequences(copy, edit, match):
    path = _write_processed(copy, "box_grab_01", edit)
    _one_line_error(lambda: A.read_processed(copy, SUBJECT, "box_grab_01", T), path, match)


def test_other_processed_file_problems(copy):
    path = A.processed_path(copy, SUBJECT, "box_grab_01")
    path.write_bytes(b"not numpy")
    _one_line_error(lambda: A.read_processed(copy, SUBJECT, "box_grab_01", T), path, "not a .npy file")
    np.save(path, np.zeros((T, 9)))
    _one_line_error(lambda: A.read_processed(copy, SUBJECT, "box_grab_01", T), path, "expected a pickled dict")
    missing = A.processed_path(copy, SUBJECT, "ketchup_grab_01")
    _one_line_error(lambda: A.read_processed(copy, SUBJECT, "ketchup_grab_01", T), missing, "file missing")


def test_cropped_images_need_their_processed_sequence(copy):
    m = A.read_misc(copy)[SUBJECT]
    missing = A.processed_path(copy, SUBJECT, "ketchup_grab_01")
    _one_line_error(
        lambda: Z.sequence_protocol(copy, SUBJECT, "ketchup_grab_01", m, T, VIEWS, images="cropped_images"),
        missing,
        r"file missing: cropped_images/ need ARCTIC's per-frame crop boxes",
    )
    shutil.rmtree(copy / "images" / SUBJECT / "ketchup_grab_01" / "5")
    _one_line_error(
        lambda: A.image_source(copy, SUBJECT, "ketchup_grab_01", VIEWS),
        copy / "images" / SUBJECT / "ketchup_grab_01",
        r"no image folder of every view \[1, 5\]",
    )
    with pytest.raises(ValueError, match="images: expected 'auto'"):
        A.image_source(copy, SUBJECT, "ketchup_grab_01", VIEWS, "crops")


def test_a_cropped_image_of_the_wrong_size(copy):
    m = A.read_misc(copy)[SUBJECT]
    p = A.image_path(copy, SUBJECT, "box_use_01", 5, 9, m, "cropped_images")
    p.write_bytes(A.image_path(copy, SUBJECT, "box_grab_01", 5, 9, m).read_bytes())  # a full 160 x 120 image
    _one_line_error(
        lambda: A.read_frames(copy, SUBJECT, "box_use_01", 5, [8, 9], m, "cropped_images"),
        p,
        r"image is 160x120 px, ARCTIC's allocentric crops are 1000x1000",
    )


def test_a_sequence_the_trimming_leaves_empty(copy):
    path = A.mano_path(copy, SUBJECT, "ketchup_grab_01")
    d = np.load(path, allow_pickle=True).item()
    for side in A.SIDES:
        for k in ("rot", "pose", "trans"):
            d[side][k] = np.asarray(d[side][k])[:20]
    np.save(path, d, allow_pickle=True)
    m = A.read_misc(copy)[SUBJECT]
    assert len(A.read_mano(copy, SUBJECT, "ketchup_grab_01")["left"]["rot"]) == 20
    _one_line_error(
        lambda: Z.sequence_protocol(copy, SUBJECT, "ketchup_grab_01", m, 20, VIEWS),
        path,
        r"20 frames leave none to evaluate.*arctic.trim_frames",
    )
    assert len(Z.sequence_protocol(copy, SUBJECT, "ketchup_grab_01", m, 20, VIEWS, trim=0)[0]) == 18


@pytest.mark.parametrize("bad", [2800.5, True, "2800", 0.0, -5, None])
def test_image_sizes_must_be_whole_numbers(copy, bad):
    path = copy / "meta" / "misc.json"
    raw = json.loads(path.read_text())
    raw[SUBJECT]["image_size"][3][0] = bad
    path.write_text(json.dumps(raw))
    _one_line_error(lambda: A.read_misc(copy), path, r"field 's01.image_size': expected 9 pairs \[w, h\]")


def test_mano_fields_as_lists_must_be_numeric(copy):
    path = A.mano_path(copy, SUBJECT, "box_grab_01")
    d = np.load(path, allow_pickle=True).item()
    d["left"]["pose"][2] = d["left"]["pose"][2][:40]  # a ragged nested list
    np.save(path, d, allow_pickle=True)
    _one_line_error(lambda: A.read_mano(copy, SUBJECT, "box_grab_01"), path, r"field 'left.pose'.*ragged")
    d["left"]["pose"] = "not numbers"
    np.save(path, d, allow_pickle=True)
    _one_line_error(lambda: A.read_mano(copy, SUBJECT, "box_grab_01"), path, r"left.pose.*got str")
    d = np.load(A.mano_path(copy, SUBJECT, "box_use_01"), allow_pickle=True).item()
    d["right"]["fitting_err"] = "anything"  # never read
    np.save(path, d, allow_pickle=True)
    assert A.read_mano(copy, SUBJECT, "box_grab_01")["right"]["rot"].shape == (T, 3)


class _BackgroundBody:
    """A body backend that needs its camera's fixed background (never run here)."""

    needs_background = True


def test_cropped_images_refuse_a_background_person_detector(doc):
    root, _ = doc
    m = A.read_misc(root)[SUBJECT]
    labels = A.gt_labels(A.read_mano(root, SUBJECT, "box_use_01"), A.hand_models())
    proc = A.read_processed(root, SUBJECT, "box_use_01", T)
    _one_line_error(
        lambda: Z.sequence_tokens(
            root,
            SUBJECT,
            "box_use_01",
            m,
            VIEWS,
            labels,
            _BackgroundBody(),
            None,
            None,
            conf_min=0.3,
            crop_px=32,
            frames=np.arange(8, 12),
            source="cropped_images",
            processed=proc,
        ),
        root / "cropped_images" / SUBJECT / "box_use_01",
        "background person detector",
    )
