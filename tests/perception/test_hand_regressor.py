"""The HaMeR stand-in: mirroring, determinism, checkpoints, that it learns, and how samples are cut."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from reach.body.hand import mirror_pose
from reach.geometry.cameras import FisheyeCamera
from reach.io.errors import CheckpointError
from reach.metrics import mpjpe_root_relative
from reach.perception.crops import chest_hand_view
from reach.perception.hand_data import HandDataConfig, HandSamples, _target_row, build_hand_samples, hand_box
from reach.perception.hand_regressor import (
    HandRegressor,
    HandRegressorConfig,
    evaluate_hand_regressor,
    joints_layer,
    load_hand_regressor,
    predict,
    save_hand_regressor,
    train_hand_regressor,
    weak_perspective_project,
)
from reach.split import SplitError, assign_splits

TINY = HandRegressorConfig(input_size=32, patch=8, dim=48, depth=2, heads=2, mlp_ratio=2.0, feature_dim=32)
TINY_CNN = HandRegressorConfig(input_size=32, feature_dim=32, backbone="cnn", cnn_widths=(8, 16, 24, 32))
M = np.diag([-1.0, 1.0, 1.0])


def _random_model(cfg=TINY, seed=0) -> HandRegressor:
    """A model whose outputs depend on the input (the trained-from-zero heads would give constants)."""
    torch.manual_seed(seed)
    model = HandRegressor(cfg)
    with torch.no_grad():
        model.head.weight.normal_(0, 0.2)
    return model.eval()


def _pose(side, O, pose, betas, transl=None, length=0.18, width=0.085) -> np.ndarray:
    """Joints (N, 21, 3) of the built-in hand posed with rotations ``O (N, 3, 3)``, float64."""
    t = lambda a: None if a is None else torch.as_tensor(np.asarray(a, np.float64))  # noqa: E731
    with torch.no_grad():
        return joints_layer(side, length, width, torch.float64)(
            t(Rotation.from_matrix(np.asarray(O, float)).as_rotvec()), t(pose), t(betas), t(transl)
        ).joints.numpy()


def _crops(n, size, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (n, size, size, 3), dtype=np.uint8)


def _synthetic_samples(n: int, size: int, seed: int = 0) -> HandSamples:
    """Samples with self-consistent targets: the joints are the built-in hand posed by (O, θ, β)."""
    rng = np.random.default_rng(seed)
    is_left = np.arange(n) % 2 == 1
    O = Rotation.random(n, random_state=seed).as_matrix()
    pose = rng.normal(0, 0.2, (n, 45))
    betas = rng.normal(0, 0.5, (n, 10))
    joints = np.zeros((n, 21, 3))
    for side, m in (("right", ~is_left), ("left", is_left)):
        joints[m] = _pose(side, O[m], pose[m], betas[m])
    cam = np.stack([rng.uniform(4, 8, n), rng.normal(0, 0.02, n), rng.normal(0, 0.02, n)], axis=1)
    kp = weak_perspective_project(joints, cam)
    f32 = lambda a: a.astype(np.float32)  # noqa: E731
    return HandSamples(
        crops=_crops(n, size, seed),
        is_left=is_left,
        source=(np.arange(n) % 4 == 3).astype(np.uint8),
        global_orient=f32(O),
        hand_pose=f32(pose),
        betas=f32(betas),
        joints=f32(joints),
        cam=f32(cam),
        keypoints_2d=f32(kp),
        hand_length_m=np.full(n, 0.18, np.float32),
        hand_width_m=np.full(n, 0.085, np.float32),
        subject=np.array(["s01"] * n, object),
        take=np.array(["t"] * n, object),
        camera=np.array(["chest_left"] * n, object),
        frame=np.arange(n, dtype=np.int64),
    )


@pytest.mark.parametrize("cfg", [TINY, TINY_CNN], ids=["vit", "cnn"])
def test_left_hands_are_mirrored_in_and_out(cfg):
    """A left-hand crop gives the un-mirrored prediction of its flipped (right-hand) crop."""
    model = _random_model(cfg)
    crops = _crops(6, cfg.input_size, seed=1)
    flipped = crops[:, :, ::-1].copy()
    left = predict(model, crops, np.ones(6, bool))
    right = predict(model, flipped, np.zeros(6, bool))
    np.testing.assert_allclose(left["global_orient"], M @ right["global_orient"] @ M, atol=1e-6)
    np.testing.assert_allclose(left["hand_pose"], mirror_pose(right["hand_pose"]), atol=1e-6)
    np.testing.assert_allclose(left["betas"], right["betas"], atol=1e-6)
    np.testing.assert_allclose(left["cam"], right["cam"] * [1, -1, 1], atol=1e-6)
    np.testing.assert_array_equal(left["features"], right["features"])
    assert not np.allclose(left["global_orient"], right["global_orient"], atol=1e-3)  # the mirror is not a no-op
    # the left model posed with the left prediction is the mirror image of the right hand
    orth = lambda o: Rotation.from_matrix(o.astype(np.float64)).as_matrix()  # noqa: E731
    jl = _pose("left", orth(left["global_orient"]), left["hand_pose"], left["betas"])
    jr = _pose("right", orth(right["global_orient"]), right["hand_pose"], right["betas"])
    np.testing.assert_allclose(jl, jr * [-1, 1, 1], atol=1e-5)


def test_predict_is_deterministic_and_batch_independent():
    model = _random_model()
    crops, is_left = _crops(10, TINY.input_size, seed=2), np.arange(10) % 3 == 0
    a = predict(model, crops, is_left)
    b = predict(model, crops, is_left)
    for k in a:
        assert a[k].dtype == np.float32
        np.testing.assert_array_equal(a[k], b[k])
    assert a["global_orient"].shape == (10, 3, 3) and a["hand_pose"].shape == (10, 45)
    assert a["betas"].shape == (10, 10) and a["cam"].shape == (10, 3) and a["features"].shape == (10, TINY.feature_dim)
    np.testing.assert_allclose(predict(model, crops, is_left, batch_size=3)["hand_pose"], a["hand_pose"], atol=1e-5)
    with pytest.raises(ValueError, match="crops"):
        predict(model, crops[:, :16, :16], is_left)
    with pytest.raises(ValueError, match="is_left"):
        predict(model, crops, is_left.astype(int))


@pytest.mark.parametrize("cfg", [TINY, TINY_CNN], ids=["vit", "cnn"])
def test_checkpoint_round_trip_gives_identical_outputs(tmp_path, cfg):
    model = _random_model(cfg)
    with torch.no_grad():
        model.mean_pose.normal_(0, 0.1)  # buffers travel too
    path = save_hand_regressor(tmp_path / "hand.pt", model, {"subjects": ["s01"]})
    loaded, meta = load_hand_regressor(path)
    assert loaded.cfg == cfg and meta == {"subjects": ["s01"]}
    crops, is_left = _crops(5, cfg.input_size, seed=3), np.array([True, False, True, False, False])
    a, b = predict(model, crops, is_left), predict(loaded, crops, is_left)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="bad.pt"):
        load_hand_regressor(tmp_path / "bad.pt")


@pytest.mark.parametrize("cfg", [TINY, TINY_CNN], ids=["vit", "cnn"])
def test_overfits_sixteen_samples_and_training_is_deterministic(cfg):
    samples = _synthetic_samples(16, cfg.input_size)
    kw = dict(
        steps=120, batch=16, lr=2e-3, seed=0, room_fraction=0.25, warmup_steps=5, colour_jitter=0.0, eval_every=1000
    )
    model, history = train_hand_regressor(samples, None, cfg, **kw)
    losses = [h["loss"] for h in history if "loss" in h]
    assert history[0]["step"] == 1
    assert losses[-1] < losses[0] / 10
    model2, _ = train_hand_regressor(samples, None, cfg, **kw)
    for (k, v), v2 in zip(model.state_dict().items(), model2.state_dict().values()):
        assert torch.equal(v, v2), k


def test_a_backbone_that_does_not_exist_or_fit_the_input_is_refused():
    with pytest.raises(ValueError, match="backbone"):
        HandRegressorConfig(backbone="resnet")
    with pytest.raises(ValueError, match="divisible by 16"):
        HandRegressorConfig(input_size=40, patch=8, backbone="cnn")


def test_evaluation_of_exact_predictions_is_zero_for_both_sides():
    """A model predicting exactly the targets (mean buffers = the one pose) scores 0 on right and
    left samples: the un-mirroring in predict() and the left hand model agree with the targets."""
    s = _synthetic_samples(4, TINY.input_size)
    s = s.subset(np.array([0, 0, 1, 1]))  # two right, two left copies of one pose each
    s = HandSamples(**{**s.__dict__, "source": np.array([0, 1, 0, 1], np.uint8)})
    out = {}
    for side, rows in (("right", [0, 1]), ("left", [2, 3])):
        model = HandRegressor(TINY).eval()
        sub = s.subset(np.array(rows))
        O, pose = sub.global_orient[0].astype(np.float64), sub.hand_pose[0].astype(np.float64)
        if side == "left":  # the network works on right hands: its buffers hold the mirrored target
            O, pose = M @ O @ M, mirror_pose(pose)
        with torch.no_grad():
            model.mean_rot6d.copy_(torch.as_tensor(np.concatenate([O[:, 0], O[:, 1]])))
            model.mean_pose.copy_(torch.as_tensor(pose))
            model.mean_betas.copy_(torch.as_tensor(sub.betas[0]))
        refs = {"same": pose, "flat": np.zeros(45)}  # right-hand articulations, like the buffers
        out[side] = evaluate_hand_regressor(model, sub, references=refs)
    for side in out:
        for src in ("chest", "room"):
            assert out[side][f"pa_mpjpe_{src}_mm"] < 0.05
            assert out[side][f"pa_mpjpe_same_{src}_mm"] < 0.05  # the right pose, mirrored for a left hand
            assert out[side][f"pa_mpjpe_flat_{src}_mm"] > 1.0
            assert out[side][f"mpjpe_rr_{src}_mm"] < 0.05
            assert out[side][f"orient_err_{src}_deg"] < 0.05
            assert out[side][f"n_{src}"] == 1


def test_evaluation_rejects_a_malformed_reference():
    s = _synthetic_samples(2, TINY.input_size)
    with pytest.raises(ValueError, match="references\\['bad'\\]"):
        evaluate_hand_regressor(HandRegressor(TINY).eval(), s, references={"bad": np.zeros(44)})


def test_targets_in_the_crop_frame_repose_the_true_joints():
    """_target_row: the built-in hand posed with the crop-frame (O, θ, β) reproduces the true joints
    seen from the virtual camera, and the weak-perspective camera reproduces their projections."""
    K = np.array([[110.0, 0.0, 191.5], [0.0, 110.0, 191.5], [0.0, 0.0, 1.0]])
    R = Rotation.from_euler("xyz", [100, 10, -20], degrees=True).as_matrix()
    cam = FisheyeCamera(
        width=384,
        height=384,
        K=K,
        D=np.array([0.02, -0.005, 0.001, 0.0]),
        R=R,
        t=np.array([0.1, 1.2, 0.3]),
        max_theta=np.radians(87.5),
    )
    rng = np.random.default_rng(0)
    for side in ("right", "left"):
        O_world = Rotation.random(random_state=int(rng.integers(100))).as_matrix()
        pose, betas = rng.normal(0, 0.2, 45), rng.normal(0, 0.5, 10)
        wrist = cam.cam_to_world(np.array([0.1, 0.15, 0.4]))
        J = _pose(side, O_world[None], pose[None], betas[None], wrist[None], 0.19, 0.08)[0]
        view = chest_hand_view(cam, hand_box(cam.project(J), 0.1), 64, 1.25)
        row = _target_row({"joints": J, "orient": O_world, "pose": pose, "betas": betas}, cam, view, 64)
        J_crop = _pose(side, row["global_orient"][None], pose[None], betas[None], None, 0.19, 0.08)
        np.testing.assert_allclose(J_crop[0], row["joints"], atol=1e-9)
        expected = (view.project_cam(cam.world_to_cam(J)) - 31.5) / 32
        np.testing.assert_allclose(row["keypoints_2d"], expected, atol=1e-9)
        # weak perspective divides by the wrist's depth 2f / (S s) instead of each joint's own depth
        weak = weak_perspective_project(row["joints"][None], row["cam"][None])[0]
        z_wrist = 2 * view.K[0, 0] / (64 * row["cam"][0])
        np.testing.assert_allclose(weak, expected * (1 + row["joints"][:, 2:] / z_wrist), atol=1e-9)
        assert mpjpe_root_relative(J_crop, row["joints"][None])[0] < 1e-9


def test_training_samples_refuse_a_test_subject(tmp_path):
    splits = assign_splits([f"s{i:02d}" for i in range(1, 11)], n_val=2, n_test=2)
    take = tmp_path / "take_s09_00"
    take.mkdir()
    (take / "subject.json").write_text(
        json.dumps({"subject_id": "s10", "height_m": 1.7, "hand_length_m": 0.18, "hand_width_m": 0.08})
    )
    with pytest.raises(SplitError, match="s10 is in the test split"):
        build_hand_samples([(take, tmp_path / "truth")], splits, ("train",), HandDataConfig(), seed=0)


def test_paper_config_runs_at_256_px():
    cfg = HandRegressorConfig.paper()
    assert (cfg.input_size, cfg.feature_dim) == (256, 1024)
    torch.manual_seed(0)
    out = predict(HandRegressor(cfg), _crops(1, 256), np.array([False]))
    assert out["features"].shape == (1, 1024) and np.isfinite(out["hand_pose"]).all()
    with pytest.raises(ValueError, match="divisible"):
        HandRegressorConfig(input_size=60, patch=8)
