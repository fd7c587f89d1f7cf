"""Worker pools that stop with their parent (:func:`reach.io.pool.process_map`)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from reach.io.pool import process_map


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("job 3 failed")
    return x


def test_results_come_in_job_order_in_process_and_in_workers():
    assert list(process_map(_square, range(7), 1, "t", "job")) == [x * x for x in range(7)]
    assert list(process_map(_square, range(7), 2, "t", "job")) == [x * x for x in range(7)]


def test_a_failing_job_stops_the_pool():
    with pytest.raises(ValueError, match="job 3 failed"):
        list(process_map(_fail_on_three, range(8), 2, "t", "job"))
    with pytest.raises(ValueError, match="workers"):
        list(process_map(_square, range(2), 0, "t", "job"))


SCRIPT = """
import os, signal, sys, time
from pathlib import Path
from reach.io.pool import process_map

OUT = Path(sys.argv[1])

def job(i):
    (OUT / f"started-{i}-{os.getpid()}").touch()
    time.sleep(30 if i < 2 else 0.5)
    return i

if __name__ == "__main__":
    signal.signal(signal.SIGTERM, lambda s, f: sys.exit(128 + s))
    signal.signal(signal.SIGINT, signal.default_int_handler)  # a background parent may ignore SIGINT
    for _ in process_map(job, range(40), 2, "t", "job"):
        pass
"""


def _start(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    script, out = tmp_path / "pool_script.py", tmp_path / "marks"
    out.mkdir()
    script.write_text(textwrap.dedent(SCRIPT))
    proc = subprocess.Popen([sys.executable, str(script), str(out)], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(list(out.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(list(out.iterdir())) == 2, "the workers did not start their first jobs"
    return proc, out


def _workers(out: Path) -> set[int]:
    return {int(p.name.rsplit("-", 1)[1]) for p in out.iterdir()}


def _gone(pid: int, within_s: float = 10.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_cancel_the_queue_and_stop_the_workers(tmp_path, sig):
    proc, out = _start(tmp_path)
    proc.send_signal(sig)
    assert proc.wait(timeout=20) != 0  # not after the 40 queued jobs (>= 20 s of work)
    assert all(_gone(pid) for pid in _workers(out))
    started = len(list(out.iterdir()))
    time.sleep(1.0)
    assert len(list(out.iterdir())) == started == 2  # no queued job ran


def test_sigkill_of_the_parent_kills_the_workers(tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    proc, out = _start(tmp_path)
    proc.kill()
    proc.wait(timeout=10)
    assert all(_gone(pid) for pid in _workers(out)), "a worker outlived its SIGKILLed parent"
