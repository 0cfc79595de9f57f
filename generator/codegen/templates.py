"""Where the C templates are, and loading them.

In a checkout they are ``templates/`` beside ``generator/``; an installed wheel carries the same
folder as ``ctrlgen/templates``. A missing template is a broken installation, not bad input:
:class:`InstallError` (exit 1, with the path).
"""

from __future__ import annotations

import functools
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
