"""Numbers as text, the one formatter of every stage: the comments of the generated C, the
design's lines (``ctrlgen design``), the plan report (``ctrlgen plan``), the campaign summary and
the review pages."""

from __future__ import annotations


def number_text(x: float | None, digits: int = 6, missing: str = "-") -> str:
    """``x`` to ``digits`` significant digits (``%g``: no trailing zeros, an exponent for the
    very large and small, ``inf`` and ``-inf`` for the infinities); ``missing`` for None (a
    value not measured)."""
    return missing if x is None else f"{x:.{digits}g}"
