"""The ``reach`` command line: one thin sub-command per pipeline stage, no logic of its own.

Each command parses its arguments, reads ``params.yaml`` once as its stage may see it
(:func:`reach.stages.stage_params`), calls the stage (:mod:`reach.stages`) and prints one summary
line. Stage modules are imported inside the commands, so that this module's own imports stay
few (they are every stage's dependency in ``dvc.yaml``).

Exit status (``docs/cli.md``): 0 success; 1 bad input — a broken capture, a bad param, a
malformed file, a file-system error — reported as one line ``reach <command>: error: …`` on
stderr naming the file and field; 2 usage (a wrong option; click's own message); 130 and 143
interrupted by SIGINT or SIGTERM, after every temporary output is removed.
"""

from __future__ import annotations

import functools
import inspect
import sys
import typing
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


#: exit status of a bad input, and of a run interrupted by SIGINT / SIGTERM (128 + signal)
EXIT_BAD_INPUT, EXIT_SIGINT, EXIT_SIGTERM = 1, 130, 143


class _Output:
    """``Annotated`` marker of a path option the command writes: :func:`user_errors` checks that
    each given one can be written before the command starts its work."""


OUTPUT = _Output()


def _outputs(fn: Callable, args: tuple, kwargs: dict) -> list[Path]:
    """The paths given to ``fn``'s parameters marked :data:`OUTPUT` (``None`` left out)."""
    hints = typing.get_type_hints(fn, include_extras=True)
    bound = inspect.signature(fn).bind(*args, **kwargs)
    bound.apply_defaults()
    marked = [n for n, h in hints.items() if any(m is OUTPUT for m in getattr(h, "__metadata__", ()))]
    return [Path(bound.arguments[n]) for n in marked if bound.arguments.get(n) is not None]


