"""The six losses of REACH-Net (paper, Sec. "Training"):

    L = λ_R L_R + λ_T L_T + λ_β L_β + λ_θ L_θ + λ_J L_J + λ_C L_C

* ``L_R``: L2 between the 6D of the unified orientation Õ and of the label, both in the first
  camera's frame (MVU is trained through its output: the paper's "stabilises training");
* ``L_T``: L1 of each view's wrist translation ``T_n`` (m, camera n) against the label's wrist;
* ``L_β``, ``L_θ``: L2 of the MANO shape and joint angles (axis-angle, flat-hand-mean);
* ``L_J``: L2 of the 21 hand joints projected onto each view's image plane, in units of the
  hand crop (normalised image coordinates relative to the crop centre, divided by the crop's
  side, clamped at ±4 crop widths): joints posed from (Õ in that view, ``T_n``, θ, β) against
  the label's, both through the same hand layer;
* ``L_C``: sigmoid cross-entropy of each view's ``c_n`` against the body backend's wrist
  confidence in that view.

Terms are means over the valid entries: hands with a label, and for per-view terms views that
see the person. Paper weights: all 1, ``λ_C = 0.1``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from reach.body.hand import HandLayer
from reach.geometry.rotations import axis_angle_to_matrix, matrix_to_6d
from reach.params import LossParams

SIDES = ("left", "right")


def local_joints(layers: dict[str, HandLayer], hand_pose: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    """``(..., 2, 21, 3)`` joints of both hands in their own frame with the wrist at the origin,
    from ``hand_pose (..., 2, 45)`` and ``betas (..., 2, k)``."""
    lead = hand_pose.shape[:-2]
    out = []
    for h, s in enumerate(SIDES):
        p = hand_pose[..., h, :].reshape(-1, 45)
        b = betas[..., h, :].reshape(len(p), -1)
        j = layers[s](torch.zeros(len(p), 3, dtype=p.dtype, device=p.device), p, b).joints
        out.append((j - j[:, :1]).reshape(*lead, 21, 3))
    return torch.stack(out, -3)


def _mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``x (..., k)`` over entries where ``mask (...)`` is True (0 if none)."""
    m = mask
    while m.ndim < x.ndim:
        m = m[..., None]
    m = m.expand_as(x)
    return torch.where(m, x, torch.zeros_like(x)).sum() / m.sum().clamp_min(1).to(x.dtype)


CROP_LIMIT = 4.0  # crop widths: a joint projected farther from the crop centre counts as this far


def _image_plane(X: torch.Tensor, ray_own: torch.Tensor, crop_angle: torch.Tensor) -> torch.Tensor:
    """Camera-frame points ``(..., 21, 3)`` → crop units relative to the crop centre ``(..., 21, 2)``,
    clamped to ±``CROP_LIMIT``: a wild early estimate (a hand placed almost at the camera) must
    not dominate the batch (without it one stage-2 step of a 20-take twin read L = 495)."""
    uv = X[..., :2] / X[..., 2:].clamp_min(0.05)
    c = ray_own[..., None, :2] / ray_own[..., None, 2:].clamp_min(0.05)
    side = 2 * torch.tan(crop_angle.clamp_min(1e-3) / 2)
    return ((uv - c) / side[..., None, None]).clamp(-CROP_LIMIT, CROP_LIMIT)


def reach_losses(
    out: dict[str, torch.Tensor],
    batch: dict[str, torch.Tensor],
    layers: dict[str, HandLayer],
    weights: LossParams = LossParams(),
) -> dict[str, torch.Tensor]:
    """Every term and ``total`` for REACH-Net outputs ``out`` (:class:`ReachNet`) on ``batch``."""
    R = batch["cam_R"]  # (B, T, N, 3, 3)
    R1 = R[:, :, 0]
    ok = batch["view_ok"].bool()
    lab = batch["label_valid"].bool()  # (B, T, 2)
    lab_any = lab & ok.any(-1, keepdim=True)
    lab_view = lab[:, :, None] & ok[..., None]  # (B, T, N, 2)
    O_w = axis_angle_to_matrix(batch["label_global_orient"])  # (B, T, 2, 3, 3)
    O_ref = R1[:, :, None] @ O_w
    wrist = batch["label_joints"][..., 0, :]  # (B, T, 2, 3)
    T_gt = torch.einsum("btnij,bthj->btnhi", R, wrist) + batch["cam_t"][:, :, :, None]
    ray_own = torch.einsum("btnij,btnhj->btnhi", R, batch["ray"])
    terms = {
        "R": _mean((matrix_to_6d(out["O_ref"]) - matrix_to_6d(O_ref)) ** 2, lab_any),
        "T": _mean((out["T_view"] - T_gt).abs(), lab_view),
        "beta": _mean((out["betas"] - batch["label_betas"][..., : out["betas"].shape[-1]]) ** 2, lab),
        "theta": _mean((out["hand_pose"] - batch["label_hand_pose"]) ** 2, lab),
    }
    J_pred = local_joints(layers, out["hand_pose"], out["betas"])  # (B, T, 2, 21, 3)
    J_gt = local_joints(layers, batch["label_hand_pose"], batch["label_betas"])
    X_pred = torch.einsum("btnhij,bthkj->btnhki", out["O_cam"], J_pred) + out["T_view"][..., None, :]
    O_cam_gt = R[:, :, :, None] @ O_w[:, :, None]
    X_gt = torch.einsum("btnhij,bthkj->btnhki", O_cam_gt, J_gt) + T_gt[..., None, :]
    angle = batch["crop_angle"][..., None].expand_as(lab_view)
    uv_p, uv_g = _image_plane(X_pred, ray_own, angle), _image_plane(X_gt, ray_own, angle)
    terms["J"] = _mean((uv_p - uv_g) ** 2, lab_view)
    terms["C"] = _mean(
        F.binary_cross_entropy_with_logits(out["conf_logit"], batch["wrist_conf"].clamp(0, 1), reduction="none"),
        ok[..., None].expand_as(lab_view),
    )
    w = {"R": weights.R, "T": weights.T, "beta": weights.beta, "theta": weights.theta, "J": weights.J, "C": weights.C}
    terms["total"] = sum(w[k] * terms[k] for k in w)
    return terms
