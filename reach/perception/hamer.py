"""HaMeR (Pavlakos et al., CVPR 2024) as the ``hand_regressor`` backend ``hamer``: our own
implementation of its architecture that loads the official checkpoint, offline.

Architecture (from the official code, ``hamer/models``; MIT licence; facts only, no code taken):

* **Backbone** ``backbone``: ViTPose's ViT-H/16 (``backbones/vit.py: vit()``) on a 256×192 (h×w)
  input — the centre 192 columns of the 256² crop. Patch embedding ``Conv2d(3, D, 16, stride 16,
  padding 2)`` → a 16×12 token grid; absolute position embedding ``(1, 1 + 16·12, D)`` whose
  first row (a class-token slot without a class token) is added to every token; 32 pre-norm
  blocks (LayerNorm ε 1e-6, 16 heads, fused ``qkv`` with bias, MLP ×4 with exact GELU);
  ``last_norm``. Output: the token map ``(N, D, 16, 12)``, D = 1280.
* **Head** ``mano_head`` (``heads/mano_head.py: MANOTransformerDecoderHead``): one zero input
  token ``(N, 1, 1)`` → ``Linear(1, dim)`` + a learnt position embedding → ``depth`` cross-
  attention decoder layers (``components/pose_transformer.py: TransformerCrossAttn``: pre-norm
  self-attention, cross-attention to the token map, MLP; LayerNorm ε 1e-5, bias-free q/k/v, GELU)
  → ``decpose`` (16 joints × 6D), ``decshape`` (10), ``deccam`` (3), each added to the mean
  parameters of ``mano_mean_params.npz`` (buffers ``init_hand_pose``, ``init_betas``,
  ``init_cam``). The 6D → rotation is Zhou et al.'s, first two columns (:func:`reach.geometry.rotations.sixd_to_matrix`).
  HaMeR's ``model_config.yaml``: ``dim`` 1024, ``depth`` 6, ``heads`` 8, ``dim_head`` 64,
  ``mlp_dim`` 1024, ``context_dim`` 1280.
* **Checkpoint** ``hamer.ckpt``: a PyTorch Lightning checkpoint whose ``state_dict`` holds
  ``backbone.*`` and ``mano_head.*`` (what :class:`HaMeR` is, key for key: ``tests/perception/test_hamer.py`` lists them from the official code),
  plus ``discriminator.*`` (the adversarial prior, training only), ``mano.*`` (the smplx MANO
  layer's buffers; we read MANO from the pkl) and ``initialized``, which are not loaded
  (:data:`IGNORED_PREFIXES`). It is read with a restricted unpickler (:func:`read_checkpoint`):
  tensors and plain containers only; its hyper-parameters (a yacs ``CfgNode``) become inert.

Conventions (HaMeR's demo, ``demo.py`` + ``datasets/vitdet_dataset.py``):

* Input crops: 256² **BGR** uint8 (as OpenCV decodes) of a square of side ``2·max(4/3·w, h)``
  around the hand box ``w × h`` (the demo's ``rescale_factor`` 2.0, widened to the 192:256
  aspect; the dataset class's default is 2.5): for a square box, :data:`BOX_SCALE` = 8/3 × its
  side. :meth:`HaMeR.preprocess` turns them to RGB, ImageNet-normalised ``(N, 3, 256, 256)``.
* Left hands are flipped horizontally on the way in and their outputs mirrored back; the
  backend sees right hands only (:func:`reach.perception.hand_regressor.predict` does both).
* Outputs in the crop camera frame (OpenCV axes), as the ``hand_regressor`` role defines them
  (:class:`reach.perception.backends.HandRegressorBackend`): ``global_orient (N, 3, 3)``;
  ``hand_pose (N, 45)`` axis-angle of joints 1..15 relative to the **flat** hand (HaMeR poses
  smplx's ``MANOLayer`` with rotation matrices, which adds no mean pose); ``betas (N, 10)``
  MANO's; ``cam (N, 3)`` weak perspective ``(s, tx, ty)`` with the wrist as origin (HaMeR's
  ``tx, ty`` translate MANO's model origin; the wrist sits ``J₀(β)`` from it, taken from
  MANO_RIGHT.pkl); ``features (N, D)`` the token map averaged over its 16×12 cells, and
  ``feature_map (N, D, 16, 12)`` the map itself. HaMeR's camera focal is
  ``EXTRA.FOCAL_LENGTH`` (5000) px at 256 px.
"""

from __future__ import annotations