def user_errors(fn: Callable) -> Callable:
    """Turn the errors a user can cause into one line on stderr and the exit statuses above;
    outputs marked :data:`OUTPUT` are checked writable first, so a late write cannot waste the work."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from reach.io.atomic import check_writable
        from reach.io.errors import FileFieldError
        from reach.split import SplitError

        command = f"reach {fn.__name__.rstrip('_').replace('_', '-')}"
        try:
            for path in _outputs(fn, args, kwargs):
                check_writable(path)
            return fn(*args, **kwargs)
        except (FileFieldError, ParamsError, SplitError, OSError) as exc:  # OSError: names its file
            typer.echo(f"{command}: error: {exc}", err=True)
            raise typer.Exit(EXIT_BAD_INPUT) from None
        except KeyboardInterrupt:
            typer.echo(f"{command}: interrupted", err=True)
            raise typer.Exit(EXIT_SIGINT) from None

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


CapturesOption = Annotated[Path, typer.Option(help="Takes in the capture layout.")]
SyncOption = Annotated[Path, typer.Option("--sync", help="Output of reach sync.")]
Body2dOption = Annotated[Path, typer.Option("--body2d", help="Output of reach body2d.")]
ChestPoseOption = Annotated[Path, typer.Option("--chest-pose", help="Output of reach chest-pose.")]
PerceptionOption = Annotated[Path, typer.Option(help="The pretrained perception weights (reach pretrain).")]
TokensOption = Annotated[Path, typer.Option("--tokens", help="Output of reach tokens.")]
TruthOption = Annotated[Path, typer.Option(help="The twin's truth (evaluation only).")]
HandSizesOption = Annotated[Path, typer.Option("--captures", help="Takes in the capture layout (subject hand sizes).")]


def _cfg(stage_name: str, params: Path, variant: str | None = None):
    """``(stage module, its params view)``."""
    import importlib

    from reach.stages import stage_params

    stage = importlib.import_module(f"reach.stages.{stage_name}")
    return stage, stage_params(stage, params, variant)


def _scores(s: dict) -> str:
    return (
        f"PA-MPJPE {s['pa_mpjpe_mm']:.2f} mm, joint angles {s['joint_angle_deg']:.2f} deg, MPJPE "
        f"{s['mpjpe_mm']:.2f} mm, orientation {s['global_orient_deg']:.1f} deg over {s['n_samples']} hands × frames "
        f"({s['n_clips']} clips)"
    )


@app.command("check-capture")
@user_errors
def check_capture(
    take_dirs: Annotated[
        list[Path], typer.Argument(help="Take directories in the capture layout (or folders of them).")
    ],
    params: ParamsOption = Path("params.yaml"),
) -> None:
    """Validate takes as the stages will read them: schemas, units, rotations, marker ids, every
    video decoded to its end, frame counts against the headers, room cameras against
    triangulate.min_views (of --params, or its default where that file does not exist)."""
    from reach.io.capture import TAKE_FILE, CaptureError, check_capture_for_stages, find_captures

    def takes(d: Path) -> list[Path]:  # a folder of takes, else the take itself (its errors name its files)
        if not (d / TAKE_FILE).is_file():
            try:
                return find_captures(d)
            except CaptureError:
                pass
        return [d]

    if params.is_file():
        min_views = _cfg("check_capture", params)[1].triangulate.min_views
    else:  # a capture checked before any project exists: the default params
        from reach.params import TriangulateParams

        min_views = TriangulateParams().min_views
    for take_dir in [t for d in take_dirs for t in takes(d)]:
        typer.echo(f"{take_dir}: ok — {check_capture_for_stages(take_dir, min_views=min_views)}")


@app.command("synth")
@user_errors
def synth(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Where the takes go, in the capture layout."), OUTPUT] = paths.CAPTURES,
    truth: Annotated[Path, typer.Option(help="Where the ground truth goes (evaluation only)."), OUTPUT] = paths.TRUTH,
    stats: Annotated[Path, typer.Option(help="Twin statistics (JSON metrics)."), OUTPUT] = paths.REPORTS
    / "twin_stats.json",
    figure: Annotated[Path, typer.Option(help="Contact sheet of one take (PNG)."), OUTPUT] = paths.FIGURES / "twin.png",
    hands_figure: Annotated[
        Path, typer.Option(help="Room-view hands at each distance, full resolution (PNG)."), OUTPUT
    ] = paths.FIGURES / "twin_hands.png",
    workers: Annotated[int, typer.Option(min=1, max=64, help="Takes rendered in parallel.")] = 2,
) -> None:
    """Render the synthetic twin of the REACH capture: takes in the capture layout + ground truth."""
    stage, cfg = _cfg("synth", params)
    stage.run(cfg, captures, truth, stats, figure, hands_figure, workers)


@app.command("synth-arctic")
@user_errors
def synth_arctic(
    params: ParamsOption = Path("params.yaml"),
    out: Annotated[Path, typer.Option(help="Root of the ARCTIC-layout twin."), OUTPUT] = paths.ARCTIC,
) -> None:
    """Render a small twin in ARCTIC's on-disk layout (raw_seqs, meta/misc.json, images)."""
    stage, cfg = _cfg("synth_arctic", params)
    typer.echo(f"synth-arctic: {stage.run(cfg, out)} sequences under {out}")


@app.command("sync")
@user_errors
def sync(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    out: Annotated[
        Path, typer.Option(help="Per take: time_model.json + the synchronised frame table."), OUTPUT
    ] = paths.SYNC,
) -> None:
    """Strobe-synchronise every take's cameras against its first room camera."""
    stage, cfg = _cfg("sync", params)
    summaries = stage.run(cfg, captures, out)
    failed = {s["take_id"]: s["failed"] for s in summaries if s["failed"]}
    typer.echo(
        f"sync: {len(summaries)} takes, worst residual {max(s['max_rms_residual_ms'] for s in summaries):.3f} ms"
        + (f"; failed cameras: {failed}" if failed else "")
    )


@app.command("pretrain-corpus")
@user_errors
def pretrain_corpus(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="Where the corpus's takes go."), OUTPUT] = paths.CORPUS / "captures",
    truth: Annotated[Path, typer.Option(help="Where the corpus's labels go."), OUTPUT] = paths.CORPUS / "truth",
    stats: Annotated[Path, typer.Option(help="Corpus statistics (JSON)."), OUTPUT] = paths.CORPUS_REPORTS
    / "corpus_stats.json",
    figure: Annotated[Path, typer.Option(help="Contact sheet of one take (PNG)."), OUTPUT] = paths.CORPUS_REPORTS
    / "corpus.png",
    workers: Annotated[int, typer.Option(min=1, max=64, help="Takes rendered in parallel.")] = 2,
) -> None:
    """Render the perception models' own training corpus (people, rooms and cameras the twin never draws)."""
    stage, cfg = _cfg("pretrain_corpus", params)
    stage.run(cfg, captures, truth, stats, figure, workers)


