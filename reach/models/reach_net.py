"""REACH-Net (paper, Sec. "REACH-Net" and appendix D): multiview, autoregressive hand pose.

Per frame ``t`` and view ``n`` of ``N`` room cameras, a token

    e_n^t = W · [PoseEncoder(body_roi, body_kp), hand_feat_left, hand_feat_right] + PE(ν_n^t)

goes through a Transformer encoder (the frame's N tokens attend to each other; views without a
person are masked). A Transformer decoder reads it with N + 1 queries: the CLS query ``q_C``
(a learnable vector) → MANO ``β, θ`` of both hands; camera queries ``q_n`` (initialised with the
ray embedding ``PE(ν_n^t)`` at the first frame) → per view and hand the orientation ``O_n`` (6D),
the wrist translation ``T_n`` (m, camera n) and a confidence logit ``c_n``. At ``t + 1`` the
queries are the decoder's outputs at ``t`` (autoregression) plus the new frame's ray embedding.

Invariance to the world frame (paper: "rotate the world and cancel the first camera's
rotation"): every geometric input is expressed in the first camera's frame — the rays to the
hands ``ν`` rotated by ``R_1``, and each camera's rotation relative to the first
``R^F_n = R_n R_1ᵀ``. Multiview Unification averages the views' orientations in that frame,

    Õ = G⁻¹( Σ_n σ(c_n) G(R^F_nᵀ O_n) / Σ_n σ(c_n) ),   G: rotation → 6D (first two columns),

and maps it back to each view as ``R^F_n Õ``; the world orientation is ``R_1ᵀ Õ``.

Choices where the paper is silent (each named in the code):

* the ray embedding encodes, per view, the rays to both hands in the first camera's frame (the
  paper's ν), the same rays in the view's own frame (the crop's perspective) and the log of the
  crop's angular size; each value goes through sin/cos Fourier features and a 2-layer MLP;
* the Pose Encoder's per-joint input is the ROI feature plus a linear map of (x, y relative to
  the box centre / box height, keypoint confidence) plus a joint-index embedding;
* ``T_n = d0 · exp(a) · ν_own + 0.1 m · (b_x, b_y, 0)`` with ``d0 = nominal_half_height_m / crop_angle``:
  the crop's side is half the person's height, so ``d0`` is the distance that height implies;
* the last layers of every head start at zero, and θ, β are residuals on the training labels'
  means: an untrained model predicts the mean hand at distance ``d0`` with an identity-like 6D;
* the autoregressive queries are the decoder's (layer-normed) outputs; the ray embedding of the
  new frame is added to them (the ablation ``ray_after_first=False`` drops it, and the encoder's,
  after the first frame; ``autoregressive=False`` re-initialises the queries every frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from reach.geometry.rotations import matrix_to_6d, sixd_to_matrix

N_JOINTS = 17
N_POSE = 45
MODEL_NAME = "reach_net"


@dataclass(frozen=True)
class ReachNetConfig:
    """Architecture (stored in checkpoints). Default: the CPU demo scale; :meth:`paper`: the paper's.

    ``body_dim``/``hand_dim``: widths of the ROI body features and the hand features (inputs);
    ``pose_dim × pose_layers × pose_heads``: the Pose Encoder; ``dim × layers × heads``: the
    encoder–decoder (``layers`` each); ``ray_freqs``: Fourier octaves of the ray embedding;
    ``use_body``, ``autoregressive``, ``ray_after_first``: the paper's ablations (all True =
    the full model).
    """

    body_dim: int = 256
    hand_dim: int = 256
    pose_dim: int = 64
    pose_layers: int = 2
    pose_heads: int = 4
    dim: int = 128
    layers: int = 2
    heads: int = 4
    mlp_ratio: float = 2.0
    ray_freqs: int = 4
    num_betas: int = 10
    dropout: float = 0.0
    nominal_half_height_m: float = 0.85
    use_body: bool = True
    autoregressive: bool = True
    ray_after_first: bool = True

    def __post_init__(self) -> None:
        for name in (
            "body_dim",
            "hand_dim",
            "pose_dim",
            "pose_layers",
            "pose_heads",
            "dim",
            "layers",
            "heads",
            "ray_freqs",
            "num_betas",
        ):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"ReachNetConfig.{name}: expected a positive integer, got {v!r}")
        if self.dim % self.heads or self.pose_dim % self.pose_heads:
            raise ValueError(
                f"ReachNetConfig: dim {self.dim} / pose_dim {self.pose_dim} must be divisible by "
                f"heads {self.heads} / pose_heads {self.pose_heads}"
            )
        if not (self.mlp_ratio > 0 and 0 <= self.dropout < 1 and self.nominal_half_height_m > 0):
            raise ValueError("ReachNetConfig: expected mlp_ratio > 0, 0 <= dropout < 1, nominal_half_height_m > 0")

    @classmethod
    def paper(cls, **overrides) -> ReachNetConfig:
        """Appendix D: Pose Encoder 6 layers × 8 heads × 256; encoder–decoder 6 layers, 4 heads,
        width 1024; hand features 1024 per hand (HaMeR); ROI-aligned body features 256 (ResNet
        layer 3), so that a view's token is 2304 = 256 + 1024 + 1024 wide."""
        base = dict(
            body_dim=256,
            hand_dim=1024,
            pose_dim=256,
            pose_layers=6,
            pose_heads=8,
            dim=1024,
            layers=6,
            heads=4,
            mlp_ratio=4.0,
        )
        return cls(**{**base, **overrides})


