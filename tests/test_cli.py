"""The CLI is a thin shell: errors a user can cause are one line on stderr and exit status 1,
and an interrupted stage leaves no half-written output."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

REACH = [sys.executable, "-m", "reach.cli"]
ROOT = Path(__file__).resolve().parents[1]


def _run(args, cwd, **kw):
    return subprocess.run(REACH + args, cwd=cwd, capture_output=True, text=True, timeout=300, **kw)


def test_help_lists_every_stage():
    out = _run(["--help"], ROOT).stdout
    for command in ("synth", "synth-arctic", "check-capture", "params"):
        assert command in out


def test_every_command_prints_its_help():
    """Each command's --help renders (rich markup in a help text, e.g. "[/x]", used to crash it)."""
    from typer.main import get_command
    from typer.testing import CliRunner

    from reach.cli import app

    group = get_command(app)
    runner = CliRunner()
    for name in group.commands:
        res = runner.invoke(app, [name, "--help"])
        assert res.exit_code == 0, f"reach {name} --help: {res.output[-300:]}"
        assert "Usage" in res.output, name


def test_bad_param_is_one_line_naming_the_key(tmp_path):
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({"synth": {"fps": -3}}))
    proc = _run(["synth", "--captures", "c", "--truth", "t"], tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0
    assert "params.yaml: synth.fps: expected a number >= 1.0" in proc.stderr
    assert not (tmp_path / "c").exists()


def test_check_capture_names_the_missing_file(tmp_path):
    take = tmp_path / "take"
    take.mkdir()
    proc = _run(["check-capture", str(take)], tmp_path)
    assert proc.returncode == 1
    assert "calibration.json" in proc.stderr and str(take) in proc.stderr


def test_params_set_args_round_trip(tmp_path):
    proc = _run(["params", "set-args", str(ROOT / "profiles" / "micro.yaml")], ROOT)
    assert proc.returncode == 0
    assert "-S synth.n_subjects=3" in proc.stdout


def test_sigterm_leaves_no_partial_output(tmp_path):
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["synth"].update(n_subjects=3, duration_s=3.0, fps=10.0, room_width=160, room_height=120, chest_size=128)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    proc = subprocess.Popen(REACH + ["synth", "--captures", "out/c", "--truth", "out/t", "--workers", "1"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # interrupt mid-write: once the staging directories hold a first file, with takes still to go
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        if (tmp_path / "out").exists() and any(f.is_file() for f in (tmp_path / "out").rglob("*")):
            break
        time.sleep(0.02)
    assert proc.poll() is None, "synth finished (or failed) before it wrote anything to interrupt"
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=120)
    assert proc.returncode != 0
    left = sorted(p.name for p in (tmp_path / "out").iterdir()) if (tmp_path / "out").exists() else []
    assert left == [], f"left behind: {left}"
