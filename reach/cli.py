"""The ``reach`` command line: one thin sub-command per pipeline stage, no logic of its own.

Each command reads ``params.yaml`` once (:func:`reach.params.load_params`), passes plain typed
values to a pure function, and turns the errors users can cause (a broken capture, a bad param)
into one line on stderr and exit status 1.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer
import yaml

from reach import paths
from reach.params import (
    MAPPING_SECTIONS,
    ParamsError,
    apply_profile,
    flatten,
    load_params,
    parse_params,
    read_yaml,
    to_plain,
)

app = typer.Typer(
    name="reach",
    help="REACH: hand pose estimation from room corners — pipeline stages (run them via `dvc repro`).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _main() -> None:
    """Stop cleanly on SIGTERM (dvc, CI and schedulers send it): the SystemExit it raises unwinds
    through the atomic writers, which then remove their temporary outputs. Stages log what they
    are doing (and how long it took) to stderr."""
    import logging
    import signal

    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s", stream=sys.stderr)


params_app = typer.Typer(help="Inspect and apply parameter profiles.", no_args_is_help=True)
app.add_typer(params_app, name="params")

ParamsOption = Annotated[Path, typer.Option("--params", help="The params file to read.")]


def user_errors(fn: Callable) -> Callable:
    """Turn the errors a user can cause into one line on stderr and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from reach.io.errors import FileFieldError
        from reach.split import SplitError

        try:
            return fn(*args, **kwargs)
        except (FileFieldError, ParamsError, SplitError, FileNotFoundError) as exc:
            typer.echo(f"reach {fn.__name__.replace('_', '-')}: error: {exc}", err=True)
            raise typer.Exit(1) from None

    return wrapper


ProfilesArgument = Annotated[
    list[Path],
    typer.Argument(help="Profiles applied in order, each replacing the sections it names, e.g. profiles/paper.yaml."),
]


def _with_profiles(params: Path, profiles: list[Path]):
    """``(mapping, validated Params)``: ``params`` with each profile applied in turn."""
    merged = read_yaml(params)
    for profile in profiles:
        merged = apply_profile(merged, read_yaml(profile), src=str(profile))
    return merged, parse_params(merged, src=" + ".join(map(str, [params, *profiles])))


@params_app.command("show")
@user_errors
def params_show(
    params: ParamsOption = Path("params.yaml"),
    profile: Annotated[
        list[Path] | None,
        typer.Option("--profile", help="Show the params with this profile applied (repeatable; nothing is written)."),
    ] = None,
) -> None:
    """Print the validated params, defaults filled in."""
    _, cfg = _with_profiles(params, profile or [])
    typer.echo(yaml.safe_dump(to_plain(cfg), sort_keys=False), nl=False)


@params_app.command("apply")
@user_errors
def params_apply(profiles: ProfilesArgument, params: ParamsOption = Path("params.yaml")) -> None:
    """Apply profiles to params.yaml (validated first; the file stays plain YAML)."""
    merged, _ = _with_profiles(params, profiles)
    from reach.io.atomic import atomic_file

    with atomic_file(params, "w") as fh:
        yaml.safe_dump(merged, fh, sort_keys=False)
    typer.echo(f"applied {', '.join(map(str, profiles))} to {params}")


@params_app.command("set-args")
@user_errors
def params_set_args(profiles: ProfilesArgument, params: ParamsOption = Path("params.yaml")) -> None:
    """Print profiles as `-S key=value` arguments for `dvc exp run` (the keys of every section they name)."""
    merged, _ = _with_profiles(params, profiles)
    owned = {name: merged[name] for profile in profiles for name in read_yaml(profile)}
    current = read_yaml(params)
    for name, section in owned.items():  # -S sets keys; it cannot remove an entry of a mapping section
        extra = sorted(set(current.get(name) or {}) - set(section or {})) if name in MAPPING_SECTIONS else []
        if extra:
            raise ParamsError(
                f"{params}: {name}.{extra[0]}: not in the profile, and `dvc exp run -S` cannot remove "
                f"it; use `reach params apply` instead"
            )
    stated = flatten(current)
    typer.echo(
        " ".join(
            f"-S {'' if key in stated else '++'}{key}={_override_value(value, key)}"
            for key, value in flatten(owned).items()
        )
    )


def _override_value(value, key: str) -> str:
    """A params value in the override grammar of `dvc exp run -S` (Hydra's), with no spaces, so
    that `$(reach params set-args …)` splits into whole arguments (``key``: for the error)."""
    import re

    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_override_value(v, key) for v in value) + "]"
    if re.fullmatch(r"[A-Za-z_/][\w./-]*", value) and value not in ("null", "true", "false"):
        return value
    if any(c.isspace() for c in value):
        raise ParamsError(
            f"{key}: {value!r} holds white space, which cannot pass through `$(reach params set-args …)`;"
            " use `reach params apply` instead"
        )
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