@app.command("pretrain")
@user_errors
def pretrain(
    params: ParamsOption = Path("params.yaml"),
    captures: Annotated[Path, typer.Option(help="The corpus's takes (reach pretrain-corpus).")] = paths.CORPUS
    / "captures",
    truth: Annotated[Path, typer.Option(help="The corpus's labels.")] = paths.CORPUS / "truth",
    out: Annotated[Path, typer.Option(help="Weights + model cards."), OUTPUT] = paths.PERCEPTION,
    curves: Annotated[Path, typer.Option(help="dvclive training curves."), OUTPUT] = paths.CORPUS_REPORTS / "train",
    metrics: Annotated[Path, typer.Option(help="Held-out corpus metrics (JSON)."), OUTPUT] = paths.CORPUS_REPORTS
    / "metrics.json",
    work: Annotated[Path, typer.Option(help="Finished models, kept so that a rerun resumes.")] = paths.PRETRAIN_WORK,
) -> None:
    """Train every perception model on the corpus (person detector, body, chest hand detector, hand regressor)."""
    stage, cfg = _cfg("pretrain", params)
    result = stage.run(cfg, captures, truth, out, curves, metrics, work)
    typer.echo("pretrain: " + ", ".join(f"{k} {v:.3g}" for k, v in result.items() if v is not None))


@app.command("perception-eval")
@user_errors
def perception_eval(
    params: ParamsOption = Path("params.yaml"),
    perception: PerceptionOption = paths.PERCEPTION,
    captures: CapturesOption = paths.CAPTURES,
    truth: TruthOption = paths.TRUTH,
    metrics: Annotated[Path, typer.Option(help="Metrics on the held-out people (JSON)."), OUTPUT] = paths.METRICS
    / "perception.json",
) -> None:
    """Score the frozen perception weights on the twin's validation and test people."""
    stage, cfg = _cfg("perception_eval", params)
    result = stage.run(cfg, perception, captures, truth, metrics)
    typer.echo("perception-eval: " + ", ".join(f"{k} {v:.3g}" for k, v in result.items() if v is not None))


@app.command("backends")
@user_errors
def backends(
    params: ParamsOption = Path("params.yaml"),
    perception: Annotated[
        Path | None, typer.Option(help="The weights directory to check (default: params.yaml's perception.weights).")
    ] = None,
) -> None:
    """List every perception backend by role: what it needs and whether that is here
    (* marks the one params.yaml selects). Exits 1 when a selected backend is unavailable."""
    from reach.params import load_params
    from reach.perception.backends import BACKENDS

    cfg = load_params(params)
    weights = perception if perception is not None else Path(cfg.perception.weights)
    external = Path(cfg.perception.external)
    typer.echo(f"pretrained weights: {weights}; official weights you supply (<external>): {external}\n")
    typer.echo("| role | backend | needs | available | what |\n|---|---|---|---|---|")
    unavailable = []
    for role, specs in BACKENDS.items():
        for name, spec in specs.items():
            missing = spec.missing(weights, external)
            chosen = getattr(cfg.perception, role) == name
            if chosen and missing:
                unavailable.append(f"{role} backend {name!r}: {'; '.join(missing)}")
            typer.echo(
                f"| {role} | {name}{' *' if chosen else ''} | {spec.needs()} | "
                f"{'no: ' + '; '.join(missing) if missing else 'yes'} | {spec.summary} |"
            )
    for line in unavailable:
        typer.echo(f"reach backends: error: {line}", err=True)
    if unavailable:
        raise typer.Exit(EXIT_BAD_INPUT)


@app.command("body2d")
@user_errors
def body2d(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    perception: PerceptionOption = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Output shard directory."), OUTPUT] = paths.BODY2D,
) -> None:
    """2D body keypoints, person boxes and hand silhouettes in every room view (the `body` backend)."""
    stage, cfg = _cfg("body2d", params)
    s = stage.run(cfg, captures, perception, out)
    typer.echo(
        f"body2d: {s['frames']} frames, person found in {100 * s['person_found_share']:.1f} %, {s['seconds']:.1f} s"
    )


