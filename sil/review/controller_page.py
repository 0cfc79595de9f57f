"""One page per controller and word length: design, plan, proofs, evidence, the generated C."""

from __future__ import annotations

import re

from ctrlgen.config_sections import THESIS_CONTROLLERS
from ctrlgen.fixed.plan_report import sources_text
from ctrlgen.numbers import number_text
from ctrlgen.sil.review.ccode import highlight
from ctrlgen.sil.review.findings import findings_table
from ctrlgen.sil.review.html import SIGNAL_UNITS, esc, num, table, verdict
from ctrlgen.sil.review.interface import interface_section

THESIS_REF = dict(
    zip(
        THESIS_CONTROLLERS,
        (
            (
                "3.1 PI control",
                "C(s) = Kc (1 + 1/(s Ti)); Kc and Ti place the closed-loop poles for the damping zeta and speed alpha "
                "of the reduced model b/(s (s + a)) (the oscillatory mode neglected); setpoint weight beta on r.",
            ),
            (
                "3.2 PID control",
                "C(s) = Kc (1 + 1/(s Ti) + s Td/(1 + s Td/N)); Ti = (a Td - N)/(a (a Td (N + 1) - N)), "
                "1/(a (1 - a Td)) for N = inf, cancels the pole at s = -a; Td = Td_a/a.",
            ),
            (
                "4.3 State feedback, zero-order hold",
                "u_k = u_ff + L (x^m_k - xhat_k) - xihat_k: LQ gain L of the Van Loan sampled cost (Q1c, Q2c), "
                "Kalman predictor on the disturbance-augmented model (Phi_z, Gamma_z, K), reference model "
                "(Phi_m, Gamma_m) and feedforward u_ff = C_m x^m + D_m r.",
            ),
            (
                "4.4 State feedback, predictive first-order hold",
                "u_{k+1} = s u_k + s h L (x^m_k - xhat_{k+1}) with the estimator [xhat; xihat]_{k+1} = "
                "Phi_E [xhat; xihat]_k + Gamma_E [u; y]; the output is the end point of the ramp over the coming period.",
            ),
        ),
    )
)

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INDEX = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])+)")


def design_value(design_json: dict, source: str):
    """The design quantity a coefficient's source names, as (anchor key, value or None): the
    value only where the source is the quantity itself (``Gamma_m[2]``, ``-bi``), not an
    expression of it (``Gamma1[2]/h``, ``Phi_m[0][0] - 1``, a coefficient's fine part)."""
    m = _INDEX.search(source)
    if m and m.group(1) in design_json:
        v = design_json[m.group(1)]
        try:
            for i in re.findall(r"\d+", m.group(2)):
                v = v[int(i)]
            if isinstance(v, list) and len(v) == 1:
                v = v[0]
        except (IndexError, TypeError):
            return m.group(1), None
        return m.group(1), _signed(v, source, m.group(0))
    for name in _NAME.findall(source):
        if name in design_json:
            return name, _signed(design_json[name], source, name)
    return None, None


def _signed(v, source: str, quantity: str):
    s = source.strip()
    if not isinstance(v, (int, float)) or s.lstrip("-").strip() != quantity:
        return None
    return -v if s.startswith("-") else v


def _design_section(name: str, dj: dict, grids: dict[str, str] | None = None) -> str:
    sec, eq = THESIS_REF.get(name, ("", ""))
    grids = grids or {}
    rows, figs = [], []
    for k, v in dj.items():
        if k in grids:  # a matrix: its grid, the values under it
            figs.append(
                f'<figure id="q-{esc(k)}"><img src="{esc(grids[k])}" alt="{esc(k)}">'
                f"<details><summary>{esc(k)}: values</summary><code>{esc(_short(v))}</code></details></figure>"
            )
        else:
            rows.append([f'<span id="q-{esc(k)}">{esc(k)}</span>', f"<code>{esc(_short(v))}</code>"])
    gallery = f'<div class="grids">{"".join(figs)}</div>' if figs else ""
    return (
        f'<h2 id="design">Design (thesis {esc(sec)})</h2><p>{esc(eq)}</p>'
        + table(["quantity", "value"], rows, left=2)
        + (
            f"<p>The matrices and vectors, red positive, blue negative, the colour scale symmetric about 0:</p>{gallery}"
            if figs
            else ""
        )
    )