@app.command("check-capture")
@user_errors
def check_capture(
    take_dirs: Annotated[list[Path], typer.Argument(help="Take directories in the capture layout.")],
) -> None:
    """Validate take directories: schemas, units, rotations, marker ids, videos, frame counts."""
    from reach.io.capture import load_capture

    for take_dir in take_dirs:
        cap = load_capture(take_dir, check_videos=True)
        frames = {cam: info.frame_count for cam, info in (cap.room_video_info or {}).items()}
        typer.echo(
            f"{take_dir}: ok — take {cap.take.take_id}, room {cap.take.room_id}, "
            f"{len(frames)} room cameras ({', '.join(f'{c}: {n} frames' for c, n in frames.items())}), "
            f"{len(cap.chest_videos)} chest cameras, {len(cap.calibration.markers.corners)} markers"
        )


@app.command("synth")
@user_errors
def synth(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Where the takes go, in the capture layout.")] = paths.CAPTURES,
    truth: Annotated[Path, typer.Option(help="Where the ground truth goes (evaluation only).")] = paths.TRUTH,
    stats: Annotated[Path, typer.Option(help="Twin statistics (JSON metrics).")] = paths.REPORTS / "twin_stats.json",
    figure: Annotated[Path, typer.Option(help="Contact sheet of one take (PNG).")] = paths.FIGURES / "twin.png",
    workers: Annotated[int, typer.Option(min=1, max=64, help="Takes rendered in parallel.")] = 2,
) -> None:
    """Render the synthetic twin of the REACH capture: takes in the capture layout + ground truth."""
    from reach.synth.twin import run_synth

    cfg = load_params(params)
    run_synth(cfg.synth, cfg.base.seed, captures=captures, truth=truth, stats=stats, figure=figure, workers=workers)


@app.command("synth-arctic")
@user_errors
def synth_arctic(
    params: ParamsOption = Path("params.yaml"),
    out: Annotated[Path, typer.Option(help="Root of the ARCTIC-layout twin.")] = paths.ARCTIC,
) -> None:
    """Render a small twin in ARCTIC's on-disk layout (raw_seqs, meta/misc.json, images)."""
    from reach.synth.arctic import write_arctic_twin

    cfg = load_params(params)
    a = cfg.synth_arctic
    write_arctic_twin(
        out,
        n_subjects=a.n_subjects,
        seqs_per_subject=a.seqs_per_subject,
        n_frames=a.n_frames,
        width=a.width,
        height=a.height,
        seed=cfg.base.seed,
    )
    typer.echo(f"synth-arctic: {a.n_subjects * a.seqs_per_subject} sequences under {out}")


@app.command("sync")
@user_errors
def sync(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    out: Annotated[Path, typer.Option(help="Per take: time_model.json + the synchronised frame table.")] = paths.SYNC,
) -> None:
    """Strobe-synchronise every take's cameras against its first room camera."""
    from reach.annotate.sync import run_sync
    from reach.io.capture import find_captures

    cfg = load_params(params)
    summaries = run_sync(find_captures(captures), out, workers=cfg.sync.workers)
    failed = {s["take_id"]: s["failed"] for s in summaries if s["failed"]}
    typer.echo(
        f"sync: {len(summaries)} takes, worst residual {max(s['max_rms_residual_ms'] for s in summaries):.3f} ms"
        + (f"; failed cameras: {failed}" if failed else "")
    )


@app.command("train-perception")
@user_errors
def train_perception(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    truth: Annotated[
        Path, typer.Option(help="The twin's truth (training and validation subjects only).")
    ] = paths.TRUTH,
    out: Annotated[Path, typer.Option(help="Checkpoint directory.")] = paths.PERCEPTION,
    curves: Annotated[Path, typer.Option(help="dvclive training curves.")] = paths.TRAIN_CURVES / "perception",
    metrics: Annotated[Path, typer.Option(help="Validation metrics (JSON).")] = paths.METRICS / "perception.json",
) -> None:
    """Train the perception stand-ins (person detector, body model, chest hand detector, hand regressor)."""
    from reach.perception.run import train_perception as run
    from reach.perception.run import training_settings

    cfg = load_params(params)
    result = run(captures, truth, out, curves, metrics, training_settings(cfg))
    typer.echo("train-perception: " + ", ".join(f"{k} {v:.3g}" for k, v in result.items() if v is not None))


