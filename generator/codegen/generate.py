"""``generated/``: the rendered C of every controller at both word lengths, and a manifest.

Layout::

    DIR/manifest.json            config, per controller its plan digest and bounds, file hashes
    DIR/int32/ctrlgen_fixed.h    shared helpers (a copy of the static templates/static/ctrlgen_fixed.h)
    DIR/int32/ctrlgen_acsl.h     the logic functions and axioms of the contracts (Frama-C WP)
    DIR/int32/<prefix>.h, .c     pi32, pid32, zoh_lqg32, pfoh_lqg32 (or the config's [prefix])
    DIR/int32/CMakeLists.txt     the folder's controllers as a CMake library target
    DIR/int32/ctrlgen.mk         the same as a Makefile fragment
    DIR/int16/...                the same for 16-bit words

``ctrlgen generate --controller NAME --word W`` writes the same layout with one controller and
one word folder.

The same config gives the same bytes: nothing depends on time or on the machine beyond the
floating-point design itself. The plan digest hashes only what the C is made of (formats,
integer coefficients, shifts, limits), so it identifies the arithmetic exactly.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

from ctrlgen.codegen.acsl import ACSL_HEADER
from ctrlgen.codegen.outdir import sha256_bytes, stale_entries, write_tree  # noqa: F401 (write_tree: the public entry point)
from ctrlgen.codegen.render import HELPER_HEADER, ctrlgen_version, helper_header, render, render_acsl, render_build_files
from ctrlgen.codegen.templates import STATIC, static_sha256
from ctrlgen.config import Config
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.plan import Plan
from ctrlgen.jsonio import json_safe
from ctrlgen.pool import ordered_map
from ctrlgen.validate import read_json

WORD_DIRS = {32: "int32", 16: "int16"}


def plan_digest(plan: Plan) -> str:
    """sha256 of the integer content of a plan (what the generated C is made of)."""
    body = {
        "controller": plan.controller,
        "word": plan.word,
        "formats": {v: f.frac for v, f in plan.formats.items()},
        "assigns": [[a.target, a.shift, a.clamp, [[t.var, t.coef] for t in a.terms]] for a in plan.assigns],
        "outputs": plan.program.outputs,
        "states": plan.program.states,
        "inputs": plan.program.inputs,
    }
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


_PLANS: dict = {}
"""The plans the forked workers render (set before they fork, so no plan crosses a pipe)."""


def _render_job(key: tuple[str, int]):
    return render(_PLANS[key])


def _render_all(plans: dict, keys: list[tuple[str, int]]) -> dict:
    """render() of each plan of ``keys``, over the cores (the bumpless start's exact solves
    make rendering a second's work for the tree)."""
    _PLANS.clear()
    _PLANS.update(plans)
    try:
        return dict(zip(keys, ordered_map(_render_job, keys)))
    finally:
        _PLANS.clear()


def tree_files(cfg: Config, plans: dict[tuple[str, int], Plan], names: Sequence[str], words: Sequence[int]) -> dict[str, str]:
    """All files of the generated tree (relative path -> text) of the plans of ``names`` at
    ``words`` (each in ``plans``), with its manifest."""
    picked = {w: WORD_DIRS[w] for w in words}
    files: dict[str, str] = {}
    entries = {}
    rendered = _render_all(plans, [(name, word) for word in picked for name in names])
    for word, folder in picked.items():
        files[f"{folder}/{HELPER_HEADER}"] = helper_header()
        files[f"{folder}/{ACSL_HEADER}"] = render_acsl()
        prefixes = []
        for name in names:
            plan = plans[(name, word)]
            r = rendered[(name, word)]
            prefixes.append(r.prefix)
            for fname, text in r.files.items():
                files[f"{folder}/{fname}"] = text
            entries[r.prefix] = {
                "controller": name,
                "word": word,
                "folder": folder,
                "plan_sha256": plan_digest(plan),
                "error_bound_u": float(f"{plan.error_bound['u']:.4g}"),
                "error_bound_y2" if plan.tracked == "y2" else f"error_bound_{plan.tracked}": float(
                    f"{plan.error_bound[plan.tracked]:.4g}"
                ),
            }
        for fname, text in render_build_files(folder, prefixes).items():
            files[f"{folder}/{fname}"] = text
    manifest = {
        "generator": f"ctrlgen {ctrlgen_version()}",
        "config": json_safe(cfg.to_dict()),
        "controllers": entries,
        "files": {p: _sha(t) for p, t in sorted(files.items())},
    }
    files["manifest.json"] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    return files


def manifest_entry(manifest: dict, controller: str, word: int) -> tuple[str, dict] | None:
    """(prefix, entry) of ``controller`` at ``word`` in a manifest; None if it holds none."""
    for prefix, entry in manifest["controllers"].items():
        if isinstance(entry, dict) and entry.get("controller") == controller and entry.get("word") == word:
            return prefix, entry
    return None


STATIC_COPIES = (HELPER_HEADER,)
"""The files of a word folder that are copies of a static file of templates/static/."""


def static_name(rel: str) -> str | None:
    """The static file a path of the generated tree copies (``int32/ctrlgen_fixed.h`` ->
    ``ctrlgen_fixed.h``), or None for a rendered file."""
    folder, _, name = rel.rpartition("/")
    return name if folder in WORD_DIRS.values() and name in STATIC_COPIES else None


def _not_shipped(rel: str, name: str, digest: str) -> str:
    shipped = static_sha256(name)
    return f"{rel}: not the static header ctrlgen ships ({STATIC}/{name}: sha256 {digest[:12]}, shipped {shipped[:12]})"


def static_problems(digests: dict) -> list[str]:
    """Each static copy among ``digests`` (relative path -> sha256, as a manifest's ``files``)
    whose SHA-256 is not that of the shipped static file."""
    return [
        _not_shipped(rel, name, digest)
        for rel, digest in sorted(digests.items())
        if (name := static_name(rel)) is not None and digest != static_sha256(name)
    ]


def stale_files(files: dict[str, str], out: Path) -> list[str]:
    """Paths that differ from ``files`` in ``out``, byte for byte (missing, changed or extra,
    empty folders and symbolic links included); a changed static copy says so, with the
    SHA-256 of both."""
    problems = stale_entries(files, out)
    for i, p in enumerate(problems):
        rel = p.removeprefix("changed ")
        name = static_name(rel) if p.startswith("changed ") else None
        if name is not None and (out / rel).is_file() and not (out / rel).is_symlink():
            problems[i] = f"changed {_not_shipped(rel, name, sha256_bytes((out / rel).read_bytes()))}"
    return problems


def read_manifest(folder: Path) -> dict:
    """The manifest of a folder written by ``ctrlgen generate``.

    Raises
    ------
    ConfigError
        No manifest.json, not JSON, or not one of ctrlgen's.
    """
    path = folder / "manifest.json"
    if not os.path.lexists(path):
        raise ConfigError(f"{folder}: no manifest.json (not written by ctrlgen generate)")
    try:
        data = read_json(path, "manifest.json", 64 << 20)
    except ConfigError as exc:
        raise ConfigError(f"{path}: not a ctrlgen manifest ({str(exc).removeprefix('manifest.json: ')})") from None
    ok = (
        isinstance(data, dict)
        and str(data.get("generator", "")).startswith("ctrlgen ")
        and isinstance(data.get("files"), dict)
        and isinstance(data.get("controllers"), dict)
    )
    if not ok:
        raise ConfigError(f"{path}: not a ctrlgen manifest (needs generator, files, controllers)")
    return data


def manifest_problems(folder: Path, plans=()) -> list[str]:
    """How ``folder`` differs from what ctrlgen wrote: each listed file missing or not the bytes
    its manifest hashes, each static copy whose listed hash is not the shipped static file's,
    and each plan of ``plans`` that the manifest does not hold with the same digest (the tree
    was generated from another config). The one check of a generated tree's integrity; raises
    :class:`ConfigError` when there is no readable manifest."""
    manifest = read_manifest(folder)
    problems = []
    for rel, digest in sorted(manifest["files"].items()):
        path = folder / rel
        if not path.is_file() or path.is_symlink():
            problems.append(f"{rel}: missing")
        elif sha256_bytes(path.read_bytes()) != digest:
            problems.append(f"{rel}: differs from its manifest (edited)")
    return problems + static_problems(manifest["files"]) + plan_problems(manifest, plans)


def plan_problems(manifest: dict, plans) -> list[str]:
    """Each plan of ``plans`` that ``manifest`` does not hold with the same digest."""
    problems = []
    for plan in plans:
        found = manifest_entry(manifest, plan.controller, plan.word)
        if found is None:
            problems.append(f"holds no {plan.controller} at {plan.word} bits")
        elif found[1].get("plan_sha256") != plan_digest(plan):
            problems.append(f"{found[0]}: generated from another plan (the plan digest differs: another config, or stale)")
    return problems


def manifest_digest(folder: Path) -> str | None:
    """sha256 of a tree's manifest.json (None without one): what a result computed on the tree
    (Eva, MISRA, target runs) records, so the report can tell whether it is about this C."""
    path = folder / "manifest.json"
    return sha256_bytes(path.read_bytes()) if path.is_file() else None


def config_problem(manifest: dict, cfg: Config) -> str | None:
    """How the config a tree was generated from (its manifest records it) differs from
    ``cfg``: the first differing key, or None if they are the same config."""
    mine = json.loads(json.dumps(json_safe(cfg.to_dict()), sort_keys=True))
    theirs = manifest.get("config")
    if theirs == mine:
        return None
    if not isinstance(theirs, dict):
        return "its manifest records no config"
    for section in sorted(set(mine) | set(theirs)):
        a, b = mine.get(section), theirs.get(section)
        if a != b:
            keys = sorted(set(a) | set(b)) if isinstance(a, dict) and isinstance(b, dict) else []
            key = next((f"{section}.{k}" for k in keys if a.get(k) != b.get(k)), section)
            return f"generated from another config ({key} differs)"
    return "generated from another config"
