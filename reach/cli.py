"""The ``reach`` command line: one thin sub-command per pipeline stage, no logic of its own.

Each command reads ``params.yaml`` once (:func:`reach.params.load_params`), passes plain typed
values to a pure function, and turns the errors users can cause (a broken capture, a bad param)
into one line on stderr and exit status 1.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Annotated, Callable

import typer
import yaml

from reach import paths
from reach.params import ParamsError, apply_overlay, flatten, load_params, parse_params, read_yaml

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
    through the atomic writers, which then remove their temporary outputs."""
    import signal

    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))


params_app = typer.Typer(help="Inspect and apply parameter profiles.", no_args_is_help=True)
app.add_typer(params_app, name="params")

ParamsOption = Annotated[Path, typer.Option("--params", help="The params file to read.")]


def user_errors(fn: Callable) -> Callable:
    """Turn the errors a user can cause into one line on stderr and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from reach.io.errors import CaptureError

        try:
            return fn(*args, **kwargs)
        except (CaptureError, ParamsError, FileNotFoundError) as exc:
            typer.echo(f"reach {fn.__name__.replace('_', '-')}: error: {exc}", err=True)
            raise typer.Exit(1) from None

    return wrapper


@params_app.command("show")
@user_errors
def params_show(params: ParamsOption = Path("params.yaml")) -> None:
    """Print the validated params, defaults filled in."""
    import dataclasses

    cfg = load_params(params)
    typer.echo(yaml.safe_dump(_plain(dataclasses.asdict(cfg)), sort_keys=False), nl=False)


@params_app.command("apply")
@user_errors
def params_apply(
    profile: Annotated[Path, typer.Argument(help="A partial params file, e.g. profiles/paper.yaml.")],
    params: ParamsOption = Path("params.yaml"),
) -> None:
    """Merge a profile into params.yaml (validated first; the file stays plain YAML)."""
    merged = apply_overlay(read_yaml(params), read_yaml(profile))
    parse_params(merged, src=f"{params} + {profile}")
    from reach.io.atomic import atomic_file

    with atomic_file(params, "w") as fh:
        yaml.safe_dump(merged, fh, sort_keys=False)
    typer.echo(f"applied {profile} to {params}")


@params_app.command("set-args")
@user_errors
def params_set_args(
    profile: Annotated[Path, typer.Argument(help="A partial params file, e.g. profiles/paper.yaml.")],
) -> None:
    """Print a profile as `-S key=value` arguments for `dvc exp run`."""
    overlay = read_yaml(profile)
    parse_params(overlay, src=str(profile))
    args = [f"-S {key}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"
            for key, value in flatten(overlay).items()]
    typer.echo(" ".join(args))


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
        typer.echo(f"{take_dir}: ok — take {cap.take.take_id}, room {cap.take.room_id}, "
                   f"{len(frames)} room cameras ({', '.join(f'{c}: {n} frames' for c, n in frames.items())}), "
                   f"{len(cap.chest_videos)} chest cameras, {len(cap.calibration.markers.corners)} markers")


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
    write_arctic_twin(out, n_subjects=a.n_subjects, seqs_per_subject=a.seqs_per_subject, n_frames=a.n_frames,
                      width=a.width, height=a.height, seed=cfg.base.seed)
    typer.echo(f"synth-arctic: {a.n_subjects * a.seqs_per_subject} sequences under {out}")


def _plain(obj):
    """Dataclass dicts hold tuples and mapping proxies; YAML wants lists and dicts."""
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    if hasattr(obj, "items"):
        return {k: _plain(v) for k, v in obj.items()}
    return obj


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