@app.command("body2d")
@user_errors
def body2d(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    perception: Annotated[Path, typer.Option(help="Checkpoints of train-perception.")] = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Output shard directory.")] = paths.BODY2D,
) -> None:
    """2D body keypoints, person boxes and hand silhouettes in every room view (the `body` backend)."""
    from reach.annotate.body2d import run_body2d
    from reach.perception.backends import load_backend

    cfg = load_params(params)
    backend = load_backend("body", cfg.perception.body, perception, score_min=cfg.body2d.person_score_min)
    takes = sorted(p for p in captures.iterdir() if (p / "take.json").is_file())
    s = run_body2d(takes, backend, out, frame_stride=cfg.body2d.frame_stride)
    typer.echo(
        f"body2d: {s['frames']} frames, person found in {100 * s['person_found_share']:.1f} %, {s['seconds']:.1f} s"
    )


@app.command("chest-pose")
@user_errors
def chest_pose(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    out: Annotated[Path, typer.Option(help="Per take: poses/ shard + summary.json.")] = paths.CHEST_POSE,
) -> None:
    """Chest fisheye poses: ceiling-marker PnP + SfM trajectory, similarity-aligned, every frame."""
    from reach.annotate.chest_pose import run_chest_pose
    from reach.io.capture import find_captures

    cfg = load_params(params).chest_pose
    written = run_chest_pose(
        find_captures(captures),
        out,
        workers=cfg.workers,
        keyframe_stride=cfg.keyframe_stride,
        pose_graph=cfg.pose_graph,
    )
    import json

    failed = [
        f"{d.name}/{side}"
        for d in written
        for side, c in json.loads((d / "summary.json").read_text())["cameras"].items()
        if c["status"] != "ok"
    ]
    typer.echo(
        f"chest-pose: {len(written)} takes under {out}"
        + (f"; not posed (no markers): {', '.join(failed)}" if failed else "")
    )


@app.command("triangulate")
@user_errors
def triangulate(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    sync_dir: Annotated[Path, typer.Option("--sync", help="Output of reach sync.")] = paths.SYNC,
    body2d_dir: Annotated[Path, typer.Option("--body2d", help="Output of reach body2d.")] = paths.BODY2D,
    out: Annotated[Path, typer.Option(help="Per take: joints/ shard.")] = paths.TRIANGULATE,
) -> None:
    """3D body keypoints from the room views, with camera selection."""
    from reach.annotate.triangulate import TriangulateOptions, run_triangulate
    from reach.io.capture import find_captures

    cfg = load_params(params)
    t = cfg.triangulate
    opts = TriangulateOptions(
        method=t.method,
        tau_m=t.tau_m,
        accept_m=t.accept_m,
        conf_min=t.conf_min,
        min_views=t.min_views,
        rolling_shutter=t.rolling_shutter,
    )
    s = run_triangulate(find_captures(captures), sync_dir, body2d_dir, out, opts)
    typer.echo(
        f"triangulate: {len(s)} takes, joints triangulated in "
        f"{100 * sum(x['joint_ok_share'] for x in s) / len(s):.1f} % of frames"
    )


@app.command("annotate-hands")
@user_errors
def annotate_hands(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    sync_dir: Annotated[Path, typer.Option("--sync", help="Output of reach sync.")] = paths.SYNC,
    chest_dir: Annotated[Path, typer.Option("--chest-pose", help="Output of reach chest-pose.")] = paths.CHEST_POSE,
    tri_dir: Annotated[Path, typer.Option("--triangulate", help="Output of reach triangulate.")] = paths.TRIANGULATE,
    body2d_dir: Annotated[
        Path, typer.Option("--body2d", help="Output of reach body2d (the hand silhouettes).")
    ] = paths.BODY2D,
    perception: Annotated[Path, typer.Option(help="Checkpoints of train-perception.")] = paths.PERCEPTION,
    out: Annotated[
        Path, typer.Option(help="Per take: hands/ shard (the labels); hand_ratio.json.")
    ] = paths.ANNOTATIONS,
) -> None:
    """MANO hands in world coordinates from the chest views, placed at the hand keypoints on the forearms."""
    from reach.annotate.annotate_hands import AnnotateOptions, run_annotate_hands
    from reach.io.capture import find_captures
    from reach.perception.backends import load_backend

    cfg = load_params(params)
    a = cfg.annotate
    detector = load_backend("hand_detector", cfg.perception.hand_detector, perception)
    regressor = load_backend("hand_regressor", cfg.perception.hand_regressor, perception)
    s = run_annotate_hands(
        find_captures(captures),
        sync_dir,
        chest_dir,
        tri_dir,
        body2d_dir,
        out,
        detector,
        regressor,
        AnnotateOptions(score_min=a.score_min, box_scale=a.box_scale, neighbour_weight=a.neighbour_weight),
    )
    cov = {side: sum(x[f"{side}_coverage"] for x in s) / len(s) for side in ("left", "right")}
    typer.echo(
        f"annotate-hands: {len(s)} takes, coverage left {100 * cov['left']:.1f} %, right {100 * cov['right']:.1f} %, "
        f"hand keypoint at {s[0]['ratio']:.2f} of the forearm"
    )