@app.command("chest-pose")
@user_errors
def chest_pose(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    sync_dir: SyncOption = paths.SYNC,
    out: Annotated[Path, typer.Option(help="Per take: poses/ shard + summary.json."), OUTPUT] = paths.CHEST_POSE,
) -> None:
    """Chest fisheye poses: ceiling-marker PnP + SfM trajectory, similarity-aligned, rig-filled, every frame."""
    import json

    stage, cfg = _cfg("chest_pose", params)
    written = stage.run(cfg, captures, sync_dir, out)
    by_status: dict[str, list[str]] = {}
    for d in written:
        for side, c in json.loads((d / "summary.json").read_text())["cameras"].items():
            by_status.setdefault(c["status"], []).append(f"{d.name}/{side}")
    typer.echo(
        f"chest-pose: {len(written)} takes under {out}"
        + (f"; posed through the rig only: {', '.join(by_status['rig'])}" if "rig" in by_status else "")
        + (f"; not posed (no markers): {', '.join(by_status['failed'])}" if "failed" in by_status else "")
    )


@app.command("triangulate")
@user_errors
def triangulate(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    sync_dir: SyncOption = paths.SYNC,
    chest_dir: ChestPoseOption = paths.CHEST_POSE,
    body2d_dir: Body2dOption = paths.BODY2D,
    out: Annotated[Path, typer.Option(help="Per take: joints/ shard."), OUTPUT] = paths.TRIANGULATE,
) -> None:
    """3D body keypoints from the room views, with camera selection; the chest cameras' poses
    name the person's left and right."""
    stage, cfg = _cfg("triangulate", params)
    s = stage.run(cfg, captures, sync_dir, chest_dir, body2d_dir, out)
    share = 100 * sum(x["joint_ok_share"] for x in s) / len(s)
    typer.echo(f"triangulate: {len(s)} takes, joints triangulated in {share:.1f} % of frames")


@app.command("annotate-hands")
@user_errors
def annotate_hands(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    sync_dir: SyncOption = paths.SYNC,
    chest_dir: ChestPoseOption = paths.CHEST_POSE,
    tri_dir: Annotated[Path, typer.Option("--triangulate", help="Output of reach triangulate.")] = paths.TRIANGULATE,
    body2d_dir: Annotated[
        Path, typer.Option("--body2d", help="Output of reach body2d (the hand silhouettes).")
    ] = paths.BODY2D,
    perception: PerceptionOption = paths.PERCEPTION,
    out: Annotated[
        Path, typer.Option(help="Per take: hands/ shard (the labels); hand_ratio.json."), OUTPUT
    ] = paths.ANNOTATIONS,
) -> None:
    """MANO hands in world coordinates from the chest views, placed at the hand keypoints on the forearms."""
    stage, cfg = _cfg("annotate_hands", params)
    s = stage.run(cfg, captures, sync_dir, chest_dir, tri_dir, body2d_dir, perception, out)
    cov = {side: sum(x[f"{side}_coverage"] for x in s) / len(s) for side in ("left", "right")}
    typer.echo(
        f"annotate-hands: {len(s)} takes, coverage left {100 * cov['left']:.1f} %, right {100 * cov['right']:.1f} %, "
        f"hand keypoint at {s[0]['ratio']:.2f} of the forearm"
    )


@app.command("annotation-accuracy")
@user_errors
def annotation_accuracy(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    truth: TruthOption = paths.TRUTH,
    sync_dir: SyncOption = paths.SYNC,
    chest_dir: ChestPoseOption = paths.CHEST_POSE,
    tri_dir: Annotated[Path, typer.Option("--triangulate")] = paths.TRIANGULATE,
    ann_dir: Annotated[Path, typer.Option("--annotations")] = paths.ANNOTATIONS,
    metrics: Annotated[Path, typer.Option(help="Metrics JSON."), OUTPUT] = paths.METRICS / "annotation.json",
    table: Annotated[Path, typer.Option(help="Markdown table."), OUTPUT] = paths.TABLES / "annotation.md",
    figure: Annotated[Path, typer.Option(help="Chest trajectory figure (PNG)."), OUTPUT] = paths.FIGURES
    / "chest_trajectories.png",
) -> None:
    """Accuracy of the automatic annotation against the twin's truth (paper's protocol included)."""
    stage, cfg = _cfg("annotation_accuracy", params)
    stage.run(cfg, captures, truth, sync_dir, chest_dir, tri_dir, ann_dir, metrics, table, figure)
    typer.echo(table.read_text(), nl=False)