def _mlp(d_in: int, d_hidden: int, d_out: int, zero_last: bool = False) -> nn.Sequential:
    last = nn.Linear(d_hidden, d_out)
    if zero_last:
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
    return nn.Sequential(nn.Linear(d_in, d_hidden), nn.GELU(), last)


def _encoder(dim: int, layers: int, heads: int, mlp_ratio: float, dropout: float) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        dim, heads, int(dim * mlp_ratio), dropout, activation="gelu", batch_first=True, norm_first=True
    )
    return nn.TransformerEncoder(layer, layers, norm=nn.LayerNorm(dim), enable_nested_tensor=False)


class PoseEncoder(nn.Module):
    """Body features: ``(B, 17, body_dim)`` ROI features + ``(B, 17, 3)`` keypoints → ``(B, pose_dim)``
    (the CLS output of a Transformer over the 17 joint tokens)."""

    def __init__(self, cfg: ReachNetConfig):
        super().__init__()
        self.feat = nn.Linear(cfg.body_dim, cfg.pose_dim)
        self.pos = nn.Linear(3, cfg.pose_dim)
        self.joint = nn.Parameter(torch.randn(N_JOINTS, cfg.pose_dim) * 0.02)
        self.cls = nn.Parameter(torch.randn(1, 1, cfg.pose_dim) * 0.02)
        self.encoder = _encoder(cfg.pose_dim, cfg.pose_layers, cfg.pose_heads, cfg.mlp_ratio, cfg.dropout)

    def forward(self, roi: torch.Tensor, kp: torch.Tensor) -> torch.Tensor:
        x = self.feat(roi) + self.pos(kp) + self.joint
        x = torch.cat([self.cls.expand(len(x), -1, -1), x], 1)
        return self.encoder(x)[:, 0]


class RayEmbedding(nn.Module):
    """Per view: rays to both hands in the first camera's frame ``(…, 2, 3)``, in the view's own
    frame ``(…, 2, 3)`` and ``log(crop_angle)`` ``(…,)`` → ``(…, dim)``."""

    def __init__(self, cfg: ReachNetConfig):
        super().__init__()
        self.register_buffer("freqs", (2.0 ** torch.arange(cfg.ray_freqs)) * math.pi, persistent=False)
        n_in = 13 * (1 + 2 * cfg.ray_freqs)
        self.mlp = _mlp(n_in, cfg.dim, cfg.dim)

    def forward(self, ray_ref: torch.Tensor, ray_own: torch.Tensor, crop_angle: torch.Tensor) -> torch.Tensor:
        x = torch.cat(
            [ray_ref.flatten(-2), ray_own.flatten(-2), torch.log(crop_angle.clamp_min(1e-4))[..., None] / 4], -1
        )
        xf = x[..., None] * self.freqs
        return self.mlp(torch.cat([x, torch.sin(xf).flatten(-2), torch.cos(xf).flatten(-2)], -1))


