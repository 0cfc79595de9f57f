"""``ctrlgen campaign FILE``: run a campaign into a folder, resumably, and summarise it.

The folder holds ``campaign.json`` (the campaign's digest: a folder belongs to one campaign),
``results.jsonl`` (one line per finished run, appended and flushed as each task finishes; a
rerun skips the runs it holds, so an interrupted campaign loses at most the tasks in flight),
``summary.json`` / ``summary.txt`` (computed from results.jsonl alone, in run order, so an
interrupted and resumed campaign has the same summary as an uninterrupted one) and ``plots/``.
A lock (``.lock``, flock) refuses a second campaign on the same folder while one runs.
"""

from __future__ import annotations

import fcntl
import json
import multiprocessing
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ctrlgen.codegen.outdir import check_folder, foreign_entries, read_nofollow, refuse_foreign, sha256_bytes
from ctrlgen.codegen.render import ctrlgen_version
from ctrlgen.errors import ConfigError
from ctrlgen.jsonio import dumps
from ctrlgen.sil.campaign.cluster import run_on_cluster
from ctrlgen.sil.campaign.spec import Campaign
from ctrlgen.sil.campaign.tasks import check_campaign, init_worker, run_ids, run_task, tasks

IDENT = "campaign.json"
OWN = (IDENT, ".lock", "results.jsonl", IDENT + ".tmp")


