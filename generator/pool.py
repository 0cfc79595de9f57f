"""Independent jobs over the cores, results in the order of the jobs.

The workers are forked: they start with the parent's modules and data (a design, the plans),
so nothing but the job and its result crosses a pipe. They start with Ctrl-C ignored (the
parent stops them) and SIGTERM at its default, so an interrupted run prints one line, not a
traceback per worker. The results are those of a serial run: each job is a pure function of
what the parent held when it forked.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

J = TypeVar("J")
R = TypeVar("R")

ENV = "CTRLGEN_JOBS"
"""Worker processes at most (default: the cores this process may use); 1 runs every job here."""


def workers() -> int:
    env = os.environ.get(ENV, "").strip()
    if env.isdigit() and int(env) >= 1:
        return int(env)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (not on Linux)
        return os.cpu_count() or 1


def _worker_signals() -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def ordered_map(fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[R]:
    """``fn(job)`` for each job, in order, in forked workers when there are several jobs and
    cores (``fn`` must be a module-level function; its exceptions reach the caller)."""
    jobs = list(jobs)
    n = min(workers(), len(jobs))
    if n <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        yield from map(fn, jobs)
        return
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)  # inherited by the forks
    try:
        pool = multiprocessing.get_context("fork").Pool(n, initializer=_worker_signals)
    finally:
        signal.signal(signal.SIGINT, sigint)
    try:
        yield from pool.imap(fn, jobs)
        pool.close()
    finally:
        pool.terminate()
        pool.join()
