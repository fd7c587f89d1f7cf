"""How far the hand keypoints lie from the twin's MANO wrists, for the ratio choices of
docs/findings.md: fixed ratios, the pooled choice of ``reach annotate-hands``, and each take's
and hand's own choice (from the curves ``pipeline/annotations/hand_ratio.json`` keeps).

Run from the repository root after ``dvc repro``:
    python docs/analysis/hand_keypoint_ratios.py
Prints medians (mm) over every frame whose elbow and wrist were triangulated, for all takes and
for the test split's takes (``pipeline/tokens/manifest.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reach.annotate.hand_keypoint import ELBOW, WRIST
from reach.io.shards import read_arrays
from reach.synth.truth import interp_at, reference_to_true_time

PIPELINE = Path("pipeline")


def forearms() -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per (take, side): triangulated elbow and wrist (Q, 3) and the truth's MANO wrist (Q, 3)."""
    out = {}
    for take_dir in sorted((PIPELINE / "captures").iterdir()):
        take = take_dir.name
        clocks = json.loads((PIPELINE / "truth" / take / "clocks.json").read_text())
        model = json.loads((PIPELINE / "sync" / take / "time_model.json").read_text())
        J = read_arrays(PIPELINE / "triangulate" / take / "joints")
        hands = read_arrays(PIPELINE / "truth" / take / "hands")
        t = reference_to_true_time(clocks, model["reference"], J["time_ref"])
        for side in ("left", "right"):
            truth = interp_at(hands["time"], hands[f"{side}_joints"], t)[:, 0]
            out[take, side] = J["joints"][:, ELBOW[side]], J["joints"][:, WRIST[side]], truth
    return out


def median_errors(arms, ratio_of, test_takes) -> tuple[float, float]:
    every, test = [], []
    for (take, side), (elbow, wrist, truth) in arms.items():
        d = 1000 * np.linalg.norm(elbow + ratio_of(take, side) * (wrist - elbow) - truth, axis=-1)
        d = d[np.isfinite(d)]
        every += list(d)
        if take in test_takes:
            test += list(d)
    return float(np.median(every)), float(np.median(test)) if test else float("nan")


def main() -> None:
    chosen = json.loads((PIPELINE / "annotations" / "hand_ratio.json").read_text())
    splits = json.loads((PIPELINE / "tokens" / "manifest.json").read_text())["splits"]
    subject = {d.name: json.loads((d / "take.json").read_text())["subject_id"] for d in (PIPELINE / "captures").iterdir()}
    test_takes = {t for t, s in subject.items() if splits.get(s) == "test"}
    arms = forearms()
    print("ratio choice                          all takes   test takes (median mm)")
    for r in (0.8, 0.9, 1.0):
        print(f"fixed {r:.2f}                            {'%9.1f   %9.1f' % median_errors(arms, lambda t, s: r, test_takes)}")
    print(f"pooled (annotate-hands: {chosen['ratio']:.2f})          "
          f"{'%9.1f   %9.1f' % median_errors(arms, lambda t, s: chosen['ratio'], test_takes)}")
    def own(take: str, side: str) -> float:
        return chosen["takes"][take][side]["ratio"]

    print(f"each take's and hand's own            {'%9.1f   %9.1f' % median_errors(arms, own, test_takes)}")


if __name__ == "__main__":
    main()
