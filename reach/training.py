"""REACH-Net training (paper, Sec. "Training" and appendix D), and
the same loop for its ablations and the baselines (``reach baseline``): every model of
:mod:`reach.models.registry` speaks REACH-Net's output contract and trains on the same losses.

Each step draws ``sequences`` temporal batches of ``frames`` consecutive reference frames seen by
``cameras`` cameras drawn at random from the take's (paper: 8 × 4 frames; N = 4 in stage 1, 2 in
stage 2 which starts from stage 1's weights), runs the model autoregressively through each
window and minimises the six losses (:mod:`reach.models.losses`) with AdamW (paper: lr 2e-5,
wd 1e-4; gradients clipped at ``grad_clip``). Training reads the ``train`` split only; the
``val`` split is scored every ``val_every`` steps (loss on fixed windows, PA-MPJPE and joint
angles on whole takes against the tokens' labels).

Outputs (``out``): ``model.pt`` (final weights + config, :mod:`reach.perception.checkpoint`),
``state.pt`` (weights, optimiser, step and sampler state, written every ``ckpt_every`` steps:
``--resume`` continues from it bit-for-bit), ``summary.json``. Curves go to ``curves`` in
dvclive's layout (:class:`reach.curves.Curves`).

Distributed: under ``torchrun`` (``WORLD_SIZE`` > 1) every rank draws the same global batch from
the same seeded sampler and takes its share of the sequences (``rank::world``); DDP averages the
gradients, so the run follows the single-process one on the same global batch. Only rank 0
writes. The backend is NCCL on GPUs and gloo on CPUs.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist

from reach.body.hand_model import HandModel, labels_hand_model
from reach.curves import Curves
from reach.io.atomic import atomic_path, to_jsonable, write_json_atomic
from reach.io.errors import CaptureError, CheckpointError
from reach.models.losses import reach_losses
from reach.models.reach_net import MODEL_NAME, ReachNet, ReachNetConfig
from reach.models.registry import build_model, check_input_dims, config_for, load_model, token_dims, with_input_dims
from reach.params import LossParams
from reach.perception.checkpoint import save_checkpoint
from reach.tokens.dataset import TakeTokens, WindowSampler, label_means, load_tokens

MODEL_FILE, STATE_FILE = "model.pt", "state.pt"


@dataclass(frozen=True)
class TrainSettings:
    """One training stage (see the module docstring), made from the params by
    :func:`stage_settings` (their defaults are the params'); ``rooms``: train on these rooms only
    (None: all; the cross-room experiment); ``log_every``: steps between log lines."""

    stage: int
    steps: int
    sequences: int
    frames: int
    cameras: int
    lr: float
    weight_decay: float
    grad_clip: float
    seed: int
    threads: int
    val_every: int
    ckpt_every: int
    weights: LossParams
    rooms: tuple[str, ...] | None = None
    log_every: int = 10

    def __post_init__(self) -> None:
        for name in ("steps", "sequences", "frames", "cameras", "val_every", "ckpt_every", "log_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"train.{name}: expected >= 1, got {getattr(self, name)}")
        if self.stage not in (1, 2):
            raise ValueError(f"train.stage: expected 1 or 2, got {self.stage}")


def model_config(p) -> ReachNetConfig:
    """:class:`ReachNetConfig` from ``params.reach_net`` (input widths are set from the tokens)."""
    r = p.reach_net
    return ReachNetConfig(
        pose_dim=r.pose_dim,
        pose_layers=r.pose_layers,
        pose_heads=r.pose_heads,
        dim=r.dim,
        layers=r.layers,
        heads=r.heads,
        mlp_ratio=r.mlp_ratio,
        ray_freqs=r.ray_freqs,
        dropout=r.dropout,
    )


def stage_settings(p, stage: int, rooms: tuple[str, ...] | None = None) -> TrainSettings:
    """:class:`TrainSettings` of ``stage`` from the validated params ``p``."""
    t = p.train
    st = t.s1 if stage == 1 else t.s2
    return TrainSettings(
        stage=stage,
        steps=st.steps,
        sequences=t.sequences,
        frames=t.frames,
        cameras=st.cameras,
        lr=t.lr if st.lr is None else st.lr,
        weight_decay=t.weight_decay,
        grad_clip=t.grad_clip,
        seed=p.base.seed,
        threads=t.threads,
        val_every=t.val_every,
        ckpt_every=t.ckpt_every,
        weights=t.loss,
        rooms=rooms,
    )


def ablation(p, name: str | None, cfg: ReachNetConfig, s: TrainSettings) -> tuple[ReachNetConfig, TrainSettings]:
    """REACH-Net's config and a stage's settings with the ablation ``name`` of ``params.ablations``
    applied (None: unchanged)."""
    if name is None:
        return cfg, s
    if name not in p.ablations:
        raise ValueError(f"ablation {name!r}: not in params.ablations (expected one of {sorted(p.ablations)})")
    a = p.ablations[name]
    cfg = replace(cfg, use_body=a.use_body, autoregressive=a.autoregressive, ray_after_first=a.ray_after_first)
    return cfg, (s if a.cameras is None else replace(s, cameras=a.cameras))


def baseline_setup(p, name: str, regressor=None, body=None):
    """``(config, settings)`` of the baseline ``name``: its backbone shaped like the pretrained
    perception stand-in it starts from (``regressor``: HaMeR/WiLoR's backbone; ``body``: the
    ArcticNets' CNN), single-view, ``baselines.steps`` (default: stage 2's) at ``baselines.lr``;
    no confidence term (single-view models have none); HaMeR/WiLoR's ``mano_dir`` is the labels'
    hand model's (:func:`reach.body.hand_model.labels_hand_model`)."""
    from reach.models.baselines import BASELINES

    if name not in BASELINES:
        raise ValueError(f"baseline {name!r}: expected one of {sorted(BASELINES)}")
    cls = BASELINES[name][0]
    cfg = cls()
    if name in ("hamer", "wilor"):
        mano_dir = labels_hand_model(p.perception).mano_dir
        cfg = replace(cfg, mano_dir=None if mano_dir is None else str(mano_dir))
    if name in ("hamer", "wilor") and regressor is not None:
        cfg = cfg.following(regressor.cfg)
    if name.startswith("arcticnet") and body is not None:
        cfg = replace(cfg, widths=tuple(body.cfg.widths))
    s = stage_settings(p, 2)
    b = p.baselines
    s = replace(s, cameras=1, steps=b.steps or s.steps, lr=b.lr, weights=replace(s.weights, C=0.0))
    return cfg, s


def _dist() -> tuple[int, int]:
    """``(rank, world)``, initialising the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return (dist.get_rank(), dist.get_world_size()) if world > 1 else (0, 1)


def shard_batch(batch: dict[str, torch.Tensor], rank: int, world: int) -> dict[str, torch.Tensor]:
    """This rank's share ``rank::world`` of a global batch (sequences on axis 0)."""
    if len(next(iter(batch.values()))) % world:
        raise ValueError(f"sequences per batch must be divisible by the {world} processes")
    return {k: v[rank::world] for k, v in batch.items()}


def val_windows(takes: list[TakeTokens], s: TrainSettings, n_batches: int = 4) -> list[dict[str, torch.Tensor]]:
    """Fixed validation windows (seeded apart from training), labelled ones where the takes have
    labels (none: no validation loss)."""
    if not takes or not any(bool(t.labels["label_valid"].any()) for t in takes):
        return []
    sampler = WindowSampler(
        takes,
        s.frames,
        min(s.cameras, min(len(t.cameras) for t in takes)),
        torch.Generator().manual_seed(10_000 + s.seed),
    )
    return [sampler(s.sequences) for _ in range(n_batches)]


@torch.no_grad()
def val_scores(model: ReachNet, takes: list[TakeTokens], windows: list, layers, s: TrainSettings) -> dict[str, float]:
    """Validation loss on fixed windows and PA-MPJPE / joint angles on whole takes (vs labels)."""
    from reach import metrics as M
    from reach.models.losses import local_joints
    from reach.prediction import eval_cameras, predict_reach_net

    model.eval()
    out = {}
    if windows:
        out["val_loss"] = float(
            np.mean([float(reach_losses(model(w)[0], w, layers, s.weights)["total"]) for w in windows])
        )
    pa, ang = [], []
    for t in takes:
        v = t.labels["label_valid"].numpy()
        if not v.any():
            continue
        p = predict_reach_net(model, t, eval_cameras(t, s.cameras))
        Jp = local_joints(
            layers, torch.as_tensor(p.hand_pose, dtype=torch.float32), torch.as_tensor(p.betas, dtype=torch.float32)
        )
        Jg = local_joints(layers, t.labels["label_hand_pose"], t.labels["label_betas"])
        pa.append(1000 * M.pa_mpjpe(Jp.numpy()[v], Jg.numpy()[v]))
        ang.append(M.joint_angle_error(p.hand_pose[v], t.labels["label_hand_pose"].numpy()[v]))
    if pa:
        out["val_pa_mpjpe_mm"] = float(np.nanmean(np.concatenate(pa)))
        out["val_joint_angle_deg"] = float(np.nanmean(np.concatenate(ang)))
    model.train()
    return out


def _save_state(
    path: Path, model: torch.nn.Module, name: str, opt, step: int, gen: torch.Generator, cfg, s: TrainSettings
) -> None:
    payload = {
        "format": "reach-train-state",
        "model_name": name,
        "config": asdict(cfg),
        "settings": to_jsonable(asdict(s)),
        "model": model.state_dict(),
        "optimizer": opt.state_dict(),
        "step": step,
        "generator": gen.get_state(),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _load_state(path: Path) -> dict:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unpickling failure is a corrupt file
        raise CheckpointError(path, f"not a readable training state ({type(err).__name__}: {err})") from None
    if not isinstance(state, dict) or state.get("format") != "reach-train-state":
        raise CheckpointError(path, "not a REACH training state")
    return state


def load_reach_net(path: str | Path) -> tuple[ReachNet, dict]:
    """A trained REACH-Net from ``model.pt`` (``CheckpointError`` naming the file on a bad one or
    on another model's checkpoint)."""
    model, name, meta = load_model(path)
    if name != MODEL_NAME:
        raise CheckpointError(Path(path), f"holds a '{name}' model, expected '{MODEL_NAME}'")
    return model, meta


def train(
    tokens_dir: Path,
    out: Path,
    curves_dir: Path,
    cfg,
    s: TrainSettings,
    *,
    init: Path | None = None,
    resume: bool = False,
    progress: bool = True,
    model_name: str = MODEL_NAME,
    pretrained: Callable[[torch.nn.Module], list[str]] | None = None,
    hand_model: HandModel = HandModel(),
) -> dict:
    """Run one training stage of ``model_name`` (config ``cfg``); returns its summary (also
    ``out/summary.json``).

    ``init``: a ``model.pt`` to start from (stage 2 from stage 1; its model and config win over
    ``cfg``). ``resume``: continue from ``out/state.pt``. ``pretrained``: called on a fresh model
    to copy pretrained weights into it (the baselines' backbones); returns what it copied.
    ``hand_model``: the model of the labels' θ/β that the losses pose joints with
    (:func:`reach.body.hand_model.labels_hand_model`; default the built-in hand).
    """
    from tqdm.auto import tqdm

    rank, world = _dist()
    torch.manual_seed(s.seed)
    torch.set_num_threads(s.threads)
    t0 = time.perf_counter()
    train_takes = load_tokens(tokens_dir, ("train",), s.rooms)
    try:
        val_takes = load_tokens(tokens_dir, ("val",), s.rooms)
    except CaptureError:  # no validation subjects (split.n_val = 0)
        val_takes = []
    dims = token_dims(train_takes[0])
    step0, state, init_model, copied = 0, None, None, []
    if resume:
        if not (out / STATE_FILE).is_file():
            raise CheckpointError(out / STATE_FILE, "no training state to resume from")
        state = _load_state(out / STATE_FILE)
        model_name = state.get("model_name", MODEL_NAME)
        cfg = config_for(model_name, state["config"])
        step0 = int(state["step"])
    elif init is not None:
        init_model, model_name, _ = load_model(init)
        cfg = init_model.cfg
    else:
        cfg = with_input_dims(cfg, dims)  # a fresh model takes its input widths from the tokens
    check_input_dims(cfg, dims, init or out / STATE_FILE)
    model = build_model(model_name, cfg)
    if state is not None:
        model.load_state_dict(state["model"])
    elif init_model is not None:
        model.load_state_dict(init_model.state_dict())
    else:
        if pretrained is not None:
            copied = pretrained(model)
        try:
            model.set_label_means(*label_means(train_takes))
        except ValueError as err:
            raise CaptureError(tokens_dir / "train", f"{err}: see tokens.labels and the annotation coverage") from None
    model.train()
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    opt = torch.optim.AdamW(model.parameters(), lr=s.lr, weight_decay=s.weight_decay, foreach=True)
    gen = torch.Generator().manual_seed(s.seed * 1000 + s.stage)
    if state is not None:
        opt.load_state_dict(state["optimizer"])
        gen.set_state(state["generator"])
    sampler = WindowSampler(train_takes, s.frames, s.cameras, gen)
    layers = hand_model.layers()
    windows = val_windows(val_takes, s)
    curves = None
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        if not resume and curves_dir.exists():
            shutil.rmtree(curves_dir)  # a fresh run starts fresh curves
        curves = Curves(curves_dir)
    last: dict[str, float] = {}
    val: dict[str, float] = {}
    bar = tqdm(range(step0, s.steps), desc=f"train s{s.stage}", unit="step", disable=not progress or rank != 0)
    for step in bar:
        batch = shard_batch(sampler(s.sequences), rank, world)
        outputs, _ = net(batch)
        terms = reach_losses(outputs, batch, layers, s.weights)
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), s.grad_clip)
        opt.step()
        logged = {f"loss_{k}": v.detach() for k, v in terms.items()}
        if world > 1:
            for v in logged.values():
                dist.all_reduce(v)
                v /= world
        last = {k: float(v) for k, v in logged.items()}
        done = step + 1
        if rank == 0 and (done % s.log_every == 0 or done == s.steps):
            curves(done, {**last, "grad_norm": float(grad_norm)})
            bar.set_postfix(loss=f"{last['loss_total']:.3f}")
        if rank == 0 and val_takes and (done % s.val_every == 0 or done == s.steps):
            val = val_scores(model, val_takes, windows, layers, s)
            curves(done, val)
        if rank == 0 and (done % s.ckpt_every == 0 or done == s.steps):
            _save_state(out / STATE_FILE, model, model_name, opt, done, gen, cfg, s)
    summary = {
        "model": model_name,
        "pretrained": copied,
        "stage": s.stage,
        "steps": s.steps,
        "world_size": world,
        "seconds": round(time.perf_counter() - t0, 2),
        "train_takes": len(train_takes),
        "val_takes": len(val_takes),
        **last,
    }
    if rank == 0:
        summary.update(val)  # the last step is always validated
        curves.close()
        save_checkpoint(
            out / MODEL_FILE,
            model_name,
            cfg,
            model.state_dict(),
            meta={
                "model": model_name,
                "stage": s.stage,
                "settings": to_jsonable(asdict(s)),
                "train_subjects": sorted({t.subject for t in train_takes}),
                **{k: v for k, v in summary.items() if isinstance(v, (int, float))},
            },
        )
        write_json_atomic(out / "summary.json", summary)
    if world > 1:
        dist.barrier()
    return summary


def train_two_stages(
    p, tokens_dir: Path, root: Path, curves: Path, *, ablation_name: str | None, rooms: tuple[str, ...] | None
) -> Path:
    """REACH-Net (or the ablation ``ablation_name``) through stage 1, then stage 2 from it, into
    ``root/s1``, ``root/s2`` with curves ``<curves>_s1``, ``<curves>_s2``; returns stage 2's
    ``model.pt``."""
    for stage in (1, 2):
        cfg, s = ablation(p, ablation_name, model_config(p), stage_settings(p, stage, rooms))
        init = root / "s1" / MODEL_FILE if stage == 2 else None
        train(
            tokens_dir,
            root / f"s{stage}",
            curves.with_name(f"{curves.name}_s{stage}"),
            cfg,
            s,
            init=init,
            hand_model=labels_hand_model(p.perception),
        )
    return root / "s2" / MODEL_FILE
