"""Where the twin's hands are relative to its room cameras, without rendering a pixel.

Usage: python bench/distance_bins.py [--params params.yaml] [--set synth.KEY=VALUE ...] [--out F.json]

Simulates every take of the twin the params describe (motion and hands only), samples each
camera's frame times, and counts for each room mount (all 16 of each room, not only the
rendered ones) the hand-frames whose hand centre projects inside the image, per distance bin of
``reach.synth.stats.DISTANCE_BINS``. Prints the test subjects' and all subjects' share of each
bin over the rendered cameras (``synth.n_room_cameras``, ``select_cameras`` order) — the
``test_share_*`` of ``reports/twin_stats.json`` up to occlusion and the image border — so that a
change of activities, mounts or layout can be judged in a minute instead of a render.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import yaml

from reach.params import load_params, parse_params, read_yaml
from reach.split import assign_splits
from reach.synth.assemble import room_camera
from reach.synth.people import make_subjects
from reach.synth.stats import DISTANCE_BINS
from reach.synth.twin import SIDES, _rooms, _Take, plan_takes


def count_bins(params: Path, overrides: list[str]) -> dict:
    raw = read_yaml(params)
    for item in overrides:
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        raw.setdefault(section, {})[name] = yaml.safe_load(value)
    cfg = parse_params(raw, src=str(params)) if overrides else load_params(params)
    s, seed = cfg.synth, cfg.base.seed
    rooms, subjects = _rooms(s, seed), make_subjects(s.n_subjects, seed)
    splits = assign_splits(
        [p.subject_id for p in subjects], cfg.split.n_val, cfg.split.n_test, method=cfg.split.method, seed=seed
    )
    takes = []
    for plan in plan_takes(s, seed):
        room, subject = rooms[plan.room_index], subjects[plan.subject_index]
        take = _Take(plan, s, room, subject)
        centres = np.concatenate(
            [
                np.stack([st.hand_joints[side].mean(0) for side in SIDES])
                for st in (take.state(float(t)) for t in np.arange(0.0, take.duration, 1.0 / s.fps))
            ]
        )  # (2T, 3) m
        counts = {}
        for k, mount in enumerate(room.cameras):
            cam = room_camera(mount, s.room_width, s.room_height, np.random.default_rng([room.seed, 7, room.layout, k]))
            uv, valid = cam.project(centres, return_valid=True)
            inside = valid & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
            d = np.linalg.norm(centres - cam.center, axis=1)[inside]
            counts[mount.name] = [int(((d >= lo) & (d < hi)).sum()) for _, lo, hi in DISTANCE_BINS]
        rendered = [m.name for m in room.cameras[: s.n_room_cameras]]
        takes.append(
            {
                "take": plan.take_id,
                "room": room.name,
                "activities": list(plan.activities),
                "split": splits[subject.subject_id],
                "rendered": rendered,
                "counts": counts,
            }
        )
        print(
            plan.take_id,
            room.name,
            splits[subject.subject_id],
            plan.activities,
            [counts[m] for m in rendered],
            flush=True,
        )
    out: dict = {"takes": takes}
    for group in ("test", "all"):
        tot = np.zeros(len(DISTANCE_BINS))
        for t in takes:
            if group == "all" or t["split"] == group:
                tot += np.sum([t["counts"][m] for m in t["rendered"]], axis=0)
        out[f"{group}_share"] = {name: float(v / max(tot.sum(), 1)) for (name, _, _), v in zip(DISTANCE_BINS, tot)}
        print(group, {k: round(v, 3) for k, v in out[f"{group}_share"].items()}, f"({int(tot.sum())} hand-frames)")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    result = count_bins(a.params, a.overrides)
    if a.out:
        a.out.write_text(json.dumps(result, indent=1))
