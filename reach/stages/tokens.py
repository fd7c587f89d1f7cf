"""``reach tokens``: REACH-Net's per-view tokens and labels (:mod:`reach.tokens.build`), split by
subject and room, written to ``pipeline/tokens/`` (``<split>/<room>/`` shards, read by
:func:`reach.tokens.dataset.load_tokens`, and ``manifest.json``)."""

from __future__ import annotations

import time
from pathlib import Path

from reach import paths
from reach.artifacts.body2d import read_body2d
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import find_captures, load_capture
from reach.io.shards import ShardWriter
from reach.params import Params, SplitParams, TokensParams
from reach.perception import hand_regressor as hr
from reach.perception.backends import load_selected
from reach.perception.features import BodyFeatureBackend
from reach.split import assign_splits
from reach.tokens.labels import take_tokens

PARAMS = (
    "base.seed",
    "split",
    "perception.body_features",
    "perception.hand_regressor",
    "perception.external",
    "tokens",
)

MANIFEST = "manifest.json"
BODY2D_COLUMNS = ["take", "camera", "frame", "keypoints", "region", "left_hand_px", "right_hand_px"]


def tokenise_takes(
    takes: list[Path],
    sync_dir: Path,
    body2d: dict,
    labels_dir: Path,
    out: Path,
    features: BodyFeatureBackend,
    regressor: hr.HandRegressor,
    p: TokensParams,
    split: SplitParams,
    seed: int,
) -> dict:
    """Tokenise every take into ``out`` (rewritten atomically); returns the manifest written.
    ``body2d``: the body2d columns :data:`BODY2D_COLUMNS`; ``features``: the ``body_features``
    backend (:mod:`reach.perception.features`)."""
    from tqdm.auto import tqdm

    if not takes:
        raise FileNotFoundError("tokens: no takes given")
    t0 = time.perf_counter()
    caps = [load_capture(c) for c in takes]
    splits = assign_splits([c.take.subject_id for c in caps], split.n_val, split.n_test, method=split.method, seed=seed)
    writers: dict[tuple[str, str], ShardWriter] = {}
    counts: dict[str, dict[str, int]] = {}
    with atomic_dir(out) as tmp:
        try:
            for take_dir, cap in tqdm(list(zip(takes, caps)), desc="tokens", unit="take"):
                part, room = splits[cap.take.subject_id], cap.take.room_id
                cols = take_tokens(take_dir, sync_dir, body2d, labels_dir, features, regressor, p, part)
                key = (part, room)
                if key not in writers:
                    writers[key] = ShardWriter(
                        tmp / part / room,
                        metadata={"labels": p.labels, "flat_hand_mean": True, "joint_order": "canonical21"},
                    )
                writers[key].write(cols)
                c = counts.setdefault(f"{part}/{room}", {"takes": 0, "rows": 0, "views_ok": 0})
                c["takes"] += 1
                c["rows"] += len(cols["take"])
                c["views_ok"] += int(cols["view_ok"].sum())
            for w in writers.values():
                w.close()
        except BaseException as err:
            for w in writers.values():
                w.abort(err)
            raise
        manifest = {
            "labels": p.labels,
            "stride": p.stride,
            "body_dim": int(features.channels),
            "hand_dim": int(regressor.cfg.feature_dim),
            "splits": splits,
            "parts": counts,
            "seconds": round(time.perf_counter() - t0, 2),
        }
        write_json_atomic(tmp / MANIFEST, manifest)
    return manifest


def run(
    cfg: Params,
    captures: Path,
    sync_dir: Path,
    body2d_dir: Path,
    labels_dir: Path | None,
    perception: Path,
    out: Path,
) -> dict:
    """The stage: every take below ``captures``; labels from ``labels_dir`` (default
    ``pipeline/annotations``, or ``pipeline/truth`` when ``tokens.labels`` is ``truth``)."""
    import torch

    t = cfg.tokens
    torch.set_num_threads(t.threads)
    features = load_selected("body_features", cfg.perception, perception)
    regressor = load_selected("hand_regressor", cfg.perception, perception)
    labels_dir = labels_dir or (paths.ANNOTATIONS if t.labels == "annotations" else paths.TRUTH)
    body2d = read_body2d(body2d_dir, columns=BODY2D_COLUMNS)
    return tokenise_takes(
        find_captures(captures), sync_dir, body2d, labels_dir, out, features, regressor, t, cfg.split, cfg.base.seed
    )
