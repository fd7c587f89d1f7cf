"""The identifier rule, against a naive character loop."""

from __future__ import annotations

import string

import pytest

from reach.io.identifiers import is_identifier

ALLOWED = set(string.ascii_letters + string.digits + "_.-")


def _naive(value) -> bool:
    return (
        isinstance(value, str)
        and 1 <= len(value) <= 64
        and value[0] in string.ascii_letters + string.digits
        and all(c in ALLOWED for c in value)
    )


@pytest.mark.parametrize(
    "value",
    [
        "take_s00_00",
        "cam00",
        "living_a",
        "no_body",
        "a",
        "A.b-c_9",
        "x" * 64,
        "x" * 65,
        "",
        ".",
        "..",
        "../x",
        "a/b",
        "a b",
        "a\n",
        "\na",
        "a;b",
        "a$b",
        "é",
        "_a",
        "-a",
        None,
        3,
        b"abc",
    ],
)
def test_identifier_rule_matches_a_naive_loop(value):
    assert is_identifier(value) == _naive(value)