import builtins
import pickle
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from torch import nn
from torch.nn import functional as F

from reach.body.mano import UnsafePickleError, load_mano
from reach.geometry.rotations import matrix_to_axis_angle, sixd_to_matrix
from reach.io.errors import FileFieldError
from reach.perception.nets import IMAGENET_MEAN, IMAGENET_STD, normalised

#: the files of HaMeR's release the backend reads from its directory, as the official demo data
#: names them (``_DATA/hamer_ckpts/checkpoints/hamer.ckpt``, ``_DATA/hamer_ckpts/model_config.yaml``,
#: ``_DATA/data/mano_mean_params.npz``, ``_DATA/data/mano/MANO_RIGHT.pkl``)
HAMER_FILES = ("hamer.ckpt", "model_config.yaml", "mano_mean_params.npz", "MANO_RIGHT.pkl")
#: checkpoint entries that are not part of the inference model
IGNORED_PREFIXES = ("discriminator.", "mano.", "initialized")
#: the crop's side over a square hand box's side (the demo's 2.0 widened by 256/192)
BOX_SCALE = 8.0 / 3.0
#: ImageNet RGB mean and std (``MODEL.IMAGE_MEAN`` / ``IMAGE_STD``)
_PATCH_PADDING = 2  # ViTPose's patch embedding pads 2 px on each side


@dataclass(frozen=True)
class HaMeRConfig:
    """Sizes of :class:`HaMeR`. Defaults: the released model (ViT-H backbone, HaMeR's head).

    ``image_size`` S: crop side px; ``crop_width``: the centre columns the backbone sees;
    backbone ``patch_size``, ``embed_dim`` D, ``depth``, ``num_heads``, ``mlp_dim``; head
    ``dim``, ``head_depth``, ``head_heads``, ``dim_head``, ``head_mlp_dim``, ``ief_iters``;
    ``num_hand_joints`` (15); ``focal_length`` px at S; ``image_mean`` / ``image_std`` (RGB, 0..1).
    """

    image_size: int = 256
    crop_width: int = 192
    patch_size: int = 16
    embed_dim: int = 1280
    depth: int = 32
    num_heads: int = 16
    mlp_dim: int = 5120
    dim: int = 1024
    head_depth: int = 6
    head_heads: int = 8
    dim_head: int = 64
    head_mlp_dim: int = 1024
    ief_iters: int = 1
    num_hand_joints: int = 15
    focal_length: float = 5000.0
    image_mean: tuple[float, float, float] = IMAGENET_MEAN
    image_std: tuple[float, float, float] = IMAGENET_STD
    num_betas: int = field(default=10, init=False)

    @property
    def input_size(self) -> int:
        """Square crop side (the ``hand_regressor`` role's ``cfg.input_size``)."""
        return self.image_size

    @property
    def feature_dim(self) -> int:
        """Width of the hand feature, D."""
        return self.embed_dim

    @property
    def grid(self) -> tuple[int, int]:
        """The backbone's token grid ``(rows, cols)`` (16×12 for 256×192)."""
        p = self.patch_size
        return (
            (self.image_size + 2 * _PATCH_PADDING - p) // p + 1,
            (self.crop_width + 2 * _PATCH_PADDING - p) // p + 1,
        )


# --------------------------------------------------------------------------------------------
# the backbone: ViTPose's ViT (module names as the official code's)
# --------------------------------------------------------------------------------------------


class _PatchEmbed(nn.Module):
    def __init__(self, dim: int, patch: int):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch, stride=patch, padding=_PATCH_PADDING)


class _SelfAttention(nn.Module):
    """Multi-head self-attention with a fused ``qkv`` projection (scale ``head_dim**-0.5``)."""

    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, N, C = x.shape
        q, k, v = self.qkv(x).reshape(B, N, 3, self.heads, C // self.heads).permute(2, 0, 3, 1, 4)
        return self.proj(F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, N, C))


class _Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(dim, hidden), nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.gelu(self.fc1(x)))


