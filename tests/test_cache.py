"""The result cache is never stale and never trusted blindly, and the results are the same with
and without it, and in parallel or serially."""

from __future__ import annotations

import dataclasses
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ctrlgen import cache
from ctrlgen.codegen.generate import plan_digest
from ctrlgen.config import Config, config_from_dict
from ctrlgen.fingerprint import code_digest, fingerprint
from ctrlgen.fixed.plan import make_plan
from ctrlgen.fixed.plans import cached_plan, plan_key
from ctrlgen.pipeline import design_all, make_plans, realize_controller


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    """Each test with an empty cache of its own."""
    folder = tmp_path / "cache"
    monkeypatch.setenv(cache.ENV, str(folder))
    cache.stats.clear()
    return folder


@pytest.fixture(scope="module")
def design():
    return design_all(Config())


def _entries(folder: Path, kind: str) -> list[Path]:
    return sorted((folder / kind).rglob("*.pkl"))


# --- fingerprints and keys ---------------------------------------------------------------


def test_a_fingerprint_is_the_same_in_another_process(design):
    """Another interpreter (another string hash seed) gives the same digest of a realized
    controller: pickle would not (its sets follow the hash order)."""
    code = (
        "from ctrlgen.config import Config; from ctrlgen.pipeline import design_all; "
        "from ctrlgen.pipeline import realize_controller; from ctrlgen.fingerprint import fingerprint; "
        "print(fingerprint(realize_controller(design_all(Config()), 'pfoh_lqg')).hex())"
    )
    env = os.environ | {"PYTHONHASHSEED": "12345", "OPENBLAS_NUM_THREADS": "1"}
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout.strip()
    assert other == fingerprint(realize_controller(design, "pfoh_lqg")).hex()


def test_a_fingerprint_sees_every_difference():
    base = {"a": np.array([1.0, 2.0]), "s": {"x", "y"}, "f": 0.1}
    assert fingerprint(base) == fingerprint({"a": np.array([1.0, 2.0]), "s": {"y", "x"}, "f": 0.1})
    for other in (
        {"a": np.array([1.0, 2.0 + 2**-51]), "s": {"x", "y"}, "f": 0.1},  # one bit of one element
        {"a": np.array([1.0, 2.0], dtype=np.float32), "s": {"x", "y"}, "f": 0.1},  # the dtype
        {"a": np.array([[1.0, 2.0]]), "s": {"x", "y"}, "f": 0.1},  # the shape
        {"a": np.array([1.0, 2.0]), "s": {"x"}, "f": 0.1},
        {"a": np.array([1.0, 2.0]), "s": {"x", "y"}, "f": 0.1 + 2**-56},
        {"s": {"x", "y"}, "a": np.array([1.0, 2.0]), "f": 0.1},  # the order of a dict
    ):
        assert fingerprint(other) != fingerprint(base)
    assert fingerprint(0.0) != fingerprint(-0.0) and fingerprint(1) != fingerprint(1.0) != fingerprint("1")
    assert fingerprint((1, 2)) != fingerprint([1, 2])


def test_a_local_function_is_refused():
    """A closure cannot be told from another of the same name: no key rather than a wrong one."""
    k = 2
    with pytest.raises(TypeError, match="local function"):
        fingerprint({"f": lambda x: k * x})


def test_every_input_of_a_plan_is_in_its_key(design, monkeypatch):
    import ctrlgen.fixed.plan as planmod

    r = realize_controller(design, "pi")
    key = plan_key(r, 16)
    assert plan_key(realize_controller(design_all(Config()), "pi"), 16) == key  # the same inputs again
    assert plan_key(r, None) == plan_key(r, 32)  # the config's word is the default
    other = design_all(config_from_dict({"pi": {"zeta": 0.51}}))
    assert plan_key(realize_controller(other, "pi"), 16) != key
    assert plan_key(r, 32) != key
    assert plan_key(r, 16, max_error_y=1e-5) != key
    assert plan_key(r, 16, realization="difference") != key
    monkeypatch.setattr(planmod, "FINE_SHARE", float("inf"))  # a planner constant changed at run time
    assert plan_key(r, 16) != key


