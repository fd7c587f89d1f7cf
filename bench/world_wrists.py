"""Where REACH-Net's world wrists go wrong, per test take, against the twin's truth.

Usage: python bench/world_wrists.py [--checkpoint pipeline/train/s2/model.pt]
       [--tokens pipeline/tokens] [--truth pipeline/truth] [--sync pipeline/sync]
       [--split test] [--params params.yaml] [--out F.json]

For each take of the split, the model run as the evaluation runs it (:func:`reach.prediction.
eval_cameras`, ``evaluate.n_cameras`` views) and, in mm or degrees, medians over its hands ×
frames:

* ``world_mm``: the world wrist (:func:`reach.models.reach_net.world_wrists`) from the truth;
* ``labels_mm``: the tokens' labels (the annotation's triangulated hand keypoints) from the truth
  (what the model learnt from, and what the pretrained-perception issue asks it to beat);
* over the views that see the person: ``view_direction_deg``, the angle at the camera between
  the view's own wrist estimate ``T_n`` and the true wrist; ``token_ray_deg``, the same for the
  token's ray (the hand crop's centre, the model's input); ``view_lateral_mm``, the former as a
  distance at the true wrist's depth; ``view_depth_error``, ``| |T_n| / |true| − 1 |``;
  ``other_hand_share``, the share of views whose token ray is nearer the other true wrist.

The orientation of the same predictions: ``orientation_deg`` (world, from the truth) and, on the
same frames, ``labels_orientation_deg``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from reach.artifacts.sync import read_time_model
from reach.geometry.rotations import axis_angle_to_matrix
from reach.metrics import global_orientation_error
from reach.models.reach_net import world_wrists
from reach.models.registry import load_model
from reach.params import load_params
from reach.prediction import eval_cameras
from reach.tokens.dataset import load_tokens, take_batch
from reach.tokens.labels import labels_from_truth


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle ``(...)`` between the vectors ``a, b (..., 3)``."""
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@torch.no_grad()
def take_report(net, take, truth: Path, sync: Path, n_cameras: int) -> dict[str, float]:
    """One take's medians (module docstring)."""
    gt = labels_from_truth(truth, take.take, read_time_model(sync, take.take)["reference"], take.time_ref)
    batch = take_batch(take, np.arange(take.n_frames), eval_cameras(take, n_cameras))
    out, _ = net(batch)
    true = gt["label_joints"][:, :, 0]  # (F, 2, 3) world m
    world = world_wrists(out, batch)[0].double().numpy()
    labelled = take.labels["label_valid"].numpy().astype(bool)
    labels = take.labels["label_joints"][:, :, 0].double().numpy()
    R, t = batch["cam_R"][0].double().numpy(), batch["cam_t"][0].double().numpy()  # (F, N, 3, 3), (F, N, 3)
    seen = batch["view_ok"][0].numpy().astype(bool)[:, :, None].repeat(2, 2)  # (F, N, 2)
    true_cam = np.einsum("fnij,fhj->fnhi", R, true) + t[:, :, None]  # (F, N, 2, 3)
    T = out["T_view"][0].double().numpy()
    ray = np.einsum("fnij,fnhj->fnhi", R, batch["ray"][0].double().numpy())
    direction = _angle_deg(T, true_cam)[seen]
    ray_err, ray_other = _angle_deg(ray, true_cam)[seen], _angle_deg(ray, true_cam[:, :, ::-1])[seen]
    depth = np.linalg.norm(true_cam, axis=-1)[seen]
    O_true = axis_angle_to_matrix(torch.as_tensor(gt["label_global_orient"])).numpy()
    O_lab = axis_angle_to_matrix(take.labels["label_global_orient"].double()).numpy()
    O_pred = out["O_world"][0].double().numpy()
    med = lambda x: float(np.nanmedian(x))
    return {
        "world_mm": med(1000 * np.linalg.norm(world - true, axis=-1)),
        "labels_mm": med(1000 * np.linalg.norm(labels - true, axis=-1)[labelled]),
        "view_direction_deg": med(direction),
        "token_ray_deg": med(ray_err),
        "view_lateral_mm": med(1000 * depth * np.radians(direction)),
        "view_depth_error": med(np.abs(np.linalg.norm(T, axis=-1)[seen] / depth - 1)),
        "other_hand_share": float((ray_other < ray_err).mean()),
        "orientation_deg": med(global_orientation_error(O_pred.reshape(-1, 3, 3), O_true.reshape(-1, 3, 3))),
        "labels_orientation_deg": med(global_orientation_error(O_lab[labelled], O_true[labelled])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", type=Path, default=Path("pipeline/train/s2/model.pt"))
    ap.add_argument("--tokens", type=Path, default=Path("pipeline/tokens"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--sync", type=Path, default=Path("pipeline/sync"))
    ap.add_argument("--split", default="test")
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--out", type=Path, default=Path("bench/results/world_wrists.json"))
    args = ap.parse_args()
    net, _, _ = load_model(args.checkpoint)
    net.eval()
    n_cameras = load_params(args.params).evaluate.n_cameras
    takes = load_tokens(args.tokens, (args.split,))
    result = {t.take: take_report(net, t, args.truth, args.sync, n_cameras) for t in takes}
    keys = list(next(iter(result.values())))
    print("| take | " + " | ".join(keys) + " |\n|---|" + "---:|" * len(keys))
    for take, r in result.items():
        print(f"| {take} | " + " | ".join(f"{r[k]:.3g}" for k in keys) + " |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"checkpoint": str(args.checkpoint), "split": args.split, "n_cameras": n_cameras}
    args.out.write_text(json.dumps({**meta, "takes": result}, indent=2) + "\n")


if __name__ == "__main__":
    main()
