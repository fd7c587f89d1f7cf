"""Atomic outputs: a stage's result appears complete under its final name, or not at all.

Every writer works on a hidden sibling temp path (same directory, so the final ``rename`` stays on
one file system) and renames it into place only when the body finished without an exception.
On an exception (KeyboardInterrupt included) the temp path is removed and any previous output is
left untouched.

- :func:`atomic_path` yields a temp *path* for libraries that write by file name
  (``cv2.VideoWriter``, ``np.save``, ``torch.save``, ``pyarrow.parquet.write_table``).
- :func:`atomic_file` yields an open file object.
- :func:`atomic_dir` yields a temp *directory* that replaces the final directory as a whole.
- :func:`write_json_atomic` writes strict JSON (sorted keys, finite numbers only).

Temp names look like ``.<name>.tmp-<pid>-<random><suffix>``. A process killed with SIGKILL can
leave one behind; it is never mistaken for an output (it is hidden and has a different name), and
the next writer of the same output removes it once its process is gone (:func:`_sweep_stale`;
an output moved aside, ``.<name>.old-…``, whose final path went missing is put back instead).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import uuid
from collections.abc import Iterator, Mapping
from os import PathLike
from pathlib import Path
from typing import IO, Any

import numpy as np

from reach.io.errors import FileFieldError

__all__ = ["atomic_path", "atomic_file", "atomic_dir", "write_json_atomic", "to_jsonable", "check_writable"]


def check_writable(path: str | PathLike[str]) -> None:
    """Raise :class:`~reach.io.errors.FileFieldError` naming ``path`` if a writer of this module
    could not create or replace it: a file where a folder must be, or a folder without write
    permission. A check before the work starts, so that an unwritable output fails in a second,
    not after an hour; the writers stay atomic either way.

    Needs write permission on the folder that will hold ``path``'s temp sibling (its parent, or
    the first existing ancestor, where the missing folders get created) and, for an existing
    folder, on the folder itself (commands write inside their output folders).
    """
    final = Path(path)
    existing = next(p for p in (final, *final.parents) if p.exists() or p.is_symlink())
    if existing != final and not existing.is_dir():
        raise FileFieldError(final, f"cannot be written: {existing} is a file, not a folder")
    holders = [final.parent if existing == final else existing]
    if existing == final and final.is_dir():
        holders.append(final)
    for folder in holders:
        if not os.access(folder, os.W_OK | os.X_OK):
            raise FileFieldError(final, f"cannot be written: no write permission on the folder {folder}")


def _temp_sibling(final: Path, tag: str) -> Path:
    # Keep the suffix: some writers (cv2.VideoWriter) pick the container from it.
    return final.with_name(f".{final.stem}.{tag}-{os.getpid()}-{uuid.uuid4().hex[:12]}{final.suffix}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _sweep_stale(final: Path) -> None:
    """Remove the temp siblings of ``final`` that a killed writer left behind (their process is
    gone); a moved-aside previous output whose final path is missing is renamed back."""
    pattern = re.compile(rf"\.{re.escape(final.stem)}\.(tmp|old)-(\d+)-[0-9a-f]{{12}}{re.escape(final.suffix)}")
    if not final.parent.is_dir():
        return
    for entry in final.parent.iterdir():
        m = pattern.fullmatch(entry.name)
        if m is None or int(m[2]) == os.getpid() or _alive(int(m[2])):
            continue
        if m[1] == "old" and not (final.exists() or final.is_symlink()):
            os.replace(entry, final)
        else:
            _remove(entry)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


@contextlib.contextmanager
def atomic_path(final_path: str | PathLike[str]) -> Iterator[Path]:
    """Yield a temp file path next to ``final_path``; on success ``os.replace`` it onto ``final_path``.

    The parent directory is created if needed. If the body raises, or leaves no file at the temp
    path, the temp path is removed and ``final_path`` is left as it was (a missing file after a
    successful body raises ``FileNotFoundError``).
    """
    final = Path(final_path)
    final.parent.mkdir(parents=True, exist_ok=True)
    _sweep_stale(final)
    tmp = _temp_sibling(final, "tmp")
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{final}: the writer produced no file at the temp path {tmp}")
        os.replace(tmp, final)
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def atomic_file(final_path: str | PathLike[str], mode: str = "w", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temp file next to ``final_path`` for writing; rename it into place on success.

    ``mode`` must be a write mode (``"w"``, ``"wb"``, ``"x"`` is not accepted). Text modes default to
    UTF-8. The data is flushed and fsync'ed before the rename.
    """
    if mode not in ("w", "wb", "wt", "w+", "wb+", "w+b"):
        raise ValueError(f"mode: expected a write mode such as 'w' or 'wb', got {mode!r}")
    if "b" not in mode:
        open_kwargs.setdefault("encoding", "utf-8")
    with atomic_path(final_path) as tmp:
        with open(tmp, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_dir(final_path: str | PathLike[str]) -> Iterator[Path]:
    """Yield an empty temp directory next to ``final_path``; on success it becomes ``final_path``.

    On success a previous ``final_path`` (directory or file) is moved aside, the temp directory is
    renamed onto ``final_path`` and the old one is deleted. Linux has no portable atomic exchange of
    two directories, so there is a window of one ``rename`` in which ``final_path`` does not exist;
    readers never see a half-written directory. On an exception the temp directory is deleted and
    the previous ``final_path`` is untouched.
    """
    final = Path(final_path)
    final.parent.mkdir(parents=True, exist_ok=True)
    _sweep_stale(final)
    tmp = _temp_sibling(final, "tmp")
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        _remove(tmp)
        raise
    old = None
    try:
        if final.exists() or final.is_symlink():
            old = _temp_sibling(final, "old")
            os.replace(final, old)
        os.replace(tmp, final)
    except BaseException:
        if old is not None and not final.exists():
            os.replace(old, final)  # put the previous output back
            old = None
        _remove(tmp)
        raise
    finally:
        if old is not None:
            _remove(old)


def to_jsonable(obj: Any, *, allow_nan: bool = False, _where: str = "") -> Any:
    """Convert ``obj`` into plain JSON types (dict/list/str/int/float/bool/None).

    numpy scalars and arrays become Python numbers and (nested) lists, tuples become lists,
    ``pathlib.Path`` becomes ``str``; dict keys must be ``str`` or integers (written as strings,
    as ``json`` does). Unless ``allow_nan``, a NaN or infinity raises ``ValueError`` naming the
    key path (``"metrics.mpjpe[3]"``), because standard JSON cannot represent it.
    """
    where = _where or "<root>"
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        if not allow_nan and not math.isfinite(value):
            raise ValueError(f"key '{where}': value {value} is not finite; JSON output must be finite")
        return value
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise TypeError(f"key '{where}': cannot write a numpy array of dtype {obj.dtype} as JSON")
        if not allow_nan and obj.dtype.kind == "f" and not np.isfinite(obj).all():
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(obj))[0])
            raise ValueError(f"key '{where}': array element {list(bad)} is {obj[bad]}; JSON output must be finite")
        return obj.tolist()
    if isinstance(obj, PathLike):
        return os.fspath(obj)
    if isinstance(obj, Mapping):
        out = {}
        for key, value in obj.items():
            if isinstance(key, (bool, np.bool_)) or not isinstance(key, (str, int, np.integer)):
                raise TypeError(f"key '{where}': dict keys must be str or int, got {type(key).__name__}")
            skey = key if isinstance(key, str) else str(int(key))
            if skey in out:
                raise ValueError(f"key '{where}': keys {key!r} and {skey!r} collide as JSON keys")
            sub = f"{_where}.{skey}" if _where else skey
            out[skey] = to_jsonable(value, allow_nan=allow_nan, _where=sub)
        return out
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, allow_nan=allow_nan, _where=f"{_where}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"key '{where}': cannot write a {type(obj).__name__} as JSON")


def write_json_atomic(path: str | PathLike[str], obj: Any, *, allow_nan: bool = False) -> None:
    """Write ``obj`` as JSON (sorted keys, indent 2, trailing newline) atomically to ``path``.

    numpy values are converted (see :func:`to_jsonable`). NaN/inf are refused with a
    ``ValueError`` naming the file and key unless ``allow_nan`` (metrics JSON must stay valid JSON
    for ``dvc metrics``). Nothing is written when conversion fails.
    """
    try:
        plain = to_jsonable(obj, allow_nan=allow_nan)
    except (TypeError, ValueError) as err:
        raise type(err)(f"{path}: {err}") from None
    text = json.dumps(plain, sort_keys=True, indent=2, allow_nan=allow_nan, ensure_ascii=False) + "\n"
    with atomic_file(path, "w") as fh:
        fh.write(text)
