"""How many different finger articulations the perception corpus holds, with the scripts'
fingers (``hand_poses: task``) and with the broad prior (``broad``, :mod:`reach.synth.hand_prior`).

The corpus takes (``params.yaml: pretrain.corpus``, seed ``pretrain.seed``) are simulated, not
rendered: the same motion :class:`reach.synth.twin._Take` renders, sampled at the cameras'
``fps`` over the whole recorded take (strobe lead-in and lead-out included). Per setting:

- ``hand_frames``: both hands of every sampled frame (left hands mirrored onto the right);
- ``distinct``: articulations at least ``--radius-deg`` apart, counted by greedy leader
  clustering (a frame joins the first leader within the radius of the per-joint RMS
  axis-angle distance, else becomes one): how many *different* hands a model is shown;
- ``distinct_per_take``: its mean over takes and hands;
- ``spread_deg``: the per-joint RMS distance from the corpus mean, averaged over the 15 joints.

Usage: ``python bench/corpus_articulation.py --out bench/results/corpus_articulation.json``
(``--takes N`` simulates the first N takes only). Takes a few minutes on one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from reach.body.hand import mirror_pose
from reach.params import load_params
from reach.synth import twin
from reach.synth.people import make_subjects


def leaders(poses: np.ndarray, radius_rad: float) -> int:
    """Greedy leader clustering of ``poses (N, 15, 3)`` axis-angle at ``radius_rad`` (per-joint RMS)."""
    lead: list[np.ndarray] = []
    for p in poses:
        if lead:
            d = np.sqrt(np.mean(np.sum((np.stack(lead) - p) ** 2, -1), -1))
            if d.min() < radius_rad:
                continue
        lead.append(p)
    return len(lead)


def simulate(cfg, seed: int, n_takes: int | None, hand_poses: str, radius_rad: float) -> dict:
    c = dataclasses.replace(cfg, hand_poses=hand_poses)
    plans = twin.plan_takes(c, seed)[:n_takes]
    rooms = twin._rooms(c, seed)
    subjects = make_subjects(c.n_subjects, seed)
    per_take, everything = [], []
    for plan in tqdm(plans, desc=hand_poses, unit="take"):
        take = twin._Take(plan, c, rooms[plan.room_index], subjects[plan.subject_index])
        rows = np.arange(0, len(take.grid), twin.SIM_OVERSAMPLE)
        for side in twin.SIDES:
            pose = take.motion.hands[side].hand_pose[rows]
            pose = (mirror_pose(pose) if side == "left" else pose).reshape(-1, 15, 3)
            per_take.append(leaders(pose, radius_rad))
            everything.append(pose)
    allp = np.concatenate(everything)
    spread = np.sqrt(np.mean(np.sum((allp - allp.mean(0)) ** 2, -1), 0))
    return {
        "takes": len(plans),
        "hand_frames": len(allp),
        "distinct": leaders(allp, radius_rad),
        "distinct_per_take": float(np.mean(per_take)),
        "spread_deg": float(np.rad2deg(spread.mean())),
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--takes", type=int, default=None, help="simulate the first N takes only")
    ap.add_argument("--radius-deg", type=float, default=10.0)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    p = load_params(a.params).pretrain
    t0 = time.perf_counter()
    r = np.deg2rad(a.radius_deg)
    res: dict = {"radius_deg": a.radius_deg, "seed": p.seed}
    for mode in ("task", "broad"):
        res.update({f"{mode}_{k}": v for k, v in simulate(p.corpus, p.seed, a.takes, mode, r).items()})
    res["seconds"] = time.perf_counter() - t0
    print(json.dumps(res, indent=1))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    return res


if __name__ == "__main__":
    main()