@app.command("annotation-accuracy")
@user_errors
def annotation_accuracy(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    truth: Annotated[Path, typer.Option(help="The twin's truth.")] = paths.TRUTH,
    sync_dir: Annotated[Path, typer.Option("--sync")] = paths.SYNC,
    chest_dir: Annotated[Path, typer.Option("--chest-pose")] = paths.CHEST_POSE,
    tri_dir: Annotated[Path, typer.Option("--triangulate")] = paths.TRIANGULATE,
    ann_dir: Annotated[Path, typer.Option("--annotations")] = paths.ANNOTATIONS,
    metrics: Annotated[Path, typer.Option(help="Metrics JSON.")] = paths.METRICS / "annotation.json",
    table: Annotated[Path, typer.Option(help="Markdown table.")] = paths.TABLES / "annotation.md",
    figure: Annotated[Path, typer.Option(help="Chest trajectory figure (PNG).")] = paths.FIGURES
    / "chest_trajectories.png",
) -> None:
    """Accuracy of the automatic annotation against the twin's truth (paper's protocol included)."""
    from reach.annotate.accuracy import annotation_accuracy as run
    from reach.annotate.accuracy import trajectory_figure, write_accuracy
    from reach.io.capture import find_captures, load_capture
    from reach.split import assign_splits, subjects_in

    cfg = load_params(params)
    a = cfg.annotation_accuracy
    takes = find_captures(captures)
    subjects = [load_capture(t).subject.subject_id for t in takes]
    splits = assign_splits(subjects, cfg.split.n_val, cfg.split.n_test, method=cfg.split.method, seed=cfg.base.seed)
    res = run(
        takes,
        truth,
        sync_dir,
        chest_dir,
        tri_dir,
        ann_dir,
        training_subjects=set(subjects_in(splits, "train")),
        seed=cfg.base.seed,
        n_manual=a.n_manual,
        click_noise_px=a.click_noise_px,
        click_reference_width_px=a.click_reference_width_px,
        clear_px=a.clear_px,
    )
    write_accuracy(res, metrics, table)
    trajectory_figure(takes[0], truth, chest_dir, figure)
    typer.echo(table.read_text(), nl=False)


@app.command("tokens")
@user_errors
def tokens(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout.")] = paths.CAPTURES,
    sync_dir: Annotated[Path, typer.Option("--sync", help="Output of reach sync.")] = paths.SYNC,
    body2d_dir: Annotated[Path, typer.Option("--body2d", help="Output of reach body2d.")] = paths.BODY2D,
    labels_dir: Annotated[
        Path | None,
        typer.Option(
            "--labels",
            help="Label source directory (default: pipeline/annotations or pipeline/truth, as tokens.labels says).",
        ),
    ] = None,
    perception: Annotated[Path, typer.Option(help="Checkpoints of train-perception.")] = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Token shards (<split>/<room>/) + manifest.json.")] = paths.TOKENS,
) -> None:
    """REACH-Net's per-view tokens and labels, split by subject and room."""
    import torch

    from reach.io.capture import find_captures
    from reach.perception.backends import load_backend
    from reach.tokens.build import TokenOptions, run_tokens

    cfg = load_params(params)
    t = cfg.tokens
    torch.set_num_threads(t.threads)
    body = load_backend("body", cfg.perception.body, perception)
    regressor = load_backend("hand_regressor", cfg.perception.hand_regressor, perception)
    labels_dir = labels_dir or (paths.ANNOTATIONS if t.labels == "annotations" else paths.TRUTH)
    m = run_tokens(
        find_captures(captures),
        sync_dir,
        body2d_dir,
        labels_dir,
        out,
        body.body,
        regressor,
        TokenOptions(stride=t.stride, labels=t.labels, conf_min=t.conf_min, crop_px=t.crop_px),
        n_val=cfg.split.n_val,
        n_test=cfg.split.n_test,
        split_method=cfg.split.method,
        seed=cfg.base.seed,
    )
    parts = ", ".join(f"{k} {v['rows']} rows ({v['views_ok']} with a person)" for k, v in m["parts"].items())
    typer.echo(f"tokens ({m['labels']} labels): {parts}; {m['seconds']:.1f} s")