class Store:
    """The output folder: lock, identity check, finished runs, appends.

    ``campaign.json`` is the folder's manifest: the campaign's digest, and the sha256 of every
    summary file and plot written (``pending``: those being written). A folder is used only if
    every entry in it is the campaign's (its results, its lock, a listed file with its bytes);
    anything else is refused by name. A campaign that fails before recording a run leaves no
    claim: what it wrote is removed."""

    def __init__(self, out: Path, c: Campaign):
        self.out = out
        check_folder("--out", out)
        ident = _ident(out)
        if os.path.lexists(out):
            listed = ident["files"] | dict.fromkeys(ident["pending"]) if ident else {}
            refuse_foreign("--out", out, foreign_entries(out, listed=listed, own=OWN if ident else ()))
        self.created = not os.path.lexists(out)
        out.mkdir(parents=True, exist_ok=True)
        self.results = out / "results.jsonl"
        self._lock = open(out / ".lock", "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise ConfigError(f"campaign: {out} is in use by another running campaign") from None
        try:
            self.done = self._load()
        except ConfigError:
            self.close()
            raise
        if ident is not None and ident["digest"] != c.digest and self.done:
            self.close()
            raise ConfigError(f"campaign: {out} holds the results of another campaign (or an edited one); use another --out")
        if ident is not None and ident["digest"] != c.digest:
            ident = None  # the claim of a campaign that recorded nothing: taken over
        self.ident = ident or {
            "generator": f"ctrlgen {ctrlgen_version()}",
            "name": c.name,
            "digest": c.digest,
            "files": {},
            "pending": [],
        }
        self.ident |= {"name": c.name, "digest": c.digest}
        self._save()

    def _save(self) -> None:
        _write_atomic(self.out / IDENT, dumps(self.ident))

    def claim(self, rel: str) -> None:
        """``rel`` is about to be written: listed as pending first."""
        new = [x for x in (rel, rel.removesuffix(".png") + ".tmp.png") if x not in self.ident["pending"]]
        if new:
            self.ident["pending"] += new
            self._save()

    def seal(self) -> None:
        """Record the bytes of the files written."""
        for rel in self.ident["pending"]:
            p = self.out / rel
            if p.is_file() and not p.is_symlink():
                self.ident["files"][rel] = sha256_bytes(read_nofollow(p))
        self.ident["pending"] = []
        self._save()

    def release(self) -> None:
        """Remove what this campaign wrote (it recorded no run)."""
        for rel in [*self.ident["files"], *self.ident["pending"], "results.jsonl", IDENT, ".lock"]:
            p = self.out / rel
            if p.is_file() and not p.is_symlink():
                os.unlink(p)
        plots = self.out / "plots"
        if plots.is_dir() and not plots.is_symlink() and not any(plots.iterdir()):
            plots.rmdir()
        if self.created and not any(self.out.iterdir()):
            self.out.rmdir()

    def _load(self) -> dict[str, dict]:
        """Finished runs; a last line cut by a kill is dropped (and truncated away)."""
        if not self.results.exists():
            return {}
        data = self.results.read_bytes()
        end = data.rfind(b"\n") + 1
        if end < len(data):
            with open(self.results, "r+b") as f:
                f.truncate(end)
        out = {}
        for n, line in enumerate(data[:end].splitlines(), start=1):
            try:
                rec = json.loads(line)
                out[rec["id"]] = rec
            except (ValueError, KeyError, TypeError, RecursionError):
                raise ConfigError(f"campaign: {self.results} line {n} is not a run record (edited?); use another --out") from None
        return out

    def append(self, records: list[dict]) -> None:
        new = [r for r in records if r["id"] not in self.done]
        if not new:
            return
        with open(self.results, "a", encoding="utf-8") as f:
            f.write("".join(json.dumps(r, sort_keys=True) + "\n" for r in new))
            f.flush()
            os.fsync(f.fileno())
        for r in new:
            self.done[r["id"]] = r

    def close(self) -> None:
        self._lock.close()


def _ident(out: Path) -> dict | None:
    """The campaign manifest of ``out`` (None without a valid one)."""
    try:
        doc = json.loads(read_nofollow(out / IDENT).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    ok = (
        isinstance(doc, dict)
        and str(doc.get("generator", "")).startswith("ctrlgen ")
        and isinstance(doc.get("digest"), str)
        and isinstance(doc.get("files"), dict)
        and all(isinstance(k, str) and isinstance(v, str) for k, v in doc["files"].items())
        and isinstance(doc.get("pending"), list)
        and all(isinstance(k, str) for k in doc["pending"])
    )
    return doc if ok else None


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _quiet_worker(c: Campaign) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    init_worker(c)


# Workers are fresh interpreters (spawn): they do not inherit the lock's descriptor (a worker
# orphaned by a kill must not hold the folder), and their BLAS is single-threaded -- threads on
# 4x4 matrices only contend (measured: a task 2.7x slower with the default thread pool).
_WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class Progress:
    def __init__(self, total: int, done: int, stream=sys.stderr):
        self.total, self.done, self.start, self.s = total, done, time.perf_counter(), stream
        self.first = done
        self.tty = stream.isatty()
        self.last = -1

    def update(self, n: int) -> None:
        self.done += n
        el = time.perf_counter() - self.start
        rate = (self.done - self.first) / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = f"[{bar}] {self.done}/{self.total} runs, {el:.0f} s, ETA {eta:.0f} s"
        if self.tty:
            self.s.write("\r" + line)
        elif int(frac * 10) != self.last:
            self.s.write(line + "\n")
        self.last = int(frac * 10)
        self.s.flush()

    def close(self) -> None:
        if self.tty:
            self.s.write("\n")


@dataclass(frozen=True)
class Timing:
    """What this call ran: closed-loop steps, wall-clock seconds, worker processes."""

    steps: int
    seconds: float
    jobs: int


def run_campaign(c: Campaign, out: Path, jobs: int, progress: bool = True, scheduler: str | None = None) -> tuple[dict, Timing]:
    """Run what is missing (in ``jobs`` local processes, or on the Dask cluster whose scheduler
    is at ``scheduler``), then summarise. Returns the summary and what this call ran."""
    check_campaign(c)  # its config, designs and scenarios: bad input fails before the folder is touched
    store = Store(out, c)
    try:
        return _run(c, store, out, jobs, progress, scheduler)
    except BaseException:
        if not store.done:
            store.release()
        raise
    finally:
        store.close()


def _run(c: Campaign, store: Store, out: Path, jobs: int, progress: bool, scheduler: str | None) -> tuple[dict, Timing]:
    all_tasks = tasks(c)
    todo = [t for t in all_tasks if not all(i in store.done for i in run_ids(c, t))]
    bar = Progress(c.runs, len(store.done)) if progress else None
    t0 = time.perf_counter()
    if not todo:
        steps = 0
    elif scheduler is not None:
        steps, jobs = run_on_cluster(scheduler, c, todo, lambda records: _record(store, bar, records))
    else:
        steps = _pool_run(c, store, todo, jobs, bar)
    if bar:
        bar.close()
    wall = time.perf_counter() - t0
    from ctrlgen.sil.campaign.summary import summarise, write_summary

    summary = summarise(c, [store.done[i] for t in all_tasks for i in run_ids(c, t)])
    write_summary(c, summary, out, store.claim)
    store.seal()
    return summary, Timing(steps, wall, jobs)


def _record(store: Store, bar: Progress | None, records: list[dict]) -> int:
    """Store one task's records; returns the closed-loop steps they ran."""
    store.append(records)
    if bar:
        bar.update(len(records))
    return sum(r["steps"] for r in records)


def _pool_run(c: Campaign, store: Store, todo: list, jobs: int, bar: Progress | None) -> int:
    """Run ``todo`` in ``jobs`` worker processes, recording each task as it finishes; returns
    the closed-loop steps run."""
    saved = {k: os.environ.get(k) for k in _WORKER_ENV}
    os.environ.update(_WORKER_ENV)
    # the workers start with Ctrl-C ignored (an interpreter that starts so keeps it so):
    # one that met it while starting, before its initializer, printed a traceback
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = multiprocessing.get_context("spawn").Pool(jobs, initializer=_quiet_worker, initargs=(c,))
    finally:
        signal.signal(signal.SIGINT, sigint)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k)
            else:
                os.environ[k] = v
    steps = 0
    with pool:
        try:
            for records in pool.imap_unordered(run_task, todo):
                steps += _record(store, bar, records)
        except KeyboardInterrupt:
            pool.terminate()
            if bar:
                bar.close()
            raise
    return steps
