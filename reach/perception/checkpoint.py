"""Checkpoints that carry the config they were trained with.

A checkpoint is one ``torch.save`` file holding plain data only (loadable with
``weights_only=True``)::

    {"format": "reach-checkpoint", "version": 1, "model": <registry name>,
     "config": <dataclasses.asdict(config)>, "state_dict": ..., "meta": <JSON-able dict>}

``meta`` records what the model was trained on (subjects, steps, seed, metrics).
:func:`build_from_checkpoint` checks a checkpoint completely before it allocates a model: the
stored config must build (on PyTorch's ``meta`` device, which allocates nothing) a model of at
most :data:`MAX_PARAMETERS` values whose state-dict keys and shapes are exactly the stored ones,
so a small crafted file cannot ask for a huge model and a mismatched one fails in one line.
"""

from __future__ import annotations

import dataclasses
import re
from os import PathLike
from pathlib import Path
from typing import Any

import torch

from reach.io.atomic import atomic_path
from reach.io.errors import CheckpointError

_FORMAT, _VERSION = "reach-checkpoint", 1
#: the most values (parameters + buffers) a loaded model may hold: HaMeR's ViT-H has 0.63 G
MAX_PARAMETERS = 2_000_000_000


def save_checkpoint(
    path: str | PathLike[str], model: str, config: Any, state_dict: dict, meta: dict | None = None
) -> Path:
    """Write a checkpoint atomically. ``config`` is a dataclass instance (stored as a dict)."""
    if not dataclasses.is_dataclass(config):
        raise TypeError(f"config: expected a dataclass instance, got {type(config).__name__}")
    payload = {
        "format": _FORMAT,
        "version": _VERSION,
        "model": model,
        "config": dataclasses.asdict(config),
        "state_dict": {k: v.detach().cpu().clone() for k, v in state_dict.items()},
        "meta": dict(meta or {}),
    }
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | PathLike[str], model: str | None = None, config_cls: type | None = None):
    """``(config, state_dict, meta)``; ``config`` is ``config_cls(**stored)`` when given, else the dict.

    Raises ``CheckpointError`` naming the file for a missing, unreadable or foreign file, or one
    holding another model than ``model``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unpickling failure is a corrupt file
        raise CheckpointError(path, _load_failure(err)) from None
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise CheckpointError(path, "not a REACH checkpoint (no 'format: reach-checkpoint')")
    if payload.get("version") != _VERSION:
        raise CheckpointError(
            path, f"checkpoint version {payload.get('version')} is not supported (expected {_VERSION})"
        )
    if model is not None and payload["model"] != model:
        raise CheckpointError(path, f"holds a '{payload['model']}' model, expected '{model}'")
    config, state, meta = payload.get("config"), payload.get("state_dict"), payload.get("meta", {})
    if (
        not isinstance(config, dict)
        or not isinstance(state, dict)
        or not isinstance(meta, dict)
        or not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items())
    ):
        raise CheckpointError(
            path, "malformed checkpoint: expected a config mapping, a state_dict of tensors and a meta mapping"
        )
    if config_cls is not None:
        try:
            config = config_from_dict(config_cls, config)
        except (TypeError, ValueError) as err:
            raise CheckpointError(path, f"config does not match {config_cls.__name__}: {err}") from None
    return config, state, meta


def _load_failure(err: Exception) -> str:
    """One line for a file ``torch.load(weights_only=True)`` refused. PyTorch's own message spans
    lines and advises loading with ``weights_only=False`` — advice never to take for a file that
    should hold plain data — so only its reason is kept."""
    text = str(err)
    reason = re.search(r"WeightsUnpickler error:\s*([^\n]+?)(?:\.\s|\n|$)", text)
    if reason:
        return f"not a REACH checkpoint: it holds more than tensors and plain data ({reason[1].strip()}); not loaded"
    first = text.strip().splitlines()[0] if text.strip() else ""
    return f"not a readable checkpoint ({type(err).__name__}{': ' + first if first else ''})"


def build_from_checkpoint(path: str | PathLike[str], model: str | None, module_cls: type, config_cls: type):
    """``(module in eval mode, config, meta)`` from a checkpoint of ``model`` (None: any), built as
    ``module_cls(config_cls(**stored config))`` once the checks of the module docstring pass;
    :class:`CheckpointError` naming the file otherwise."""
    path = Path(path)
    cfg, state, meta = load_checkpoint(path, model, config_cls)
    try:
        with torch.device("meta"):
            probe = module_cls(cfg).state_dict()
    except (TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(path, f"its config does not build a {module_cls.__name__}: {err}") from None
    size = sum(t.numel() for t in probe.values())
    if size > MAX_PARAMETERS:
        raise CheckpointError(path, f"its config asks for a model of {size:,} values, more than {MAX_PARAMETERS:,}")
    missing, unexpected = sorted(set(probe) - set(state)), sorted(set(state) - set(probe))
    wrong = sorted(k for k in set(probe) & set(state) if tuple(probe[k].shape) != tuple(state[k].shape))
    if missing or unexpected or wrong:
        parts = [
            f"{what} {', '.join(keys[:3])}{' …' if len(keys) > 3 else ''}"
            for what, keys in (("missing", missing), ("unexpected", unexpected), ("wrong shape", wrong))
            if keys
        ]
        raise CheckpointError(path, "weights do not fit the stored config: " + "; ".join(parts))
    net = module_cls(cfg)
    net.load_state_dict(state)
    return net.eval(), cfg, meta


def config_from_dict(cls: type, data: dict) -> Any:
    """Rebuild a (possibly nested) config dataclass from ``dataclasses.asdict`` output."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        v = data[f.name]
        if dataclasses.is_dataclass(f.type) and isinstance(v, dict):
            v = config_from_dict(f.type, v)
        elif isinstance(v, list):
            v = tuple(v)
        kwargs[f.name] = v
    unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise TypeError(f"unknown fields {sorted(unknown)}")
    return cls(**kwargs)
