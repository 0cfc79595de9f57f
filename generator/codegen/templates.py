"""Where the C templates and the static C files are, and loading them.

In a checkout they are ``templates/`` beside ``generator/``; an installed wheel carries the same
folder as ``ctrlgen/templates``. A missing template is a broken installation, not bad input:
:class:`InstallError` (exit 1, with the path).

``templates/static/`` holds hand-written C that no template renders: the fixed-point helpers
``ctrlgen_fixed.h`` (copied into every word folder of the generated tree), and the firmware's
``f64.h`` with its host check ``f64_check.c``. They are copied byte for byte
(:func:`static_bytes`); a generated tree's copy is checked against the shipped file's SHA-256
(:func:`static_sha256`, :func:`ctrlgen.codegen.generate.static_problems`).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import jinja2

from ctrlgen.errors import InstallError

_PACKAGE = Path(__file__).resolve().parent.parent


def template_dir() -> Path:
    """The folder holding the ``*.j2`` templates."""
    for candidate in (_PACKAGE / "templates", _PACKAGE.parent / "templates"):
        if candidate.is_dir():
            return candidate
    raise InstallError(f"internal error: the C templates are missing (looked in {_PACKAGE / 'templates'})")


STATIC = "static"
"""The folder of ``templates/`` holding the static C files."""


def static_path(name: str) -> Path:
    """The shipped static C file ``name`` (e.g. ``ctrlgen_fixed.h``)."""
    path = template_dir() / STATIC / name
    if not path.is_file():
        raise InstallError(f"internal error: the static C file {path} is missing (a broken installation)")
    return path


def static_bytes(name: str) -> bytes:
    """The bytes of the shipped static C file ``name``, as they are copied (no newline or
    encoding translation; read each time, as a changed template is reloaded)."""
    return static_path(name).read_bytes()


def static_text(name: str) -> str:
    """The static C file ``name`` as text (it is ASCII: the same bytes once written)."""
    return static_bytes(name).decode("utf-8")


def static_sha256(name: str) -> str:
    """SHA-256 of the shipped static C file ``name``: what a copy of it must hash to."""
    return hashlib.sha256(static_bytes(name)).hexdigest()


@functools.cache
def environment() -> jinja2.Environment:
    """The Jinja2 environment of every C template: strict, no escaping, stable whitespace.
    One per process: it keeps the compiled templates (compiling them was 90 % of rendering),
    and reloads a template whose file changed."""
    return jinja2.Environment(
        loader=_Loader(str(template_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
        trim_blocks=True,
        lstrip_blocks=True,
    )


class _Loader(jinja2.FileSystemLoader):
    def get_source(self, environment, template):
        try:
            return super().get_source(environment, template)
        except jinja2.TemplateNotFound:
            path = Path(self.searchpath[0]) / template
            raise InstallError(f"internal error: template {path} is missing (a broken installation)") from None
