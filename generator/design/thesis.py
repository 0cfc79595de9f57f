"""The reproduction table: every number the thesis prints, beside the value ctrlgen computes.

A printed number matches when the reproduced value rounds to it at the printed precision
(|reproduced - printed| <= half a unit of the last printed digit). Where the print is a known
typo (see the errata) the row keeps the printed value, flags it, and is checked against the
corrected value. Rows whose ``source`` is "errata" are numbers the thesis does not print but
which the errata derives and which pin down a reading of the text.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from ctrlgen.config import Config
from ctrlgen.config_sections import PIConfig, PIDConfig
from ctrlgen.design.designs import Design, design_models
from ctrlgen.design.pi import design_pi
from ctrlgen.design.pid import design_pid, max_stable_gain

_NUM = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"


def _parse(text: str) -> list[tuple[float, float]]:
    """Values and half-units of the last digit of a printed number or complex 'a±bi'."""
    text = text.replace(" ", "")
    m = re.fullmatch(rf"({_NUM})(?:±({_NUM})i)?", text)
    if not m:
        raise ValueError(f"cannot parse printed value {text!r}")
    return [(float(p), _half_unit(p)) for p in m.groups() if p is not None]


def _half_unit(p: str) -> float:
    mant, _, exp = p.partition("e")
    decimals = len(mant.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals) * 10.0 ** (int(exp) if exp else 0)


@dataclass(frozen=True)
class Row:
    """One printed number.

    Attributes
    ----------
    quantity : str
    printed : str
        As printed ("0.2120", "-0.6974±11.4475i", "0.1755e-2").
    reproduced : complex
        The value ctrlgen computes (real numbers have zero imaginary part).
    corrected : str or None
        The correct value where the print is a typo.
    source : str
        Thesis section, or "errata".
    note : str
    """

    quantity: str
    printed: str
    reproduced: complex
    corrected: str | None = None
    source: str = ""
    note: str = ""

    @property
    def typo(self) -> bool:
        return self.corrected is not None

    @property
    def match(self) -> bool:
        target = _parse(self.corrected if self.corrected is not None else self.printed)
        parts = [self.reproduced.real, abs(self.reproduced.imag)] if len(target) == 2 else [self.reproduced.real]
        return all(abs(x - v) <= tol * (1 + 1e-9) + 1e-15 for x, (v, tol) in zip(parts, target))

    def reproduced_text(self) -> str:
        ref = self.corrected or self.printed
        digits = [len(p.partition("e")[0].partition(".")[2]) for p in re.findall(_NUM, ref.replace(" ", ""))]
        d = max(digits) + 2
        exp = re.search(r"e([-+]?\d+)", ref)
        scale = 10.0 ** int(exp.group(1)) if exp else 1.0
        if len(_parse(ref)) == 2:
            return f"{self.reproduced.real:.{d}f}±{abs(self.reproduced.imag):.{d}f}i"
        if exp:
            return f"{self.reproduced.real / scale:.{d}f}e{exp.group(1)}"
        return f"{self.reproduced.real:.{d}f}"

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "quantity": self.quantity,
            "printed": self.printed,
            "reproduced": self.reproduced_text(),
            "match": self.match,
            "typo": self.typo,
            "source": self.source,
        }
        if self.corrected is not None:
            out["corrected"] = self.corrected
        if self.note:
            out["note"] = self.note
        return out


def _pole(poles: np.ndarray, printed: str) -> complex:
    """The reproduced pole nearest to the printed one (upper half plane)."""
    vals = _parse(printed)
    target = complex(vals[0][0], vals[1][0] if len(vals) == 2 else 0.0)
    cand = [p if p.imag >= 0 else p.conjugate() for p in poles]
    return complex(min(cand, key=lambda p: abs(p - target)))


def _matrix_rows(entry: dict[str, Any], value: np.ndarray, source: str) -> list[Row]:
    scale, typos = entry.get("scale", ""), entry.get("typos", {})
    rows = []
    for i, line in enumerate(entry["matrix"]):
        for j, text in enumerate(line):
            idx = f"({i + 1},{j + 1})" if value.shape[1] > 1 else f"({i + 1})"
            corrected = typos[idx] + scale if idx in typos else None
            rows.append(Row(f"{entry['quantity']}{idx}", text + scale, complex(value[i, j]), corrected=corrected, source=source))
    return rows


def _slow_pi_pole(d: Design, near: str) -> complex:
    return _pole(d.pi.closed_loop_poles, near)


# The values a row names that are not a field of the design (thesis_table.toml, `value`).
_COMPUTED: dict[str, Callable[..., Any]] = {
    "2 zeta_p omega_p": lambda d: 2 * d.plant.zeta_p * d.plant.omega_p,
    "omega_p^2": lambda d: d.plant.omega_p**2,
    "pi / (10 omega_p) in ms": lambda d: 1e3 * math.pi / (10 * d.plant.omega_p),
    "magnitude of a PI pole": lambda d, near: abs(_slow_pi_pole(d, near)),
    "damping of a PI pole": lambda d, near: -_slow_pi_pole(d, near).real / abs(_slow_pi_pole(d, near)),
    "Kc_max at Td = Td_a / a": lambda d, Td_a: max_stable_gain(d.plant, Td_a / d.plant.a, math.inf),
    "Kc_max at Td": lambda d, Td: max_stable_gain(d.plant, Td, math.inf),
    "a Td": lambda d: d.plant.a * d.pid.Td,
    "PFOH LQ-optimal fifth pole in z": lambda d: min(np.exp(d.pfoh_lqg.lq_optimal_poles * d.h), key=lambda z: z.real).real,
}

# The designs a row's `with` redoes with other config fields.
_REDESIGN: dict[str, Callable[[Design, dict[str, Any]], Any]] = {
    "pi": lambda d, cfg: design_pi(d.plant, PIConfig(**cfg), d.h),
    "pid": lambda d, cfg: design_pid(d.plant, PIDConfig(**cfg), d.h),
}


def _value(d: Design, entry: dict[str, Any], redone: dict | None = None) -> Any:
    """What ctrlgen computes for a row of the table file. ``redone`` keeps the designs of
    `with` (four rows share each of Table 3.1's)."""
    name = entry["value"]
    if name in _COMPUTED:
        return _COMPUTED[name](d, **entry.get("args", {}))
    root, *path = name.split(".")
    if "with" in entry:
        key = (root, tuple(sorted(entry["with"].items())))
        redone = {} if redone is None else redone
        if key not in redone:
            redone[key] = _REDESIGN[root](d, entry["with"])
        x = redone[key]
    else:
        x = getattr(d, root)
    for attr in path:
        x = getattr(x, attr)
    x = x[tuple(entry["at"])] if "at" in entry else x
    return 20 * math.log10(x) if entry.get("dB") else x


def _holds(d: Design, entry: dict[str, Any]) -> bool:
    """Whether each path of the row's `when` has its given value."""
    return all(_value(d, {"value": path}) == want for path, want in entry.get("when", {}).items())


def _rows(d: Design, entry: dict[str, Any], source: str, redone: dict) -> list[Row]:
    """The rows of one entry of the table file: a number, a matrix or a list of poles."""
    value = _value(d, entry, redone)
    if "matrix" in entry:
        return _matrix_rows(entry, value, source)
    if "poles" in entry:
        return [Row(entry["quantity"], printed, _pole(value, printed), source=source) for printed in entry["poles"]]
    extra = {k: entry[k] for k in ("corrected", "note") if k in entry}
    return [Row(entry["quantity"], entry["printed"], complex(value), source=source, **extra)]


def reproduction_table(d: Design | None = None) -> list[Row]:
    """Every printed number of the thesis for the nominal design (with the errata), in the
    order of thesis_table.toml."""
    d = d or design_models(Config())
    table = tomllib.loads((resources.files("ctrlgen.design") / "thesis_table.toml").read_text(encoding="utf-8"))
    rows: list[Row] = []
    redone: dict = {}
    for section in table["section"]:
        for entry in section["rows"]:
            if _holds(d, entry):
                rows += _rows(d, entry, entry.get("source", section["source"]), redone)
    return rows


def format_table(rows: list[Row]) -> str:
    """Plain-text table: quantity, printed, reproduced, match, note."""
    head = ("quantity", "printed", "reproduced", "match", "note")
    body = []
    for r in rows:
        status = ("yes" if r.match else "NO") + (" (typo)" if r.typo else "")
        note = "; ".join(x for x in (f"typo, correct value {r.corrected}" if r.typo else "", r.note) if x)
        body.append((r.quantity, r.printed, r.reproduced_text(), status, (note + f" [{r.source}]").strip()))
    widths = [max(len(x[i]) for x in body + [head]) for i in range(4)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)) + "  " + head[4]]
    lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 4)
    for b in body:
        lines.append("  ".join(x.ljust(w) for x, w in zip(b, widths)) + "  " + b[4])
    n_ok = sum(r.match for r in rows)
    lines.append(f"{n_ok} of {len(rows)} rows match ({sum(r.typo for r in rows)} printed typos flagged)")
    return "\n".join(lines) + "\n"