@app.command("tokens")
@user_errors
def tokens(
    params: ParamsOption = Path("params.yaml"),
    captures: CapturesOption = paths.CAPTURES,
    sync_dir: SyncOption = paths.SYNC,
    body2d_dir: Body2dOption = paths.BODY2D,
    labels_dir: Annotated[
        Path | None,
        typer.Option(
            "--labels",
            help="Label source directory (default: pipeline/annotations or pipeline/truth, as tokens.labels says).",
        ),
    ] = None,
    perception: PerceptionOption = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Token shards (<split>/<room>/) + manifest.json."), OUTPUT] = paths.TOKENS,
) -> None:
    """REACH-Net's per-view tokens and labels, split by subject and room."""
    stage, cfg = _cfg("tokens", params)
    m = stage.run(cfg, captures, sync_dir, body2d_dir, labels_dir, perception, out)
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
    tokens_dir: TokensOption = paths.TOKENS,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Checkpoint directory (default: pipeline/train/s<stage>; with --ablation "
            "pipeline/train/<ablation>/s<stage>)."
        ),
        OUTPUT,
    ] = None,
    init: Annotated[
        Path | None, typer.Option(help="Weights to start from (stage 2 default: s1/model.pt beside --out).")
    ] = None,
    curves: Annotated[
        Path | None,
        typer.Option(
            help="Training curves (default: reports/train/s<stage>; with --ablation reports/train/<ablation>_s<stage>)."
        ),
        OUTPUT,
    ] = None,
    room: Annotated[list[str] | None, typer.Option(help="Train on these rooms only (repeatable).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue from <out>/state.pt.")] = False,
    ablation: Annotated[
        str | None, typer.Option(help="Train this variant of params.ablations instead of the full model.")
    ] = None,
) -> None:
    """Train REACH-Net (stage 1 with 4 cameras, stage 2 with 2 from stage 1); torchrun-ready."""
    from reach.stages.train import train_stage

    # an ablation reads params.ablations.<name> besides the training params: its own stage's view
    _, cfg = _cfg("ablation", params, ablation) if ablation else _cfg("train", params, str(stage))
    if ablation is not None and ablation not in cfg.ablations:
        raise ParamsError(f"--ablation: {ablation!r} is not in params.ablations ({', '.join(cfg.ablations)})")
    out = out or (paths.TRAIN / ablation if ablation else paths.TRAIN) / f"s{stage}"
    curves = curves or paths.TRAIN_CURVES / (f"{ablation}_s{stage}" if ablation else f"s{stage}")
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
    keys = ("loss_total", "val_loss", "val_pa_mpjpe_mm", "val_joint_angle_deg", "seconds")
    typer.echo(f"train s{stage}: " + ", ".join(f"{k} {v:.4g}" for k, v in s.items() if k in keys))


@app.command("evaluate")
@user_errors
def evaluate(
    name: Annotated[
        str, typer.Argument(help="Name of the result: reports/metrics/<name>.json, pipeline/eval/<name>/.")
    ],
    checkpoint: Annotated[
        Path | None,
        typer.Option(
            help="A model.pt of reach train / baseline / ablation / cross-room (REACH-Net, an ablation or a baseline: the "
            "checkpoint says which)."
        ),
    ] = None,
    mean_pose: Annotated[
        bool,
        typer.Option(
            "--mean-pose",
            help="Score the trivial predictor instead (the training labels' mean at the annotated hand keypoints).",
        ),
    ] = False,
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: TokensOption = paths.TOKENS,
    captures: HandSizesOption = paths.CAPTURES,
    truth: TruthOption = paths.TRUTH,
    sync_dir: SyncOption = paths.SYNC,
    ann_dir: Annotated[
        Path, typer.Option("--annotations", help="Hand keypoints (mean_pose places its hands there).")
    ] = paths.ANNOTATIONS,
    split: Annotated[str, typer.Option(help="Split to score (default: test).")] = "test",
    room: Annotated[list[str] | None, typer.Option(help="Score these rooms only (repeatable; default: all).")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Per-frame/per-clip results (default: pipeline/eval/<name>)."), OUTPUT
    ] = None,
    metrics: Annotated[
        Path | None, typer.Option(help="Summary (default: reports/metrics/<name>.json)."), OUTPUT
    ] = None,
) -> None:
    """Score a model on the test split against the twin's truth (PA-MPJPE, joint angles, …)."""
    if (checkpoint is None) == (not mean_pose):
        raise typer.BadParameter("give exactly one of --checkpoint and --mean-pose", param_hint="--checkpoint")
    stage, cfg = _cfg("evaluate", params)
    s = stage.run(
        cfg,
        name,
        checkpoint=checkpoint,
        ann_dir=ann_dir if mean_pose else None,
        tokens_dir=tokens_dir,
        captures=captures,
        truth=truth,
        sync_dir=sync_dir,
        split=split,
        rooms=tuple(room) if room else None,
        out=out or paths.EVAL / name,
        metrics=metrics or paths.METRICS / f"{name}.json",
    )
    typer.echo(f"evaluate {name}: {_scores(s)}")