@app.command("train")
@user_errors
def train(
    stage: Annotated[
        int,
        typer.Option(help="1: N = train.s1.cameras from scratch; 2: N = train.s2.cameras from stage 1.", min=1, max=2),
    ] = 1,
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: Annotated[Path, typer.Option("--tokens", help="Output of reach tokens.")] = paths.TOKENS,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Checkpoint directory (default: pipeline/train/s<stage>; with --ablation pipeline/train/<ablation>/s<stage>)."
        ),
    ] = None,
    init: Annotated[
        Path | None, typer.Option(help="Weights to start from (stage 2 default: s1/model.pt beside --out).")
    ] = None,
    curves: Annotated[
        Path | None,
        typer.Option(
            help="Training curves (default: reports/train/s<stage>; with --ablation reports/train/<ablation>_s<stage>)."
        ),
    ] = None,
    room: Annotated[list[str] | None, typer.Option(help="Train on these rooms only (repeatable).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue from <out>/state.pt.")] = False,
    ablation: Annotated[
        str | None,
        typer.Option(
            help="Train this variant of params.ablations instead of the full model (default: the full model)."
        ),
    ] = None,
) -> None:
    """Train REACH-Net (stage 1 with 4 cameras, stage 2 with 2 from stage 1); torchrun-ready."""
    from reach.train import train_stage

    cfg = load_params(params)
    out = out or (paths.TRAIN / ablation if ablation else paths.TRAIN) / f"s{stage}"
    curves = curves or paths.TRAIN_CURVES / (f"{ablation}_s{stage}" if ablation else f"s{stage}")
    if ablation is not None and ablation not in cfg.ablations:
        raise typer.BadParameter(
            f"{ablation!r} is not in params.ablations ({', '.join(cfg.ablations)})", param_hint="--ablation"
        )
    s = train_stage(
        cfg,
        stage,
        tokens_dir,
        out,
        curves,
        ablation_name=ablation,
        rooms=tuple(room) if room else None,
        init=init,
        resume=resume,
    )
    shown = {
        k: v
        for k, v in s.items()
        if k in ("loss_total", "val_loss", "val_pa_mpjpe_mm", "val_joint_angle_deg", "seconds")
    }
    typer.echo(f"train s{stage}: " + ", ".join(f"{k} {v:.4g}" for k, v in shown.items()))


@app.command("train-baseline")
@user_errors
def train_baseline(
    name: Annotated[str, typer.Argument(help="hamer, wilor, arcticnet_sf, arcticnet_lstm or body2hands.")],
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: Annotated[Path, typer.Option("--tokens", help="Output of reach tokens.")] = paths.TOKENS,
    perception: Annotated[
        Path, typer.Option(help="Checkpoints of train-perception (the pretrained backbones).")
    ] = paths.PERCEPTION,
    out: Annotated[Path | None, typer.Option(help="Checkpoint directory (default: pipeline/train/<name>).")] = None,
    curves: Annotated[Path | None, typer.Option(help="Training curves (default: reports/train/<name>).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue from <out>/state.pt.")] = False,
) -> None:
    """Train a baseline single-view on the same tokens and crops, for stage 2's iterations."""
    from reach.models.baselines import BASELINES
    from reach.train import train_baseline as run

    cfg = load_params(params)
    if name not in BASELINES:
        raise typer.BadParameter(f"{name!r}: expected one of {', '.join(BASELINES)}", param_hint="NAME")
    s = run(
        cfg, name, tokens_dir, perception, out or paths.TRAIN / name, curves or paths.TRAIN_CURVES / name, resume=resume
    )
    typer.echo(
        f"train-baseline {name}: loss {s['loss_total']:.4g}, {s['seconds']:.1f} s"
        + (f", started from the pretrained {', '.join(s['pretrained'])}" if s["pretrained"] else "")
    )


