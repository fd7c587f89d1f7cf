"""The CLI is a thin shell: errors a user can cause are one line on stderr and exit status 1,
and an interrupted stage leaves no half-written output."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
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


@pytest.mark.parametrize(
    "profiles",
    [[], ["micro"], ["paper"], ["paper", "paper-improved"], ["paper", "paper-smoke"], ["real"], ["official"]],
)
def test_params_show_on_the_repository_params_and_every_profile(profiles):
    args = [a for p in profiles for a in ("--profile", str(ROOT / "profiles" / f"{p}.yaml"))]
    proc = _run(["params", "show", *args], ROOT)
    assert proc.returncode == 0, proc.stderr
    shown = yaml.safe_load(proc.stdout)
    assert shown["ablations"]["no_body"]["use_body"] is False  # the mapping section that once crashed it
    if profiles[:1] == ["paper"]:
        assert shown["train"]["s2"]["lr"] is None and shown["train"]["lr"] == pytest.approx(2e-5)


def test_params_show_refuses_a_partial_profile(tmp_path):
    (tmp_path / "p.yaml").write_text("train:\n  lr: 0.00002\n")
    proc = _run(["params", "show", "--profile", str(tmp_path / "p.yaml")], ROOT)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "p.yaml: train: a profile states every key" in proc.stderr


@pytest.mark.parametrize("profiles", [["micro"], ["paper", "paper-smoke"]])
def test_params_set_args_round_trip_through_dvcs_own_override_parser(tmp_path, profiles):
    """`dvc exp run $(reach params set-args …)`: word-split as a shell would, applied by dvc's own
    Hydra override code to a copy of params.yaml, the result is the profiles applied."""
    from dvc.utils.hydra import apply_overrides

    from reach.params import apply_profile, parse_params, read_yaml

    paths = [str(ROOT / "profiles" / f"{p}.yaml") for p in profiles]
    proc = _run(["params", "set-args", *paths], ROOT)
    assert proc.returncode == 0, proc.stderr
    words = proc.stdout.split()
    assert words[::2] == ["-S"] * (len(words) // 2) and "-S synth.n_subjects=" in proc.stdout
    target = tmp_path / "params.yaml"
    target.write_text((ROOT / "params.yaml").read_text())
    apply_overrides(target, words[1::2])
    expected = read_yaml(ROOT / "params.yaml")
    for p in paths:
        expected = apply_profile(expected, read_yaml(Path(p)), p)
    assert parse_params(read_yaml(target)) == parse_params(expected)


def test_sigterm_leaves_no_partial_output(tmp_path):
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["synth"].update(n_subjects=3, duration_s=3.0, fps=10.0, room_width=160, room_height=120, chest_size=128)
    params["split"].update(n_val=1, n_test=1)  # synth checks the split before it renders
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    proc = subprocess.Popen(
        REACH + ["synth", "--captures", "out/c", "--truth", "out/t", "--workers", "1"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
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
