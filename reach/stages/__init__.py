"""One thin module per DVC stage of ``dvc.yaml`` (and per command that runs a stage's work, such as
``reach infer``): it reads its params, calls the core code (``reach.annotate``, ``reach.tokens``,
``reach.models``, …), and writes its outputs through :mod:`reach.artifacts`.

Each stage module declares ``PARAMS``, the dotted params keys it reads; ``{variant}`` stands for
the stage's variant (a baseline's or an ablation's name, a training stage's number). That list is
its ``dvc.yaml`` ``params:`` (``tests/test_architecture.py`` checks), and the stage is handed a
view of the params that refuses every other key (:func:`reach.params.scoped`), so a stage cannot
depend on a value that dvc does not watch for it. No stage imports another stage.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import Any

from reach.params import load_params, scoped


def stage_params(stage: ModuleType, params: Path, variant: str | None = None) -> Any:
    """The params of ``params`` as ``stage`` may read them (its ``PARAMS``, ``{variant}``
    filled in)."""
    keys = tuple(k.format(variant=variant) for k in stage.PARAMS)
    name = stage.__name__.rsplit(".", 1)[-1] + (f"@{variant}" if variant is not None else "")
    return scoped(load_params(params), keys, name)
