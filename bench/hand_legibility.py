"""Does MediaPipe Hands find the twin's chest-view hands, by hand surface and imaging?

Usage: python bench/hand_legibility.py [--params params.yaml] [--takes 10]
       [--times 0.8,1.6,2.4,3.2] [--surfaces capsules,mesh] [--imaging 384,768:0.8,native,blur1.6]
       [--out F.json] [--panel F.png]

Needs the ``mediapipe`` extra (as ``bench/realism.py``). For the first ``--takes`` takes of the
twin of ``--params`` (``synth``), at each of ``--times`` (s), each chest camera and each hand whose
joints all project into the lens: the virtual pinhole view that ``bench/realism.py`` aims at the
hand (2.5x its box in a 384² fisheye frame, 256² px) is ray-cast directly, not resampled from a
rendered fisheye frame, which isolates how the hand is drawn from how the frame is sampled:

- ``S`` (an integer): at the pixel count that view spans in an S² chest frame, bilinearly
  upsampled to 256² (what cropping an S² frame gives; ``384`` is the twin's);
- ``S:sigma``: the same after a Gaussian point-spread function of ``sigma`` px at that
  resolution (optics and demosaicing soften a real camera's edges; the twin's are aliased);
- ``native``: at 256² itself (an unboundedly sharp chest camera); ``blurX``: native, then a
  Gaussian of X crop px.

A hand counts where at least 1500 of the 256² view's pixels are its label (about 100 px of a
384² frame). Detection as ``bench/realism.py``: ``static_image_mode``, two hands, confidence
0.5, a returned hand whose landmarks' centroid lies in the true box enlarged 1.5x and not nearer
the other hand; its error is the mean landmark distance (crop px). Prints and writes, per
surface and imaging, the hands tried, the share MediaPipe returned any hand (``raw``), the
detection rate and the median error; ``--panel`` saves eight example views per row.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.params import load_params
from reach.perception.crops import chest_hand_view
from reach.render.post import to_uint8_bgr
from reach.render.raycast import render
from reach.render.scene import Label, Scene
from reach.synth.assemble import chest_camera
from reach.synth.people import make_subjects
from reach.synth.twin import SIDES, _rooms, _Take, plan_takes

sys.path.insert(0, str(Path(__file__).resolve().parent))
import realism  # the detection rule and its constants

MIN_VIEW_PX = 1500  # hand label pixels in the 256² view for a hand to count
REFERENCE_SIZE = 384  # the chest frame size whose crop geometry the views reproduce


def view_pixels(imaging: str, box_side: float) -> int:
    """Side (px) at which the view is ray-cast for an imaging mode (box side in 384² px)."""
    if imaging == "native" or imaging.startswith("blur"):
        return realism.CROP
    size = int(imaging.split(":")[0])
    return int(min(realism.CROP, max(8, round(realism.HAND_FOV_SCALE * box_side * size / REFERENCE_SIZE))))


def finish(image: np.ndarray, imaging: str) -> np.ndarray:
    """The cast view (BGR, n²) as a 256² crop under the imaging mode."""
    if imaging.startswith("blur"):
        return cv2.GaussianBlur(image, (0, 0), float(imaging[4:]))
    if ":" in imaging:
        image = cv2.GaussianBlur(image, (0, 0), float(imaging.split(":")[1]))
    if image.shape[0] != realism.CROP:
        image = cv2.resize(image, (realism.CROP, realism.CROP), interpolation=cv2.INTER_LINEAR)
    return image


def detect(hands_model, rgb: np.ndarray, truth: np.ndarray, other: np.ndarray) -> tuple[bool, bool, float]:
    """(any hand returned, this hand detected, its mean landmark error px) under realism's rule."""
    res = hands_model.process(rgb)
    found = realism.match_hand(res, truth, other)
    return bool(res.multi_hand_landmarks), found is not None, float("nan") if found is None else found["err"]