def _short(v) -> str:
    if isinstance(v, float):
        return number_text(v, 10)
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return str(v)


def _why(v: str, f, g: float, margin: int, limited: bool, limits) -> str:
    if limited:
        return f"holds the output limits [{limits[0]:g}, {limits[1]:g}] (the clamp guarantees the range)"
    need = g * 2.0**margin
    return (
        f"proven |{v}| ≤ {g:.4g}; with {margin} margin bit(s) {need:.4g} must fit: "
        f"{f.q} holds {f.max_real:.4g}, one integer bit fewer would hold {f.max_real / 2:.4g}"
    )


_VARIABLE_HEAD = [
    "variable",
    "kind",
    "format",
    "LSB",
    "proven |x|",
    "ideal loop |x|",
    "simulated |x| (thesis, bit-true)",
    "headroom (bits)",
    "meaning",
    "why this format",
]
_TERM_HEAD = [
    "variable",
    "source (design quantity)",
    "integer",
    "frac bits",
    "real value",
    "ideal value",
    "design value",
    "rel. error",
]


def _variables_table(plan, pj: dict, peaks: dict) -> str:
    """Every variable: its format, its ranges (proven, ideal, simulated) and why the format."""
    limits = (plan.bounds.u_min, plan.bounds.u_max)
    clamped = {a.target for a in plan.assigns if a.clamp is not None}
    signals = [(i, i) for i in plan.program.inputs] + list(plan.program.outputs)
    units = {var: SIGNAL_UNITS[sig] for sig, var in signals if sig in SIGNAL_UNITS}  # the struct fields' units
    rows, ids = [], []
    for vj in pj["variables"]:
        v = vj["name"]
        f = plan.formats[v]
        g = vj["guaranteed_max"]
        rows.append(
            [
                esc(v),
                esc(vj["kind"]),
                esc(vj["q"]),
                num(vj["lsb"], ".3g"),
                num(g, ".5g"),
                num(vj["ideal_max"], ".5g"),
                num(peaks.get(v), ".5g"),
                num(vj["headroom_bits"], ".2f"),
                esc(plan.program.describe.get(v, "") + (f" (in {units[v]})" if v in units else "")),
                esc(_why(v, f, g, plan.margin_bits, v in clamped, limits)),
            ]
        )
        ids.append(f"v-{v}")
    return table(_VARIABLE_HEAD, rows, left=3, ids=ids)


def _assign_html(aj: dict, a, lines_of: dict, cpage: str, dj: dict) -> str:
    """One assignment: its sum, accumulator and C lines, and a row per coefficient (the
    dropped ones too), each linked to its variable and design quantity."""
    lines = lines_of.get(a.target, [])
    where = ", ".join(f'<a href="#{cpage}-L{n}">L{n}</a>' for n in lines) or "—"
    trows, tids = [], []
    for j, t in enumerate(a.terms):
        key, dv = design_value(dj, t.source)
        src = f'<a href="#q-{esc(key)}">{esc(t.source)}</a>' if key else esc(t.source)
        trows.append(
            [
                f'<a href="#v-{esc(t.var)}">{esc(t.var)}</a>',
                src,
                str(t.coef),
                str(t.frac),
                f"{t.real:.12g}",
                f"{t.ideal:.12g}",
                num(dv, ".12g") if dv is not None else "—",
                f"{t.rel_error:.2g}",
            ]
        )
        tids.append(f"t-{a.target}-{j}")
    for t in a.dropped:
        trows.append([esc(t.var), esc(t.source), "dropped", "", "0", f"{t.ideal:.12g}", "—", "1"])
        tids.append("")
    clamp = f", clamped to [{a.clamp[0]}, {a.clamp[1]}]" if a.clamp else ""
    return (
        f'<h4 id="a-{esc(a.target)}">{esc(a.target)} := round(Σ C·V / 2^{a.shift}){clamp}</h4>'
        f"<p>{esc(a.comment)} Accumulator at 2^-{a.acc_frac}, headroom {aj['acc_headroom_bits']:.2f} bits "
        f"for any word values; {'exact (no rounding)' if a.exact else 'one rounding (half an LSB)'}. C lines: {where}</p>"
        + table(_TERM_HEAD, trows, left=2, ids=tids)
    )


