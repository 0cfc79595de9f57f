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
from dataclasses import dataclass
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


def _matrix_rows(
    name: str, printed: list[list[str]], value: np.ndarray, source: str, typos: dict[tuple[int, int], str], scale: str = ""
) -> list[Row]:
    rows = []
    for i, line in enumerate(printed):
        for j, text in enumerate(line):
            idx = f"({i + 1},{j + 1})" if value.shape[1] > 1 else f"({i + 1})"
            p = text + scale
            rows.append(
                Row(
                    f"{name}{idx}",
                    p,
                    complex(value[i, j]),
                    corrected=(typos[(i, j)] + scale) if (i, j) in typos else None,
                    source=source,
                )
            )
    return rows


_A = [
    ["0", "7.9198", "0", "0"],
    ["-7.9198", "-1.1183", "7.9198", "0"],
    ["0", "0", "0", "8.2939"],
    ["8.2939", "0", "-8.2939", "-1.4662"],
]
_PHI_23 = [
    ["0.9769", "0.2120", "0.0231", "0.0017"],
    ["-0.2120", "0.9469", "0.2120", "0.0239"],
    ["0.0253", "0.0018", "0.9747", "0.2208"],
    ["0.2191", "0.0239", "-0.2191", "0.9357"],
]
_PHI_24 = [r[:] for r in _PHI_23]
_PHI_24[2][0] = "0.0252"
_PHI_TYPOS = {(1, 0): "-0.2102", (1, 2): "0.2102"}


