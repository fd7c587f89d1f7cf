"""``reach triangulate``: 3D body keypoints from the room views with camera selection
(:mod:`reach.annotate.triangulate`), written to ``pipeline/triangulate/<take>/``
(:mod:`reach.artifacts.triangulation`)."""

from __future__ import annotations

import time
from pathlib import Path

from reach.annotate.triangulate import triangulate_take
from reach.artifacts.body2d import read_body2d
from reach.artifacts.triangulation import write_joints
from reach.io.atomic import atomic_dir
from reach.io.capture import find_captures
from reach.params import Params, TriangulateParams

PARAMS = ("triangulate",)


def triangulate_takes(
    takes: list[Path], sync_dir: Path, chest_dir: Path, body2d_dir: Path, out: Path, p: TriangulateParams
) -> list[dict]:
    """Triangulate every take into ``out`` (rewritten atomically); one summary per take:
    ``take_id``, ``seconds``, ``joint_ok_share``."""
    from tqdm.auto import tqdm

    body2d = read_body2d(body2d_dir)
    summaries = []
    with atomic_dir(out) as tmp:
        for take_dir in tqdm(takes, desc="triangulate", unit="take"):
            t0 = time.perf_counter()
            cols = triangulate_take(take_dir, sync_dir, chest_dir, body2d, p)
            write_joints(tmp / take_dir.name, cols, p.method)
            summaries.append(
                {
                    "take_id": take_dir.name,
                    "seconds": time.perf_counter() - t0,
                    "joint_ok_share": float(cols["joint_ok"].mean()),
                }
            )
    return summaries


def run(cfg: Params, captures: Path, sync_dir: Path, chest_dir: Path, body2d_dir: Path, out: Path) -> list[dict]:
    """The stage: every take below ``captures``."""
    return triangulate_takes(find_captures(captures), sync_dir, chest_dir, body2d_dir, out, cfg.triangulate)