@app.command("baseline")
@user_errors
def baseline(
    name: Annotated[str, typer.Argument(help="A baseline of params.baselines.names.")],
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: TokensOption = paths.TOKENS,
    perception: Annotated[
        Path, typer.Option(help="The pretrained perception weights (the baselines' backbones).")
    ] = paths.PERCEPTION,
    out: Annotated[
        Path | None, typer.Option(help="Checkpoint directory (default: pipeline/train/<name>)."), OUTPUT
    ] = None,
    curves: Annotated[
        Path | None, typer.Option(help="Training curves (default: reports/train/<name>)."), OUTPUT
    ] = None,
    resume: Annotated[bool, typer.Option(help="Continue from <out>/state.pt.")] = False,
) -> None:
    """Train one baseline single-view on the same tokens and crops, for stage 2's iterations (dvc
    stage baselines@NAME; `reach evaluate NAME --checkpoint pipeline/train/NAME/model.pt` scores it)."""
    stage, cfg = _cfg("baseline", params, name)
    s = stage.run(
        cfg, name, tokens_dir, perception, out or paths.TRAIN / name, curves or paths.TRAIN_CURVES / name, resume=resume
    )
    typer.echo(
        f"baseline {name}: loss {s['loss_total']:.4g}, {s['seconds']:.1f} s"
        + (f", started from the pretrained {', '.join(s['pretrained'])}" if s["pretrained"] else "")
    )


@app.command("ablation")
@user_errors
def ablation(
    name: Annotated[str, typer.Argument(help="An ablation of params.ablations.")],
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: TokensOption = paths.TOKENS,
) -> None:
    """Train one ablation through both stages (dvc stage ablations@NAME): writes
    pipeline/train/NAME/s1|s2 and reports/train/NAME_s1|_s2 (`reach evaluate NAME --checkpoint
    pipeline/train/NAME/s2/model.pt` scores it)."""
    stage, cfg = _cfg("ablation", params, name)
    typer.echo(f"ablation {name}: {stage.run(cfg, name, tokens_dir)}")


@app.command("cross-room")
@user_errors
def cross_room(
    params: ParamsOption = Path("params.yaml"),
    tokens_dir: TokensOption = paths.TOKENS,
) -> None:
    """Train REACH-Net (both stages) on cross_room.train_room only: writes pipeline/train/cross_room/s1|s2
    and reports/train/cross_room_s1|_s2 (`reach evaluate cross_room --checkpoint
    pipeline/train/cross_room/s2/model.pt --room <cross_room.test_room>` scores it)."""
    stage, cfg = _cfg("cross_room", params)
    typer.echo(f"cross-room: {stage.run(cfg, tokens_dir)}")


@app.command("infer")
@user_errors
def infer(
    checkpoint: Annotated[Path, typer.Argument(help="A trained REACH-Net model.pt (e.g. pipeline/train/s2/model.pt).")],
    captures: Annotated[
        list[Path], typer.Argument(help="Take directories in the capture layout (or folders of them).")
    ],
    params: ParamsOption = Path("params.yaml"),
    perception: PerceptionOption = paths.PERCEPTION,
    out: Annotated[Path, typer.Option(help="Per take: hands/ shards, overlays, summary.json."), OUTPUT] = paths.INFER,
    camera: Annotated[list[str] | None, typer.Option(help="Room camera ids to use (repeatable; default all).")] = None,
    stride: Annotated[int, typer.Option(help="Every n-th reference frame.", min=1)] = 1,
    assume_synchronised: Annotated[bool, typer.Option(help="Cameras share a clock: skip the strobe sync.")] = False,
    overlay: Annotated[bool, typer.Option(help="Write overlay videos and a PNG.")] = True,
) -> None:
    """Both hands in world coordinates from any calibrated capture with a trained REACH-Net."""
    stage, cfg = _cfg("infer", params)
    for s in stage.run(
        cfg,
        checkpoint,
        captures,
        perception,
        out,
        cameras=tuple(camera) if camera else None,
        stride=stride,
        assume_synchronised=assume_synchronised,
        overlay=overlay,
    ):
        typer.echo(
            f"infer {s['take_id']}: {s['frames']} frames from {', '.join(s['cameras'])} (person seen in "
            f"{100 * s['person_seen_share']:.0f} % of views), {s['frames_per_s']:.1f} frames/s -> {out / s['take_id']}"
        )


