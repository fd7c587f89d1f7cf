"""The six REACH-Net losses: zero at the labels, the right reductions, masks respected."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from fake_tokens import take_rows

from reach.body.hand_model import HandModel
from reach.geometry.rotations import axis_angle_to_matrix
from reach.models.losses import local_joints, reach_losses
from reach.params import LossParams
from reach.tokens.dataset import dense_take, take_batch

LAYERS = HandModel().layers()


def _batch(T=3, N=3, seed=0):
    t = dense_take(take_rows("t", n_frames=6, n_cams=4, seed=seed), "t")
    return take_batch(t, np.arange(T), np.arange(N))


def _perfect(b):
    """Outputs that equal the labels exactly."""
    O_w = axis_angle_to_matrix(b["label_global_orient"])  # (B, T, 2, 3, 3)
    R = b["cam_R"]
    O_ref = R[:, :, 0, None] @ O_w
    wrist = b["label_joints"][..., 0, :]
    T_view = torch.einsum("btnij,bthj->btnhi", R, wrist) + b["cam_t"][:, :, :, None]
    O_cam = R[:, :, :, None] @ O_w[:, :, None]
    return {
        "O_ref": O_ref,
        "O_cam": O_cam,
        "O_view": O_cam,
        "T_view": T_view,
        "hand_pose": b["label_hand_pose"].clone(),
        "betas": b["label_betas"].clone(),
        "conf_logit": torch.zeros(b["view_ok"].shape + (2,)),
    }


def test_geometric_terms_vanish_at_the_labels():
    b = _batch()
    terms = reach_losses(_perfect(b), b, LAYERS)
    for k in ("R", "T", "beta", "theta", "J"):
        assert float(terms[k]) < 1e-8, k
    # L_C is the sigmoid cross-entropy against the wrist confidence of the views that see the person
    ok = b["view_ok"].bool()[..., None].expand(-1, -1, -1, 2)
    ref = F.binary_cross_entropy_with_logits(torch.zeros(int(ok.sum())), b["wrist_conf"][ok])
    assert torch.isclose(terms["C"], ref, atol=1e-6)
    assert torch.isclose(terms["total"], 0.1 * terms["C"], atol=1e-6)


def test_terms_measure_what_they_say():
    b = _batch()
    out = _perfect(b)
    out["T_view"] = out["T_view"] + torch.tensor([0.0, 0.0, 0.3])  # 30 cm deeper in every view
    out["hand_pose"] = out["hand_pose"] + 0.2
    terms = reach_losses(out, b, LAYERS)
    assert torch.isclose(terms["T"], torch.tensor(0.1), atol=1e-5)  # L1 mean over x, y, z
    assert torch.isclose(terms["theta"], torch.tensor(0.04), atol=1e-5)  # L2 (mean square)
    assert float(terms["J"]) > 0  # the posed joints moved in the image
    assert float(terms["R"]) < 1e-8 and float(terms["beta"]) < 1e-8


def test_invalid_labels_and_views_do_not_count():
    b = _batch()
    out = _perfect(b)
    b["label_valid"][:, 1, 0] = False
    b["label_hand_pose"][:, 1, 0] = float("nan")  # whatever a missing label holds is ignored
    b["view_ok"][:, 2, 1] = False
    out["T_view"][:, 2, 1] += 5.0
    terms = reach_losses(out, b, LAYERS)
    for k in ("R", "T", "beta", "theta", "J"):
        assert float(terms[k]) < 1e-8, k


def test_weights_scale_the_total():
    b = _batch()
    out = _perfect(b)
    out["betas"] = out["betas"] + 0.5
    w = LossParams(beta=3.0, C=0.0, J=0.0)  # (β also moves the posed joints)
    terms = reach_losses(out, b, LAYERS, w)
    assert torch.isclose(terms["total"], 3.0 * terms["beta"], atol=1e-6)


def test_local_joints_put_the_wrist_at_the_origin():
    b = _batch()
    J = local_joints(LAYERS, b["label_hand_pose"], b["label_betas"])
    assert J.shape == b["label_joints"].shape
    assert torch.allclose(J[..., 0, :], torch.zeros(3), atol=1e-7)
    # the labels' joints are these, rotated by the global orientation and moved to the wrist
    O = axis_angle_to_matrix(b["label_global_orient"])
    posed = torch.einsum("...ij,...kj->...ki", O, J) + b["label_joints"][..., :1, :]
    assert torch.allclose(posed, b["label_joints"], atol=1e-5)


def test_a_hand_at_the_camera_does_not_blow_up_the_joint_loss():
    b = _batch()
    out = _perfect(b)
    out["T_view"] = out["T_view"] * 0.01  # every hand a few cm in front of its camera
    terms = reach_losses(out, b, LAYERS)
    assert float(terms["J"]) <= 2 * 4.0**2 and float(terms["J"]) > 0.1
