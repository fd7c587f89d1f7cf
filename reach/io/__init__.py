"""Input/output: capture layout (schemas + validation), video, Parquet shards, atomic writes.

Submodules (each importable on its own; names below are also re-exported lazily here):

- :mod:`reach.io.errors`  — ``CaptureError``, ``ShardError`` (one-line, name the file and field)
- :mod:`reach.io.atomic`  — ``atomic_dir``, ``atomic_file``, ``atomic_path``, ``write_json_atomic``
- :mod:`reach.io.capture` — take-directory schemas, ``load_capture``, ``find_captures``
- :mod:`reach.io.video`   — ``probe_video``, ``iter_frames``, ``read_frames``, ``VideoWriter``
- :mod:`reach.io.shards`  — ``ShardWriter``, ``read_shards``, ``read_array(s)``, ``read_manifest``
"""

from __future__ import annotations

import importlib
from typing import Any

_SUBMODULES = ("errors", "atomic", "capture", "video", "shards")


def __getattr__(name: str) -> Any:
    for sub in _SUBMODULES:
        module = importlib.import_module(f"{__name__}.{sub}")
        if name in getattr(module, "__all__", ()):
            return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    names = set(globals())
    for sub in _SUBMODULES:
        names.update(importlib.import_module(f"{__name__}.{sub}").__all__)
    return sorted(names)
