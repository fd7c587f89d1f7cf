"""Which of REACH-Net's inputs carries the hand articulation to people it never saw: a linear
probe per input, scored as the evaluation scores the models.

Usage: python bench/token_probes.py [--tokens pipeline/tokens] [--captures pipeline/captures]
       [--truth pipeline/truth] [--sync pipeline/sync] [--params params.yaml] [--out F.json]

For each input of the tokens (``hand_feat``: the pretrained hand regressor's features of the
view's crop of that hand; ``body_roi``: the body features ROI-aligned at the 17 keypoints;
``body_kp``: the keypoints relative to the person box; and all three together), a ridge
regression per hand from the input of one view to that hand's label θ, fitted on the training
split's labelled views (the inputs standardised; the ridge weight chosen on the validation
split against its labels, from 10⁰ … 10⁷). On the test split, each frame's θ is the mean of the
probe's over the views the models see (:func:`reach.prediction.eval_cameras`) that see the
person (the training labels' mean where none does), posed with the mean pose's β and world
orientation, and scored by :func:`reach.evaluation.score_take` against the truth: PA-MPJPE and
joint angles beside the mean pose's (the probe with a zero weight), Welch's one-tailed p of
the probe's per-clip PA-MPJPE being below the mean pose's (``evaluate.clip_s`` clips), and the
probe's fit on the training split against its labels (mean |Δθ|, deg; the mean pose's too).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from reach.evaluation import per_clip, score_take
from reach.params import load_params
from reach.prediction import Predictions, eval_cameras, mean_pose_model
from reach.stats import welch_one_tailed
from reach.tokens.dataset import TakeTokens, load_tokens

INPUTS = {
    "hand_feat": ("hand_feat",),
    "body_roi": ("body_roi",),
    "body_kp": ("body_kp",),
    "all": ("hand_feat", "body_roi", "body_kp"),
}
ALPHAS = tuple(10.0**k for k in range(8))


def view_inputs(take: TakeTokens, keys: tuple[str, ...], hand: int) -> np.ndarray:
    """``(F, C, D)`` the per-view input of ``hand`` (the hand's own features; the body's for both;
    ``D = 0`` without ``keys``)."""
    parts = [np.zeros((take.n_frames, len(take.cameras), 0))]
    for k in keys:
        v = take.views[k].double().numpy()
        v = v[:, :, hand] if k == "hand_feat" else v
        parts.append(v.reshape(*v.shape[:2], -1))
    return np.concatenate(parts, -1)


def labelled_views(takes: list[TakeTokens], keys: tuple[str, ...], hand: int) -> tuple[np.ndarray, np.ndarray]:
    """``X (M, D)``, ``θ (M, 45)`` over the views that see the person in the frames where the hand
    has a label."""
    X, Y = [], []
    for t in takes:
        x = view_inputs(t, keys, hand)
        ok = t.views["view_ok"].numpy().astype(bool) & t.labels["label_valid"].numpy()[:, hand, None].astype(bool)
        f, c = np.nonzero(ok)
        X.append(x[f, c])
        Y.append(t.labels["label_hand_pose"].double().numpy()[f, hand])
    return np.concatenate(X), np.concatenate(Y)


class Ridge:
    """Ridge regression on standardised inputs, intercept unpenalised."""

    def __init__(self, X: np.ndarray, Y: np.ndarray, alpha: float):
        self.mu, self.sd = X.mean(0), X.std(0) + 1e-8
        Z = (X - self.mu) / self.sd
        self.y0 = Y.mean(0)
        self.W = np.linalg.solve(Z.T @ Z + alpha * np.eye(Z.shape[1]), Z.T @ (Y - self.y0))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.y0 + ((X - self.mu) / self.sd) @ self.W


def take_pose(probe: Ridge, take: TakeTokens, keys: tuple[str, ...], hand: int, cameras: np.ndarray, mean: np.ndarray):
    """``(F, 45)`` θ of one hand: the probe's mean over ``cameras`` that see the person."""
    x = view_inputs(take, keys, hand)[:, cameras]
    ok = take.views["view_ok"].numpy().astype(bool)[:, cameras]
    pred = probe(x.reshape(-1, x.shape[-1])).reshape(*x.shape[:2], -1)
    n = ok.sum(1, keepdims=True)
    return np.where(n > 0, (pred * ok[..., None]).sum(1) / np.maximum(n, 1), mean)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tokens", type=Path, default=Path("pipeline/tokens"))
    ap.add_argument("--captures", type=Path, default=Path("pipeline/captures"))
    ap.add_argument("--truth", type=Path, default=Path("pipeline/truth"))
    ap.add_argument("--sync", type=Path, default=Path("pipeline/sync"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--out", type=Path, default=Path("bench/results/token_probes.json"))
    args = ap.parse_args()
    cfg = load_params(args.params)
    n_cameras = cfg.evaluate.n_cameras
    train, val, test = (load_tokens(args.tokens, (s,)) for s in ("train", "val", "test"))
    mean = mean_pose_model(train)
    result: dict[str, dict] = {}
    clips: dict[str, np.ndarray] = {}
    for name, keys in {"mean_pose": (), **INPUTS}.items():
        poses = {t.take: np.broadcast_to(mean["hand_pose"], (t.n_frames, 2, 45)).copy() for t in test}
        chosen, fit_deg = [], []
        for h in range(2):
            X, Y = labelled_views(train, keys, h)
            if not keys:
                fit_deg.append(float(np.degrees(np.abs(mean["hand_pose"][h] - Y)).mean()))
                continue
            Xv, Yv = labelled_views(val, keys, h)
            scored = [(float(np.degrees(np.abs(Ridge(X, Y, a)(Xv) - Yv)).mean()), a) for a in ALPHAS]
            _, alpha = min(scored)
            probe = Ridge(X, Y, alpha)
            chosen.append(alpha)
            fit_deg.append(float(np.degrees(np.abs(probe(X) - Y)).mean()))
            for t in test:
                poses[t.take][:, h] = take_pose(probe, t, keys, h, eval_cameras(t, n_cameras), mean["hand_pose"][h])
        frames = []
        for t in test:
            F = t.n_frames
            pred = Predictions(
                hand_pose=poses[t.take],
                betas=np.broadcast_to(mean["betas"], (F, *mean["betas"].shape)).copy(),
                O_world=np.broadcast_to(mean["O_world"], (F, 2, 3, 3)).copy(),
                wrist=np.full((F, 2, 3), np.nan),
                cameras=eval_cameras(t, n_cameras).tolist(),
            )
            frames.append(score_take(pred, t, args.truth, args.sync, args.captures))
        df = pd.concat(frames)
        clips[name] = per_clip(df, cfg.evaluate.clip_s)["pa_mpjpe_mm"].to_numpy()
        result[name] = {
            "pa_mpjpe_mm": float(df["pa_mpjpe_mm"].mean()),
            "p_below_mean_pose": None if not keys else welch_one_tailed(clips[name], clips["mean_pose"])[1],
            "joint_angle_deg": float(df["joint_angle_deg"].mean()),
            "ridge_alpha": chosen,
            "train_fit_abs_deg": fit_deg,
        }
        print(
            f"{name:10s} PA-MPJPE {result[name]['pa_mpjpe_mm']:.2f} mm, joint angles "
            f"{result[name]['joint_angle_deg']:.2f} deg, p {result[name]['p_below_mean_pose']}, "
            f"alpha {chosen}, train |Δθ| {fit_deg}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"n_cameras": n_cameras, "inputs": result}, indent=2) + "\n")


if __name__ == "__main__":
    main()
