"""``generated/``: the rendered C of every controller at both word lengths, and a manifest.

Layout::

    DIR/manifest.json            config, per controller its plan digest and bounds, file hashes
    DIR/int32/ctrlgen_fixed.h    shared helpers
    DIR/int32/<prefix>.h, .c     pi32, pid32, zoh_lqg32, pfoh_lqg32
    DIR/int16/...                the same for 16-bit words

The same config gives the same bytes: nothing depends on time or on the machine beyond the
floating-point design itself. The plan digest hashes only what the C is made of (formats,
integer coefficients, shifts, limits), so it identifies the arithmetic exactly.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from .config import Config
from .design import CONTROLLERS, Design, design_all
from .errors import ConfigError
from .jsonio import json_safe
from .plan import Plan, make_plan
from .render import HELPER_HEADER, ctrlgen_version, render, render_helper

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


def generate_files(
    cfg: Config, design: Design | None = None, plans: dict | None = None
) -> tuple[dict[str, str], dict[tuple[str, int], Plan]]:
    """All files of the generated tree (relative path -> text) and the plans they came from."""
    d = design or design_all(cfg)
    plans = dict(plans or {})
    files: dict[str, str] = {}
    controllers = {}
    for word, folder in WORD_DIRS.items():
        files[f"{folder}/{HELPER_HEADER}"] = render_helper()
        for name in CONTROLLERS:
            plan = plans.get((name, word)) or make_plan(d, name, word)
            plans[(name, word)] = plan
            r = render(d, plan)
            for fname, text in r.files.items():
                files[f"{folder}/{fname}"] = text
            controllers[r.prefix] = {
                "controller": name,
                "word": word,
                "folder": folder,
                "plan_sha256": plan_digest(plan),
                "error_bound_u": float(f"{plan.error_bound['u']:.4g}"),
                "error_bound_y2": float(f"{plan.error_bound['y2']:.4g}"),
            }
    manifest = {
        "generator": f"ctrlgen {ctrlgen_version()}",
        "config": json_safe(cfg.to_dict()),
        "controllers": controllers,
        "files": {p: _sha(t) for p, t in sorted(files.items())},
    }
    files["manifest.json"] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    return files, plans


def stale_files(files: dict[str, str], out: Path) -> list[str]:
    """Paths that differ from ``files`` in ``out``, byte for byte (missing, changed or extra)."""
    problems = []
    for rel, text in sorted(files.items()):
        p = out / rel
        if not p.is_file():
            problems.append(f"missing {rel}")
        elif p.read_bytes() != text.encode("utf-8"):
            problems.append(f"changed {rel}")
    if out.is_dir():
        for p in sorted(out.rglob("*")):
            if p.is_file() and p.relative_to(out).as_posix() not in files:
                problems.append(f"extra {p.relative_to(out).as_posix()}")
    return problems


def read_manifest(folder: Path) -> dict:
    """The manifest of a folder written by ``ctrlgen generate``.

    Raises
    ------
    ConfigError
        No manifest.json, not JSON, or not one of ctrlgen's.
    """
    path = folder / "manifest.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{folder}: no manifest.json (not written by ctrlgen generate)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not a ctrlgen manifest ({exc})") from None
    ok = (
        isinstance(data, dict)
        and str(data.get("generator", "")).startswith("ctrlgen ")
        and isinstance(data.get("files"), dict)
        and isinstance(data.get("controllers"), dict)
    )
    if not ok:
        raise ConfigError(f"{path}: not a ctrlgen manifest (needs generator, files, controllers)")
    return data


def _ours(out: Path) -> bool:
    """True if every file in ``out`` is listed by its ctrlgen manifest."""
    try:
        listed = set(read_manifest(out)["files"]) | {"manifest.json"}
    except ConfigError:
        return False
    return all(p.relative_to(out).as_posix() in listed for p in out.rglob("*") if not p.is_dir())


def write_tree(files: dict[str, str], out: Path) -> None:
    """Write the tree into a temporary sibling, then swap it in: never half-written.

    Refuses to replace a folder holding anything ctrlgen did not write (every file must be
    listed by the folder's manifest), so it cannot delete a user's files.
    """
    out = out.resolve()
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not _ours(out))):
        raise ConfigError(f"--out {out}: exists and holds files ctrlgen did not write; choose another folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700
    try:
        for rel, text in files.items():
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(text.encode("utf-8"))
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
