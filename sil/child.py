"""Run the compiled closed loop in a child process, so that the C cannot take ctrlgen with it.

The child is a fork of the current process (the cffi module is already loaded, so a run costs
one fork, a few milliseconds, against seconds for the rest of a SIL check). It writes its
results into shared memory; its stdout goes to a private file. The parent waits at most a time
limit derived from the number of steps; a crash, an endless loop, an exit from inside the C,
or output on stdout becomes a :class:`SILError`: one line naming the controller and the step
reached. Ctrl-C stops the child too.
"""

from __future__ import annotations

import ctypes
import faulthandler
import mmap
import os
import select
import signal
import tempfile
import time
from collections.abc import Callable

import numpy as np

# seconds allowed per closed-loop step (a step takes about a microsecond) and a fixed allowance
SECONDS_PER_STEP = 1e-4
SECONDS_FIXED = 2.0


class SILError(RuntimeError):
    """The C of a controller crashed, hung, exited or printed during a SIL run (one line)."""


def time_limit(steps: int) -> float:
    return SECONDS_FIXED + SECONDS_PER_STEP * steps


def shared_array(n: int, dtype) -> np.ndarray:
    """A zeroed array in anonymous shared memory (written by a forked child, read here)."""
    dtype = np.dtype(dtype)
    buf = mmap.mmap(-1, max(1, n * dtype.itemsize))
    return np.frombuffer(buf, dtype=dtype, count=n)


_libc = ctypes.CDLL(None)
PR_SET_PDEATHSIG = 1


def _child(call: Callable[[], float], result: np.ndarray, out_fd: int, err_fd: int, parent: int) -> None:
    """In the child: never returns."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        faulthandler.disable()  # a crash is reported by the parent, in one line
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)  # an endless loop dies with ctrlgen
        if os.getppid() != parent:
            os._exit(1)
        os.dup2(out_fd, 1)
        os.dup2(err_fd, 2)
        t0 = time.perf_counter()
        n = call()
        result[1] = time.perf_counter() - t0
        _libc.fflush(None)
        result[0] = n
        result[2] = 1.0  # finished
        os._exit(0)
    except BaseException:
        os._exit(70)


def _head(f) -> str:
    """The first line the child wrote to a stream (a sanitizer's report, say), shortened."""
    f.seek(0)
    line = f.read(400).decode("utf-8", "replace").strip().splitlines()
    return line[0][:200] if line else ""


def run_isolated(call: Callable[[], float], *, label: str, steps: int, reached: Callable[[], int], h: float) -> tuple[int, float]:
    """Run ``call`` (the harness loop, returning its step count) in a child process.

    Returns (what ``call`` returned, seconds it took). ``reached()`` tells, after a failure,
    how many steps the loop had started (from what it wrote to shared memory).

    Raises
    ------
    SILError
        Crash, timeout, exit before the end, or output on stdout or stderr; one line.
    """
    result = shared_array(3, np.float64)
    limit = time_limit(steps)
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            _child(call, result, out.fileno(), err.fileno(), parent)
        status = _wait(pid, limit)

        def where() -> str:
            k = max(1, reached())
            said = _head(err)
            return f"in step {k} of {steps} (t = {(k - 1) * h:.6g} s)" + (f": {said}" if said else "")

        if status is None:
            raise SILError(f"sil: {label}: the C did not finish within {limit:.3g} s, stopped {where()}: an endless loop?")
        if os.WIFSIGNALED(status):
            sig = signal.Signals(os.WTERMSIG(status)).name
            raise SILError(f"sil: {label}: the C crashed ({sig}) {where()}")
        code = os.WEXITSTATUS(status)
        if code == 70:
            raise SILError(f"sil: {label}: the harness failed in the child process")
        if result[2] != 1.0:
            raise SILError(f"sil: {label}: the C exited (status {code}) {where()}")
        for name, f in (("stdout", out), ("stderr", err)):
            size = os.fstat(f.fileno()).st_size
            if size:
                raise SILError(f"sil: {label}: the C wrote {size} bytes to {name} during the run ({_head(f)!r}); a controller must not print")
    return int(result[0]), float(result[1])


def _wait(pid: int, limit: float) -> int | None:
    """The child's wait status, or None after killing it at the time limit. Ctrl-C kills it
    and propagates."""
    fd = os.pidfd_open(pid)
    try:
        ready, _, _ = select.select([fd], [], [], limit)
        if not ready:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return None
        return os.waitpid(pid, 0)[1]
    except BaseException:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        raise
    finally:
        os.close(fd)