def run(params: Path, takes: int, times: list[float], surfaces: list[str], imaging: list[str], panel: Path | None):
    mp = realism.import_mediapipe()
    hands_model = mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=2, min_detection_confidence=0.5)
    p = load_params(params)
    seed = p.base.seed
    rows: dict[tuple[str, str], list[tuple[bool, bool, float]]] = {(s, m): [] for s in surfaces for m in imaging}
    examples: dict[tuple[str, str], list[np.ndarray]] = {}
    for plan in plan_takes(p.synth, seed)[:takes]:
        room = _rooms(p.synth, seed)[plan.room_index]
        subject = make_subjects(p.synth.n_subjects, seed)[plan.subject_index]
        by_surface = {s: _Take(plan, dataclasses.replace(p.synth, hands=s), room, subject) for s in surfaces}
        for t in times:
            states = {s: take.state(t) for s, take in by_surface.items()}
            first = states[surfaces[0]]
            for chest in SIDES:
                pose = first.chest[chest]
                cam = chest_camera(REFERENCE_SIZE, p.synth.chest_fov_deg, pose[:3, :3], pose[:3, 3])
                for side in SIDES:
                    joints, other_joints = first.hand_joints[side], first.hand_joints[realism._OTHER[side]]
                    uv = np.asarray(cam.project(joints), float)
                    if not np.all(np.isfinite(uv)):
                        continue
                    box = realism._box(uv)
                    try:
                        view = chest_hand_view(cam, box, realism.CROP, scale=realism.HAND_FOV_SCALE)
                    except ValueError:
                        continue
                    truth = view.project_cam(cam.world_to_cam(joints))[realism.CANONICAL_TO_OPENPOSE]
                    other = view.project_cam(cam.world_to_cam(other_joints)).mean(0)
                    box_side = max(box[2] - box[0], box[3] - box[1])
                    label = int(Label.LEFT_HAND if side == "left" else Label.RIGHT_HAND)
                    for surface, st in states.items():
                        take = by_surface[surface]
                        scene = Scene(
                            [*take.static.primitives, *st.scene.primitives],
                            lights=take.static.lights,
                            ambient=take.static.ambient,
                        )
                        for mode in imaging:
                            n = view_pixels(mode, box_side)
                            grid = (np.arange(n) + 0.5) * realism.CROP / n - 0.5
                            dirs = view.rays_cam(np.stack(np.meshgrid(grid, grid), -1)) @ cam.R
                            res = render(scene, cam.center, dirs)
                            if (res.label == label).sum() * (realism.CROP / n) ** 2 < MIN_VIEW_PX:
                                continue
                            image = finish(to_uint8_bgr(res.color), mode)
                            rows[(surface, mode)].append(
                                detect(hands_model, np.ascontiguousarray(image[..., ::-1]), truth, other)
                            )
                            if panel is not None and len(examples.setdefault((surface, mode), [])) < 8:
                                examples[(surface, mode)].append(image)
    summary = {}
    for (surface, mode), got in rows.items():
        errors = [e for _, hit, e in got if hit]
        summary[f"{surface}@{mode}"] = {
            "hands": len(got),
            "raw": round(float(np.mean([r for r, _, _ in got])), 3) if got else -1,
            "detection_rate": round(float(np.mean([h for _, h, _ in got])), 3) if got else -1,
            "median_err_px": round(float(np.median(errors)), 1) if errors else -1,
        }
    if panel is not None and examples:
        blank = np.zeros((realism.CROP, realism.CROP, 3), np.uint8)
        strips = [np.hstack(ims + [blank] * (8 - len(ims))) for ims in examples.values()]
        cv2.imwrite(str(panel), np.vstack(strips))
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--takes", type=int, default=10)
    ap.add_argument("--times", default="0.8,1.6,2.4,3.2", help="seconds into each take")
    ap.add_argument("--surfaces", default="capsules,mesh", help="synth.hands values")
    ap.add_argument("--imaging", default="384,768:0.8,native,blur1.6", help="see the module docstring")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--panel", type=Path, default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    summary = run(
        a.params,
        a.takes,
        [float(x) for x in a.times.split(",")],
        a.surfaces.split(","),
        a.imaging.split(","),
        a.panel,
    )
    print("| surface @ imaging | hands | any hand | detected | median error (px) |\n|---|---:|---:|---:|---:|")
    for key, row in summary.items():
        print(f"| {key} | {row['hands']} | {row['raw']} | {row['detection_rate']} | {row['median_err_px']} |")
    if a.out is not None:
        a.out.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