@app.command("evaluate")
@user_errors
def evaluate(
    name: Annotated[
        str, typer.Argument(help="Name of the result: reports/metrics/<name>.json, pipeline/eval/<name>/.")
    ],
    checkpoint: Annotated[
        Path | None,
        typer.Option(
            help="A model.pt of reach train / train-baseline (REACH-Net, an "
            "ablation or a baseline: the checkpoint says which)."
        ),
    ] = None,
    mean_pose: Annotated[
        bool,
        typer.Option(
            "--mean-pose",
            help="Score the trivial predictor instead (the training labels' mean at the triangulated hands).",
        ),
    ] = False,
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: Annotated[Path, typer.Option("--tokens")] = paths.TOKENS,
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout (subject hand sizes).")] = paths.CAPTURES,
    truth: Annotated[Path, typer.Option(help="The twin's truth.")] = paths.TRUTH,
    sync_dir: Annotated[Path, typer.Option("--sync")] = paths.SYNC,
    ann_dir: Annotated[
        Path, typer.Option("--annotations", help="Hand keypoints (mean_pose places its hands there).")
    ] = paths.ANNOTATIONS,
    split: Annotated[str, typer.Option(help="Split to score (default: test).")] = "test",
    room: Annotated[list[str] | None, typer.Option(help="Score these rooms only (repeatable; default: all).")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Per-frame/per-clip results (default: pipeline/eval/<name>).")
    ] = None,
    metrics: Annotated[Path | None, typer.Option(help="Summary (default: reports/metrics/<name>.json).")] = None,
) -> None:
    """Score a model on the test split against the twin's truth (PA-MPJPE, joint angles, …)."""
    from reach import evaluate as E
    from reach.io.capture import CaptureError
    from reach.tokens.dataset import load_tokens

    cfg = load_params(params)
    rooms = tuple(room) if room else None
    if (checkpoint is None) == (not mean_pose):
        raise typer.BadParameter("give exactly one of --checkpoint and --mean-pose", param_hint="--checkpoint")
    takes = load_tokens(tokens_dir, (split,), rooms)
    if checkpoint is not None:
        preds = E.checkpoint_predictions(checkpoint, takes, cfg.evaluate.n_cameras)
    else:
        try:
            mean = E.mean_pose_model(load_tokens(tokens_dir, ("train",), rooms))
        except ValueError as err:
            raise CaptureError(tokens_dir / "train", str(err)) from None
        preds = [[E.predict_mean_pose(mean, t, ann_dir, cfg.evaluate.n_cameras)] for t in takes]
    s = E.evaluate_predictions(
        name,
        preds,
        takes,
        truth,
        sync_dir,
        captures,
        cfg.evaluate.clip_s,
        out or paths.EVAL / name,
        metrics or paths.METRICS / f"{name}.json",
    )
    typer.echo(
        f"evaluate {name}: PA-MPJPE {s['pa_mpjpe_mm']:.2f} mm, joint angles {s['joint_angle_deg']:.2f} deg, "
        f"MPJPE {s['mpjpe_mm']:.2f} mm, orientation {s['global_orient_deg']:.1f} deg over {s['n_samples']} "
        f"hands × frames ({s['n_clips']} clips)"
    )


@app.command("experiment")
@user_errors
def experiment(
    name: Annotated[
        str,
        typer.Argument(help="An ablation of params.ablations, a baseline of params.baselines.names, or cross_room."),
    ],
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: Annotated[Path, typer.Option("--tokens", help="Output of reach tokens.")] = paths.TOKENS,
    perception: Annotated[
        Path, typer.Option(help="Checkpoints of train-perception (the baselines' backbones).")
    ] = paths.PERCEPTION,
    captures: Annotated[Path, typer.Option(help="Takes in the capture layout (subject hand sizes).")] = paths.CAPTURES,
    truth: Annotated[Path, typer.Option(help="The twin's truth.")] = paths.TRUTH,
    sync_dir: Annotated[Path, typer.Option("--sync", help="Output of reach sync.")] = paths.SYNC,
) -> None:
    """Train one experiment of the paper and score it on the test split, in one process (what the
    dvc stages run): an ablation (both stages), a baseline, or cross-room (both stages on
    cross_room.train_room, scored on cross_room.test_room). Writes pipeline/train/NAME,
    reports/train/NAME[_s1|_s2], pipeline/eval/NAME and reports/metrics/NAME.json."""
    from reach import evaluate as E
    from reach.tokens.dataset import load_tokens
    from reach.train import MODEL_FILE, train_baseline, train_stage

    cfg = load_params(params)
    test_rooms = None
    if name in cfg.ablations or name == "cross_room":
        rooms = (cfg.cross_room.train_room,) if name == "cross_room" else None
        for stage in (1, 2):
            train_stage(
                cfg,
                stage,
                tokens_dir,
                paths.TRAIN / name / f"s{stage}",
                paths.TRAIN_CURVES / f"{name}_s{stage}",
                ablation_name=None if rooms else name,
                rooms=rooms,
            )
        checkpoint = paths.TRAIN / name / "s2" / MODEL_FILE
        test_rooms = (cfg.cross_room.test_room,) if rooms else None
    elif name in cfg.baselines.names:
        train_baseline(cfg, name, tokens_dir, perception, paths.TRAIN / name, paths.TRAIN_CURVES / name)
        checkpoint = paths.TRAIN / name / MODEL_FILE
    else:
        raise typer.BadParameter(
            f"{name!r} is not an ablation ({', '.join(cfg.ablations)}), a baseline "
            f"({', '.join(cfg.baselines.names)}) or cross_room",
            param_hint="NAME",
        )
    takes = load_tokens(tokens_dir, ("test",), test_rooms)
    s = E.evaluate_predictions(
        name,
        E.checkpoint_predictions(checkpoint, takes, cfg.evaluate.n_cameras),
        takes,
        truth,
        sync_dir,
        captures,
        cfg.evaluate.clip_s,
        paths.EVAL / name,
        paths.METRICS / f"{name}.json",
    )
    typer.echo(
        f"experiment {name}: PA-MPJPE {s['pa_mpjpe_mm']:.2f} mm, joint angles {s['joint_angle_deg']:.2f} deg "
        f"over {s['n_samples']} hands × frames ({s['n_clips']} clips)"
    )


