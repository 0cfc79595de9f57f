"""An analysis's command line and its results file, as ``ctrlgen report`` reads it
(:mod:`ctrlgen.sil.review.analyses`): the rows with the digest of the tree's manifest."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ctrlgen.codegen.generate import manifest_digest


def analysis_parser(tool: str, description: str, flag: str) -> argparse.ArgumentParser:
    """The command line of an analysis of a generated tree: DIR (default generated/) and
    ``--json FILE`` for the report's ``flag``."""
    ap = argparse.ArgumentParser(prog=f"python -m ctrlgen.sil.checks.{tool}", description=description)
    ap.add_argument("dir", nargs="?", type=Path, default=Path("generated"), help="a generated tree (default: generated)")
    ap.add_argument("--json", type=Path, metavar="FILE", help=f"also write the results as JSON (for ctrlgen report {flag})")
    return ap


def write_results(path: Path, tool: str, version: str | None, generated: Path, ok: bool, rows: list[dict]) -> None:
    """An analysis's results as the report reads them: with the digest of the tree's manifest."""
    doc = {"tool": tool, "version": version, "generated": manifest_digest(generated), "ok": ok, "rows": rows}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