def test_the_code_digest_follows_the_source(tmp_path, monkeypatch):
    pkg = tmp_path / "pkgdigest"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "mod.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import ctrlgen.fingerprint as fp

    monkeypatch.setattr(fp, "_CODE", {})
    first = code_digest(("pkgdigest",))
    (pkg / "mod.py").write_text("X = 2\n")
    fp._CODE.clear()
    assert code_digest(("pkgdigest",)) != first


# --- entries: atomic, checked --------------------------------------------------------------


def test_store_and_load(own_cache):
    key = cache.entry_key("t", ("ctrlgen",), 1)
    assert cache.load("t", key) is None
    cache.store("t", key, {"v": np.arange(3)})
    assert np.array_equal(cache.load("t", key)["v"], np.arange(3))
    assert cache.stats["t hit"] == 1 and cache.stats["t miss"] == 1
    assert (own_cache / "secret").stat().st_mode & 0o077 == 0


def _tamper_cases(entry: Path, other: Path):
    blob = entry.read_bytes()
    yield "a flipped bit", blob[:-10] + bytes([blob[-10] ^ 1]) + blob[-9:]
    yield "truncated", blob[: len(blob) // 2]
    yield "empty", b""
    yield "another key's entry", other.read_bytes()
    # a payload swapped and signed without the secret
    body = pickle.dumps({"v": "forged"})
    yield "forged", cache.MAGIC + b"\0" * 32 + body


def test_a_tampered_or_corrupt_entry_is_recomputed(own_cache):
    calls = []

    def compute(v):
        calls.append(v)
        return {"v": v}

    k1, k2 = (cache.entry_key("t", ("ctrlgen",), i) for i in (1, 2))
    cache.cached("t", k1, lambda: compute(1))
    cache.cached("t", k2, lambda: compute(2))
    e1, e2 = (next((own_cache / "t").rglob(f"{k}.pkl")) for k in (k1, k2))
    for what, blob in list(_tamper_cases(e1, e2)):
        e1.write_bytes(blob)
        n = len(calls)
        assert cache.cached("t", k1, lambda: compute(1)) == {"v": 1}, what
        assert len(calls) == n + 1, what  # recomputed, and stored again whole
        assert cache.load("t", k1) == {"v": 1}, what
    assert cache.stats["t bad"] == 5


def test_the_cache_can_be_off(monkeypatch, own_cache):
    monkeypatch.setenv(cache.ENV, "off")
    assert cache.cache_dir() is None
    key = cache.entry_key("t", ("ctrlgen",), 1)
    cache.store("t", key, 1)
    assert cache.load("t", key) is None and not own_cache.exists()


def test_an_unwritable_cache_only_costs_time(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.ENV, str(blocker / "cache"))
    assert cache.cached("t", cache.entry_key("t", ("ctrlgen",), 1), lambda: 7) == 7


def test_readers_never_see_half_an_entry(own_cache):
    """Writers replace the entry over and over while this process reads it: every read is the
    whole value or nothing, never a rejected (partly written) entry."""
    key = cache.entry_key("t", ("ctrlgen",), "big")
    value = np.arange(200_000.0)
    cache.store("t", key, value)
    pids = []
    for _ in range(2):
        pid = os.fork()
        if pid == 0:
            try:
                for _ in range(30):
                    cache.store("t", key, value)
            finally:
                os._exit(0)
        pids.append(pid)
    reads, running = 0, set(pids)
    while running or reads < 30:
        got = cache.load("t", key)
        assert got is not None and np.array_equal(got, value)
        reads += 1
        running = {p for p in running if os.waitpid(p, os.WNOHANG) == (0, 0)}
    assert cache.stats["t bad"] == 0
    assert not [p for p in (own_cache / "t").rglob("*") if p.name.startswith(".part-")]


# --- the same results: cached or not, parallel or serial -----------------------------------


def test_a_stored_plan_is_the_plan(design, own_cache):
    r = realize_controller(design, "pi")
    made = cached_plan(r, 16)
    assert cache.stats["plan miss"] == 1 and len(_entries(own_cache, "plan")) == 1
    again = cached_plan(r, 16)
    assert cache.stats["plan hit"] == 1
    assert fingerprint(again) == fingerprint(made) == fingerprint(make_plan(r, 16))
    # another input: another plan, not the stored one
    cached_plan(r, 16, max_error_y=1e-9)
    assert cache.stats["plan miss"] == 2 and len(_entries(own_cache, "plan")) == 2


@pytest.mark.slow
def test_plans_in_parallel_are_the_serial_plans(design, monkeypatch):
    monkeypatch.setenv(cache.ENV, "off")
    jobs = [("pi", 32), ("pid", 32), ("pi", 16), ("pid", 16)]
    monkeypatch.setenv("CTRLGEN_JOBS", "2")
    parallel = make_plans(design, jobs)
    monkeypatch.setenv("CTRLGEN_JOBS", "1")
    serial = make_plans(design, jobs)
    assert list(parallel) == list(serial) == jobs
    for job in jobs:
        assert plan_digest(parallel[job]) == plan_digest(serial[job])
        assert fingerprint(parallel[job]) == fingerprint(serial[job]), job


def _same_evidence(a, b) -> None:
    ra, rb = dict(a.result), dict(b.result)
    ra.pop("c_seconds"), rb.pop("c_seconds")  # the harness's own timing
    assert ra == rb
    for f in dataclasses.fields(a):
        if f.name != "result":
            assert fingerprint(getattr(a, f.name)) == fingerprint(getattr(b, f.name)), f.name


@pytest.mark.slow
def test_evidence_stored_parallel_and_serial_is_the_same(design, monkeypatch, own_cache):
    from ctrlgen.sil.evidence import PARTS, evidence

    plans = make_plans(design, [("pi", 32), ("pi", 16)])
    monkeypatch.setenv("CTRLGEN_JOBS", "2")
    first = evidence(design, plans, PARTS)
    assert cache.stats["sil miss"] == 2 and cache.stats["behaviour miss"] == 2
    stored = evidence(design, plans, PARTS)
    assert cache.stats["sil hit"] == 2 and cache.stats["behaviour hit"] == 2
    monkeypatch.setenv(cache.ENV, "off")
    monkeypatch.setenv("CTRLGEN_JOBS", "1")
    serial = evidence(design, plans, PARTS)
    for job in plans:
        for other in (stored, serial):
            _same_evidence(first[job]["sil"], other[job]["sil"])
            assert first[job]["behaviour"] == other[job]["behaviour"]
    assert first[("pi", 32)]["sil"].result["within_bounds"]


@pytest.mark.slow
def test_evidence_of_another_plan_is_recomputed(design, own_cache):
    from ctrlgen.sil.evidence import evidence

    plans = make_plans(design, [("pi", 16)])
    evidence(design, plans, ("sil",))
    other = {("pi", 16): dataclasses.replace(plans[("pi", 16)], margin_bits=2)}
    evidence(design, other, ("sil",))
    assert cache.stats["sil miss"] == 2 and cache.stats["sil hit"] == 0
    # a corrupt entry is recomputed, not trusted
    for entry in _entries(own_cache, "sil"):
        entry.write_bytes(entry.read_bytes()[:100])
    evidence(design, plans, ("sil",))
    assert cache.stats["sil bad"] == 1 and cache.stats["sil hit"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig, status, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_signal_stops_the_parallel_plans_in_one_line(tmp_path, sig, status, word):
    """Ctrl-C or SIGTERM while the workers plan: one line, the exit status, no worker left."""
    exe = Path(sys.executable).with_name("ctrlgen")
    if not exe.exists():
        pytest.skip("console script not installed")
    env = os.environ | {cache.ENV: "off", "CTRLGEN_JOBS": "2"}
    proc = subprocess.Popen(
        [exe, "generate", "--out", str(tmp_path / "gen")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    kids: list[str] = []
    for _ in range(600):
        time.sleep(0.05)
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        if len(kids) >= 2:
            break
    assert kids, "no worker started"
    time.sleep(0.3)  # inside their first plans
    # a terminal's Ctrl-C reaches the workers too; SIGTERM the parent alone
    for pid in [str(proc.pid)] + (kids if sig == signal.SIGINT else []):
        os.kill(int(pid), sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == status and err == f"ctrlgen: error: {word}\n", err
    assert not (tmp_path / "gen").exists()
    time.sleep(0.2)
    for pid in kids:
        stat = Path(f"/proc/{pid}/stat")
        assert not stat.exists() or stat.read_text().split(")")[1].split()[0] == "Z"
