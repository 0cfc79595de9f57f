"""Run the compiled closed loop in a child process, so that the C cannot take ctrlgen with it.

The child is a fork of this process made once for a compiled controller (its cffi module is
already loaded) and reused for every run of it, so a run costs two pipe messages and copying
its arrays through shared memory, not a fork. Its stdout and stderr go to private files. The
parent waits at most a time limit derived from the number of steps; a crash, an endless loop,
an exit from inside the C, or output on stdout or stderr becomes a :class:`SILError`: one line
naming the controller and the step reached. The child is then gone and the next run forks a
fresh one. One child lives at a time (switching controllers forks again), so its copy of this
process's memory does not multiply. Ctrl-C stops it too.
"""

from __future__ import annotations

import atexit
import ctypes
import faulthandler
import mmap
import os
import pickle
import select
import signal
import struct
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# seconds allowed per closed-loop step (a step takes about a microsecond) and a fixed allowance
SECONDS_PER_STEP = 1e-4
SECONDS_FIXED = 2.0
_CTYPES = {np.dtype(np.float64): "double[]", np.dtype(np.int32): "int32_t[]", np.dtype(np.int16): "int16_t[]"}
_REPLY = struct.Struct("<qd")  # steps run, seconds
_ALIGN = 64
PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None)


class SILError(RuntimeError):
    """The C of a controller crashed, hung, exited or printed during a SIL run (one line)."""


def time_limit(steps: int) -> float:
    return SECONDS_FIXED + SECONDS_PER_STEP * steps


@dataclass(frozen=True)
class Out:
    """An output array of the call: ``count`` items of ``dtype``, initialised to ``fill``."""

    dtype: type
    count: int
    fill: float = 0


def call_isolated(built, function: str, args: list, *, steps: int, h: float, reached: Callable[[list[np.ndarray]], int]):
    """``built.lib.<function>(*args)`` in the controller's child process.

    ``args`` are ints, ndarrays (inputs, copied in) and :class:`Out` (outputs, returned as
    arrays). ``reached(outputs)`` tells, after a failure, how many steps the loop had started.
    Returns (the call's return value, its seconds, the output arrays).
    """
    with _LOCK:
        global _current
        need = sum(_size(a) for a in args if not isinstance(a, int))
        if _current is None or _current.built is not built or _current.capacity < need:
            _close_current()
            _current = _Worker(built, max(need, 1 << 20))
        w = _current
        items, views, outs = w.lay_out(args)
        try:
            status, n, seconds = w.call(function, items, time_limit(steps))
            if status != "ok":
                _current = None
                raise SILError(_failure(built.prefix, status, w, steps, h, reached([views[i] for i in outs])))
            printed = w.printed()
            if printed:
                _close_current()
                raise SILError(f"sil: {built.prefix}: the C wrote {printed}; a controller must not print")
        except BaseException:
            if _current is w:
                _close_current()  # interrupted while waiting: the child is stopped too
            raise
        return n, seconds, [views[i].copy() for i in outs]


def _size(a) -> int:
    nbytes = a.count * np.dtype(a.dtype).itemsize if isinstance(a, Out) else a.nbytes
    return (nbytes + _ALIGN - 1) // _ALIGN * _ALIGN + _ALIGN


def _failure(label: str, status, w: _Worker, steps: int, h: float, k: int) -> str:
    k = max(1, k)
    said = w.first_line_of_stderr()
    where = f"in step {k} of {steps} (t = {(k - 1) * h:.6g} s)" + (f": {said}" if said else "")
    if status == "timeout":
        return f"sil: {label}: the C did not finish within {time_limit(steps):.3g} s, stopped {where}: an endless loop?"
    if os.WIFSIGNALED(status):
        return f"sil: {label}: the C crashed ({signal.Signals(os.WTERMSIG(status)).name}) {where}"
    code = os.WEXITSTATUS(status)
    if code == 70:
        return f"sil: {label}: the harness failed in the child process {where}"
    return f"sil: {label}: the C exited (status {code}) {where}"