class _Block(nn.Module):
    def __init__(self, dim: int, heads: int, hidden: int):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = _SelfAttention(dim, heads)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = _Mlp(dim, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class ViT(nn.Module):
    """ViTPose's ViT backbone: ``(N, 3, S, crop_width)`` → token map ``(N, D, rows, cols)``."""

    def __init__(self, cfg: HaMeRConfig):
        super().__init__()
        rows, cols = cfg.grid
        self.patch_embed = _PatchEmbed(cfg.embed_dim, cfg.patch_size)
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + rows * cols, cfg.embed_dim))
        self.blocks = nn.ModuleList(_Block(cfg.embed_dim, cfg.num_heads, cfg.mlp_dim) for _ in range(cfg.depth))
        self.last_norm = nn.LayerNorm(cfg.embed_dim, eps=1e-6)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.patch_embed.proj(x)
        B, D, rows, cols = x.shape
        x = x.flatten(2).transpose(1, 2) + self.pos_embed[:, 1:] + self.pos_embed[:, :1]
        for block in self.blocks:
            x = block(x)
        return self.last_norm(x).transpose(1, 2).reshape(B, D, rows, cols)


# --------------------------------------------------------------------------------------------
# the head: HaMeR's MANO transformer decoder (module names as the official code's)
# --------------------------------------------------------------------------------------------


class _PreNorm(nn.Module):
    def __init__(self, dim: int, fn: nn.Module):
        super().__init__()
        self.norm, self.fn = nn.LayerNorm(dim), fn