@app.command("infer")
@user_errors
def infer(
    checkpoint: Annotated[Path, typer.Argument(help="A trained REACH-Net model.pt (e.g. pipeline/train/s2/model.pt).")],
    captures: Annotated[
        list[Path], typer.Argument(help="Take directories in the capture layout (or a folder of them).")
    ],
    params: ParamsOption = Path("params.yaml"),
    perception: Annotated[Path, typer.Option(help="Checkpoints of train-perception.")] = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Per take: hands/ shards, overlays, summary.json.")] = paths.INFER,
    camera: Annotated[list[str] | None, typer.Option(help="Room camera ids to use (repeatable; default all).")] = None,
    stride: Annotated[int, typer.Option(help="Every n-th reference frame.", min=1)] = 1,
    assume_synchronised: Annotated[bool, typer.Option(help="Cameras share a clock: skip the strobe sync.")] = False,
    overlay: Annotated[bool, typer.Option(help="Write overlay videos and a PNG.")] = True,
) -> None:
    """Both hands in world coordinates from any calibrated capture with a trained REACH-Net."""
    import torch

    from reach.infer import InferOptions, infer_take
    from reach.io.capture import find_captures
    from reach.perception.backends import load_backend
    from reach.train import load_reach_net

    cfg = load_params(params)
    torch.set_num_threads(cfg.tokens.threads)
    net, _ = load_reach_net(checkpoint)
    body = load_backend("body", cfg.perception.body, perception, score_min=cfg.body2d.person_score_min)
    regressor = load_backend("hand_regressor", cfg.perception.hand_regressor, perception)
    takes = [t for c in captures for t in ([c] if (c / "take.json").is_file() else find_captures(c))]
    opts = InferOptions(
        cameras=tuple(camera) if camera else None,
        stride=stride,
        conf_min=cfg.tokens.conf_min,
        assume_synchronised=assume_synchronised,
        overlay=overlay,
    )
    for take in takes:
        s = infer_take(take, net, body, regressor, out, opts)
        typer.echo(
            f"infer {s['take_id']}: {s['frames']} frames from {', '.join(s['cameras'])} "
            f"(person seen in {100 * s['person_seen_share']:.0f} % of views), {s['frames_per_s']:.1f} frames/s "
            f"-> {out / s['take_id']}"
        )