class _Worker:
    """One child process serving calls into one compiled controller."""

    def __init__(self, built, capacity: int):
        self.built, self.capacity, self.last = built, capacity, None
        self.mem = mmap.mmap(-1, capacity)  # shared with the child
        self.view = np.frombuffer(self.mem, dtype=np.uint8)
        self.out, self.err = tempfile.TemporaryFile(), tempfile.TemporaryFile()
        self.seen = [0, 0]
        cmd_r, self.cmd_w = os.pipe()
        self.rep_r, rep_w = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            os.close(self.cmd_w)
            os.close(self.rep_r)
            _serve(built, self.view, cmd_r, rep_w, self.out.fileno(), self.err.fileno(), parent)
        os.close(cmd_r)
        os.close(rep_w)
        self.pid, self.pidfd = pid, os.pidfd_open(pid)

    def lay_out(self, args: list) -> tuple[list, list[np.ndarray], list[int]]:
        """Place the arrays in shared memory: (items for the child, views, indices of outputs)."""
        items, views, outs, off = [], [], [], 0
        for a in args:
            if isinstance(a, int):
                items.append(a)
                views.append(None)
                continue
            dtype = np.dtype(a.dtype)
            count = a.count if isinstance(a, Out) else a.size
            v = self.view[off : off + count * dtype.itemsize].view(dtype)
            if isinstance(a, Out):
                v[:] = a.fill
                outs.append(len(views))
            else:
                v[:] = a.ravel()
            items.append((_CTYPES[dtype], off, count * dtype.itemsize))
            views.append(v)
            off += _size(a)
        return items, views, outs

    def call(self, function: str, items: list, limit: float):
        """('ok', n, seconds), or (wait status | 'timeout', 0, 0) when the child is gone."""
        msg = pickle.dumps((function, items))
        try:
            _write_all(self.cmd_w, struct.pack("<I", len(msg)) + msg)
        except BrokenPipeError:
            pass  # the child is gone: its status follows
        ready, _, _ = select.select([self.rep_r, self.pidfd], [], [], limit)
        if self.rep_r in ready:
            data = os.read(self.rep_r, _REPLY.size)
            if len(data) == _REPLY.size:
                n, seconds = _REPLY.unpack(data)
                return "ok", n, seconds
        if not ready:
            self.kill()
            self.last = "timeout"
            return "timeout", 0, 0.0
        self.last = os.waitpid(self.pid, 0)[1]
        self.close_fds()
        return self.last, 0, 0.0

    def printed(self) -> str:
        """What the child wrote since the last call ('' if nothing)."""
        for i, (name, f) in enumerate((("stdout", self.out), ("stderr", self.err))):
            size = os.fstat(f.fileno()).st_size
            if size > self.seen[i]:
                f.seek(self.seen[i])
                head = f.read(40).decode("utf-8", "replace")
                return f"{size - self.seen[i]} bytes to {name} during the run ({head!r})"
        return ""

    def first_line_of_stderr(self) -> str:
        """A sanitizer's report, say."""
        self.err.seek(self.seen[1])
        lines = self.err.read(400).decode("utf-8", "replace").strip().splitlines()
        return lines[0][:200] if lines else ""

    def kill(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        self.close_fds()

    def close_fds(self) -> None:
        for fd in (self.cmd_w, self.rep_r, self.pidfd):
            try:
                os.close(fd)
            except OSError:
                pass
        self.cmd_w = self.rep_r = self.pidfd = -1


def _write_all(fd: int, data: bytes) -> None:
    while data:
        data = data[os.write(fd, data) :]


def _read_exact(fd: int, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = os.read(fd, n - len(buf))
        if not chunk:
            os._exit(0)  # the parent closed the pipe: done
        buf += chunk
    return buf


def _serve(built, view: np.ndarray, cmd: int, reply: int, out_fd: int, err_fd: int, parent: int) -> None:
    """The child's loop: never returns."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        faulthandler.disable()  # a crash is reported by the parent, in one line
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)  # an endless loop dies with ctrlgen
        if os.getppid() != parent:
            os._exit(1)
        os.dup2(out_fd, 1)
        os.dup2(err_fd, 2)
        while True:
            (size,) = struct.unpack("<I", _read_exact(cmd, 4))
            function, items = pickle.loads(_read_exact(cmd, size))
            args = [x if isinstance(x, int) else built.ffi.from_buffer(x[0], view[x[1] : x[1] + x[2]]) for x in items]
            t0 = time.perf_counter()
            n = getattr(built.lib, function)(*args)
            seconds = time.perf_counter() - t0
            _libc.fflush(None)
            _write_all(reply, _REPLY.pack(int(n), seconds))
    except BaseException:
        os._exit(70)


_LOCK = threading.Lock()
_current: _Worker | None = None


def _close_current() -> None:
    global _current
    if _current is not None:
        _current.kill()
        _current = None


atexit.register(_close_current)
