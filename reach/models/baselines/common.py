"""What the single-view baselines share: their image input, mirroring, the crop's camera frame,
and REACH-Net's output contract (so one training loop, one loss and one scorer serve them all).

Every baseline sees ONE room view (``N = 1``) and, per hand, the stored hand crop of that view
(``hand_crop (B, T, 1, 2, S, S, 3)`` uint8 BGR from ``reach tokens``: the same virtual-camera
crop REACH-Net's hand features come from). It estimates, per hand and frame, in the crop's
virtual camera frame: the orientation (6D), MANO θ (flat-hand-mean, the hand's own side), β and
``(a, b_x, b_y)`` of the wrist translation

    T_crop = d0 · exp(a) · (0, 0, 1) + 0.1 m · (b_x, b_y, 0),   d0 = 0.85 m / crop_angle,

the crop-frame form of REACH-Net's ``T_n`` (the weak-perspective camera of HaMeR-style heads,
made metric by the crop's angular size). :func:`view_outputs` turns that into REACH-Net's
outputs for a single view (MVU over one view is the identity).

The crop frame (:func:`crop_rotation`) is :func:`reach.geometry.virtual.aim`'s: z along the
crop's optical axis (``ray`` in camera coordinates), y as close to the camera's y as possible.
Models that mirror (HaMeR, WiLoR: a right-hand network) flip left crops horizontally on the way
in and un-mirror on the way out with ``M·O·M``, θ per joint ``(x, −y, −z)``, ``b_x → −b_x``
(M = diag(−1, 1, 1): FACTS.md, and :func:`reach.perception.hand_regressor.mirror_targets`).
"""

from __future__ import annotations

import torch
from torch import nn

from reach.body.hand import mirror_pose
from reach.geometry.rotations import mirror_rotation, sixd_to_matrix

N_POSE = 45
NOMINAL_HALF_HEIGHT_M = 0.85  # the crop's side is half the person's height: d0 = 0.85 m / angle
PARAMS = 6 + N_POSE  # 6D + θ, then β (num_betas), then (a, b_x, b_y)


def n_params(num_betas: int) -> int:
    """Width of a parameter vector: 6D, θ (45), β, (a, b_x, b_y)."""
    return PARAMS + num_betas + 3


def crop_images(batch: dict[str, torch.Tensor], mirror_left: bool) -> torch.Tensor:
    """``hand_crop (B, T, 1, 2, S, S, 3)`` uint8 BGR → ``(B·T·2, 3, S, S)`` float in [0, 1] (BGR),
    ordered (b, t, hand); with ``mirror_left`` the left crops (hand 0) are flipped horizontally."""
    c = batch["hand_crop"]
    if c.ndim != 7 or c.shape[2] != 1 or c.shape[3] != 2:
        raise ValueError(
            f"hand_crop: expected (B, T, 1, 2, S, S, 3), got {tuple(c.shape)} (single-view models take N = 1)"
        )
    x = c[:, :, 0].float().div(255.0)  # (B, T, 2, S, S, 3)
    if mirror_left:
        x = torch.cat([x[:, :, :1].flip(-2), x[:, :, 1:]], 2)
    return x.reshape(-1, *x.shape[-3:]).permute(0, 3, 1, 2).contiguous()


def unmirror(p: torch.Tensor, num_betas: int) -> torch.Tensor:
    """Parameter vectors ``(B, T, 2, P)`` (absolute 6D) of mirrored (right-hand-like) estimates →
    each hand's own side: the left hand's (index 0) orientation, θ and ``b_x`` mirrored back."""
    left = p[:, :, 0]
    R_left = mirror_rotation(sixd_to_matrix(left[..., :6]))
    bx = PARAMS + num_betas + 1
    left = torch.cat(
        [
            R_left[..., :, 0],
            R_left[..., :, 1],
            mirror_pose(left[..., 6 : 6 + N_POSE]),
            left[..., 6 + N_POSE : bx],
            -left[..., bx : bx + 1],
            left[..., bx + 1 :],
        ],
        -1,
    )
    return torch.stack([left, p[:, :, 1]], 2)


