"""Worker pools that stop with their parent: :func:`process_map`.

A stage that fans takes or videos out to processes must not outlive an interruption: on an error,
Ctrl-C (SIGINT) or SIGTERM in the parent, the queued jobs are cancelled and the running workers
terminated before the exception goes on (so the atomic writers above remove their temporary
outputs); on Linux each worker also asks the kernel to kill it when its parent dies (SIGKILL
included), so no orphan keeps computing.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import TypeVar

J = TypeVar("J")
R = TypeVar("R")

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Worker initializer: SIGKILL this process when its parent exits (Linux ``prctl``); the
    parent handles SIGINT, so workers ignore it (a terminal's Ctrl-C reaches the whole group)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _terminate(pool: ProcessPoolExecutor, futures: list[Future[R]]) -> None:
    for f in futures:
        f.cancel()
    processes = list((pool._processes or {}).values())  # the executor has no public handle on them
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(timeout=5)


def process_map(fn: Callable[[J], R], jobs: Iterable[J], workers: int, desc: str, unit: str) -> Iterator[R]:
    """``fn(job)`` for every job, in job order, in up to ``workers`` spawned processes (in this
    process when ``workers`` is 1 or there is one job), with a progress bar on stderr.

    ``fn`` and the jobs must pickle. On any exception (a job's, or one raised into the caller
    while it consumes the results: KeyboardInterrupt, SystemExit from SIGTERM) or when the caller
    stops iterating, queued jobs are cancelled and workers terminated before it propagates."""
    from tqdm.auto import tqdm

    jobs = list(jobs)
    if workers < 1:
        raise ValueError(f"workers: expected >= 1, got {workers}")
    with tqdm(total=len(jobs), desc=desc, unit=unit) as bar:
        if workers == 1 or len(jobs) <= 1:
            for job in jobs:
                result = fn(job)
                bar.update()
                yield result
            return
        pool = ProcessPoolExecutor(
            min(workers, len(jobs)), mp_context=mp.get_context("spawn"), initializer=_die_with_parent
        )
        futures: list[Future[R]] = []
        try:
            futures = [pool.submit(fn, job) for job in jobs]
            for f in futures:
                result = f.result()
                bar.update()
                yield result
        except BaseException:
            _terminate(pool, futures)
            raise
        pool.shutdown()