@app.command("arctic")
@user_errors
def arctic(
    params: ParamsOption = Path("params.yaml"),
    root: Annotated[
        Path | None,
        typer.Option(
            help="ARCTIC data root with raw_seqs/, meta/misc.json, images/ "
            "(default: params arctic.root, pipeline/arctic)."
        ),
    ] = None,
    checkpoint: Annotated[
        Path, typer.Option(help="The trained REACH-Net (default: pipeline/train/s2/model.pt).")
    ] = paths.TRAIN / "s2" / "model.pt",
    perception: Annotated[
        Path, typer.Option(help="Checkpoints of train-perception (default: pipeline/perception).")
    ] = paths.PERCEPTION,
    tokens_dir: Annotated[
        Path,
        typer.Option(
            "--tokens",
            help="REACH tokens whose training labels give the mean-pose reference (default: pipeline/tokens).",
        ),
    ] = paths.TOKENS,
    out: Annotated[
        Path, typer.Option(help="per_frame.parquet + per_sequence.parquet (default: pipeline/eval/arctic).")
    ] = paths.EVAL / "arctic",
    metrics: Annotated[
        Path, typer.Option(help="Flat metrics JSON (default: reports/metrics/arctic.json).")
    ] = paths.METRICS / "arctic.json",
    subject: Annotated[
        list[str] | None,
        typer.Option(help="Evaluate these subjects only, repeatable (default: all subjects under raw_seqs/)."),
    ] = None,
) -> None:
    """REACH-Net zero-shot on ARCTIC: MPJPE.ra (wrist-aligned, mm) from the allocentric views arctic.views."""
    import torch

    from reach.arctic import reader as A
    from reach.arctic.zero_shot import run_arctic, training_mean_pose
    from reach.perception.backends import load_backend
    from reach.train import load_reach_net

    cfg = load_params(params)
    a = cfg.arctic
    root = root or Path(a.root)
    A.read_misc(root)  # fail fast on a malformed dataset, before loading any model
    A.list_sequences(root, subject)
    hands = A.hand_models(a.mano_dir)
    torch.set_num_threads(cfg.tokens.threads)
    net, _ = load_reach_net(checkpoint)
    body = load_backend("body", cfg.perception.body, perception, score_min=cfg.body2d.person_score_min)
    regressor = load_backend("hand_regressor", cfg.perception.hand_regressor, perception)
    mean = training_mean_pose(tokens_dir)
    s = run_arctic(
        root,
        net,
        body,
        regressor,
        mean,
        out,
        metrics,
        views=a.views,
        hands=hands,
        subjects=subject,
        conf_min=cfg.tokens.conf_min,
        crop_px=cfg.tokens.crop_px,
        checkpoint=checkpoint,
    )

    def mm(v):
        return "n/a" if v is None else f"{v:.1f} mm"

    typer.echo(
        f"arctic: MPJPE.ra {mm(s['mpjpe_ra_mm'])} (mean pose {mm(s['mean_pose_mpjpe_ra_mm'])}), PA-MPJPE "
        f"{mm(s['pa_mpjpe_mm'])} over {s['n_frames']} frames of {s['n_sequences']} sequences from views "
        f"{', '.join(map(str, a.views))}; person found in {100 * (s['person_share'] or 0):.0f} % of views; "
        f"{s['seconds']:.1f} s"
    )


@app.command("report")
@user_errors
def report(
    metrics: Annotated[
        Path, typer.Option(help="Metrics JSON of every model, arctic.json and annotation.json.")
    ] = paths.METRICS,
    eval_dir: Annotated[
        Path, typer.Option("--eval", help="Per model: per_clip.parquet, per_frame.parquet, predictions/<take>.npz.")
    ] = paths.EVAL,
    captures: Annotated[
        Path, typer.Option(help="Takes in the capture layout (figure frames, dataset table).")
    ] = paths.CAPTURES,
    curves: Annotated[Path, typer.Option(help="dvclive training curves, one folder per run.")] = paths.TRAIN_CURVES,
    twin_stats: Annotated[Path, typer.Option(help="Dataset statistics of reach synth.")] = paths.REPORTS
    / "twin_stats.json",
    tokens_dir: Annotated[
        Path, typer.Option("--tokens", help="Output of reach tokens (its manifest.json).")
    ] = paths.TOKENS,
    tables: Annotated[Path, typer.Option(help="Where the tables go (<name>.md, .tex, .csv).")] = paths.TABLES,
    figures: Annotated[Path, typer.Option(help="Where the figures go (PNG).")] = paths.FIGURES,
    readme: Annotated[
        Path, typer.Option(help="The report's README (tables embedded, figures described).")
    ] = paths.REPORTS / "README.md",
    cross_room_test_room: Annotated[
        str | None,
        typer.Option(help="The room the cross-room model was tested on (default: params cross_room.test_room)."),
    ] = None,
    params: ParamsOption = Path("params.yaml"),
    take: Annotated[
        str | None,
        typer.Option(
            help="Test take of the qualitative and trajectory figures (default: the "
            "first by name with REACH-Net predictions and a capture)."
        ),
    ] = None,
    frames: Annotated[int, typer.Option(min=1, max=8, help="Reference frames (rows) of the qualitative figure.")] = 3,
    occluded_px: Annotated[
        float, typer.Option(min=0.0, help="A hand counts as not visible in a view below this segmented area (px²).")
    ] = 1.0,
) -> None:
    """The paper's tables (Markdown, LaTeX, CSV), figures and reports/README.md from the evaluations."""
    from reach.report.run import write_report

    test_room = cross_room_test_room or load_params(params).cross_room.test_room
    r = write_report(
        metrics,
        eval_dir,
        captures,
        curves,
        twin_stats,
        tokens_dir / "manifest.json",
        tables,
        figures,
        readme,
        cross_room_test_room=test_room,
        take=take,
        n_frames=frames,
        occluded_px=occluded_px,
    )
    typer.echo(
        f"report: {len(r['tables'])} table files under {tables}, {len(r['figures'])} figures under {figures}, "
        f"{readme}" + (f"; {len(r['warnings'])} missing inputs (listed in {readme})" if r["warnings"] else "")
    )


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