class ReachNet(nn.Module):
    """The model; :meth:`forward` runs a whole window autoregressively, :meth:`step` one frame.

    Inputs are batches as in :mod:`reach.tokens.dataset` (per-view ``(B, T, N, …)``; only the
    input keys are read). Outputs (dict of tensors, time axis ``T`` after ``B``):

        O_view (B,T,N,2,3,3)  each view's own orientation estimate (hand → camera n)
        conf_logit (B,T,N,2)  c_n before the sigmoid
        T_view (B,T,N,2,3)    wrist translation in camera n (m)
        O_ref (B,T,2,3,3)     the unified orientation (hand → first camera), MVU
        O_cam (B,T,N,2,3,3)   the unified orientation in each view, R^F_n Õ
        O_world (B,T,2,3,3)   R_1ᵀ Õ (hand → world)
        hand_pose (B,T,2,45)  θ axis-angle, flat-hand-mean, each hand its own side
        betas (B,T,2,num_betas)
    """

    def __init__(self, cfg: ReachNetConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.dim
        self.pose_encoder = PoseEncoder(cfg) if cfg.use_body else None
        self.token = nn.Linear((cfg.pose_dim if cfg.use_body else 0) + 2 * cfg.hand_dim, d)
        self.ray = RayEmbedding(cfg)
        self.cls_query = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.cam_query = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.encoder = _encoder(d, cfg.layers, cfg.heads, cfg.mlp_ratio, cfg.dropout)
        dec = nn.TransformerDecoderLayer(
            d, cfg.heads, int(d * cfg.mlp_ratio), cfg.dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.decoder = nn.TransformerDecoder(dec, cfg.layers, norm=nn.LayerNorm(d))
        self.hand_head = _mlp(d, d, 2 * (cfg.num_betas + N_POSE), zero_last=True)
        self.view_head = _mlp(d, d, 2 * (6 + 3 + 1), zero_last=True)
        self.register_buffer("sixd_base", torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]), persistent=False)
        # θ and β are predicted as residuals on the training labels' means (set by reach.training,
        # stored in checkpoints): an untrained head predicts the mean hand, as HaMeR's does
        self.register_buffer("pose_mean", torch.zeros(2, N_POSE))
        self.register_buffer("betas_mean", torch.zeros(2, cfg.num_betas))

    def set_label_means(self, hand_pose: torch.Tensor, betas: torch.Tensor) -> None:
        """Set the means ``(2, 45)`` / ``(2, num_betas)`` that θ / β are predicted relative to."""
        self.pose_mean.copy_(hand_pose)
        self.betas_mean.copy_(betas[..., : self.cfg.num_betas])

    # ------------------------------------------------------------------ one frame
    def frame_geometry(self, x: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The world-invariant geometry of one frame ``(B, N, …)``: ``R1 (B,3,3)``, ``R_rel
        (B,N,3,3)`` = R_n R_1ᵀ, ``ray_ref``/``ray_own (B,N,2,3)``."""
        R = x["cam_R"]
        R1 = R[:, 0]
        ray = x["ray"]
        return {
            "R1": R1,
            "R_rel": R @ R1.transpose(-1, -2)[:, None],
            "ray_ref": torch.einsum("bij,bnhj->bnhi", R1, ray),
            "ray_own": torch.einsum("bnij,bnhj->bnhi", R, ray),
        }

    def encode(self, x: dict[str, torch.Tensor], use_ray: torch.Tensor) -> dict:
        """The part of a frame that does not depend on the queries, for a batch of frames
        ``(M, N, …)`` (:meth:`forward` encodes a window's ``B·T`` frames in one call): the
        geometry, ``ok``/``pad (M, N)``, the ray embedding ``pe (M, N, dim)`` and the encoder's
        ``memory (M, N, dim)``; ``use_ray (M,)`` bool: the frames whose tokens get ``pe`` added."""
        cfg = self.cfg
        M, N = x["view_ok"].shape
        geo = self.frame_geometry(x)
        ok = x["view_ok"].bool()
        pad = ~ok & ok.any(1, keepdim=True)  # a frame where no view sees the person attends to all
        parts = []
        if self.pose_encoder is not None:
            roi = x["body_roi"].reshape(M * N, N_JOINTS, cfg.body_dim)
            parts.append(self.pose_encoder(roi, x["body_kp"].reshape(M * N, N_JOINTS, 3)).reshape(M, N, cfg.pose_dim))
        parts.append(x["hand_feat"].reshape(M, N, 2 * cfg.hand_dim))
        e = self.token(torch.cat(parts, -1))
        pe = self.ray(geo["ray_ref"], geo["ray_own"], x["crop_angle"])
        e = torch.where(use_ray[:, None, None], e + pe, e)
        return {"geo": geo, "ok": ok, "pad": pad, "pe": pe, "memory": self.encoder(e, src_key_padding_mask=pad)}

    def decode(self, enc: dict, queries: torch.Tensor | None, use_ray: bool) -> torch.Tensor:
        """The decoder on one frame ``enc`` (of :meth:`encode`), from ``queries (B, N + 1, dim)``
        of the previous frame or None → decoder outputs ``(B, N + 1, dim)``."""
        pe = enc["pe"]
        if queries is None or not self.cfg.autoregressive:
            q = torch.cat([self.cls_query.expand(len(pe), -1, -1), self.cam_query + pe], 1)
        else:
            q = queries + torch.cat([torch.zeros_like(pe[:, :1]), pe], 1) if use_ray else queries
        return self.decoder(q, enc["memory"], memory_key_padding_mask=enc["pad"])

    def step(self, x: dict[str, torch.Tensor], queries: torch.Tensor | None, first: bool = True):
        """One frame. ``x``: per-view inputs ``(B, N, …)``; ``queries (B, N + 1, dim)`` from the
        previous frame or None (initial queries). Returns ``(outputs without the T axis,
        decoder outputs (B, N + 1, dim))``."""
        use_ray = first or self.cfg.ray_after_first
        enc = self.encode(x, torch.full((len(x["view_ok"]),), use_ray, device=x["view_ok"].device))
        out = self.decode(enc, queries, use_ray)
        return self._heads(out, x, enc["geo"], enc["ok"]), out

    def _heads(self, out: torch.Tensor, x: dict, geo: dict, ok: torch.Tensor) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        B, N = ok.shape
        h = self.hand_head(out[:, 0]).reshape(B, 2, cfg.num_betas + N_POSE)
        v = self.view_head(out[:, 1:]).reshape(B, N, 2, 10)
        O_view = sixd_to_matrix(v[..., :6] + self.sixd_base)
        d0 = cfg.nominal_half_height_m / x["crop_angle"].clamp_min(1e-3)  # (B, N)
        ray_own = geo["ray_own"]
        lateral = torch.cat([v[..., 7:9], torch.zeros_like(v[..., 9:10])], -1)  # metres / 0.1, camera x, y
        T_view = d0[..., None, None] * torch.exp(v[..., 6:7].clamp(-3, 3)) * ray_own + 0.1 * lateral
        conf = v[..., 9]
        R_rel = geo["R_rel"]
        O_ref = multiview_unification(O_view, R_rel, conf, ok)
        return {
            "O_view": O_view,
            "conf_logit": conf,
            "T_view": T_view,
            "O_ref": O_ref,
            "O_cam": R_rel[:, :, None] @ O_ref[:, None],
            "O_world": geo["R1"].transpose(-1, -2)[:, None] @ O_ref,
            "hand_pose": self.pose_mean + h[..., cfg.num_betas :],
            "betas": self.betas_mean + h[..., : cfg.num_betas],
        }

    # ------------------------------------------------------------------ a window
    def forward(self, batch: dict[str, torch.Tensor], queries: torch.Tensor | None = None):
        """Run frames ``0 … T-1`` of ``batch`` autoregressively (``queries``: the state carried
        from an earlier window, or None). Returns ``(outputs with a T axis, last queries)``."""
        ok = batch["view_ok"]
        if ok.ndim != 3:
            raise ValueError(f"view_ok: expected (B, T, N), got {tuple(ok.shape)}")
        B, T = ok.shape[:2]
        # everything but the decoder is per frame: it runs on the window's B·T frames at once
        x = {k: batch[k].flatten(0, 1) for k in INPUT_KEYS}
        use_ray = [self.cfg.ray_after_first or (t == 0 and queries is None) for t in range(T)]
        enc = self.encode(x, torch.tensor(use_ray, device=ok.device).repeat(B))  # frames in (b, t) order
        per_frame = {k: v.unflatten(0, (B, T)) for k, v in enc.items() if k != "geo"}
        outs = []
        for t in range(T):
            queries = self.decode({k: v[:, t] for k, v in per_frame.items()}, queries, use_ray[t])
            outs.append(queries)
        heads = self._heads(torch.stack(outs, 1).flatten(0, 1), x, enc["geo"], enc["ok"])
        return {k: v.unflatten(0, (B, T)) for k, v in heads.items()}, queries


def multiview_unification(
    O_view: torch.Tensor, R_rel: torch.Tensor, conf_logit: torch.Tensor, view_ok: torch.Tensor
) -> torch.Tensor:
    """MVU (paper Eq.): ``Õ = G⁻¹(Σ_n σ(c_n) G(R^F_nᵀ O_n) / Σ_n σ(c_n))`` over the views that see
    the person.

    Args:
        O_view: ``(B, N, 2, 3, 3)`` each view's orientation of both hands (hand → camera n).
        R_rel: ``(B, N, 3, 3)`` camera n's rotation relative to the first camera, R_n R_1ᵀ.
        conf_logit: ``(B, N, 2)`` c_n before the sigmoid.
        view_ok: ``(B, N)`` bool; views without a person get (almost) no weight.
    Returns:
        ``(B, 2, 3, 3)`` hand → first camera.
    """
    O_ref_n = R_rel.transpose(-1, -2)[:, :, None] @ O_view
    w = torch.sigmoid(conf_logit) * view_ok[..., None] + 1e-6  # a frame without any view stays finite
    g = (matrix_to_6d(O_ref_n) * w[..., None]).sum(1) / w.sum(1)[..., None]
    return sixd_to_matrix(g)


INPUT_KEYS = ("body_roi", "body_kp", "hand_feat", "ray", "cam_R", "crop_angle", "view_ok")


DEPTH_PULL = 3e-3
"""Weight of a view's own wrist depth against its ray in :func:`world_wrists` (relative to the
ray's lateral term): it makes the solve well-posed for any set of views without a special case
(one view gives its own estimate, near-parallel rays their weighted depth), and is small enough
to leave crossing rays where least squares puts them (on the validation split against its
labels, median 49 mm at 3e-3, 50 mm at 1e-6, 53 mm at 1e-2, 66 mm at 2e-2)."""


def world_wrists(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """``(B, T, 2, 3)`` world wrist positions from the views' translations ``T_n``.

    Each view's ``T_n`` is a direction from its camera centre (what the image shows well) and a
    depth along it (what one view shows poorly): its world estimate is ``X_n = R_nᵀ (T_n − t_n)``
    on the ray ``c_n + λ d_n``. The wrist minimises ``Σ_n w_n (‖(I − d_n d_nᵀ)(p − c_n)‖² + ε ‖p −
    X_n‖²)`` with ``w_n = σ(c_n)`` and ``ε`` = :data:`DEPTH_PULL`, i.e. it solves
    ``Σ w_n (I − d_n d_nᵀ + εI) p = Σ w_n (I − d_n d_nᵀ + εI) X_n``: where the views' rays cross,
    their crossing (least squares); along near-parallel rays, their weighted depth; with one
    view, ``X_n``. NaN where no view sees the person (a position needs an observation; θ, β, O
    carry over).
    """
    R, t = batch["cam_R"], batch["cam_t"]
    ok = batch["view_ok"].bool()
    T = torch.where(ok[..., None, None], out["T_view"], torch.zeros_like(out["T_view"]))
    X = torch.einsum("btnji,btnhj->btnhi", R, T - t[:, :, :, None])  # per-view world estimates
    centre = -torch.einsum("btnji,btnj->btni", R, t)[:, :, :, None]  # (B, T, N, 1, 3)
    d = X - centre
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    w = (torch.sigmoid(out["conf_logit"]) + 1e-3) * ok[..., None]  # (B, T, N, 2)
    eye = torch.eye(3, dtype=X.dtype, device=X.device)
    A = (eye * (1 + DEPTH_PULL) - d[..., :, None] * d[..., None, :]) * w[..., None, None]  # (B, T, N, 2, 3, 3)
    seen = (ok.sum(2) >= 1)[..., None].expand(-1, -1, 2)  # (B, T, 2)
    lhs = torch.where(seen[..., None, None], A.sum(2), eye.expand(*seen.shape, 3, 3))
    pos = torch.linalg.solve(lhs, (A @ X[..., None]).sum(2)[..., 0])
    return torch.where(seen[..., None], pos, torch.full_like(pos, float("nan")))
