"""Subject splits: who may be trained on, tuned on, and tested on.

The split is by subject (paper: 40/5/5), so no person is seen in training and at test time.
Two methods (``params.yaml: split.method``):

* ``random`` (the paper's "randomly split"): the subjects, sorted by id, are permuted by a
  generator seeded from ``base.seed``; the first ``n_test`` of the permutation are the test
  split, the next ``n_val`` validation, the rest training. The same ids and seed give the same
  split on every machine (NumPy's PCG64 permutation is platform-independent).
* ``last``: subjects sorted by id; the last ``n_test`` are the test split, the ``n_val`` before
  them validation, the rest training. In the twin, subjects alternate between the two rooms, so
  a split of consecutive subjects holds both rooms.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

SPLITS = ("train", "val", "test")


class SplitError(ValueError):
    """A stage was asked to use a subject outside the split it is allowed to read."""


METHODS = ("last", "random")
_SPLIT_STREAM = 5  # the seed's sub-stream for the split, apart from the other seeded draws


def assign_splits(
    subject_ids: Iterable[str], n_val: int, n_test: int, *, method: str = "last", seed: int = 0
) -> dict[str, str]:
    """``{subject_id: "train" | "val" | "test"}`` by ``method`` (module docstring; ``seed`` is
    used by ``random`` only); at least one training subject must remain."""
    if method not in METHODS:
        raise SplitError(f"split.method: expected one of {', '.join(METHODS)}, got {method!r}")
    ids = sorted(set(subject_ids))
    if n_val < 0 or n_test < 0:
        raise SplitError(f"split: n_val and n_test must be >= 0, got {n_val}, {n_test}")
    if len(ids) - n_val - n_test < 1:
        raise SplitError(
            f"split: {len(ids)} subjects cannot hold {n_val} validation + {n_test} test subjects "
            "and still leave one to train on"
        )
    if method == "random":
        order = [ids[i] for i in np.random.default_rng([seed, _SPLIT_STREAM]).permutation(len(ids))]
    else:
        order = ids[::-1]
    return {s: "test" if i < n_test else "val" if i < n_test + n_val else "train" for i, s in enumerate(order)}


def subjects_in(splits: Mapping[str, str], *names: str) -> list[str]:
    """The subject ids of the named splits, sorted."""
    for n in names:
        if n not in SPLITS:
            raise SplitError(f"split: unknown split {n!r} (expected one of {', '.join(SPLITS)})")
    return sorted(s for s, v in splits.items() if v in names)


def require_split(splits: Mapping[str, str], subject_id: str, allowed: Iterable[str], purpose: str) -> None:
    """Refuse (``SplitError``) to use ``subject_id`` for ``purpose`` unless its split is allowed."""
    allowed = tuple(allowed)
    got = splits.get(subject_id)
    if got not in allowed:
        raise SplitError(
            f"{purpose}: subject {subject_id} is in the {got or 'unknown'} split; "
            f"only {'/'.join(allowed)} subjects may be used"
        )
