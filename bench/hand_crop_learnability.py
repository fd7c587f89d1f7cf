"""Can the hand regressor learn articulation that transfers to new people, by how the chest
crops are imaged? Trained on the twin's training subjects, scored on its held-out ones.

Usage: python bench/hand_crop_learnability.py [--captures pipeline/captures] [--truth pipeline/truth]
       [--params params.yaml] [--every 0.05] [--steps 3000] [--imaging 384,native3]
       [--backbones vit,cnn] [--dropout 0] [--cache F.pkl] [--out F.json] [--panel F.png]

The shipped regressor's articulation barely leaves its prior on new people (0.93× on the twin's
held-out chest crops, ``reports/metrics/perception.json``). This separates the imaging from the
corpus: for every ``--every`` s of each take, each chest camera and each hand the twin's truth
says is visible, the 64² chest-crop view of the pipeline (``reach.perception.crops.chest_hand_view``
around the jittered hand box, as ``reach.perception.hand_data`` cuts it) is ray-cast directly
under each imaging mode:

- ``S`` (an integer): at the pixel count the view spans in an S² chest frame (its side: the
  jittered box's × ``view_scale``), one ray per pixel centre, bilinearly resampled to 64²
  (``384``: the twin's chest frames);
- ``nativeK``: at 64² itself with K×K rays per pixel averaged (an anti-aliased 64-px crop).

A fresh ``HandRegressor`` (the shipped config, with each of ``--backbones``) is trained per mode
on the training subjects' crops (``--steps``, batch 32) and scored on the validation and test
subjects': PA-MPJPE against the prior (the training labels' mean pose on the same crops) and the
median orientation error.
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
import zlib
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.io.capture import find_captures, load_capture
from reach.params import load_params
from reach.perception import hand_data as hd
from reach.perception import hand_regressor as hr
from reach.perception.crops import chest_hand_view
from reach.render.post import to_uint8_bgr
from reach.render.raycast import render
from reach.render.scene import Scene
from reach.split import assign_splits
from reach.synth.assemble import chest_camera
from reach.synth.people import make_subjects
from reach.synth.twin import SIDES, _rooms, _Take, plan_takes

SIZE = 64  # the regressor's input (HandRegressorConfig().input_size)


def cast(scene: Scene, cam, view, mode: str, span_px: float) -> np.ndarray:
    """The view under one imaging mode, as a 64² BGR crop; ``span_px``: the pixels its side
    spans in the 384² chest frame."""
    if mode.startswith("native"):
        k = int(mode[6:])
        sub = (np.arange(SIZE * k) + 0.5) / k - 0.5  # k×k sample centres per pixel
        dirs = view.rays_cam(np.stack(np.meshgrid(sub, sub), -1)) @ cam.R
        color = render(scene, cam.center, dirs).color.reshape(SIZE, k, SIZE, k, 3).mean((1, 3))
        return to_uint8_bgr(color)
    frame = int(mode)
    n = int(min(SIZE, max(8, round(span_px * frame / 384))))
    grid = (np.arange(n) + 0.5) * SIZE / n - 0.5
    dirs = view.rays_cam(np.stack(np.meshgrid(grid, grid), -1)) @ cam.R
    image = to_uint8_bgr(render(scene, cam.center, dirs).color)
    return cv2.resize(image, (SIZE, SIZE), interpolation=cv2.INTER_LINEAR) if n != SIZE else image


def samples(captures: Path, truth: Path, params, every: float, modes: list[str], split_of: dict) -> dict:
    """Per split (``train`` / ``heldout``) and mode: the target rows with their crops."""
    p = params
    cfg = hd.HandDataConfig()
    plans = {pl.take_id: pl for pl in plan_takes(p.synth, p.base.seed)}
    rooms, people = _rooms(p.synth, p.base.seed), make_subjects(p.synth.n_subjects, p.base.seed)
    out: dict = {(s, m): [] for s in ("train", "heldout") for m in modes}
    for take_dir in find_captures(captures):
        take_id = take_dir.name
        plan = plans[take_id]
        subject = people[plan.subject_index]
        split = "train" if split_of[subject.subject_id] == "train" else "heldout"
        synth = _Take(plan, p.synth, rooms[plan.room_index], subject)
        truth_take = hd._Take(take_dir, truth / take_id)
        rng = np.random.default_rng([0, zlib.crc32(take_id.encode())])
        t_lo, t_hi = float(truth_take.hands["time"][0]), float(truth_take.hands["time"][-1])
        for t in np.arange(t_lo + every, t_hi - every, every):
            st = synth.state(float(t))
            scene = Scene(
                [*synth.static.primitives, *st.scene.primitives],
                lights=synth.static.lights,
                ambient=synth.static.ambient,
            )
            for chest in SIDES:
                pose = st.chest[chest]
                cam = chest_camera(p.synth.chest_size, p.synth.chest_fov_deg, pose[:3, :3], pose[:3, 3])
                for side in SIDES:
                    hand = truth_take.hand_at(side, float(t))
                    if np.abs(hand["joints"] - st.hand_joints[side]).max() > 1e-3:
                        raise RuntimeError(f"{take_id} t={t:.2f}: the truth's hand is not the rendered one")
                    uv, valid = cam.project(hand["joints"], return_valid=True)
                    if not (np.all(valid) and np.all(cam.in_image(uv))):
                        continue
                    box = hd.jitter_box(hd.hand_box(uv, cfg.box_margin), rng, cfg.jitter_center, cfg.jitter_scale)
                    try:
                        view = chest_hand_view(cam, box, SIZE, cfg.view_scale)
                    except ValueError:
                        continue
                    row = {
                        "is_left": side == "left",
                        "source": 0,
                        "camera": f"chest_{chest}",
                        "frame": 0,
                        "subject": subject.subject_id,
                        "take": take_id,
                        "hand_length_m": subject.hand_length_m,
                        "hand_width_m": subject.hand_width_m,
                        **hd._target_row(hand, cam, view, SIZE),
                    }
                    span = cfg.view_scale * float(max(box[2] - box[0], box[3] - box[1]))
                    for m in modes:
                        out[(split, m)].append({**row, "crop": cast(scene, cam, view, m, span)})
        print(take_id, split, len(out[(split, modes[0])]), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--every", type=float, default=0.05)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--imaging", default="384,native3")
    ap.add_argument("--backbones", default="vit,cnn")
    ap.add_argument("--dropout", type=float, default=0.0, help="HandRegressorConfig.dropout")
    ap.add_argument("--cache", type=Path, default=None, help="keep the rendered crops here for the next run")
    ap.add_argument("--out", type=Path, default=Path("bench/results/hand_crop_learnability.json"))
    ap.add_argument("--panel", type=Path, default=None)
    a = ap.parse_args()
    torch.set_num_threads(2)
    p = load_params(a.params)
    modes = a.imaging.split(",")
    subjects = [load_capture(d).subject.subject_id for d in find_captures(a.captures)]
    split_of = assign_splits(subjects, p.split.n_val, p.split.n_test, method=p.split.method, seed=p.base.seed)
    t0 = time.perf_counter()
    if a.cache is not None and a.cache.is_file():
        rows = pickle.loads(a.cache.read_bytes())
    else:
        rows = samples(a.captures, a.truth, p, a.every, modes, split_of)
        if a.cache is not None:
            a.cache.write_bytes(pickle.dumps(rows))
    render_s = time.perf_counter() - t0
    result = {"every_s": a.every, "steps": a.steps, "render_s": round(render_s, 1)}
    for m in modes:
        train, held = hd._from_rows(rows[("train", m)], SIZE), hd._from_rows(rows[("heldout", m)], SIZE)
        for backbone in a.backbones.split(","):
            t1 = time.perf_counter()
            model, _ = hr.train_hand_regressor(
                train,
                held,
                hr.HandRegressorConfig(backbone=backbone, dropout=a.dropout),
                steps=a.steps,
                batch=32,
                lr=1e-3,
                seed=0,
                threads=2,
                room_fraction=0.0,
                eval_every=10**9,
            )
            scores = hr.evaluate_hand_regressor(model, held)
            fit = hr.evaluate_hand_regressor(model, train)
            key = f"{m}@{backbone}"
            result[key] = {
                "train_crops": len(train),
                "heldout_crops": len(held),
                "train_s": round(time.perf_counter() - t1, 1),
                "heldout_pa_mpjpe_mm": scores["pa_mpjpe_chest_mm"],
                "heldout_prior_pa_mpjpe_mm": scores["pa_mpjpe_prior_chest_mm"],
                "heldout_ratio": scores["pa_mpjpe_chest_mm"] / scores["pa_mpjpe_prior_chest_mm"],
                "heldout_orient_median_deg": scores["orient_err_chest_median_deg"],
                "train_pa_mpjpe_mm": fit["pa_mpjpe_chest_mm"],
                "train_prior_pa_mpjpe_mm": fit["pa_mpjpe_prior_chest_mm"],
            }
            print(key, json.dumps(result[key]), flush=True)
    if a.panel is not None:
        strips = [
            np.hstack([r["crop"] for r in rows[("heldout", m)][:: max(1, len(rows[("heldout", m)]) // 12)][:12]])
            for m in modes
        ]
        cv2.imwrite(str(a.panel), cv2.resize(np.vstack(strips), None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
