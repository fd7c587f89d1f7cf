"""The HaMeR stand-in: a small ViT that regresses MANO-style hand parameters from a square crop.

HaMeR "estimates MANO β, θ and orientation O from a 256² crop"; its real weights cannot be
downloaded here, so :class:`HandRegressor` is trained inside the pipeline on the twin's training
subjects (:mod:`reach.perception.hand_data`). Later stages use its predictions (hand annotation)
and its penultimate-layer features (the REACH-Net hand tokens).

Conventions (HaMeR's):

* Input: ``(N, S, S, 3)`` uint8 **BGR** crops (as OpenCV decodes), ``S = input_size``, sampled
  through a virtual pinhole camera (:mod:`reach.perception.crops`).
* The network only ever sees right hands: a LEFT hand's crop is flipped horizontally on the way
  in, and its outputs are un-mirrored on the way out — orientation ``M·O·M``, ``M = diag(-1,1,1)``;
  θ per joint ``(x, y, z) → (x, -y, -z)``; camera ``tx → -tx``; β unchanged. The flip
  ``u → S-1-u`` is exactly ``x → -x`` in the crop camera frame (principal point at the centre),
  and the left hand model is the x-mirror of the right one (:mod:`reach.body.hand`), so the
  un-mirrored parameters pose the left model. All of it lives in :func:`predict`.
* Outputs, in the crop's virtual camera frame (OpenCV axes): ``global_orient`` (3, 3) rotation
  model → crop camera (``Rᵀ·O`` gives the real camera frame, :func:`reach.perception.crops.crop_to_camera_rotation`);
  ``hand_pose`` (45,) axis-angle of the 15 finger joints, **flat-hand-mean** (θ = 0 is the flat hand;
  ``HandLayer(..., flat_hand_mean=True)``); ``betas`` (10,) in the built-in hand's basis (β0, overall
  size, is 0 in the twin: sizes come from the subject's measured hand); ``cam`` (3,) weak
  perspective ``(s, tx, ty)``: crop-normalised coordinates ``(u - c) / (S/2) = s · (X + tx)``,
  ``(v - c) / (S/2) = s · (Y + ty)`` for root-relative joints ``(X, Y)`` [m], so the wrist sits at
  ``(tx, ty, 2f / (S·s))`` in the crop camera frame (``f`` its focal, px) — HaMeR's convention;
  ``features`` (F,) the hand feature (penultimate layer).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from reach.body.hand import HandLayer, mirror_pose
from reach.body.hand_mesh import build_reach_hand
from reach.geometry.rotations import (
    chordal_l2_mean,
    matrix_to_6d,
    matrix_to_axis_angle,
    mirror_rotation,
    sixd_to_matrix,
)
from reach.metrics import global_orientation_error, mpjpe_root_relative, pa_mpjpe, to_mm
from reach.perception.checkpoint import build_from_checkpoint, save_checkpoint
from reach.perception.nets import Encoder

__all__ = [
    "HandRegressorConfig",
    "HandRegressor",
    "predict",
    "save_hand_regressor",
    "load_hand_regressor",
    "joints_layer",
    "LOSS_WEIGHTS",
    "crops_to_input",
    "mirror_crops",
    "mirror_targets",
    "weak_perspective_project",
    "train_hand_regressor",
    "evaluate_hand_regressor",
    "MODEL_NAME",
]

MODEL_NAME = "hand_regressor"
_NUM_POSE = 45
_PIXEL_MEAN, _PIXEL_STD = 0.45, 0.25  # crops are roughly centred on mid-grey


SOURCES = ("chest", "room")
"""``HandSamples.source`` codes: 0 chest fisheye crop, 1 room camera crop."""


@dataclass(frozen=True)
class HandRegressorConfig:
    """Architecture of :class:`HandRegressor` (stored in its checkpoints).

    ``input_size`` crop side [px], divisible by ``patch`` [px] (by 16 for ``cnn``); ``backbone`` ``vit``: a ViT of
    ``depth`` pre-norm blocks of width ``dim`` with ``heads`` attention heads and MLP width
    ``mlp_ratio · dim``, whose CLS token goes through one ``feature_dim`` layer (the hand feature,
    paper 1024) to the parameter heads; ``cnn``: a convolutional encoder with ``cnn_widths``
    channels at strides 2, 4, 8, 16 (:class:`reach.perception.nets.Encoder`) whose stride-16 map,
    flattened, goes through that layer instead (``patch``, ``dim``, ``depth``, ``heads`` and
    ``mlp_ratio`` unused). The default is the CPU demo scale; :meth:`paper` the paper's.
    """

    input_size: int = 64
    patch: int = 8
    dim: int = 128
    depth: int = 4
    heads: int = 4
    mlp_ratio: float = 2.0
    feature_dim: int = 256
    num_betas: int = 10
    dropout: float = 0.0
    backbone: str = "vit"
    cnn_widths: tuple[int, int, int, int] = (32, 64, 128, 256)

    def __post_init__(self) -> None:
        if self.backbone not in ("vit", "cnn"):
            raise ValueError(f"HandRegressorConfig.backbone: expected 'vit' or 'cnn', got {self.backbone!r}")
        if self.backbone == "cnn" and (self.input_size % 16 or len(self.cnn_widths) != 4 or min(self.cnn_widths) < 1):
            raise ValueError(
                f"HandRegressorConfig: a cnn backbone needs input_size divisible by 16 and four positive "
                f"widths, got {self.input_size} and {self.cnn_widths}"
            )
        for name in ("input_size", "patch", "dim", "depth", "heads", "feature_dim", "num_betas"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"HandRegressorConfig.{name}: expected a positive integer, got {v!r}")
        if self.input_size % self.patch:
            raise ValueError(
                f"HandRegressorConfig: input_size {self.input_size} is not divisible by patch {self.patch}"
            )
        if self.dim % self.heads:
            raise ValueError(f"HandRegressorConfig: dim {self.dim} is not divisible by heads {self.heads}")
        if not (self.mlp_ratio > 0 and 0 <= self.dropout < 1):
            raise ValueError(
                f"HandRegressorConfig: expected mlp_ratio > 0 and 0 <= dropout < 1, "
                f"got {self.mlp_ratio}, {self.dropout}"
            )

    @classmethod
    def paper(cls, feature_dim: int = 1024) -> HandRegressorConfig:
        """The paper's scale: HaMeR's 256² crops, patch 16 (256 tokens), and a transformer the size
        of HaMeR's MANO head (6 blocks of width 1024, 8 heads, MLP 1024) with ``feature_dim``-d
        hand features (the paper's 1024: e = 256 + 1024 + 1024)."""
        return cls(input_size=256, patch=16, dim=1024, depth=6, heads=8, mlp_ratio=1.0, feature_dim=feature_dim)


class HandRegressor(nn.Module):
    """ViT over ``patch``² patches → CLS → hand feature (``feature_dim``) → MANO heads.

    :meth:`forward` takes normalised images (:func:`crops_to_input`) of RIGHT(-like) hands and
    returns the right-hand parameters; use :func:`predict` for crops of either side. The heads
    predict offsets from the training set's mean parameters (buffers ``mean_*``, set by
    :func:`train_hand_regressor` and stored in the state dict), as HaMeR starts from the mean pose.
    ``box_scale`` None: its crops are cut at the params' ``annotate.box_scale``, which its
    pretraining used too.
    """

    box_scale: float | None = None

    def __init__(self, cfg: HandRegressorConfig):
        super().__init__()
        self.cfg = cfg
        if cfg.backbone == "cnn":
            self.encoder = Encoder(cfg.cnn_widths)
            cells = (cfg.input_size // 16) ** 2
            self.feature = nn.Sequential(
                nn.Flatten(), nn.Dropout(cfg.dropout), nn.Linear(cfg.cnn_widths[3] * cells, cfg.feature_dim), nn.GELU()
            )
        else:
            n = (cfg.input_size // cfg.patch) ** 2
            self.patch_embed = nn.Conv2d(3, cfg.dim, cfg.patch, stride=cfg.patch)
            self.cls_token = nn.Parameter(torch.zeros(1, 1, cfg.dim))
            self.pos_embed = nn.Parameter(torch.randn(1, n + 1, cfg.dim) * 0.02)
            self.blocks = nn.ModuleList(
                nn.TransformerEncoderLayer(
                    cfg.dim,
                    cfg.heads,
                    int(round(cfg.mlp_ratio * cfg.dim)),
                    cfg.dropout,
                    activation="gelu",
                    batch_first=True,
                    norm_first=True,
                )
                for _ in range(cfg.depth)
            )
            self.norm = nn.LayerNorm(cfg.dim)
            self.feature = nn.Sequential(nn.Linear(cfg.dim, cfg.feature_dim), nn.GELU())
        self.head = nn.Linear(cfg.feature_dim, 6 + _NUM_POSE + cfg.num_betas + 3)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)
        self.register_buffer("mean_rot6d", matrix_to_6d(torch.eye(3)))
        self.register_buffer("mean_pose", torch.zeros(_NUM_POSE))
        self.register_buffer("mean_betas", torch.zeros(cfg.num_betas))
        self.register_buffer("mean_cam", torch.tensor([10.0, 0.0, 0.0]))

    def preprocess(self, crops: np.ndarray) -> torch.Tensor:
        """``(N, S, S, 3)`` uint8 BGR crops → the network input (:func:`crops_to_input`)."""
        return crops_to_input(crops)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """``x`` ``(N, 3, S, S)`` normalised crops → dict of ``(N, …)`` right-hand outputs:
        ``rot6d`` (6), ``global_orient`` (3, 3), ``hand_pose`` (45), ``betas`` (B), ``cam`` (3),
        ``features`` (F); frames and units as in the module docstring."""
        s = self.cfg.input_size
        if x.ndim != 4 or tuple(x.shape[1:]) != (3, s, s):
            raise ValueError(f"x: expected shape (N, 3, {s}, {s}), got {tuple(x.shape)}")
        if self.cfg.backbone == "cnn":
            feat = self.feature(self.encoder(x)[16])
        else:
            tok = self.patch_embed(x).flatten(2).transpose(1, 2)
            tok = torch.cat([self.cls_token.expand(tok.shape[0], -1, -1), tok], dim=1) + self.pos_embed
            for block in self.blocks:
                tok = block(tok)
            feat = self.feature(self.norm(tok[:, 0]))
        out = self.head(feat)
        nb = self.cfg.num_betas
        rot6d = out[:, :6] + self.mean_rot6d
        return {
            "rot6d": rot6d,
            "global_orient": sixd_to_matrix(rot6d),
            "hand_pose": out[:, 6 : 6 + _NUM_POSE] + self.mean_pose,
            "betas": out[:, 6 + _NUM_POSE : 6 + _NUM_POSE + nb] + self.mean_betas,
            "cam": out[:, 6 + _NUM_POSE + nb :] + self.mean_cam,
            "features": feat,
        }


# --------------------------------------------------------------------------------------------
# mirroring and the weak-perspective camera
# --------------------------------------------------------------------------------------------


def _check_crops(crops, is_left=None, size: int | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    c = np.asarray(crops)
    if c.ndim != 4 or c.shape[3] != 3 or c.shape[1] != c.shape[2] or c.dtype != np.uint8:
        raise ValueError(f"crops: expected (N, S, S, 3) uint8 BGR, got shape {c.shape} dtype {c.dtype}")
    if size is not None and c.shape[1] != size:
        raise ValueError(f"crops: the model takes {size}x{size} crops, got {c.shape[1]}x{c.shape[2]}")
    if is_left is None:
        return c, None
    left = np.asarray(is_left)
    if left.shape != (c.shape[0],) or left.dtype != np.bool_:
        raise ValueError(f"is_left: expected ({c.shape[0]},) bool, got shape {left.shape} dtype {left.dtype}")
    return c, left


def mirror_crops(crops: np.ndarray, is_left: np.ndarray) -> np.ndarray:
    """``(N, S, S, 3)`` crops with the LEFT ones flipped horizontally (``u → S-1-u``): what the
    network sees. A copy; right crops unchanged."""
    c, left = _check_crops(crops, is_left)
    out = c.copy()
    out[left] = c[left][:, :, ::-1]
    return out


def mirror_targets(is_left: np.ndarray, **params: np.ndarray) -> dict[str, np.ndarray]:
    """Mirror the parameters of the LEFT samples (``is_left (N,)``) through the crop's x = 0 plane.

    Keyword arrays (any subset, leading dim N, float): ``global_orient (N, 3, 3)`` → ``M·O·M``;
    ``hand_pose (N, 45)`` → per joint ``(x, -y, -z)``; ``betas`` unchanged; ``cam (N, 3)`` →
    ``(s, -tx, ty)``; ``keypoints_2d (N, J, 2)`` → ``u → -u``
    (crop-normalised). An involution: it maps left-hand targets to the right-hand targets of the
    flipped crop (:func:`mirror_crops`) and the network's right-hand outputs back to the left hand.
    """
    left = np.asarray(is_left)
    if left.ndim != 1 or left.dtype != np.bool_:
        raise ValueError(f"is_left: expected an (N,) bool array, got shape {left.shape} dtype {left.dtype}")
    flips = {
        "global_orient": lambda a: np.asarray(mirror_rotation(a)),
        "hand_pose": mirror_pose,
        "betas": lambda a: a,
        "cam": lambda a: a * np.array([1.0, -1.0, 1.0]),
        "keypoints_2d": lambda a: a * np.array([-1.0, 1.0]),
    }
    out = {}
    for name, value in params.items():
        if name not in flips:
            raise ValueError(f"mirror_targets: unknown parameter {name!r} (expected one of {', '.join(flips)})")
        a = np.asarray(value)
        if a.shape[:1] != left.shape:
            raise ValueError(f"{name}: expected {left.shape[0]} rows like is_left, got shape {a.shape}")
        m = a.astype(np.float64, copy=True)
        if left.any():
            m[left] = flips[name](a[left].astype(np.float64))
        out[name] = m.astype(a.dtype) if a.dtype.kind == "f" else m
    return out


def weak_perspective_project(joints_rel, cam):
    """Root-relative joints ``(N, J, 3)`` [m] and cameras ``(N, 3)`` → crop-normalised 2D
    ``(N, J, 2)``: ``s · (X + tx, Y + ty)``. numpy or torch (differentiable)."""
    if tuple(joints_rel.shape[-1:]) != (3,) or joints_rel.ndim != 3 or tuple(cam.shape) != (joints_rel.shape[0], 3):
        raise ValueError(
            f"joints_rel, cam: expected (N, J, 3) and (N, 3), got {tuple(joints_rel.shape)} and {tuple(cam.shape)}"
        )
    return cam[:, None, :1] * (joints_rel[..., :2] + cam[:, None, 1:])


def crops_to_input(crops: np.ndarray) -> torch.Tensor:
    """``(N, S, S, 3)`` uint8 BGR → ``(N, 3, S, S)`` float32 normalised network input."""
    c, _ = _check_crops(crops)
    x = torch.from_numpy(np.ascontiguousarray(c)).permute(0, 3, 1, 2).float()
    return (x / 255.0 - _PIXEL_MEAN) / _PIXEL_STD


# --------------------------------------------------------------------------------------------
# checkpoints and inference
# --------------------------------------------------------------------------------------------


def save_hand_regressor(path: str | PathLike[str], model: HandRegressor, meta: dict | None = None) -> Path:
    """Write ``model`` with its config (:func:`reach.perception.checkpoint.save_checkpoint`)."""
    return save_checkpoint(path, MODEL_NAME, model.cfg, model.state_dict(), meta)


def load_hand_regressor(path: str | PathLike[str]) -> tuple[HandRegressor, dict]:
    """``(model in eval mode, meta)`` from a checkpoint written by :func:`save_hand_regressor`
    (``CheckpointError`` naming the file when it is not one)."""
    model, _, meta = build_from_checkpoint(path, MODEL_NAME, HandRegressor, HandRegressorConfig)
    return model, meta


def predict(model, crops: np.ndarray, is_left: np.ndarray, batch_size: int = 256) -> dict[str, np.ndarray]:
    """Hand parameters of crops of either side (deterministic, batched, no grad, float32).

    Args:
        model: a ``hand_regressor`` backend (:class:`reach.perception.backends.HandRegressorBackend`:
            a trained :class:`HandRegressor`, HaMeR, ...; put in eval mode here).
        crops: ``(N, S, S, 3)`` uint8 BGR, ``S = model.cfg.input_size``.
        is_left: ``(N,)`` bool; left crops are mirrored in and their outputs mirrored out.
    Returns:
        numpy float32 arrays in the crop's virtual camera frame (module docstring):
        ``global_orient (N, 3, 3)``, ``hand_pose (N, 45)`` (flat-hand-mean, the hand's own side),
        ``betas (N, B)``, ``cam (N, 3)``, ``features (N, F)``.
    """
    c, left = _check_crops(crops, is_left, model.cfg.input_size)
    if batch_size < 1:
        raise ValueError(f"batch_size: expected >= 1, got {batch_size}")
    x = mirror_crops(c, left)
    model.eval()
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("global_orient", "hand_pose", "betas", "cam", "features")}
    with torch.no_grad():
        for i in range(0, len(x), batch_size):
            out = model(model.preprocess(x[i : i + batch_size]))
            for k in parts:
                parts[k].append(out[k].float().numpy())
    if not parts["features"]:  # no crops: empty outputs of the right shapes
        F, B = model.cfg.feature_dim, model.cfg.num_betas
        return {
            "global_orient": np.zeros((0, 3, 3), np.float32),
            "hand_pose": np.zeros((0, 45), np.float32),
            "betas": np.zeros((0, B), np.float32),
            "cam": np.zeros((0, 3), np.float32),
            "features": np.zeros((0, F), np.float32),
        }
    res = {k: np.concatenate(v) for k, v in parts.items()}
    feats = res.pop("features")
    res = {k: v.astype(np.float32) for k, v in mirror_targets(left, **res).items()}
    res["features"] = feats
    return res


# --------------------------------------------------------------------------------------------
# training
# --------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _deterministic_torch(threads: int):
    """Fixed thread count and deterministic algorithms for the block; restores the previous state."""
    prev_threads, prev_det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        yield
    finally:
        torch.set_num_threads(prev_threads)
        torch.use_deterministic_algorithms(prev_det)


def _colour_jitter(x: torch.Tensor, gen: torch.Generator, strength: float) -> torch.Tensor:
    """Per-sample brightness, contrast and per-channel gain on normalised inputs ``(N, 3, S, S)``."""
    n = x.shape[0]
    gain = 1 + strength * (2 * torch.rand(n, 3, 1, 1, generator=gen) - 1)
    contrast = 1 + strength * (2 * torch.rand(n, 1, 1, 1, generator=gen) - 1)
    shift = strength * (2 * torch.rand(n, 1, 1, 1, generator=gen) - 1) / _PIXEL_STD * 0.5
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    return (x - mean) * contrast * gain + mean + shift


def _right_handed_arrays(samples) -> dict[str, np.ndarray]:
    """The samples as the network sees them: left crops flipped, their targets mirrored."""
    m = mirror_targets(
        samples.is_left,
        global_orient=samples.global_orient,
        hand_pose=samples.hand_pose,
        betas=samples.betas,
        cam=samples.cam,
        keypoints_2d=samples.keypoints_2d,
    )
    m["crops"] = mirror_crops(samples.crops, samples.is_left)
    return m


def train_hand_regressor(
    train_samples,
    val_samples,
    cfg: HandRegressorConfig,
    *,
    steps: int,
    batch: int,
    lr: float,
    seed: int,
    room_fraction: float = 0.25,
    weight_decay: float = 1e-4,
    warmup_steps: int = 20,
    colour_jitter: float = 0.2,
    loss_weights: dict[str, float] | None = None,
    eval_every: int = 50,
    threads: int = 1,
    log: Callable[[int, dict], None] | None = None,
) -> tuple[HandRegressor, list[dict]]:
    """Train a :class:`HandRegressor` on :class:`reach.perception.hand_data.HandSamples`.

    Seeded and deterministic on CPU (``torch.manual_seed``, deterministic algorithms, ``threads``
    torch threads; the previous torch settings are restored). AdamW (``lr``, ``weight_decay``) with
    linear warm-up and cosine decay over ``steps`` steps of ``batch`` samples, ``room_fraction`` of
    each batch room crops and the rest chest crops (:class:`_BatchSampler`). Left samples are
    mirrored to right hands (:func:`mirror_crops`/:func:`mirror_targets`, as :func:`predict`);
    augmentation: per-sample colour jitter of strength ``colour_jitter`` (the box jitter is in the
    samples; a random flip would only turn right hands into left ones, which the network never
    sees). Loss: the weighted sum (:data:`LOSS_WEIGHTS`, overridden by ``loss_weights``) of batch
    means of ``pose`` |θ̂-θ|²/45, ``betas`` |β̂-β|²/10, ``orient`` |Ô-O|²_F/9, ``joints`` |Ĵ-J|²/21
    and ``joints_local`` |Ĵ_O-J|²/21 (in cm²) and ``kp2d`` |k̂-k|²/21 (crop-normalised), where Ĵ, J are
    the root-relative joints of the built-in right hand (:func:`joints_layer`, ``flat_hand_mean=True``)
    posed with the predicted / true (O, θ, β) in the crop frame, Ĵ_O with the predicted (θ, β) under
    the true O (the articulation term that drives PA-MPJPE, free of the orientation error), and k̂ the
    weak-perspective projection (:func:`weak_perspective_project`) of Ĵ against the true 2D joints k.

    ``log(step, metrics)`` (optional) receives ``loss`` (and its terms) at step 1, every 10 steps and the
    validation metrics (:func:`evaluate_hand_regressor`) every ``eval_every`` steps and at the end.
    Returns ``(model in eval mode, history)``; ``history`` is the list of those dicts, each with ``step``.
    """
    if len(train_samples) == 0:
        raise ValueError("train_samples: no training samples")
    if not (steps >= 1 and batch >= 1 and lr > 0 and threads >= 1 and eval_every >= 1):
        raise ValueError(
            f"steps, batch, lr, threads, eval_every: expected positive values, got "
            f"{steps}, {batch}, {lr}, {threads}, {eval_every}"
        )
    if not 0 <= room_fraction <= 1:
        raise ValueError(f"room_fraction: expected a fraction in [0, 1], got {room_fraction}")
    if train_samples.crops.shape[1] != cfg.input_size:
        raise ValueError(
            f"train_samples: crops are {train_samples.crops.shape[1]} px, the model takes {cfg.input_size}"
        )
    weights = dict(LOSS_WEIGHTS) if loss_weights is None else {**LOSS_WEIGHTS, **loss_weights}
    unknown = set(weights) - set(LOSS_WEIGHTS)
    if unknown:
        raise ValueError(f"loss_weights: unknown terms {sorted(unknown)} (expected {', '.join(LOSS_WEIGHTS)})")
    history: list[dict] = []

    def record(step: int, metrics: dict) -> None:
        history.append({"step": step, **metrics})
        if log is not None:
            log(step, metrics)

    with _deterministic_torch(threads):
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        model = HandRegressor(cfg)
        hand = joints_layer("right")
        d = _right_handed_arrays(train_samples)
        t = {k: torch.as_tensor(np.asarray(v, np.float32)) for k, v in d.items() if k != "crops"}
        with torch.no_grad():
            model.mean_rot6d.copy_(matrix_to_6d(chordal_l2_mean(t["global_orient"].double())).float())
            model.mean_pose.copy_(t["hand_pose"].mean(0))
            model.mean_betas.copy_(t["betas"].mean(0))
            model.mean_cam.copy_(t["cam"].mean(0))
            t["joints_model"] = _model_joints(hand, t["global_orient"], t["hand_pose"], t["betas"])
        x_all = crops_to_input(d["crops"])
        opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt,
            lambda s: min(1.0, (s + 1) / max(warmup_steps, 1)) * 0.5 * (1 + math.cos(math.pi * min(s, steps) / steps)),
        )
        draw = _BatchSampler(train_samples.source, batch, room_fraction, gen)
        t0 = time.perf_counter()
        for step in tqdm(range(1, steps + 1), desc="hand regressor", unit="step", leave=False):
            model.train()
            idx = draw()
            x = _colour_jitter(x_all[idx], gen, colour_jitter) if colour_jitter > 0 else x_all[idx]
            out = model(x)
            terms = _loss_terms(out, {k: v[idx] for k, v in t.items()}, hand, weights)
            loss = sum(terms.values())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            if step == 1 or step % 10 == 0 or step == steps:
                record(
                    step,
                    {
                        "loss": float(loss.detach()),
                        **{f"loss_{k}": float(v.detach()) for k, v in terms.items()},
                        "lr": sched.get_last_lr()[0],
                        "seconds": time.perf_counter() - t0,
                    },
                )
            if val_samples is not None and len(val_samples) and (step % eval_every == 0 or step == steps):
                record(step, {f"val_{k}": v for k, v in evaluate_hand_regressor(model, val_samples).items()})
    model.eval()
    return model, history


def joints_layer(
    side: str, hand_length_m: float = 0.18, hand_width_m: float = 0.085, dtype: torch.dtype = torch.float32
) -> HandLayer:
    """The built-in hand's :class:`HandLayer` (``flat_hand_mean=True``) reduced to the vertices its
    joints need (the five fingertips): the same 21 joints as the full model, without skinning the
    mesh."""
    data = build_reach_hand(side, hand_length_m, hand_width_m)
    tips = data.tip_vertex_ids
    data = dataclasses.replace(
        data,
        v_template=data.v_template[tips],
        faces=np.zeros((0, 3), np.int64),
        weights=data.weights[tips],
        shapedirs=data.shapedirs[tips],
        tip_vertex_ids=np.arange(len(tips)),
    )
    return HandLayer(data, flat_hand_mean=True, dtype=dtype)


class _BatchSampler:
    """Batches of ``batch`` indices: ``round(room_fraction · batch)`` room samples (all of them if
    there are only room samples), the rest chest samples, each pool walked in seeded random
    permutations (epochs)."""

    def __init__(self, source: np.ndarray, batch: int, room_fraction: float, gen: torch.Generator):
        pools = [torch.as_tensor(np.flatnonzero(source == code)) for code in range(2)]
        n_room = 0 if len(pools[1]) == 0 else batch if len(pools[0]) == 0 else int(round(room_fraction * batch))
        self.parts = [(pool, k) for pool, k in zip(pools, (batch - n_room, n_room)) if k > 0]
        self.gen = gen
        self.state = [(pool[torch.randperm(len(pool), generator=gen)], 0) for pool, _ in self.parts]

    def __call__(self) -> torch.Tensor:
        out = []
        for j, (pool, k) in enumerate(self.parts):
            order, pos = self.state[j]
            take = []
            while k > 0:
                if pos == len(order):
                    order, pos = pool[torch.randperm(len(pool), generator=self.gen)], 0
                m = min(k, len(order) - pos)
                take.append(order[pos : pos + m])
                pos, k = pos + m, k - m
            self.state[j] = (order, pos)
            out += take
        return torch.cat(out)


def _model_joints(hand: HandLayer, O: torch.Tensor, pose: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    """Root-relative joints ``(N, 21, 3)`` [m] of ``hand`` posed with orientation ``O (N, 3, 3)``."""
    return hand(matrix_to_axis_angle(O), pose, betas).joints


LOSS_WEIGHTS = {"pose": 1.0, "betas": 0.1, "orient": 10.0, "joints": 0.1, "joints_local": 1.0, "kp2d": 1.0}
"""Default weights of :func:`train_hand_regressor`'s loss terms."""


def _loss_terms(out: dict, tgt: dict, hand: HandLayer, weights: dict) -> dict[str, torch.Tensor]:
    """Weighted loss terms (means over the batch); joints in units of 1 cm."""
    cm = 0.01
    joints = _model_joints(hand, out["global_orient"], out["hand_pose"], out["betas"])
    local = _model_joints(hand, tgt["global_orient"], out["hand_pose"], out["betas"])
    terms = {
        "pose": ((out["hand_pose"] - tgt["hand_pose"]) ** 2).mean(),
        "betas": ((out["betas"] - tgt["betas"]) ** 2).mean(),
        "orient": ((out["global_orient"] - tgt["global_orient"]) ** 2).mean(),
        "joints": (((joints - tgt["joints_model"]) / cm) ** 2).sum(-1).mean(),
        "joints_local": (((local - tgt["joints_model"]) / cm) ** 2).sum(-1).mean(),
        "kp2d": ((weak_perspective_project(joints, out["cam"]) - tgt["keypoints_2d"]) ** 2).sum(-1).mean(),
    }
    return {k: weights[k] * v for k, v in terms.items() if weights.get(k, 0) > 0}


# --------------------------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------------------------


def _posed_joints(
    O: np.ndarray,
    pose: np.ndarray,
    betas: np.ndarray,
    is_left: np.ndarray,
    hand_length: np.ndarray,
    hand_width: np.ndarray,
) -> np.ndarray:
    """Root-relative joints ``(N, 21, 3)`` [m] of each sample's own side and measured hand size."""
    out = np.zeros((len(O), 21, 3))
    keys = np.stack([is_left.astype(float), hand_length, hand_width], axis=1)
    for key in np.unique(keys, axis=0):
        m = np.all(keys == key, axis=1)
        layer = joints_layer("left" if key[0] else "right", float(key[1]), float(key[2]), torch.float64)
        with torch.no_grad():
            out[m] = _model_joints(
                layer,
                torch.as_tensor(O[m], dtype=torch.float64),
                torch.as_tensor(pose[m], dtype=torch.float64),
                torch.as_tensor(betas[m], dtype=torch.float64),
            ).numpy()
    return out


def evaluate_hand_regressor(
    model: HandRegressor, samples, batch_size: int = 256, references: dict[str, np.ndarray] | None = None
) -> dict[str, float]:
    """Accuracy of :func:`predict` on :class:`reach.perception.hand_data.HandSamples`.

    The predicted (O, θ, β) pose the built-in hand of the sample's side scaled to its subject's
    measured hand (``hand_length_m``/``hand_width_m`` of subject.json, as the annotation scales its
    hands); the result is compared with the true root-relative joints in the crop frame. Flat keys,
    per source (``chest``, ``room``): ``pa_mpjpe_{src}_mm`` (Procrustes with scale), ``mpjpe_rr_{src}_mm``
    (wrist-aligned, so orientation errors count), ``orient_err_{src}_deg`` and
    ``orient_err_{src}_median_deg`` (geodesic error of the global orientation in the crop frame,
    mean and median), ``pa_mpjpe_prior_{src}_mm`` (the model's mean pose for every
    sample: the skill reference), ``n_{src}``. Sources without samples are left out.
    ``references``: more constant predictors, name -> right-hand MANO articulation ``(45,)``
    (flat-hand mean; mirrored for left samples), scored as ``pa_mpjpe_{name}_{src}_mm``.
    """
    pred = predict(model, samples.crops, samples.is_left, batch_size)
    O = pred["global_orient"].astype(np.float64)
    O = sixd_to_matrix(matrix_to_6d(O))  # re-orthonormalise the float32 output
    args = (samples.is_left, samples.hand_length_m, samples.hand_width_m)
    joints = _posed_joints(O, pred["hand_pose"].astype(np.float64), pred["betas"].astype(np.float64), *args)
    n = len(samples)
    prior = mirror_targets(
        samples.is_left,
        hand_pose=np.broadcast_to(model.mean_pose.numpy(), (n, _NUM_POSE)),
        betas=np.broadcast_to(model.mean_betas.numpy(), (n, model.cfg.num_betas)),
    )
    joints_prior = _posed_joints(O, prior["hand_pose"], prior["betas"], *args)
    joints_ref = {}
    for name, pose in (references or {}).items():
        pose = np.asarray(pose, np.float64)
        if pose.shape != (_NUM_POSE,) or not np.isfinite(pose).all():
            raise ValueError(f"references[{name!r}]: expected a finite ({_NUM_POSE},) articulation, got {pose.shape}")
        ref = mirror_targets(samples.is_left, hand_pose=np.broadcast_to(pose, (n, _NUM_POSE)).copy())
        joints_ref[name] = _posed_joints(O, ref["hand_pose"], prior["betas"], *args)
    out: dict[str, float] = {}
    for code, src in enumerate(SOURCES):
        m = samples.source == code
        if not m.any():
            continue
        gt = samples.joints[m].astype(np.float64)
        out[f"pa_mpjpe_{src}_mm"] = float(np.nanmean(to_mm(pa_mpjpe(joints[m], gt))))
        out[f"mpjpe_rr_{src}_mm"] = float(np.nanmean(to_mm(mpjpe_root_relative(joints[m], gt))))
        err = global_orientation_error(O[m], samples.global_orient[m].astype(np.float64))
        out[f"orient_err_{src}_deg"] = float(np.nanmean(err))
        out[f"orient_err_{src}_median_deg"] = float(np.nanmedian(err))
        out[f"pa_mpjpe_prior_{src}_mm"] = float(np.nanmean(to_mm(pa_mpjpe(joints_prior[m], gt))))
        for name, ref in joints_ref.items():
            out[f"pa_mpjpe_{name}_{src}_mm"] = float(np.nanmean(to_mm(pa_mpjpe(ref[m], gt))))
        out[f"n_{src}"] = int(m.sum())
    return out