class _HeadSelfAttention(nn.Module):
    def __init__(self, dim: int, heads: int, dim_head: int):
        super().__init__()
        self.heads = heads
        self.to_qkv = nn.Linear(dim, 3 * heads * dim_head, bias=False)
        self.to_out = nn.Sequential(nn.Linear(heads * dim_head, dim), nn.Dropout(0.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        q, k, v = (_split_heads(t, self.heads) for t in self.to_qkv(x).chunk(3, dim=-1))
        return self.to_out(_merge_heads(F.scaled_dot_product_attention(q, k, v)))


class _HeadCrossAttention(nn.Module):
    def __init__(self, dim: int, context_dim: int, heads: int, dim_head: int):
        super().__init__()
        self.heads = heads
        self.to_kv = nn.Linear(context_dim, 2 * heads * dim_head, bias=False)
        self.to_q = nn.Linear(dim, heads * dim_head, bias=False)
        self.to_out = nn.Sequential(nn.Linear(heads * dim_head, dim), nn.Dropout(0.0))

    def forward(self, x: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        k, v = (_split_heads(t, self.heads) for t in self.to_kv(context).chunk(2, dim=-1))
        q = _split_heads(self.to_q(x), self.heads)
        return self.to_out(_merge_heads(F.scaled_dot_product_attention(q, k, v)))


class _FeedForward(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(0.0), nn.Linear(hidden, dim), nn.Dropout(0.0)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def _split_heads(t: torch.Tensor, heads: int) -> torch.Tensor:
    B, N, C = t.shape
    return t.reshape(B, N, heads, C // heads).transpose(1, 2)


def _merge_heads(t: torch.Tensor) -> torch.Tensor:
    B, H, N, d = t.shape
    return t.transpose(1, 2).reshape(B, N, H * d)


class _CrossAttnLayers(nn.Module):
    def __init__(self, cfg: HaMeRConfig):
        super().__init__()
        d = cfg.dim
        self.layers = nn.ModuleList(
            nn.ModuleList(
                [
                    _PreNorm(d, _HeadSelfAttention(d, cfg.head_heads, cfg.dim_head)),
                    _PreNorm(d, _HeadCrossAttention(d, cfg.embed_dim, cfg.head_heads, cfg.dim_head)),
                    _PreNorm(d, _FeedForward(d, cfg.head_mlp_dim)),
                ]
            )
            for _ in range(cfg.head_depth)
        )

    def forward(self, x: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        for sa, ca, ff in self.layers:
            x = sa.fn(sa.norm(x)) + x
            x = ca.fn(ca.norm(x), context) + x
            x = ff.fn(ff.norm(x)) + x
        return x


class _TransformerDecoder(nn.Module):
    def __init__(self, cfg: HaMeRConfig):
        super().__init__()
        self.to_token_embedding = nn.Linear(1, cfg.dim)
        self.pos_embedding = nn.Parameter(torch.randn(1, 1, cfg.dim))
        self.transformer = _CrossAttnLayers(cfg)


class MANOHead(nn.Module):
    """HaMeR's ``MANOTransformerDecoderHead``: token map ``(N, D, rows, cols)`` → 6D rotations
    ``(N, 6·16)`` (global orientation first), MANO β ``(N, 10)``, camera ``(N, 3)``, each as
    the mean parameters plus the decoded update (``ief_iters`` times)."""

    def __init__(self, cfg: HaMeRConfig, mean_params: dict[str, np.ndarray] | None = None):
        super().__init__()
        npose = 6 * (cfg.num_hand_joints + 1)
        self.ief_iters = cfg.ief_iters
        self.transformer = _TransformerDecoder(cfg)
        self.decpose, self.decshape, self.deccam = (
            nn.Linear(cfg.dim, npose),
            nn.Linear(cfg.dim, 10),
            nn.Linear(cfg.dim, 3),
        )
        mp = mean_params or {"pose": np.zeros(npose), "shape": np.zeros(10), "cam": np.zeros(3)}
        for name, key in (("init_hand_pose", "pose"), ("init_betas", "shape"), ("init_cam", "cam")):
            self.register_buffer(name, torch.as_tensor(np.asarray(mp[key], np.float32)).reshape(1, -1))

    def forward(self, feature_map: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        context = feature_map.flatten(2).transpose(1, 2)  # (N, rows·cols, D)
        N = len(context)
        pose, betas, cam = (b.expand(N, -1) for b in (self.init_hand_pose, self.init_betas, self.init_cam))
        dec = self.transformer
        for _ in range(self.ief_iters):
            token = dec.to_token_embedding(context.new_zeros(N, 1, 1)) + dec.pos_embedding
            out = dec.transformer(token, context)[:, 0]
            pose, betas, cam = pose + self.decpose(out), betas + self.decshape(out), cam + self.deccam(out)
        return pose, betas, cam


class HaMeR(nn.Module):
    """The HaMeR network as the ``hand_regressor`` backend (module docstring).

    ``root_offset``: MANO's rest wrist joint as ``(3,)`` template position plus ``(3, 10)``
    shape directions, m (:func:`mano_root_offset`; not in the checkpoint), so that the camera is
    returned wrist-relative. Zero (the default) keeps HaMeR's model-origin camera."""

    box_scale = BOX_SCALE

    def __init__(
        self,
        cfg: HaMeRConfig,
        mean_params: dict[str, np.ndarray] | None = None,
        root_offset: tuple[np.ndarray, np.ndarray] | None = None,
    ):
        super().__init__()
        self.cfg = cfg
        self.backbone = ViT(cfg)
        self.mano_head = MANOHead(cfg, mean_params)
        j0, j0_dirs = root_offset or (np.zeros(3), np.zeros((3, 10)))
        self.register_buffer("j0", torch.as_tensor(np.asarray(j0, np.float32)), persistent=False)
        self.register_buffer("j0_dirs", torch.as_tensor(np.asarray(j0_dirs, np.float32)), persistent=False)

    def preprocess(self, crops: np.ndarray) -> torch.Tensor:
        """``(N, S, S, 3)`` uint8 BGR crops → ``(N, 3, S, S)`` float32 RGB, ImageNet-normalised."""
        c = np.asarray(crops)
        S = self.cfg.image_size
        if c.ndim != 4 or c.shape[1:] != (S, S, 3) or c.dtype != np.uint8:
            raise ValueError(f"crops: HaMeR takes (N, {S}, {S}, 3) uint8 BGR, got shape {c.shape} dtype {c.dtype}")
        return normalised(c, self.cfg.image_mean, self.cfg.image_std)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """``x (N, 3, S, S)`` (:meth:`preprocess`) → the role's outputs (module docstring)."""
        margin = (self.cfg.image_size - self.cfg.crop_width) // 2
        fmap = self.backbone(x[..., margin : margin + self.cfg.crop_width])
        pose6, betas, cam = self.mano_head(fmap)
        R = sixd_to_matrix(pose6.reshape(len(x), -1, 6))
        root = self.j0 + betas @ self.j0_dirs.T  # (N, 3): the wrist in MANO's model frame
        return {
            "global_orient": R[:, 0],
            "hand_pose": matrix_to_axis_angle(R[:, 1:]).reshape(len(x), -1),
            "betas": betas,
            "cam": cam + torch.cat([torch.zeros_like(cam[:, :1]), root[:, :2]], dim=1),
            "features": fmap.mean((2, 3)),
            "feature_map": fmap,
        }


# --------------------------------------------------------------------------------------------
# the release files
# --------------------------------------------------------------------------------------------


class _Inert(dict):
    """What any non-tensor global of a checkpoint becomes: accepts any arguments and state."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__()

    def __setstate__(self, state: Any) -> None:
        self["__state__"] = state


_TORCH_REBUILDS = {"_rebuild_tensor_v2", "_rebuild_parameter", "_rebuild_tensor", "_rebuild_from_type_v2"}
_SAFE_BUILTINS = {"set", "frozenset", "complex", "slice", "range", "bytes", "bytearray", "dict", "list", "tuple"}
_REFUSED = {"builtins", "__builtin__", "os", "posix", "nt", "subprocess", "sys", "importlib", "runpy", "pickle"}
_REFUSED |= {"shutil", "socket", "ctypes", "code", "pty", "multiprocessing", "webbrowser", "operator", "functools"}


class _CheckpointUnpickler(pickle.Unpickler):
    """Resolves tensors, dtypes, ``OrderedDict`` and inert builtins (``set``, ``tuple``, ...);
    callables of modules that could run code (``os``, ``subprocess``, ``builtins.eval``, ...)
    raise :class:`UnsafePickleError`; every other class (yacs' ``CfgNode``, Lightning's
    callbacks, numpy scalars) becomes :class:`_Inert`, so nothing a checkpoint names is run."""

    def find_class(self, module: str, name: str) -> Any:
        if module in ("builtins", "__builtin__") and name in _SAFE_BUILTINS:
            return getattr(builtins, name)
        if module == "torch._utils" and name in _TORCH_REBUILDS:
            return getattr(torch._utils, name)
        if module == "torch" and isinstance(getattr(torch, name, None), torch.dtype):
            return getattr(torch, name)
        if module == "collections" and name == "OrderedDict":
            return OrderedDict
        if module.split(".")[0] in _REFUSED:
            raise UnsafePickleError(f"refusing to unpickle global '{module}.{name}' (not on the allow-list)")
        return _Inert


class _CheckpointPickle:
    """A ``pickle_module`` for :func:`torch.load` with the restricted unpickler."""

    Unpickler = _CheckpointUnpickler
    load = staticmethod(pickle.load)


def read_checkpoint(path: str | Path) -> dict[str, torch.Tensor]:
    """The ``state_dict`` of a Lightning checkpoint (or a bare state dict) at ``path``, read
    without running any code it holds (:class:`_CheckpointUnpickler`). ``FileFieldError`` naming
    the file when it is not one, ``UnsafePickleError`` naming a refused global."""
    path = Path(path)
    try:
        obj = torch.load(path, map_location="cpu", pickle_module=_CheckpointPickle, weights_only=False)
    except UnsafePickleError as e:
        raise UnsafePickleError(f"{path}: {e}") from None
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError) as e:
        raise FileFieldError(path, f"not a PyTorch checkpoint ({e})") from None
    sd = obj.get("state_dict", obj) if isinstance(obj, dict) else None
    if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise FileFieldError(path, "no state_dict of tensors", "state_dict")
    return dict(sd)


def config_from_files(model_config: str | Path, state: dict[str, torch.Tensor]) -> HaMeRConfig:
    """:class:`HaMeRConfig` from HaMeR's ``model_config.yaml`` (the head, image size and
    normalisation, focal) and the checkpoint's shapes (the backbone's width, depth, MLP and
    patch, which the official code fixes in ``vit()``; its 16 heads are kept)."""
    path = Path(model_config)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise FileFieldError(path, f"unreadable YAML ({e})") from None
    model = (doc or {}).get("MODEL") if isinstance(doc, dict) else None
    if not isinstance(model, dict):
        raise FileFieldError(path, "no MODEL section", "MODEL")
    head = model.get("MANO_HEAD", {}) or {}
    dec = head.get("TRANSFORMER_DECODER", {}) or {}
    if head.get("TYPE", "transformer_decoder") != "transformer_decoder" or head.get("JOINT_REP", "6d") != "6d":
        raise FileFieldError(
            path, "only HaMeR's transformer_decoder head with 6d joints is supported", "MODEL.MANO_HEAD"
        )
    if head.get("TRANSFORMER_INPUT", "zero") != "zero":
        raise FileFieldError(path, "only the zero input token is supported", "MODEL.MANO_HEAD.TRANSFORMER_INPUT")
    try:
        proj = state["backbone.patch_embed.proj.weight"]
        fc1 = state["backbone.blocks.0.mlp.fc1.weight"]
    except KeyError as e:
        raise FileFieldError(path, f"the checkpoint has no {e.args[0]} to size the backbone") from None
    depth = 1 + max(int(k.split(".")[2]) for k in state if k.startswith("backbone.blocks."))
    size = int(model.get("IMAGE_SIZE", 256))
    bbox = model.get("BBOX_SHAPE", [192, 256])
    try:
        cfg = HaMeRConfig(
            image_size=size,
            crop_width=int(bbox[0]) * size // int(bbox[1]),
            patch_size=int(proj.shape[-1]),
            embed_dim=int(proj.shape[0]),
            depth=depth,
            mlp_dim=int(fc1.shape[0]),
            dim=int(dec.get("dim", 1024)),
            head_depth=int(dec["depth"]),
            head_heads=int(dec["heads"]),
            dim_head=int(dec.get("dim_head", 64)),
            head_mlp_dim=int(dec["mlp_dim"]),
            ief_iters=int(head.get("IEF_ITERS", 1)),
            num_hand_joints=int((doc.get("MANO") or {}).get("NUM_HAND_JOINTS", 15)),
            focal_length=float((doc.get("EXTRA") or {}).get("FOCAL_LENGTH", 5000.0)),
            image_mean=_rgb(model.get("IMAGE_MEAN", IMAGENET_MEAN)),
            image_std=_rgb(model.get("IMAGE_STD", IMAGENET_STD)),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise FileFieldError(path, f"MODEL.MANO_HEAD.TRANSFORMER_DECODER incomplete ({e})") from None
    context = dec.get("context_dim", cfg.embed_dim)
    if int(context) != cfg.embed_dim:
        raise FileFieldError(path, f"context_dim {context} != the backbone's width {cfg.embed_dim}", "context_dim")
    return cfg


def _rgb(values: Any) -> tuple[float, float, float]:
    r, g, b = (float(v) for v in values)
    return r, g, b


def mano_root_offset(mano_pkl: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """MANO's rest wrist joint ``J₀(β) = j0 + j0_dirs @ β`` from MANO_RIGHT.pkl: ``j0 (3,)`` and
    ``j0_dirs (3, 10)``, m (the safe loader :func:`reach.body.mano.load_mano`)."""
    m = load_mano(mano_pkl, side="right")
    r = m.joint_regressor[0]
    return r @ m.v_template, np.einsum("v,vcb->cb", r, m.shapedirs[..., :10])


def load_mean_params(path: str | Path) -> dict[str, np.ndarray]:
    """``mano_mean_params.npz``: ``pose (96,)`` (16 × 6D), ``shape (10,)``, ``cam (3,)``."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: np.asarray(z[k], np.float32).reshape(-1) for k in ("pose", "shape", "cam")}
    except KeyError as e:
        raise FileFieldError(path, "missing array", e.args[0]) from None
    except (OSError, ValueError) as e:
        raise FileFieldError(path, f"not an npz archive ({e})") from None
    for k, n in (("pose", 96), ("shape", 10), ("cam", 3)):
        if len(out[k]) != n or not np.isfinite(out[k]).all():
            raise FileFieldError(path, f"expected {n} finite values, got {len(out[k])}", k)
    return out


def load_state(model: HaMeR, state: dict[str, torch.Tensor], path: str | Path) -> None:
    """Load an official ``state_dict`` into ``model``: every ``backbone.*`` / ``mano_head.*``
    entry must be there with its shape and nothing else may be, but for :data:`IGNORED_PREFIXES`;
    otherwise ``FileFieldError`` naming the file and the keys."""
    keep = {k: v for k, v in state.items() if not k.startswith(IGNORED_PREFIXES)}
    own = model.state_dict()
    missing, unexpected = sorted(own.keys() - keep.keys()), sorted(keep.keys() - own.keys())
    wrong = [
        f"{k} {tuple(keep[k].shape)} (expected {tuple(own[k].shape)})"
        for k in own.keys() & keep.keys()
        if keep[k].shape != own[k].shape
    ]
    for what, names in (("missing", missing), ("unexpected", unexpected), ("wrong-shaped", wrong)):
        if names:
            more = f" and {len(names) - 5} more" if len(names) > 5 else ""
            raise FileFieldError(Path(path), f"{what} HaMeR keys: {', '.join(names[:5])}{more}")
    model.load_state_dict(keep, strict=True)


def load_hamer(directory: str | Path) -> HaMeR:
    """The released HaMeR from the files :data:`HAMER_FILES` in ``directory``, in eval mode."""
    d = Path(directory)
    state = read_checkpoint(d / HAMER_FILES[0])
    cfg = config_from_files(d / HAMER_FILES[1], state)
    model = HaMeR(cfg, load_mean_params(d / HAMER_FILES[2]), mano_root_offset(d / HAMER_FILES[3]))
    load_state(model, state, d / HAMER_FILES[0])
    return model.eval()