def _plan_section(plan, pj: dict, peaks: dict, lines_of: dict, cpage: str, dj: dict, pictures: str = "") -> str:
    out = [
        '<h2 id="plan">Plan</h2>',
        f"<p>{plan.word}-bit words, int{plan.arith.acc} accumulator, int{plan.arith.coef} coefficients, "
        f"{plan.margin_bits} margin bit(s), h = {plan.program.h:g} s.</p>",
        pictures,
        _variables_table(plan, pj, peaks),
        "<h3>Assignments and coefficients</h3>",
    ]
    out += [_assign_html(aj, a, lines_of, cpage, dj) for aj, a in zip(pj["assigns"], plan.assigns)]
    return "\n".join(out)


def _proofs_section(plan, pictures: str = "") -> str:
    b = plan.bounds
    eb, cb = plan.error_bound, plan.coefficient_error_bound
    items = [
        (
            "Ranges",
            f"Every variable's proven |x| is the l1 norm of the closed loop (exact sampled plant and this controller with the "
            f"quantized coefficients) from the declared signals |r| ≤ {b.r_max:g}, |d| ≤ {b.d_max:g} (load held over a "
            f"period), |n| ≤ {b.n_max:g} on each measurement, and every rounding error as a further input of half an LSB; "
            f"the tail of the impulse response is bounded by a Lyapunov contraction. Assumes the output limits stay inactive: "
            + (
                "proven for the declared signals."
                if plan.linear_guarantee
                else "NOT guaranteed for the declared signals (see notes)."
            ),
        ),
        (
            "Accumulator",
            "Σ |C_j| 2^(word-1) plus the rounding constant fits the accumulator for any word values of inputs and states: "
            "no partial sum can overflow, whatever the loop does.",
        ),
        (
            "Rounding error",
            f"|C - float with the same coefficients| ≤ u {eb['u']:.4g}, y1 {eb['y1']:.4g}, y2 {eb['y2']:.4g}: l1 gains from the "
            "rounding errors to u, y1, y2; covers every alignment of the roundings; assumes no saturation (proven above) and "
            f"inactive limits. Its parts on {plan.tracked}, largest first: {sources_text(plan)}.",
        ),
        (
            "Coefficient quantization",
            f"|float quantized - float ideal| ≤ u {cb['u']:.4g}, y1 {cb['y1']:.4g}, y2 {cb['y2']:.4g}: l1 norm of the difference "
            "of the two closed loops from the declared signals. The total against the ideal design is the sum of the two bounds.",
        ),
    ]
    if plan.spec.ramp:
        items.append(
            (
                "PFOH hold",
                "The bounds are for the ideal ramp; the DAC staircase of ramp(j) is measured by the SIL (figure below).",
            )
        )
    body = "".join(f"<li><b>{esc(k)}.</b> {esc(v)}</li>" for k, v in items)
    notes = "".join(f"<li>{esc(n)}</li>" for n in plan.notes)
    return f'<h2 id="proofs">Proofs: what each bound covers and assumes</h2><ul>{body}</ul>{pictures}' + (
        f"<h3>Notes</h3><ul>{notes}</ul>" if notes else ""
    )


# (label, signal, error key, bound key) of the SIL result's errors against their bounds
_BOUND_ROWS = (
    ("|Δu| vs same coefficients", "u", "max_abs_err_u", "error_bound_u"),
    ("|Δy1| vs same coefficients", "y1", "max_abs_err_y1", "error_bound_y1"),
    ("|Δy2| vs same coefficients", "y2", "max_abs_err_y2", "error_bound_y2"),
    ("|Δu| vs ideal design", "u", "max_abs_err_u_ideal", "bound_u_ideal"),
    ("|Δy2| vs ideal design", "y2", "max_abs_err_y2_ideal", "bound_y2_ideal"),
)


