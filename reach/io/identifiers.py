"""Identifiers: the one rule for every name that becomes a path component, a dvc stage name or
a word of a shell command — takes, rooms, subjects, cameras (``take.json``, ``calibration.json``)
and experiment variants (``params.yaml``: ablations, rooms).

An identifier is 1 to 64 characters of ``A-Z a-z 0-9 _ . -`` starting with a letter or digit,
matched in full (no trailing newline, no ``/``, no white space, no shell metacharacters, never
``.`` or ``..``).
"""

from __future__ import annotations

import re
from typing import TypeGuard

PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
RULE = "1-64 characters of A-Z a-z 0-9 _ . -, starting with a letter or digit"


def is_identifier(value: object) -> TypeGuard[str]:
    """Whether ``value`` is a string that is an identifier (module docstring)."""
    return isinstance(value, str) and PATTERN.fullmatch(value) is not None
