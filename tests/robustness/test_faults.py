"""Bad inputs and faults, as a user meets them on the command line.

Every case breaks one thing and asserts the exit-code convention of ``docs/architecture.md``:
exit status 1, exactly one line on stderr that names the file (and the field, where there is one),
no traceback, no partial or stale output — and that the same command succeeds once the input is
repaired. The cases run in-process (typer's test runner) except the interruptions, which need a
real process to signal.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tiny_capture import make_take, write_video
from typer.testing import CliRunner

from reach.cli import app

ROOT = Path(__file__).resolve().parents[2]


def run(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


def assert_one_line_error(res, *names: str) -> str:
    """Exit 1, one line ``reach <command>: error: …`` on stderr (its last; progress bars may come
    before it) naming each of ``names``, and the failure went through the CLI's error path (no
    exception escaped: no traceback)."""
    assert res.exit_code == 1, (res.exit_code, res.output, res.exception)
    assert isinstance(res.exception, SystemExit), f"an exception escaped: {res.exception!r}"
    lines = res.stderr.strip().splitlines()
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1 and lines[-1] == errors[0], res.stderr  # before it: progress bars only
    assert errors[0].startswith("reach "), errors[0]
    assert "Traceback" not in res.output
    for name in names:
        assert name in errors[0], (name, errors[0])
    return errors[0]


def no_hidden_leftovers(folder: Path) -> None:
    left = [p for p in folder.rglob(".*") if ".tmp-" in p.name or ".old-" in p.name]
    assert left == [], left


# --------------------------------------------------------------------------------------------
# The capture layout, through `reach check-capture`
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    return make_take(tmp_path_factory.mktemp("template") / "t000", n_room=3)


@pytest.fixture
def take(template: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "captures" / "t000"
    shutil.copytree(template, dst)
    return dst


def _edit(path: Path, fn: Callable[[dict], None]) -> None:
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


def _set(path: str, value) -> Callable[[dict], None]:
    def fn(d: dict) -> None:
        *keys, last = path.split(".")
        for k in keys:
            d = d[k]
        d[last] = value

    return fn


def _truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


#: (case id, how to break the take, words the error must name)
CAPTURE_FAULTS: list[tuple[str, Callable[[Path], None], tuple[str, ...]]] = [
    ("missing calibration", lambda t: (t / "calibration.json").unlink(), ("calibration.json",)),
    ("missing take.json", lambda t: (t / "take.json").unlink(), ("take.json",)),
    ("missing subject.json", lambda t: (t / "subject.json").unlink(), ("subject.json",)),
    ("calibration not JSON", lambda t: (t / "calibration.json").write_text("{oops"), ("calibration.json",)),
    ("calibration a JSON list", lambda t: (t / "calibration.json").write_text("[1, 2]"), ("calibration.json",)),
    ("take.json empty", lambda t: (t / "take.json").write_text(""), ("take.json",)),
    ("take fps zero", lambda t: _edit(t / "take.json", _set("fps", 0)), ("take.json", "fps")),
    ("take fps a string", lambda t: _edit(t / "take.json", _set("fps", "thirty")), ("take.json", "fps")),
    (
        "take_id differs from folder",
        lambda t: _edit(t / "take.json", _set("take_id", "t999")),
        ("take.json", "take_id"),
    ),
    (
        "take_id ends in a newline",
        lambda t: _edit(t / "take.json", _set("take_id", "t000\n")),
        ("take.json", "take_id"),
    ),
    ("take_id with a slash", lambda t: _edit(t / "take.json", _set("take_id", "../t000")), ("take.json", "take_id")),
    ("subject differs", lambda t: _edit(t / "subject.json", _set("subject_id", "s02")), ("subject.json", "subject_id")),
    ("subject id with shell chars", lambda t: _edit(t / "subject.json", _set("subject_id", "s;rm")), ("subject.json",)),
    ("negative hand length", lambda t: _edit(t / "subject.json", _set("hand_length_m", -0.1)), ("subject.json",)),
    ("room video missing", lambda t: (t / "room" / "cam01.mp4").unlink(), ("cam01",)),
    ("uncalibrated room video", lambda t: write_video(t / "room" / "cam09.mp4"), ("cam09",)),
    ("chest video missing", lambda t: (t / "chest" / "left.mp4").unlink(), ("left.mp4",)),
    ("room video truncated", lambda t: _truncate(t / "room" / "cam00.mp4"), ("cam00.mp4",)),
    ("chest video truncated", lambda t: _truncate(t / "chest" / "right.mp4"), ("right.mp4",)),
    ("video of zero bytes", lambda t: (t / "room" / "cam02.mp4").write_bytes(b""), ("cam02.mp4",)),
    ("video of noise bytes", lambda t: (t / "room" / "cam02.mp4").write_bytes(os.urandom(4096)), ("cam02.mp4",)),
    ("video of the wrong size", lambda t: write_video(t / "room" / "cam00.mp4", size=(48, 24)), ("cam00",)),
    ("video of the wrong fps", lambda t: write_video(t / "room" / "cam00.mp4", fps=12.0), ("cam00",)),
    ("a one-frame video", lambda t: write_video(t / "chest" / "left.mp4", n=1), ("left.mp4", "frame")),
    (
        "a video that is a folder",
        lambda t: ((t / "room" / "cam01.mp4").unlink(), (t / "room" / "cam01.mp4").mkdir()),
        ("cam01.mp4",),
    ),
    (
        "R not a rotation",
        lambda t: _edit(t / "calibration.json", _set("room_cameras.cam00.R", np.eye(3).tolist()[:2] + [[0, 0, 2.0]])),
        ("calibration.json", "cam00"),
    ),
    (
        "NaN in K",
        lambda t: (t / "calibration.json").write_text((t / "calibration.json").read_text().replace("30.0", "NaN", 1)),
        ("calibration.json",),
    ),
    (
        "K of the wrong shape",
        lambda t: _edit(t / "calibration.json", _set("room_cameras.cam01.K", [[1, 0], [0, 1]])),
        ("calibration.json", "cam01"),
    ),
    (
        "unknown marker dictionary",
        lambda t: _edit(t / "calibration.json", _set("markers.dictionary", "DICT_9X9_1")),
        ("calibration.json", "dictionary"),
    ),
    (
        "negative marker size",
        lambda t: _edit(t / "calibration.json", _set("markers.marker_size", -0.15)),
        ("calibration.json",),
    ),
    (
        "camera id with a slash",
        lambda t: _edit(
            t / "calibration.json", lambda d: d["room_cameras"].update({"a/b": d["room_cameras"].pop("cam02")})
        ),
        ("calibration.json",),
    ),
    (
        "two room cameras, min_views 3",
        lambda t: (
            _edit(t / "calibration.json", lambda d: d["room_cameras"].pop("cam02")),
            (t / "room" / "cam02.mp4").unlink(),
        ),
        ("calibration.json", "min_views"),
    ),
]


def _has_key(d: dict, dotted: str) -> bool:
    for k in dotted.split("."):
        if not isinstance(d, dict) or k not in d:
            return False
        d = d[k]
    return True


@pytest.mark.parametrize("case, breaks, names", CAPTURE_FAULTS, ids=[c[0] for c in CAPTURE_FAULTS])
def test_check_capture_names_the_broken_file_and_a_repaired_take_passes(template, take, case, breaks, names):
    ok = run("check-capture", take, "--params", ROOT / "params.yaml")
    assert ok.exit_code == 0, ok.output
    breaks(take)
    assert_one_line_error(run("check-capture", take, "--params", ROOT / "params.yaml"), *names)
    shutil.rmtree(take)
    shutil.copytree(template, take)
    assert run("check-capture", take, "--params", ROOT / "params.yaml").exit_code == 0


def test_captures_folders_that_hold_no_take(tmp_path):
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run("sync", "--captures", tmp_path / "empty", "--out", tmp_path / "s"), "empty", "take.json")
    assert_one_line_error(run("sync", "--captures", tmp_path / "nope", "--out", tmp_path / "s"), "nope")
    (tmp_path / "file").write_text("x")
    assert_one_line_error(run("sync", "--captures", tmp_path / "file" / "c", "--out", tmp_path / "s"), "file")
    assert not (tmp_path / "s").exists()


def test_two_takes_with_one_id_are_refused_before_any_work(template, tmp_path):
    for room in ("room_a", "room_b"):
        shutil.copytree(template, tmp_path / "captures" / room / "t000")
    res = run("sync", "--captures", tmp_path / "captures", "--out", tmp_path / "sync")
    assert_one_line_error(res, "t000", "take_id")
    assert not (tmp_path / "sync").exists()


def test_a_take_without_strobe_fails_sync_naming_the_video_and_writes_nothing(take, tmp_path):
    res = run("sync", "--captures", take.parent, "--out", tmp_path / "sync", "--params", ROOT / "params.yaml")
    assert_one_line_error(res, "cam00")
    assert not (tmp_path / "sync").exists()
    no_hidden_leftovers(tmp_path)


def test_a_symlinked_take_is_found_once(template, tmp_path):
    shutil.copytree(template, tmp_path / "data" / "t000")
    (tmp_path / "captures").mkdir()
    os.symlink(tmp_path / "data" / "t000", tmp_path / "captures" / "t000")
    os.symlink(tmp_path / "data", tmp_path / "captures" / "again")  # the same take twice through links
    res = run("check-capture", tmp_path / "captures", "--params", ROOT / "params.yaml")
    assert res.exit_code == 0 and res.stdout.count(": ok") == 1, res.output


# --------------------------------------------------------------------------------------------
# Params and profiles
# --------------------------------------------------------------------------------------------


def _params(tmp_path: Path, edit: Callable[[dict], None] | None = None, text: str | None = None) -> Path:
    path = tmp_path / "params.yaml"
    if text is not None:
        path.write_text(text)
        return path
    d = yaml.safe_load((ROOT / "params.yaml").read_text())
    if edit:
        edit(d)
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


PARAMS_FAULTS: list[tuple[str, Callable[[dict], None] | str, tuple[str, ...]]] = [
    ("unknown section", lambda d: d.update(sink={"a": 1}), ("sink",)),
    ("unknown key", lambda d: d["sync"].update(wrokers=2), ("sync.wrokers",)),
    ("string for an int", lambda d: d["sync"].update(workers="two"), ("sync.workers",)),
    ("bool for an int", lambda d: d["tokens"].update(stride=True), ("tokens.stride",)),
    ("out of range", lambda d: d["synth"].update(fps=0), ("synth.fps",)),
    ("NaN", lambda d: d["train"].update(lr=float("nan")), ("train.lr",)),
    ("infinite", lambda d: d["train"].update(lr=float("inf")), ("train.lr",)),
    ("even median window", lambda d: d["sync"].update(baseline_frames=14), ("sync.baseline_frames",)),
    ("ratio out of [0, 1]", lambda d: d["annotate"].update(ratios=[0.5, 1.5]), ("annotate.ratios[1]",)),
    ("duplicate rooms", lambda d: d["synth"].update(rooms=["living_a", "living_a"]), ("synth.rooms",)),
    ("empty rooms", lambda d: d["synth"].update(rooms=[]), ("synth.rooms",)),
    ("unknown choice", lambda d: d["triangulate"].update(method="vote"), ("triangulate.method",)),
    ("unknown baseline", lambda d: d["baselines"].update(names=["hamer", "dino"]), ("baselines.names",)),
    ("ablation name with shell characters", lambda d: d["ablations"].update({"x;rm -rf ~": {}}), ("ablations",)),
    ("ablation name climbing out", lambda d: d["ablations"].update({"../x": {}}), ("ablations",)),
    ("a section that is a list", lambda d: d.update(sync=[1, 2]), ("sync",)),
    ("bad YAML", "sync: [1, 2\n", ("params.yaml",)),
    ("a Python object tag", "sync: !!python/object:os.system {}\n", ("params.yaml",)),
    ("YAML that is a list", "- 1\n- 2\n", ("params.yaml",)),
]


@pytest.mark.parametrize("case, edit, names", PARAMS_FAULTS, ids=[c[0] for c in PARAMS_FAULTS])
def test_bad_params_are_one_line_naming_the_key(tmp_path, case, edit, names):
    path = _params(tmp_path, text=edit) if isinstance(edit, str) else _params(tmp_path, edit)
    assert_one_line_error(run("params", "show", "--params", path), *names)
    assert run("params", "show", "--params", _params(tmp_path)).exit_code == 0


def test_params_that_are_missing_or_a_folder(tmp_path):
    assert_one_line_error(run("params", "show", "--params", tmp_path / "none.yaml"), "none.yaml")
    (tmp_path / "dir.yaml").mkdir()
    assert_one_line_error(run("params", "show", "--params", tmp_path / "dir.yaml"), "dir.yaml")


def test_profiles_that_leave_keys_out_or_name_unknown_sections(tmp_path):
    partial = tmp_path / "partial.yaml"
    partial.write_text("sync:\n  workers: 1\n")
    assert_one_line_error(run("params", "show", "--profile", partial, "--params", ROOT / "params.yaml"), "sync")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("nonsense:\n  a: 1\n")
    assert_one_line_error(run("params", "show", "--profile", unknown, "--params", ROOT / "params.yaml"), "nonsense")


def test_an_unknown_variant_on_the_command_line(tmp_path):
    params = ROOT / "params.yaml"
    assert_one_line_error(run("ablation", "no_such", "--params", params, "--tokens", tmp_path), "no_such")
    assert_one_line_error(run("baseline", "no_such", "--params", params, "--tokens", tmp_path), "no_such")
    assert_one_line_error(run("train", "--ablation", "no_such", "--params", params, "--tokens", tmp_path), "no_such")


# --------------------------------------------------------------------------------------------
# Checkpoints, through `reach infer`
# --------------------------------------------------------------------------------------------


def _bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _checkpoint(path: Path, payload) -> Path:
    torch.save(payload, path)
    return path


def _valid_payload() -> dict:
    from reach.models.reach_net import ReachNet, ReachNetConfig

    cfg = ReachNetConfig(pose_dim=16, pose_layers=1, pose_heads=2, dim=32, layers=1, heads=4, body_dim=8, hand_dim=6)
    import dataclasses

    net = ReachNet(cfg)
    return {
        "format": "reach-checkpoint",
        "version": 1,
        "model": "reach_net",
        "config": dataclasses.asdict(cfg),
        "state_dict": net.state_dict(),
        "meta": {},
    }


CHECKPOINT_FAULTS: list[tuple[str, Callable[[Path], Path]]] = [
    ("missing", lambda d: d / "none.pt"),
    ("zero bytes", lambda d: _bytes(d / "z.pt", b"")),
    ("noise bytes", lambda d: _bytes(d / "n.pt", os.urandom(2048))),
    ("a folder", lambda d: (d / "f.pt").mkdir() or d / "f.pt"),
    ("a list", lambda d: _checkpoint(d / "l.pt", [1, 2, 3])),
    ("another format", lambda d: _checkpoint(d / "o.pt", {**_valid_payload(), "format": "other"})),
    ("no config", lambda d: _checkpoint(d / "c.pt", {k: v for k, v in _valid_payload().items() if k != "config"})),
    (
        "an unknown config key",
        lambda d: _checkpoint(d / "k.pt", {**_valid_payload(), "config": {**_valid_payload()["config"], "wings": 2}}),
    ),
    (
        "a config asking for a huge model",
        lambda d: _checkpoint(
            d / "h.pt", {**_valid_payload(), "config": {**_valid_payload()["config"], "dim": 2**17, "layers": 48}}
        ),
    ),
    (
        "a state dict of other keys",
        lambda d: _checkpoint(d / "s.pt", {**_valid_payload(), "state_dict": {"w": torch.zeros(2)}}),
    ),
    ("another model", lambda d: _checkpoint(d / "m.pt", {**_valid_payload(), "model": "hamer"})),
    ("a pickled object", lambda d: _checkpoint(d / "p.pt", {**_valid_payload(), "meta": {"x": Path("x")}})),
]


@pytest.mark.parametrize("case, make", CHECKPOINT_FAULTS, ids=[c[0] for c in CHECKPOINT_FAULTS])
def test_bad_checkpoints_are_one_line_naming_the_file(take, tmp_path, case, make):
    ckpt = make(tmp_path)
    res = run("infer", ckpt, take, "--out", tmp_path / "out", "--params", ROOT / "params.yaml")
    line = assert_one_line_error(res, ckpt.name)
    assert "weights_only" not in line  # PyTorch's advice to load untrusted files is not passed on
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------------------------
# The ARCTIC reader, through `reach arctic`
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def arctic_root(tmp_path_factory) -> Path:
    from reach.synth.arctic import write_arctic_twin

    root = tmp_path_factory.mktemp("arctic") / "arctic"
    write_arctic_twin(root, n_subjects=1, seqs_per_subject=1, n_frames=3, width=64, height=48, seed=0)
    return root


ARCTIC_FAULTS: list[tuple[str, Callable[[Path], None], tuple[str, ...]]] = [
    ("misc.json missing", lambda r: (r / "meta" / "misc.json").unlink(), ("misc.json",)),
    ("misc.json not JSON", lambda r: (r / "meta" / "misc.json").write_text("{"), ("misc.json",)),
    ("misc.json a list", lambda r: (r / "meta" / "misc.json").write_text("[]"), ("misc.json",)),
    ("raw_seqs missing", lambda r: shutil.rmtree(r / "raw_seqs"), ("raw_seqs",)),
]


@pytest.mark.parametrize("case, breaks, names", ARCTIC_FAULTS, ids=[c[0] for c in ARCTIC_FAULTS])
def test_a_broken_arctic_root_fails_before_any_model_loads(arctic_root, tmp_path, case, breaks, names):
    root = tmp_path / "arctic"
    shutil.copytree(arctic_root, root)
    breaks(root)
    res = run(
        "arctic",
        "--root",
        root,
        "--checkpoint",
        tmp_path / "none.pt",
        "--params",
        ROOT / "params.yaml",
        "--out",
        tmp_path / "out",
        "--metrics",
        tmp_path / "m.json",
    )
    assert_one_line_error(res, *names)
    assert not (tmp_path / "out").exists() and not (tmp_path / "m.json").exists()


def test_an_arctic_subject_that_is_not_there(arctic_root, tmp_path):
    res = run(
        "arctic",
        "--root",
        arctic_root,
        "--subject",
        "s99",
        "--checkpoint",
        tmp_path / "none.pt",
        "--params",
        ROOT / "params.yaml",
        "--out",
        tmp_path / "out",
        "--metrics",
        tmp_path / "m.json",
    )
    assert_one_line_error(res, "s99")


# --------------------------------------------------------------------------------------------
# The file system
# --------------------------------------------------------------------------------------------


def test_an_output_under_a_regular_file(tmp_path):
    (tmp_path / "file").write_text("x")
    params = _params(tmp_path, lambda d: d["synth_arctic"].update(n_subjects=1, seqs_per_subject=1, n_frames=2))
    res = run("synth-arctic", "--out", tmp_path / "file" / "arctic", "--params", params)
    assert_one_line_error(res, "file")
    assert (tmp_path / "file").read_text() == "x"


#: (command and its arguments, an output option): the check that outputs can be written runs
#: before any input is read, so every input may be missing here and the error names the output.
OUTPUT_OPTIONS = [
    (["synth"], "--stats"),
    (["synth-arctic"], "--out"),
    (["sync"], "--out"),
    (["pretrain-corpus"], "--stats"),
    (["pretrain"], "--metrics"),
    (["perception-eval"], "--metrics"),
    (["body2d"], "--out"),
    (["chest-pose"], "--out"),
    (["triangulate"], "--out"),
    (["annotate-hands"], "--out"),
    (["annotation-accuracy"], "--figure"),
    (["tokens"], "--out"),
    (["train", "--stage", "1"], "--curves"),
    (["baseline", "hamer"], "--out"),
    (["evaluate", "m", "--mean-pose"], "--metrics"),
    (["infer", "none.pt", "none"], "--out"),
    (["arctic"], "--metrics"),
    (["report"], "--readme"),
]


@pytest.mark.parametrize("args, option", OUTPUT_OPTIONS, ids=[a[0] for a, _ in OUTPUT_OPTIONS])
def test_an_unwritable_output_fails_before_any_work(tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)  # every default input and output is under an empty folder
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    (tmp_path / "file").write_text("x")
    res = run(*args, option, "file/out")
    assert_one_line_error(res, "file/out", "is a file, not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "params.yaml"]  # nothing written


def test_reports_that_cannot_be_written(tmp_path):
    (tmp_path / "file").write_text("x")
    res = run(
        "report",
        "--metrics",
        tmp_path / "m",
        "--eval",
        tmp_path / "e",
        "--captures",
        tmp_path / "c",
        "--curves",
        tmp_path / "cu",
        "--twin-stats",
        tmp_path / "t.json",
        "--tokens",
        tmp_path / "tok",
        "--tables",
        tmp_path / "file" / "tables",
        "--figures",
        tmp_path / "f",
        "--readme",
        tmp_path / "R.md",
        "--params",
        ROOT / "params.yaml",
    )
    assert_one_line_error(res, "file")


# --------------------------------------------------------------------------------------------
# Interruption with workers: SIGINT, SIGTERM, SIGKILL mid-run, then a rerun
# --------------------------------------------------------------------------------------------


def _synth_params(tmp_path: Path) -> Path:
    def edit(d: dict) -> None:
        d["synth"].update(n_subjects=4, duration_s=2.0, fps=10.0, room_width=160, room_height=120, chest_size=128)
        d["split"].update(n_val=1, n_test=1)

    return _params(tmp_path, edit)


#: the synth command the interruption cases run, and rerun
SYNTH_ARGS = ["synth", "--captures", "out/c", "--truth", "out/t", "--stats", "out/s.json", "--figure", "out/f.png",
              "--workers", "2"]  # fmt: skip


def _start_synth(tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from reach.cli import app; sys.argv[0] = 'reach'; app()",
            *SYNTH_ARGS,
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for_a_first_file(proc: subprocess.Popen, root: Path) -> None:
    deadline = time.monotonic() + 180
    while proc.poll() is None and time.monotonic() < deadline:
        if root.exists() and any(f.is_file() for f in root.rglob("*")):
            return
        time.sleep(0.05)
    raise AssertionError("synth finished (or failed) before it wrote anything to interrupt")


def _children_gone(pgid: int, within_s: float = 20.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_a_split_the_subjects_cannot_hold_fails_before_synth_renders(tmp_path):
    params = _params(tmp_path, lambda d: (d["synth"].update(n_subjects=4), d["split"].update(n_val=2, n_test=2)))
    out = tmp_path / "out"
    res = run("synth", "--params", params, *[str(out / a) if a.startswith("out/") else a for a in SYNTH_ARGS[1:]])
    assert_one_line_error(res, "split", "4 subjects")
    assert not out.exists()  # nothing rendered


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_interrupted_synth_with_workers_leaves_nothing_and_reruns(tmp_path, sig, code):
    _synth_params(tmp_path)
    proc = _start_synth(tmp_path)
    _wait_for_a_first_file(proc, tmp_path / "out")
    proc.send_signal(sig)
    assert proc.wait(timeout=120) == code
    assert _children_gone(proc.pid), "a worker outlived the interrupted stage"
    out = tmp_path / "out"
    visible = [p.name for p in out.iterdir() if not p.name.startswith(".")] if out.exists() else []
    assert visible == [], f"partial outputs: {visible}"
    if sig != signal.SIGKILL:  # SIGKILL cannot clean up: its hidden temp folders are the next run's job
        no_hidden_leftovers(tmp_path)
    rerun = subprocess.run(
        [
            sys.executable,
            "-m",
            "reach.cli",
            *SYNTH_ARGS,
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert len(list((out / "c").iterdir())) == 4
    no_hidden_leftovers(tmp_path)
