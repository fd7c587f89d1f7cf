"""Errors about user files: every message names the file and, where there is one, the field.

``str(err)`` is always one line::

    <path>: field 'room_cameras.cam03.K': expected shape (3, 3), got (3, 4)
    <path>: frame 7 of 10 could not be decoded (file truncated or corrupt)
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

__all__ = ["FileFieldError", "CaptureError", "ShardError", "CheckpointError"]


class FileFieldError(ValueError):
    """A problem with a user-facing file, optionally located at a field inside it.

    Attributes:
        path: the offending file (or directory).
        field: dotted path of the field inside the file (``"room_cameras.cam03.K"``), or None.
        detail: the message without the ``path``/``field`` prefix.
    """

    def __init__(self, path: str | PathLike[str], message: str, field: str | None = None):
        self.path = Path(path)
        self.field = field
        self.detail = " ".join(str(message).split())  # one line, whatever the caller passed
        prefix = f"{self.path}: field '{field}': " if field else f"{self.path}: "
        super().__init__(prefix + self.detail)

    # keep pickling (multiprocessing workers) working with 3 args
    def __reduce__(self) -> tuple[type[FileFieldError], tuple[Path, str, str | None]]:
        return (type(self), (self.path, self.detail, self.field))


class CaptureError(FileFieldError):
    """The capture layout (videos, calibration.json, take.json, subject.json) is invalid."""


class ShardError(FileFieldError):
    """A Parquet shard directory (manifest.json + shard files) is missing, incomplete or inconsistent."""


class CheckpointError(FileFieldError):
    """A model checkpoint is missing, unreadable, of another model, or of an unsupported version."""
