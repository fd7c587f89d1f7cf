"""``reach body2d``: 2D body keypoints, person boxes and hand silhouettes in every room view of
every take (:mod:`reach.annotate.body2d`, the ``body`` backend), written to ``pipeline/body2d/``
(:mod:`reach.artifacts.body2d`)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from reach.annotate.body2d import body2d_take
from reach.artifacts.body2d import body2d_writer
from reach.io.capture import find_captures, load_capture
from reach.params import Params
from reach.perception.backends import load_selected
from reach.perception.background import room_backgrounds

PARAMS = ("perception.body", "perception.segmentation", "perception.external", "body2d")


def body2d_takes(takes: list[Path], backend, out: Path, frame_stride: int, segmentation=None) -> dict:
    """Write the body2d shard directory for ``takes`` (``backend``: the ``body`` backend;
    ``segmentation``: the ``segmentation`` one, None: the body backend's own); returns a summary
    (``frames``, ``person_found_share``, ``seconds``)."""
    from tqdm.auto import tqdm

    if not takes:
        raise FileNotFoundError("body2d: no takes given")
    t0, n, found = time.perf_counter(), 0, 0
    # one background per physical camera, from every take it recorded (reach.perception.background)
    backgrounds = room_backgrounds(takes) if getattr(backend, "needs_background", False) else None
    with body2d_writer(out, frame_stride) as writer:
        for take in tqdm(takes, desc="body2d", unit="take"):
            rows = body2d_take(
                load_capture(take), backend, frame_stride, backgrounds=backgrounds, segmentation=segmentation
            )
            writer.write(rows)
            n += len(rows["frame"])
            found += int(np.isfinite(rows["person_box"]).all(1).sum())
        writer.metadata.update({"frames": n, "person_found": found})
    return {"frames": n, "person_found_share": found / max(n, 1), "seconds": time.perf_counter() - t0}


def run(cfg: Params, captures: Path, perception: Path, out: Path) -> dict:
    """The stage: every take below ``captures``, with the checkpoints of ``perception``."""
    backend = load_selected("body", cfg.perception, perception, score_min=cfg.body2d.person_score_min)
    segmentation = load_selected("segmentation", cfg.perception, perception)
    return body2d_takes(find_captures(captures), backend, out, cfg.body2d.frame_stride, segmentation)