def reproduction_table(d: Design | None = None) -> list[Row]:
    """Every printed number of the thesis for the nominal design (with the errata)."""
    d = d or design_models(Config())
    p = d.plant
    rows: list[Row] = []
    add = rows.append

    # Chapter 2: plant and sampling.
    add(
        Row(
            "m2 (kg)",
            "2.54",
            complex(d.config.plant.m2),
            source="thesis 2.2",
            note="rounded: the printed A needs m2 = 2.544 (2.54 gives A(4,1) = 8.3005)",
        )
    )
    rows += _matrix_rows("A", _A, p.A, "thesis 2.2", {})
    rows += _matrix_rows("B", [["0"], ["0.5987"], ["0"], ["0"]], p.B, "thesis 2.2", {})
    add(Row("Kp", "326", complex(p.Kp), source="thesis 2.2", note="printed rounded; designs use 326.16"))
    add(Row("a", "1.28", complex(p.a), source="thesis 2.2"))
    add(Row("omega_p (rad/s)", "11.5", complex(p.omega_p), source="thesis 2.2"))
    add(Row("zeta_p", "0.0567", complex(p.zeta_p), source="thesis 2.2"))
    add(Row("2 zeta_p omega_p", "1.3", complex(2 * p.zeta_p * p.omega_p), source="thesis 2.2"))
    add(Row("omega_p^2", "131", complex(p.omega_p**2), source="thesis 2.2"))
    add(
        Row(
            "h = pi / (10 omega_p) (ms)",
            "27.4",
            complex(1e3 * math.pi / (10 * p.omega_p)),
            source="thesis 2.3",
            note="the designs use h = 0.0274 s",
        )
    )
    rows += _matrix_rows("Phi (2.3)", _PHI_23, d.zoh.Phi, "thesis 2.3", _PHI_TYPOS)
    rows += _matrix_rows("Gamma (2.3)", [["0.1755"], ["1.6029"], ["0.0008"], ["0.0132"]], d.zoh.Gamma, "thesis 2.3", {}, "e-2")
    rows += _matrix_rows("Phi (2.4)", _PHI_24, d.pfoh.Phi, "thesis 2.4", _PHI_TYPOS | {(2, 0): "0.0253"})
    rows += _matrix_rows(
        "Gamma (2.4)", [["0.1755"], ["1.6029"], ["0.0008"], ["0.0131"]], d.pfoh.Gamma, "thesis 2.4", {(3, 0): "0.0132"}, "e-2"
    )
    rows += _matrix_rows(
        "Gamma1 (2.4)", [["0.1609"], ["2.2159"], ["0.0004"], ["0.0090"]], d.pfoh.Gamma1, "thesis 2.4", {(3, 0): "0.0091"}, "e-4"
    )

    # 3.1 PI.
    nominal = d.pi
    add(Row("PI alpha (zeta = 0.5)", "0.6423", complex(nominal.alpha), source="thesis 3.1"))
    add(Row("PI Kc (zeta = 0.5)", "0.3326", complex(nominal.Kc), source="thesis 3.1"))
    add(Row("PI Ti (zeta = 0.5)", "3.1140", complex(nominal.Ti), source="thesis 3.1"))
    for printed in ("-0.6511±11.4119i", "-0.3211±0.5598i", "-0.6402"):
        add(Row("PI closed-loop pole", printed, _pole(nominal.closed_loop_poles, printed), source="thesis 3.1"))
    slow = _pole(nominal.closed_loop_poles, "-0.3211±0.5598i")
    add(Row("PI closed-loop alpha", "0.6453", complex(abs(slow)), source="thesis 3.1"))
    add(Row("PI closed-loop zeta", "0.4976", complex(-slow.real / abs(slow)), source="thesis 3.1"))
    table31 = {
        0.3: ("0.8028", "-0.5018", "0.4157", "2.3"),
        0.5: ("0.6423", "-0.3211", "0.3326", "1.7"),
        0.7: ("0.5352", "-0.2230", "0.2771", "1.5"),
    }
    for zeta, (alpha, zc, kc, smax) in table31.items():
        pi = design_pi(p, PIConfig(zeta=zeta), d.h)
        add(Row(f"Table 3.1 alpha (zeta = {zeta})", alpha, complex(pi.alpha), source="thesis 3.1"))
        add(Row(f"Table 3.1 z_c (zeta = {zeta})", zc, complex(pi.z_c), source="thesis 3.1"))
        add(Row(f"Table 3.1 Kc (zeta = {zeta})", kc, complex(pi.Kc), source="thesis 3.1"))
        add(
            Row(
                f"Table 3.2 Smax (zeta = {zeta})",
                smax,
                complex(pi.Smax),
                source="thesis 3.1",
                note="printed as 'table 3.1' in the text",
            )
        )

    # 3.2 PID.
    for td, kmax in ((0.1, "5.96"), (0.2, "3.19"), (0.3, "2.18"), (0.5, "1.33")):
        add(
            Row(
                f"Table 3.3 Kc_max (Td = {td}/a, N = inf)",
                kmax,
                complex(max_stable_gain(p, td / p.a, math.inf)),
                source="thesis 3.2",
                note="printed as 'Table 3.2' in the text",
            )
        )
    add(
        Row(
            "PID nominal a Td (captions: Td = 0.2/a)",
            "0.2",
            complex(p.a * d.pid.Td),
            source="thesis 3.2",
            note="the text's 'Td = 0.2' omits the /a",
        )
    )
    add(
        Row(
            "Kc_max if Td were 0.2 (not 0.2/a)",
            "2.52",
            complex(max_stable_gain(p, 0.2, math.inf)),
            source="errata",
            note="below the Kc = 3 of Fig. 3.8, so Td = 0.2/a",
        )
    )
    s13 = design_pid(p, PIDConfig(Kc=1.0, Td_a=0.5, N=10.0), d.h)
    add(Row("Fig. 3.13 sensitivity peak (dB)", "10.8", complex(20 * math.log10(s13.Smax)), source="thesis 3.2"))
    add(Row("Fig. 3.13 sensitivity peak (factor)", "3.5", complex(s13.Smax), source="thesis 3.2"))
    add(
        Row(
            "Fig. 3.13 peak frequency (rad/s)",
            "11.18",
            complex(s13.w_Smax),
            source="errata",
            note="thesis: 'slightly larger than 10 rad/s'",
        )
    )

    # 4.3 ZOH state feedback.
    zl = d.zoh_lqg
    for printed in ("-0.6974±11.4475i", "-1.4882±1.1367i"):
        add(Row("ZOH controller pole", printed, _pole(zl.controller_poles, printed), source="thesis 4.3"))
    for printed in ("-9.6679±18.9098i", "-3.8795±9.0700i", "-20.0756"):
        add(Row("ZOH observer pole", printed, _pole(zl.observer_poles, printed), source="thesis 4.3"))
    add(Row("b = Kp / omega_p^2", "2.4807", complex(p.b), source="errata"))
    add(Row("C_m(1) = -alpha^2 / b", "-1.6125", complex(zl.ref.C_m[0, 0]), source="errata"))
    add(
        Row(
            "C_m(2)",
            "-5.377",
            complex(zl.ref.C_m[0, 1]),
            corrected="-8.670",
            source="thesis 4.3",
            note="printed (a - 2 alpha)/(c1 alpha^2); correct (a - 2 alpha)/(c1 b)",
        )
    )
    add(Row("C_m(3)", "0", complex(zl.ref.C_m[0, 2]), source="thesis 4.3"))
    add(Row("C_m(4)", "0", complex(zl.ref.C_m[0, 3]), source="thesis 4.3"))
    add(Row("D_m = alpha^2 / b", "1.6125", complex(zl.ref.D_m), source="errata"))

    # 4.4 PFOH state feedback.
    pl = d.pfoh_lqg
    add(Row("PFOH l_u", "46.92", complex(pl.l_u), source="errata"))
    add(Row("PFOH s = 1/(1 + h l_u)", "0.4375", complex(pl.s), source="errata"))
    for printed in ("-0.6942±11.4476i", "-1.4878±1.1387i", "-28.8820"):
        add(Row("PFOH controller pole", printed, _pole(pl.controller_poles, printed), source="thesis 4.4"))
    z5 = min(np.exp(pl.lq_optimal_poles * d.h), key=lambda z: z.real)
    add(Row("PFOH LQ-optimal fifth pole (z)", "-0.268", complex(z5.real), source="errata", note="not the implemented loop"))
    if pl.estimator_model == "thesis":
        for printed in ("-23.9309±36.7502i", "-3.8455±9.0825i", "-36.3741"):
            add(Row("PFOH observer pole", printed, _pole(pl.observer_poles, printed), source="thesis 4.4"))
        for printed in ("-25.27±45.44i", "-17.61", "-3.846±9.083i"):
            add(Row("PFOH estimator error pole", printed, _pole(pl.estimator_error_poles, printed), source="errata"))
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
