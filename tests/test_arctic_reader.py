"""The ARCTIC reader round-trips the ARCTIC-layout twin and names the file of every problem."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
import torch

from reach.arctic import reader as A
from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.io.errors import CaptureError
from reach.synth import arctic as S

SEED = 1  # this seed gives the subject ioi_offset 1, so the image names are shifted
N_FRAMES = 3
SEQ = ("s01", "box_grab_01")


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    root = tmp_path_factory.mktemp("arctic") / "data"
    S.write_arctic_twin(root, n_subjects=1, seqs_per_subject=1, n_frames=N_FRAMES, width=96, height=72, seed=SEED)
    return root


@pytest.fixture
def copy(twin, tmp_path):
    dst = tmp_path / "data"
    shutil.copytree(twin, dst)
    return dst


def _twin_motion():
    """The twin's flat-hand-mean MANO params before the hands-mean conversion, redrawn from its seed."""
    rng = np.random.default_rng([SEED, 41])
    S._cameras(rng, 96, 72)
    rng.integers(0, 4)
    return S._sequence(rng, N_FRAMES)


def test_misc_and_cameras_equal_the_file(twin):
    raw = json.loads((twin / "meta" / "misc.json").read_text())
    misc = A.read_misc(twin)
    assert list(misc) == ["s01"]
    m = misc["s01"]
    assert m.ioi_offset == raw["s01"]["ioi_offset"] == 1
    assert np.array_equal(m.world2cam, np.array(raw["s01"]["world2cam"]))
    assert np.array_equal(m.K, np.array(raw["s01"]["intris_mat"]))
    cams = A.arctic_cameras(m)
    assert len(cams) == 8
    for v, cam in enumerate(cams):
        T = np.array(raw["s01"]["world2cam"][v])
        assert np.array_equal(cam.R, T[:3, :3]) and np.array_equal(cam.t, T[:3, 3])
        assert np.array_equal(cam.K, np.array(raw["s01"]["intris_mat"][v]))
        assert (cam.width, cam.height) == tuple(raw["s01"]["image_size"][v + 1]) == (96, 72)


def test_sequences_and_mano_read_like_np_load(twin):
    assert A.list_sequences(twin) == [SEQ]
    assert A.list_sequences(twin, ["s01"]) == [SEQ]
    mano = A.read_mano(twin, *SEQ)
    ref = np.load(A.mano_path(twin, *SEQ), allow_pickle=True).item()
    for side in A.SIDES:
        for k in ("rot", "pose", "trans"):
            assert np.array_equal(mano[side][k], ref[side][k].astype(np.float64))
        assert "fitting_err" in ref[side] and "fitting_err" not in mano[side]  # REACH never uses it
        assert ref[side]["shape"].shape == (10,) and mano[side]["shape"].shape == (N_FRAMES, 10)
        assert np.array_equal(mano[side]["shape"], np.broadcast_to(ref[side]["shape"], (N_FRAMES, 10)))


def test_gt_joints_are_the_joints_the_twin_rendered(twin):
    labels = A.gt_labels(A.read_mano(twin, *SEQ), A.hand_models())
    motion = _twin_motion()
    for h, side in enumerate(A.SIDES):
        m = motion[side]
        layer = HandLayer(build_reach_hand(side, 0.18, 0.085), flat_hand_mean=True, dtype=torch.float64)
        with torch.no_grad():
            J = layer(
                torch.as_tensor(m["rot"]),
                torch.as_tensor(m["pose"]),
                torch.as_tensor(np.broadcast_to(m["shape"], (N_FRAMES, 10)).copy()),
                torch.as_tensor(m["trans"]),
            ).joints.numpy()
        # the file holds float32: the joints agree to a few micrometres
        assert np.abs(labels["label_joints"][:, h] - J).max() < 2e-5
        assert np.abs(labels["label_hand_pose"][:, h] - m["pose"]).max() < 1e-5  # flat-hand-mean labels
    assert np.array_equal(A.gt_joints(A.read_mano(twin, *SEQ), A.hand_models()), labels["label_joints"])
    # the same joints through a hands-mean layer fed the file's pose directly (the smplx way)
    mano = A.read_mano(twin, *SEQ)
    for h, side in enumerate(A.SIDES):
        layer = HandLayer(build_reach_hand(side, 0.18, 0.085), flat_hand_mean=False, dtype=torch.float64)
        with torch.no_grad():
            J = layer(*(torch.as_tensor(mano[side][k]) for k in ("rot", "pose", "shape", "trans"))).joints.numpy()
        assert np.abs(labels["label_joints"][:, h] - J).max() < 1e-10
    # and the hands are in view of the cameras that rendered them
    cams = A.arctic_cameras(A.read_misc(twin)["s01"])
    inside = np.mean([cam.in_image(cam.project(labels["label_joints"])).mean() for cam in cams])
    assert inside > 0.9