@app.command("arctic")
@user_errors
def arctic(
    params: ParamsOption = Path("params.yaml"),
    root: Annotated[
        Path | None,
        typer.Option(
            help="ARCTIC data root with raw_seqs/, meta/misc.json, images/ or cropped_images/, optionally "
            "processed_seqs/ (default: params arctic.root)."
        ),
    ] = None,
    checkpoint: Annotated[
        Path, typer.Option(help="The trained REACH-Net (default: pipeline/train/s2/model.pt).")
    ] = paths.TRAIN / "s2" / "model.pt",
    perception: PerceptionOption = paths.PERCEPTION,
    tokens_dir: Annotated[
        Path, typer.Option("--tokens", help="REACH tokens whose training labels give the mean-pose reference.")
    ] = paths.TOKENS,
    out: Annotated[Path, typer.Option(help="per_frame.parquet + per_sequence.parquet."), OUTPUT] = paths.EVAL
    / "arctic",
    metrics: Annotated[Path, typer.Option(help="Flat metrics JSON."), OUTPUT] = paths.METRICS / "arctic.json",
    subject: Annotated[
        list[str] | None, typer.Option(help="Evaluate these subjects only, repeatable (default: all under raw_seqs/).")
    ] = None,
) -> None:
    """REACH-Net zero-shot on ARCTIC: MPJPE.ra (wrist-aligned, mm, ARCTIC's frames and valid hands) from the
    allocentric views arctic.views."""
    stage, cfg = _cfg("arctic", params)
    s = stage.run(cfg, root, checkpoint, perception, tokens_dir, out, metrics, subject)

    def mm(v):
        return "n/a" if v is None else f"{v:.1f} mm"

    typer.echo(
        f"arctic: MPJPE.ra {mm(s['mpjpe_ra_mm'])} (mean pose {mm(s['mean_pose_mpjpe_ra_mm'])}), PA-MPJPE "
        f"{mm(s['pa_mpjpe_mm'])} over {s['n_frames']} frames of {s['n_sequences']} sequences; person found in "
        f"{100 * (s['person_share'] or 0):.0f} % of views; {s['seconds']:.1f} s"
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
    tables: Annotated[Path, typer.Option(help="Where the tables go (<name>.md, .tex, .csv)."), OUTPUT] = paths.TABLES,
    figures: Annotated[Path, typer.Option(help="Where the figures go (PNG)."), OUTPUT] = paths.FIGURES,
    readme: Annotated[
        Path, typer.Option(help="The report's README (tables embedded, figures described)."), OUTPUT
    ] = paths.REPORTS / "README.md",
    params: ParamsOption = Path("params.yaml"),
    take: Annotated[
        str | None,
        typer.Option(
            help="Test take of the qualitative and trajectory figures (default: the first by name with "
            "REACH-Net predictions and a capture)."
        ),
    ] = None,
    frames: Annotated[int, typer.Option(min=1, max=8, help="Reference frames (rows) of the qualitative figure.")] = 3,
    occluded_px: Annotated[
        float, typer.Option(min=0.0, help="A hand counts as not visible in a view below this segmented area (px²).")
    ] = 1.0,
) -> None:
    """The paper's tables (Markdown, LaTeX, CSV), figures and reports/README.md from the evaluations."""
    stage, cfg = _cfg("report", params)
    r = stage.run(
        cfg,
        metrics,
        eval_dir,
        captures,
        curves,
        twin_stats,
        tokens_dir / "manifest.json",
        tables,
        figures,
        readme,
        take=take,
        n_frames=frames,
        occluded_px=occluded_px,
    )
    typer.echo(
        f"report: {len(r['tables'])} table files under {tables}, {len(r['figures'])} figures under {figures}, {readme}"
        + (f"; {len(r['warnings'])} missing inputs (listed in {readme})" if r["warnings"] else "")
    )


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