def crop_rotation(ray_cam: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` crop optical axes in camera coordinates → ``(..., 3, 3)`` camera → crop
    rotation (rows x, y, z), as :func:`reach.geometry.virtual.aim` builds it."""
    z = ray_cam / ray_cam.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    up = torch.zeros_like(z)
    up[..., 1] = 1.0
    y = up - (up * z).sum(-1, keepdim=True) * z
    y = y / y.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    x = torch.cross(y, z, dim=-1)
    return torch.stack([x, y, z], -2)


class SingleViewBaseline(nn.Module):
    """Base class: label-mean buffers (θ, β are residuals on them, as REACH-Net's) and the
    forward contract ``forward(batch) -> (outputs, None)`` of :class:`reach.models.reach_net.ReachNet`.

    Subclasses implement :meth:`estimate`: ``batch → (B, T, 2, P)`` parameter residuals in the
    crop frame (:func:`n_params`; the 6D is added to the identity's, θ and β to the label
    means); with ``mirrors`` the estimates are of mirrored left crops and are un-mirrored.
    """

    mirrors = False

    def __init__(self, num_betas: int):
        super().__init__()
        self.num_betas = num_betas
        self.register_buffer("pose_mean", torch.zeros(2, N_POSE))
        self.register_buffer("betas_mean", torch.zeros(2, num_betas))
        self.register_buffer("sixd_base", torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]), persistent=False)

    def set_label_means(self, hand_pose: torch.Tensor, betas: torch.Tensor) -> None:
        """Set the means ``(2, 45)`` / ``(2, num_betas)`` that θ / β are predicted relative to."""
        self.pose_mean.copy_(hand_pose)
        self.betas_mean.copy_(betas[..., : self.num_betas])

    def load_pretrained(self, regressor=None, body=None) -> list[str]:
        """Copy weights from the perception stand-ins (the HaMeR-like hand regressor, the body
        network's CNN); returns the names of what was copied. Default: nothing."""
        return []

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, batch: dict[str, torch.Tensor], queries=None):
        if batch["view_ok"].ndim != 3 or batch["view_ok"].shape[2] != 1:
            raise ValueError(
                f"{type(self).__name__} is a single-view model: expected view_ok (B, T, 1), got "
                f"{tuple(batch['view_ok'].shape)}"
            )
        p = self.estimate(batch)
        p = torch.cat([p[..., :6] + self.sixd_base, p[..., 6:]], -1)
        if self.mirrors:
            p = unmirror(p, self.num_betas)
        return view_outputs(p, batch, self.pose_mean, self.betas_mean), None


def view_outputs(
    p: torch.Tensor, batch: dict[str, torch.Tensor], pose_mean: torch.Tensor, betas_mean: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Crop-frame parameters ``p (B, T, 2, P)`` of one view (absolute 6D; θ, β residuals on the
    means) → REACH-Net's outputs (:class:`reach.models.reach_net.ReachNet`, ``N = 1``;
    ``conf_logit`` zeros)."""
    nb = betas_mean.shape[-1]
    R = batch["cam_R"][:, :, 0]  # (B, T, 3, 3) world → camera
    ray_cam = torch.einsum("btij,bthj->bthi", R, batch["ray"][:, :, 0])  # (B, T, 2, 3)
    # a view without a person has no crop (zero rays): use the optical axis, so every output
    # stays a rotation (such frames carry no label; REACH-Net keeps its estimate there too)
    axis = torch.zeros_like(ray_cam)
    axis[..., 2] = 1.0
    ray_cam = torch.where(
        batch["view_ok"][:, :, :1, None].bool() & (ray_cam.norm(dim=-1, keepdim=True) > 0.5), ray_cam, axis
    )
    R_crop = crop_rotation(ray_cam)  # camera → crop
    O_crop = sixd_to_matrix(p[..., :6])
    O_cam = R_crop.transpose(-1, -2) @ O_crop  # hand → camera
    angle = batch["crop_angle"][:, :, 0].clamp_min(1e-3)  # (B, T)
    a, b = p[..., PARAMS + nb], p[..., PARAMS + nb + 1 : PARAMS + nb + 3]
    d0 = (NOMINAL_HALF_HEIGHT_M / angle)[..., None]
    T_crop = torch.cat([0.1 * b, (d0 * torch.exp(a.clamp(-3, 3)))[..., None]], -1)
    T_cam = torch.einsum("bthji,bthj->bthi", R_crop, T_crop)  # R_cropᵀ T_crop
    O_view = O_cam[:, :, None]
    return {
        "O_view": O_view,
        "conf_logit": torch.zeros(O_view.shape[:4], dtype=p.dtype, device=p.device),
        "T_view": T_cam[:, :, None],
        "O_ref": O_cam,
        "O_cam": O_view,
        "O_world": R.transpose(-1, -2)[:, :, None] @ O_cam,
        "hand_pose": pose_mean + p[..., 6 : 6 + N_POSE],
        "betas": betas_mean + p[..., PARAMS : PARAMS + nb],
    }


def mlp(d_in: int, d_hidden: int, d_out: int, zero_last: bool = True) -> nn.Sequential:
    """Two-layer GELU MLP; the last layer starts at zero (an untrained head predicts the mean)."""
    net = nn.Sequential(nn.Linear(d_in, d_hidden), nn.GELU(), nn.Linear(d_hidden, d_out))
    if zero_last:
        nn.init.zeros_(net[-1].weight)
        nn.init.zeros_(net[-1].bias)
    return net
