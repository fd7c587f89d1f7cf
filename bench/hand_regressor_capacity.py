"""Can the hand regressor fit the articulation at all? Train it on the chest crops of a few takes
and score it on those same crops, against the mean pose of those crops' labels.

A PA-MPJPE far below the mean pose's here, next to one at the mean pose on held-out people
(``models/perception/hand_regressor.card.json``), says the network memorises the articulation
rather than generalising it (docs/findings.md, "pretrained perception").

    python bench/hand_regressor_capacity.py --captures pipeline/captures --truth pipeline/truth \
        --takes 3 --steps 400 --out bench/results/hand_regressor_capacity.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from reach.io.capture import find_captures, load_capture
from reach.perception import hand_data as hd
from reach.perception import hand_regressor as hr


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--takes", type=int, default=3)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--out", type=Path, default=Path("bench/results/hand_regressor_capacity.json"))
    args = ap.parse_args()
    takes = find_captures(args.captures)[: args.takes]
    splits = {load_capture(t).subject.subject_id: "train" for t in takes}
    cfg = hd.HandDataConfig(crop_size=64, view_scale=1.25, include_room=False)
    samples = hd.build_hand_samples([(t, args.truth / t.name) for t in takes], splits, ("train",), cfg, 0)
    t0 = time.perf_counter()
    model, _ = hr.train_hand_regressor(
        samples,
        samples,
        hr.HandRegressorConfig(),
        steps=args.steps,
        batch=32,
        lr=1e-3,
        seed=0,
        threads=1,
        room_fraction=0.0,
        eval_every=10**9,
    )
    result = {
        "takes": len(takes),
        "crops": len(samples),
        "steps": args.steps,
        "seconds": round(time.perf_counter() - t0, 1),
        **hr.evaluate_hand_regressor(model, samples),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
