"""Atomic outputs and the one-line file/field errors."""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from reach.io.atomic import atomic_dir, atomic_file, atomic_path, check_writable, write_json_atomic
from reach.io.errors import CaptureError, FileFieldError, ShardError


def test_error_format_and_pickle(tmp_path: Path):
    e = CaptureError(tmp_path / "calibration.json", "expected shape (3, 3),\n got (3, 4)", "room_cameras.cam03.K")
    assert str(e) == f"{tmp_path}/calibration.json: field 'room_cameras.cam03.K': expected shape (3, 3), got (3, 4)"
    assert isinstance(e, ValueError)
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is CaptureError and str(back) == str(e) and back.field == e.field
    assert str(ShardError("d/manifest.json", "file missing")) == "d/manifest.json: file missing"


def test_atomic_dir_replaces_on_success(tmp_path: Path):
    out = tmp_path / "stage"
    with atomic_dir(out) as d:
        (d / "a.txt").write_text("one")
        assert not out.exists()  # nothing visible before the body finished
    assert (out / "a.txt").read_text() == "one"
    with atomic_dir(out) as d:
        (d / "b.txt").write_text("two")
    assert sorted(p.name for p in out.iterdir()) == ["b.txt"]  # fully rewritten, old files gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stage"]


def test_atomic_dir_keeps_previous_on_error(tmp_path: Path):
    out = tmp_path / "stage"
    out.mkdir()
    (out / "keep.txt").write_text("previous")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_dir(out) as d:
                (d / "partial.txt").write_text("half")
                (d / "sub").mkdir()
                raise exc
        assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
        assert (out / "keep.txt").read_text() == "previous"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["stage"]  # no temp dirs left


def test_atomic_dir_error_without_previous(tmp_path: Path):
    out = tmp_path / "deep" / "stage"
    with pytest.raises(ValueError):
        with atomic_dir(out):
            raise ValueError("x")
    assert not out.exists()
    assert list((tmp_path / "deep").iterdir()) == []


def test_atomic_file_and_path(tmp_path: Path):
    f = tmp_path / "x.bin"
    with atomic_file(f, "wb") as fh:
        fh.write(b"abc")
    with pytest.raises(RuntimeError):
        with atomic_file(f, "wb") as fh:
            fh.write(b"zzz")
            raise RuntimeError
    assert f.read_bytes() == b"abc"
    with pytest.raises(ValueError, match="mode"):
        with atomic_file(f, "r"):
            pass
    p = tmp_path / "arr.npy"
    with atomic_path(p) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".npy" and tmp.name.startswith(".")
        np.save(tmp, np.arange(3))
    np.testing.assert_array_equal(np.load(p), np.arange(3))
    with pytest.raises(FileNotFoundError, match="no file"):
        with atomic_path(tmp_path / "never.npy"):
            pass
    assert sorted(q.name for q in tmp_path.iterdir()) == ["arr.npy", "x.bin"]


def test_write_json_atomic(tmp_path: Path):
    p = tmp_path / "m.json"
    write_json_atomic(p, {"b": np.float32(0.5), "a": {"z": np.arange(3), "y": np.int64(4), 2: True}, "p": Path("x/y")})
    text = p.read_text()
    assert text.endswith("\n")
    assert json.loads(text) == {"a": {"2": True, "y": 4, "z": [0, 1, 2]}, "b": 0.5, "p": "x/y"}
    assert text.index('"a"') < text.index('"b"') and text.index('"y"') < text.index('"z"')

    with pytest.raises(ValueError, match=r"m\.json: key 'a\.mpjpe\[1\]'.*not finite"):
        write_json_atomic(p, {"a": {"mpjpe": [1.0, float("nan")]}})
    with pytest.raises(ValueError, match=r"key 'x': array element \[0, 1\] is inf"):
        write_json_atomic(p, {"x": np.array([[1.0, np.inf]])})
    with pytest.raises(TypeError, match="key 'o'"):
        write_json_atomic(p, {"o": object()})
    assert json.loads(p.read_text())["b"] == 0.5  # failed writes left the file alone
    write_json_atomic(p, {"x": float("nan")}, allow_nan=True)
    assert "NaN" in p.read_text()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.json"]


def _dead_pid() -> int:
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return int(proc.stdout)


def test_the_next_writer_removes_what_a_killed_writer_left(tmp_path):
    """A SIGKILLed stage leaves its hidden temp folder; the next run of that output removes it,
    keeps a live writer's, and puts back a previous output that was moved aside."""
    import os

    dead, final = _dead_pid(), tmp_path / "out"
    stale = tmp_path / f".out.tmp-{dead}-{'a' * 12}"
    stale.mkdir()
    (stale / "half.parquet").write_text("x")
    live = tmp_path / f".out.tmp-{os.getppid()}-{'b' * 12}"
    live.mkdir()
    other = tmp_path / f".other.tmp-{dead}-{'c' * 12}"
    other.mkdir()
    with atomic_dir(final) as tmp:
        (tmp / "ok").write_text("1")
    assert not stale.exists() and live.exists() and other.exists()
    assert (final / "ok").read_text() == "1"
    # killed between moving the previous output aside and renaming the new one in
    final_file = tmp_path / "metrics.json"
    aside = tmp_path / f".metrics.old-{dead}-{'d' * 12}.json"
    aside.write_text('{"old": 1}')
    with pytest.raises(RuntimeError), atomic_file(final_file) as fh:  # a rerun that fails too
        fh.write('{"new": 1}')
        raise RuntimeError("fails")
    assert not aside.exists() and final_file.read_text() == '{"old": 1}'


def test_check_writable_names_the_file_in_the_way(tmp_path):
    (tmp_path / "file").write_text("x")
    check_writable(tmp_path / "new" / "deeper" / "out.json")  # missing folders get created
    check_writable(tmp_path)  # an existing folder
    check_writable(tmp_path / "file")  # an existing file is replaced
    for bad in (tmp_path / "file" / "out", tmp_path / "file" / "a" / "b.json"):
        with pytest.raises(FileFieldError, match=r"file is a file, not a folder") as err:
            check_writable(bad)
        assert err.value.path == bad
    assert (tmp_path / "file").read_text() == "x" and not (tmp_path / "new").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_check_writable_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        for bad in (ro, ro / "out.json", ro / "a" / "b"):
            with pytest.raises(FileFieldError, match="no write permission"):
                check_writable(bad)
    finally:
        ro.chmod(0o700)
