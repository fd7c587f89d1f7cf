"""``reach sync``: strobe-synchronise every take's cameras against its first room camera
(:mod:`reach.annotate.sync`) into ``pipeline/sync/<take>/`` (:mod:`reach.artifacts.sync`)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from reach.annotate.sync import SyncResult, sync_take
from reach.artifacts.sync import write_sync
from reach.io.atomic import atomic_dir
from reach.io.capture import check_unique_take_ids, find_captures, load_capture
from reach.io.pool import process_map
from reach.params import Params, SyncParams

PARAMS = ("sync",)

log = logging.getLogger(__name__)


def _summary(result: SyncResult) -> dict:
    cams = result.time_model["cameras"]
    rms = [c["rms_residual_ms"] for c in cams.values() if c["status"] == "ok"]
    return {
        "take_id": result.take_id,
        "reference": result.time_model["reference"],
        "ok": sorted(c for c, e in cams.items() if e["status"] == "ok"),
        "failed": {c: e["reason"] for c, e in cams.items() if e["status"] != "ok"},
        "max_rms_residual_ms": max(rms),
        "seconds": round(result.seconds, 2),
    }


def _sync_one(job: tuple[Path, SyncParams]) -> SyncResult:
    import cv2

    cv2.setNumThreads(1)
    take_dir, p = job
    return sync_take(load_capture(take_dir), p)


def sync_takes(takes: list[Path], out: Path, p: SyncParams) -> list[dict]:
    """Synchronise ``takes`` into ``out/<take_id>/``; ``out`` is rewritten as a whole (atomically:
    nothing is left behind when a take fails). Takes run in ``p.workers`` processes.

    Returns:
        one summary per take: ``take_id``, ``reference``, ``ok`` (camera ids), ``failed``
        ({camera: reason}), ``max_rms_residual_ms``, ``seconds``.
    """
    if not takes:
        raise ValueError("captures: expected at least one take directory")
    check_unique_take_ids(takes)
    t0 = time.perf_counter()
    results: list[dict] = []
    with atomic_dir(out) as tmp:
        for result in process_map(_sync_one, [(d, p) for d in takes], p.workers, "sync", "take"):
            write_sync(tmp / result.take_id, result.time_model, result.frames)
            results.append(_summary(result))
    failed = sum(len(s["failed"]) for s in results)
    log.info("%d takes, %d camera(s) failed, in %.1f s", len(results), failed, time.perf_counter() - t0)
    return results


def run(cfg: Params, captures: Path, out: Path) -> list[dict]:
    """The stage: every take below ``captures``."""
    return sync_takes(find_captures(captures), out, cfg.sync)
