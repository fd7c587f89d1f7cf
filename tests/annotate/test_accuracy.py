"""The annotation-accuracy stage's stand-in for manual clicks."""

from __future__ import annotations

import numpy as np
import pytest

from reach.annotate.accuracy import simulated_clicks
from reach.geometry.cameras import PinholeCamera


@pytest.mark.parametrize("width", [640, 2704])
def test_click_noise_is_the_same_share_of_the_image_at_any_resolution(width):
    """2 px at the paper's 2704 px width are 2 * 640 / 2704 = 0.47 px at 640 px; the clicks
    are centred on the projections."""
    f = 0.55 * width
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (0.75 * width - 1) / 2], [0, 0, 1]])
    cam = PinholeCamera(width, int(0.75 * width), K, np.zeros(5), np.eye(3), np.zeros(3))
    rng = np.random.default_rng(0)
    joints = np.column_stack([rng.uniform(-1, 1, (20000, 2)), rng.uniform(4, 8, 20000)])
    err = simulated_clicks(cam, joints, rng, 2.0, 2704) - cam.project(joints)
    assert np.std(err) == pytest.approx(2.0 * width / 2704, rel=0.02)
    assert np.abs(err.mean(0)).max() < 0.02 * width / 2704
    assert np.array_equal(simulated_clicks(cam, joints[:5], rng, 0.0, 2704), cam.project(joints[:5]))


def _posed(side, size, pose, betas, data=None):
    """Joints of ``pose``/``betas`` on the built-in hand of ``size`` (or the model ``data``),
    randomly turned and moved."""
    import torch

    from reach.body.hand import HandLayer
    from reach.body.hand_mesh import build_reach_hand

    layer = HandLayer(data or build_reach_hand(side, *size), flat_hand_mean=True, dtype=torch.float64)
    n = len(pose)
    with torch.no_grad():
        return layer(
            torch.as_tensor(np.random.default_rng(1).normal(0, 1, (n, 3))),
            torch.as_tensor(pose),
            torch.as_tensor(betas),
            torch.as_tensor(np.random.default_rng(2).normal(0, 1, (n, 3))),
        ).joints.numpy()


def _take(subject, side, pose, truth_pose, size=(0.18, 0.085)):
    """One take's rows as far as the mean-pose reference reads them: annotated θ ``pose``, the
    truth ``truth_pose`` posed on the subject's hand at a random orientation and place."""
    betas = np.random.default_rng(3).normal(0, 0.5, (len(pose), 10))
    return {
        "subject": subject,
        "hand_size": size,
        "reference": {
            side: {
                "pose": pose,
                "betas": betas,
                "truth_pose": truth_pose,
                "truth_joints": _posed(side, size, truth_pose, betas),
            }
        },
    }


def test_the_mean_pose_reference_is_the_training_takes_mean_and_scores_like_a_naive_posing(tmp_path):
    """The reference is the mean annotated θ over the training takes only; where it equals the
    truth it scores 0 (PA-MPJPE ignores where and how the hand is turned), elsewhere exactly
    what posing the mean θ by hand and Procrustes-aligning it gives — on the annotation's hand
    model (MANO with HaMeR's θ/β)."""
    from body.mano_fixture import write_mano_dir

    from reach import metrics as M
    from reach.annotate.accuracy import _mean_pose_errors, _mean_pose_reference
    from reach.body.hand_model import HandModel
    from reach.body.mano import load_mano

    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 0.3, (2, 4, 45))
    per = [_take("s0", "left", a, a), _take("s1", "left", b, b), _take("s9", "left", b[:2] + 5, b[:2])]
    ref = _mean_pose_reference(per, [True, True, False])
    assert set(ref) == {"left"}
    np.testing.assert_allclose(ref["left"], np.concatenate([a, b]).mean(0))
    # a take whose truth is the mean pose: zero error
    mean = ref["left"][None].repeat(3, 0)
    pa, angle = _mean_pose_errors(_take("s9", "left", mean, mean), ref, HandModel())
    np.testing.assert_allclose(pa, 0, atol=1e-6)
    np.testing.assert_allclose(angle, 0, atol=1e-4)
    # any other truth: the naive computation on the subject's hand with the annotation's β
    take = per[0]
    pa, angle = _mean_pose_errors(take, ref, HandModel())
    r = take["reference"]["left"]
    naive = _posed("left", take["hand_size"], np.broadcast_to(ref["left"], (4, 45)).copy(), r["betas"])
    np.testing.assert_allclose(pa, 1000 * M.pa_mpjpe(naive, r["truth_joints"]), rtol=1e-9)
    np.testing.assert_allclose(angle, M.joint_angle_error(np.broadcast_to(ref["left"], (4, 45)), a), rtol=1e-9)
    assert min(pa) > 0.5
    mano = HandModel(write_mano_dir(tmp_path / "mano"))
    pa_mano, angle_mano = _mean_pose_errors(take, ref, mano)
    data = load_mano(mano.mano_dir / "MANO_LEFT.pkl", side="left")
    naive = _posed("left", None, np.broadcast_to(ref["left"], (4, 45)).copy(), r["betas"], data)
    np.testing.assert_allclose(pa_mano, 1000 * M.pa_mpjpe(naive, r["truth_joints"]), rtol=1e-9)
    np.testing.assert_allclose(angle_mano, angle)  # θ is compared as it is
    assert not np.allclose(pa_mano, pa)