def test_image_paths_carry_the_offset(twin):
    m = A.read_misc(twin)["s01"]
    for view in (1, 8):
        for f in range(N_FRAMES):
            p = A.image_path(twin, *SEQ, view, f, m)
            assert p == twin / "images" / "s01" / "box_grab_01" / str(view) / f"{f + 1:05d}.jpg" and p.is_file()
    frames = A.read_frames(twin, *SEQ, 5, [0, 2], m)
    assert frames.shape == (2, 72, 96, 3) and frames.dtype == np.uint8 and frames.std() > 1
    with pytest.raises(ValueError, match="1–8"):
        A.image_path(twin, *SEQ, 0, 0, m)


# ---------------------------------------------------------------------------------- errors


def _misc_error(root, match):
    with pytest.raises(CaptureError, match=match) as err:
        A.read_misc(root)
    assert str(root / "meta" / "misc.json") in str(err.value) and "\n" not in str(err.value)


def test_missing_misc(copy):
    (copy / "meta" / "misc.json").unlink()
    _misc_error(copy, "file missing")


def test_malformed_json(copy):
    (copy / "meta" / "misc.json").write_text('{"s01": {"world2cam": [1, 2')
    _misc_error(copy, "invalid JSON at line 1")


def _edit_misc(root, fn):
    path = root / "meta" / "misc.json"
    raw = json.loads(path.read_text())
    fn(raw["s01"])
    path.write_text(json.dumps(raw))


def test_missing_world2cam(copy):
    _edit_misc(copy, lambda s: s.pop("world2cam"))
    _misc_error(copy, r"field 's01.world2cam': missing required field")


def test_3x3_world2cam(copy):
    _edit_misc(copy, lambda s: s.update(world2cam=[np.eye(3).tolist()] * 8))
    _misc_error(copy, r"s01.world2cam.*expected shape \(8, 4, 4\), got \(8, 3, 3\)")


def test_nan_in_intrinsics(copy):
    def nan(s):
        s["intris_mat"][2][0][0] = float("nan")

    _edit_misc(copy, nan)
    _misc_error(copy, r"s01.intris_mat.*non-finite.*\[2, 0, 0\]")


def test_missing_sequence_file(copy):
    with pytest.raises(CaptureError, match="file missing") as err:
        A.read_mano(copy, "s01", "nope")
    assert str(copy / "raw_seqs" / "s01" / "nope.mano.npy") in str(err.value)
    with pytest.raises(CaptureError, match=r"no sequences of subject\(s\) \['s09'\]"):
        A.list_sequences(copy, ["s09"])


def _mano_error(root, match):
    with pytest.raises(CaptureError, match=match) as err:
        A.read_mano(root, *SEQ)
    assert str(A.mano_path(root, *SEQ)) in str(err.value)


def test_corrupt_mano_files(copy):
    path = A.mano_path(copy, *SEQ)
    good = path.read_bytes()
    path.write_bytes(b"garbage, not numpy")
    _mano_error(copy, "not a .npy file")
    path.write_bytes(good[: len(good) // 2])  # truncated pickle
    _mano_error(copy, "not a readable pickle")
    np.save(path, np.zeros((3, 45)))
    _mano_error(copy, "expected a pickled dict")
    ref = np.load(_good_file(copy, good), allow_pickle=True).item()
    np.save(path, {"right": ref["right"]}, allow_pickle=True)
    _mano_error(copy, "field 'left': missing required field")
    bad = {s: dict(ref[s]) for s in A.SIDES}
    bad["left"]["pose"] = bad["left"]["pose"][:, :44]
    np.save(path, bad, allow_pickle=True)
    _mano_error(copy, r"left.pose.*expected shape \(3, 45\), got \(3, 44\)")
    bad = {s: dict(ref[s]) for s in A.SIDES}
    bad["right"]["trans"] = bad["right"]["trans"].copy()
    bad["right"]["trans"][1, 2] = np.nan
    np.save(path, bad, allow_pickle=True)
    _mano_error(copy, "right.trans.*non-finite.*frame 1")
    np.save(path, np.array(["a", "b"], dtype=object), allow_pickle=True)
    _mano_error(copy, "expected a dict with 'right' and 'left'")


def _good_file(root, data: bytes):
    p = root / "good.npy"
    p.write_bytes(data)
    return p


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_a_mano_file_cannot_run_code(copy):
    np.save(A.mano_path(copy, *SEQ), np.array(_Evil(), dtype=object), allow_pickle=True)
    _mano_error(copy, "refusing to unpickle global")


def test_missing_and_corrupt_images(copy):
    m = A.read_misc(copy)["s01"]
    p = A.image_path(copy, *SEQ, 5, 2, m)
    p.unlink()
    with pytest.raises(CaptureError, match="image missing") as err:
        A.read_frames(copy, *SEQ, 5, [0, 1, 2], m)
    assert str(p) in str(err.value)
    p.write_bytes(b"\xff\xd8 not really a jpeg")
    with pytest.raises(CaptureError, match="could not be decoded") as err:
        A.read_frames(copy, *SEQ, 5, [2], m)
    assert str(p) in str(err.value)


def test_missing_mano_model_file(tmp_path):
    with pytest.raises(CaptureError, match="MANO_LEFT.pkl: MANO model file missing"):
        A.hand_models(tmp_path)