def _evidence_section(ev, prefix: str, plots: dict[str, str], target_rows: list[dict]) -> str:
    if ev is None:
        return '<h2 id="evidence">Evidence</h2><p class="muted">No SIL result.</p>'
    r = ev.result
    rows = [
        [
            "bit-true (C vs model, integers)",
            f"max |diff| {r['max_abs_diff_bittrue']} over {r['steps']} steps",
            verdict(r["max_abs_diff_bittrue"] == 0),
        ],
        *(
            [f"{label} ({SIGNAL_UNITS[z]})", f"{r[err]:.4g} ≤ {r[bound]:.4g}", verdict(r[err] <= r[bound])]
            for label, z, err, bound in _BOUND_ROWS
        ),
        [
            "max |r - y2| on [15, 20) s (steady state before the load), m",
            f"C {ev.steady_error:.3g}, float {ev.steady_error_float:.3g}",
            "",
        ],
        ["saturations / limit clamps", f"{r['saturations']} / {r['limit_clamps']}", verdict(r["saturations"] == 0)],
    ]
    out = [
        '<h2 id="evidence">Evidence: the generated C in closed loop (thesis scenario)</h2>',
        table(["check", "observed", ""], rows, left=2),
    ]
    for label, src in plots.items():
        out.append(f'<h3>{esc(label)}</h3><img src="{esc(src)}" alt="{esc(label)}">')
    if target_rows:
        keys = [
            k
            for k in ("target", "opt", "text", "step_text", "step_stack", "products", "ratio")
            if any(k in t for t in target_rows)
        ]
        trs = []
        for t in target_rows:
            ins = t.get("instructions") or {}
            trs.append(
                [esc(t.get(k, "")) for k in keys]
                + [esc(ins.get("min", "")), esc(num(ins.get("mean"), ".1f")), esc(ins.get("max", ""))]
            )
        out.append(
            '<h3 id="target">Embedded targets (instructions per step)</h3>' + table(keys + ["min", "mean", "max"], trs, left=2)
        )
    return "\n".join(out)


def controller_page(
    prefix: str,
    plan,
    pj: dict,
    dj: dict,
    c_texts: dict[str, str],
    ev,
    plots: dict[str, str],
    target_rows: list[dict],
    stale: list[str],
    analyses: str = "",
    signoff: str = "",
    marks: dict[str, dict[int, list[str]]] | None = None,
    clock_hz: float | None = None,
    pictures: dict | None = None,
) -> tuple[str, str]:
    """(title, body) of the page; ``marks``: the analyses' findings per file and line;
    ``pictures``: see :func:`ctrlgen.sil.review.controller_figs.page_figures`."""
    pics = pictures or {}
    code_parts, lines_of_all, ids = [], {}, {}
    marks = marks or {}
    for fname, text in c_texts.items():
        pid = fname.rsplit(".", 1)[-1]  # "c", "h": the page's one source and one header
        ids[fname] = pid
        html_code, lines_of = highlight(text, plan if fname.endswith(".c") else None, pid, fname, marks.get(fname))
        if fname.endswith(".c"):
            lines_of_all = lines_of
            cpage = pid
        where = f"{plan_dir(plan)}/{fname}" + (" (rendered from the config)" if stale else "")
        code_parts.append(f'<h3 id="file-{pid}">{esc(where)}</h3>{html_code}')
    warn = "".join(f'<p class="bad">{esc(s)}</p>' for s in stale)
    body = (
        signoff
        + warn
        + '<p><a href="#signoff">sign-off</a> · <a href="#design">design</a> · <a href="#plan">plan</a> · <a href="#proofs">proofs</a> · '
        + '<a href="#evidence">evidence</a> · <a href="#interface">interface</a> · <a href="#code">C</a></p>'
        + _design_section(plan.controller, dj, pics.get("matrices"))
        + _plan_section(plan, pj, ev.peaks if ev else {}, lines_of_all, cpage, dj, pics.get("plan", ""))
        + _proofs_section(plan, pics.get("proofs", ""))
        + _evidence_section(ev, prefix, plots, target_rows)
        + interface_section(plan, prefix, c_texts.get(f"{prefix}.h", ""), target_rows, clock_hz)
        + (f'<div id="analyses">{analyses}{findings_table(marks, ids)}</div>' if analyses else "")
        + '<h2 id="code">Generated C</h2><p>Each line links (→) to its assignment; each underlined integer links to its '
        + "coefficient, hover for its real and ideal value. "
        + (
            "The text is what this config generates: generated/ holds other C.</p>"
            if stale
            else f"The text is that of generated/{plan_dir(plan)}, byte for byte.</p>"
        )
        + "".join(code_parts)
    )
    return f"{prefix}: {THESIS_REF.get(plan.controller, ('', ''))[0]}, {plan.word}-bit", body


def plan_dir(plan) -> str:
    return f"int{plan.word}"


def headroom(plan) -> float:
    return plan.acc_headroom_bits()
