"""``ctrlgen report``: the review site (index, one page per controller and word length, the
thesis table, the thesis's figures, the diff against a generated tree), static and
self-contained: every page carries its CSS, every figure is an SVG beside it."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
import subprocess
import tempfile
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ctrlgen.codegen.diff import diff_trees
from ctrlgen.codegen.generate import plan_digest
from ctrlgen.codegen.outdir import MANIFEST, check_replaceable, read_nofollow, walk, write_tree
from ctrlgen.codegen.render import ctrlgen_version, prefix_for
from ctrlgen.codegen.templates import template_dir
from ctrlgen.config import Config, load_config
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.errors import ConfigError
from ctrlgen.fixed.plan_json import plan_to_json
from ctrlgen.jsonio import dumps, json_safe
from ctrlgen.pipeline import design_all, design_to_json, generate_files
from ctrlgen.sil.drawn import drawn_all, key_of, once, once_all, store_files, stored_files
from ctrlgen.sil.evidence import evidence
from ctrlgen.sil.main_job import MainJob
from ctrlgen.sil.review import svg
from ctrlgen.sil.review.analyses import (
    Analyses,
    campaign_cell,
    controller_section,
    copy_campaign_plots,
    index_cell,
    load_analyses,
)
from ctrlgen.sil.review.campaign_page import campaign_page
from ctrlgen.sil.review.ccode import pygments_css
from ctrlgen.sil.review.controller_figs import page_figures
from ctrlgen.sil.review.controller_page import THESIS_REF, controller_page
from ctrlgen.sil.review.diff_page import diff_page
from ctrlgen.sil.review.findings import code_marks
from ctrlgen.sil.review.html import SIGNAL_UNITS, esc, num, page, table, verdict
from ctrlgen.sil.review.signoff import CSS as SIGNOFF_CSS
from ctrlgen.sil.review.signoff import box, sign_off, site_box
from ctrlgen.sil.review.thesis_figs import float_runs, thesis_figures
from ctrlgen.validate import items, number, read_json, show

ROOT = Path(__file__).resolve().parents[2]


def _sha_bytes(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def git_commit(root: Path = ROOT) -> str | None:
    """HEAD of the checkout the code runs from (with '-dirty' for local changes), or None."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True, text=True, timeout=10
        )
        return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _target_rows(target_json: Path | None) -> tuple[list[dict], str | None]:
    """The rows of ``python -m ctrlgen.sil.target --cost --json`` and its problems (one line)."""
    if target_json is None:
        return [], None
    doc = read_json(target_json, f"--target-json {target_json}")
    rows = doc.get("rows") if isinstance(doc, dict) else None
    if not isinstance(rows, list):
        raise ConfigError(
            f"--target-json {target_json}: no 'rows' list (expected the output of python -m ctrlgen.sil.target --cost --json)"
        )
    problems = doc.get("problems") or []
    items(f"--target-json {target_json}", "rows", rows, 10_000)
    rows = [r for r in rows if isinstance(r, dict) and isinstance(r.get("controller"), str)]
    for i, r in enumerate(rows):
        for k in ("target", "opt", "text"):
            if isinstance(r.get(k), (dict, list)):
                raise ConfigError(f"--target-json {target_json}: rows[{i}].{k} must be a string or a number, got {show(r[k])}")
        if not isinstance(r.get("instructions") or {}, dict):
            raise ConfigError(f"--target-json {target_json}: rows[{i}].instructions must be a table")
        mean = (r.get("instructions") or {}).get("mean")
        if mean is not None:
            number(f"--target-json {target_json}", f"rows[{i}].instructions.mean", mean, 0.0)
    if not isinstance(problems, list):
        problems = [problems]
    return rows, "; ".join(map(show, problems)) or None


NAV = [("index", "index.html"), ("thesis table", "thesis.html"), ("thesis figures", "figures.html"), ("diff", "diff.html")]


def build_report(
    config: Path | None,
    out: Path,
    generated: Path = Path("generated"),
    against: Path | None = None,
    target_json: Path | None = None,
    eva_json: Path | None = None,
    misra_json: Path | None = None,
    campaign: Path | None = None,
    cfg: Config | None = None,
    made: MainJob | None = None,
    extra: Path | None = None,
    flag: str = "--out",
    wp_json: Path | None = None,
) -> dict:
    """Write the site into ``out``; returns the index's summary (also ``out/report.json``).
    ``cfg``: the config ``config`` holds, when the caller has loaded it already; ``made``: the
    design, files, plans and SIL evidence of a main job just run on it (else from the cache,
    or computed); ``extra``: a folder whose files join the site (the main job's summary and
    plots).

    The site is made in a temporary folder, then replaces ``out`` as ``generate --out`` does
    (:func:`ctrlgen.codegen.outdir.write_tree`, with a manifest): a folder holding anything
    ctrlgen did not write there is refused by name, before any work, and left as it was."""
    check_replaceable(out, flag)
    stage = Path(tempfile.mkdtemp(prefix="ctrlgen-report-"))
    try:
        meta = _build(config, stage, generated, against, target_json, eva_json, misra_json, campaign, cfg, made, wp_json)
        files = _tree(stage) | (_tree(extra) if extra is not None else {})
        files[MANIFEST] = (
            json.dumps(
                {"generator": f"ctrlgen {ctrlgen_version()}", "files": {r: _sha_bytes(b) for r, b in sorted(files.items())}},
                indent=1,
            )
            + "\n"
        )
        write_tree(files, out, flag)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return meta


def _tree(folder: Path) -> dict[str, bytes]:
    """The regular files below ``folder`` (relative path -> bytes)."""
    return {rel: read_nofollow(folder / rel) for rel, kind in walk(folder) if kind == "file"}


def _build(config, out, generated, against, target_json, eva_json, misra_json, campaign, cfg, made, wp_json) -> dict:
    t0 = time.perf_counter()
    cfg = load_config(config) if cfg is None else cfg
    if against is not None and not against.is_dir():
        raise ConfigError(f"--against {against}: not a folder")
    targets, target_problem = _target_rows(target_json)  # bad input fails before anything is written
    d = made.design if made is not None else design_all(cfg)
    phases = {"design": time.perf_counter() - t0}
    files, plans = (made.files, made.plans) if made is not None else generate_files(cfg, d)
    phases["plans"] = time.perf_counter() - t0
    analyses = load_analyses(_sha_bytes(files["manifest.json"].encode()), eva_json, misra_json, campaign, wp_json)
    copy_campaign_plots(analyses, campaign, out)
    fresh_files = {rel for rel, text in files.items() if _same(generated / rel, text)}
    fresh = {job for job in plans if all(f"int{job[1]}/{n}" in fresh_files for n in _c_names(job))}
    # the figures' float runs in a forked worker (the simulations are pure Python) while the
    # SIL evidence is collected
    pool = ProcessPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1)), mp_context=multiprocessing.get_context("fork"))
    try:
        evidence = _evidence(d, plans, generated, fresh, made)
        phases["sil"] = time.perf_counter() - t0
        prefixes = {job: prefix_for(*job) for job in plans}
        figs_future = _thesis_figures(pool, d, evidence, prefixes, out / "plots")
        phases["float runs"] = time.perf_counter() - t0
        run = _Run(
            config,
            cfg,
            d,
            files,
            plans,
            prefixes,
            evidence,
            fresh,
            generated,
            against,
            target_json,
            targets,
            target_problem,
            phases,
            t0,
            analyses,
        )
        meta = _pages(out, run, figs_future)
    finally:
        pool.shutdown(cancel_futures=True)
    return meta


def _thesis_figures(pool, d, evidence: dict, prefixes: dict, plots: Path) -> Future:
    """The thesis's figures: stored ones, or drawn in a worker while the pages are written
    here (from the float runs of another, and the SIL's ideal programs, the float reference of
    the C, as the nominal runs), then stored."""
    fixed = {prefixes[j]: e.fixed for j, e in evidence.items()}
    ideal = {name: e.ideal for (name, word), e in evidence.items() if word == 32}
    key = key_of("files", thesis_figures, d, fixed, ideal)
    figs = stored_files(key, plots)
    if figs is not None:
        done: Future = Future()
        done.set_result(figs)
        return done
    runs = pool.submit(float_runs, d, False).result() | ideal
    drawing = pool.submit(thesis_figures, d, fixed, plots, runs)

    def store(f: Future) -> None:
        if not f.cancelled() and f.exception() is None:
            store_files(key, f.result(), plots, [fig.file for fig in f.result()])

    drawing.add_done_callback(store)
    return drawing


def _evidence(d, plans: dict, generated: Path, fresh: set, made: MainJob | None) -> dict:
    """Each plan's C on the thesis scenario (built from ``generated`` where it is fresh, else
    rendered): the main job's, or stored, or computed now."""
    jobs = sorted(plans, key=lambda j: (-j[1], j[0]))
    if made is not None and all("sil" in made.evidence.get(job, {}) for job in jobs):
        return {job: made.evidence[job]["sil"] for job in jobs}
    sources = {job: generated / f"int{job[1]}" if job in fresh else None for job in jobs}
    found = evidence(d, {job: plans[job] for job in jobs}, ("sil",), sources)
    return {job: found[job]["sil"] for job in jobs}


@dataclass
class _Run:
    """What the pages are made of."""

    config: Path | None
    cfg: object
    d: object
    files: dict
    plans: dict
    prefixes: dict
    evidence: dict
    fresh: set
    generated: Path
    against: Path | None
    target_json: Path | None
    targets: list
    target_problem: str | None
    phases: dict
    t0: float
    analyses: Analyses


def _evidence_figures(prefix: str, plan, ev, plots: Path, pics: dict) -> tuple[list, dict]:
    """The figures of a controller's SIL evidence drawn here (the error band against the proven
    bound, and the PFOH's DAC staircase) around those of page_figures (``pics``): their drawing
    calls and their captions -> files, in the page's order."""
    B = {z: plan.error_bound[z] + plan.coefficient_error_bound[z] for z in ("u", "y1", "y2")}
    err = plots / f"err_{prefix}.svg"
    calls = [
        (
            err,
            svg.error_band,
            (ev.fixed, ev.ideal, B, err, f"{prefix}: generated C minus the ideal float design, thesis scenario"),
        )
    ]
    figs = {
        "fixed minus float (ideal design) with the proven bound (rounding + coefficients) as a band": f"plots/err_{prefix}.svg"
    } | pics["evidence"]
    if ev.staircase is not None:
        dac = plots / f"dac_{prefix}.svg"
        calls.append(
            (
                dac,
                svg.staircase,
                (*ev.staircase, dac, f"{prefix}: DAC staircase within each period (first periods after the step)"),
            )
        )
        figs["PFOH DAC staircase: ramp(j) of the generated C within each period"] = f"plots/dac_{prefix}.svg"
    return calls, figs


def _controller(run: _Run, job, dj: dict, plots: Path, shared: set) -> tuple[list, tuple, dict]:
    """One controller and word: its figures' drawing calls, its page's call and its row of the
    index (with the sign-off)."""
    name, word = job
    plan, prefix, ev = run.plans[job], run.prefixes[job], run.evidence.get(job)
    pj = plan_to_json(plan, ev.peaks if ev else None)
    calls, pics = page_figures(prefix, plan, dj, ev, plots, shared)
    figs = {}
    if ev is not None:
        more, figs = _evidence_figures(prefix, plan, ev, plots, pics)
        calls += more
    c_texts = {n: _c_text(run.files, run.generated, f"int{word}/{n}") for n in _c_names(job)}
    stale = (
        []
        if job in run.fresh
        else [
            f"generated/int{word} does not hold what this config generates for {prefix}: the C shown is rendered from the config"
        ]
    )
    trows = [t for t in run.targets if t.get("controller") == prefix]
    extra = controller_section(run.analyses, prefix, name, word)
    res = None if ev is None else ev.result | {"steady_error": ev.steady_error, "steady_error_float": ev.steady_error_float}
    so = sign_off(plan, res, run.analyses, prefix, bool(stale))
    marks = code_marks(run.analyses, prefix, c_texts)
    args = (prefix, plan, pj, dj, c_texts, ev, figs, trows, stale, extra, box(so), marks, run.cfg.target.clock_hz, pics)
    row = _summary_row(job, prefix, plan, ev, trows) | _analysis_row(run.analyses, prefix, name, word) | {"signoff": so.to_json()}
    return calls, (controller_page, args), row


def _controller_pages(out: Path, run: _Run) -> list[dict]:
    """Every controller's page (and its figures); returns the index's rows."""
    plots = out / "plots"
    dj_all = design_to_json(run.d)
    jobs = sorted(run.plans, key=lambda j: (-j[1], CONTROLLERS.index(j[0])))
    figures, pages, summary_rows, shared = [], [], [], set()
    for job in jobs:
        calls, page_call, row = _controller(run, job, dj_all.get(job[0], {}), plots, shared)
        figures += calls
        pages.append(page_call)
        summary_rows.append(row)
    # figures and pages in forked workers (the thesis's figures are drawn in another meanwhile)
    drawn_all(figures)
    for job, (title, body) in zip(jobs, once_all(pages)):
        _write(out / f"{run.prefixes[job]}.html", page(title, body, NAV, pygments_css() + SIGNOFF_CSS))
    return summary_rows


def _other_pages(out: Path, run: _Run, figs_future) -> tuple[list, object, list]:
    """The thesis table, the thesis's figures, the diff and the campaign: returns the thesis
    rows, the diff and the navigation (with the campaign when there is one)."""
    from ctrlgen.design.thesis import reproduction_table

    thesis_rows = once(reproduction_table, run.d)
    _write(out / "thesis.html", page("Thesis reproduction table", _thesis_body(thesis_rows), NAV))
    figs = figs_future.result()
    _write(out / "figures.html", page("The thesis's figures, reproduced", _figures_body(figs), NAV))
    run.phases["thesis figures"] = time.perf_counter() - run.t0
    other = run.against or run.generated
    pmap = {run.prefixes[j]: p for j, p in run.plans.items()}
    td = diff_trees(run.files, other, run.d, pmap, label=str(other))
    _write(out / "diff.html", page(f"Diff: this config's C against {other}", diff_page(td), NAV))
    nav = NAV
    if run.analyses.campaign is not None:
        nav = [*NAV, ("campaign", "campaign.html")]
        _write(out / "campaign.html", page("Campaign", campaign_page(run.analyses.campaign, run.analyses.campaign_plots), nav))
    return thesis_rows, td, nav


def _pages(out: Path, run: _Run, figs_future) -> dict:
    """Every page of the site and report.json; returns the site's facts (report.json's)."""
    summary_rows = _controller_pages(out, run)
    run.phases["controller pages"] = time.perf_counter() - run.t0
    thesis_rows, td, nav = _other_pages(out, run, figs_future)
    inputs = _inputs(run.config, run.files, run.target_json) | {
        k: _sha_bytes(p.read_bytes()) for k, p in run.analyses.inputs.items()
    }
    meta = {
        "generator": f"ctrlgen {ctrlgen_version()}",
        "commit": git_commit(),
        "config_file": str(run.config) if run.config else None,
        "config": json_safe(run.cfg.to_dict()),
        "inputs": inputs,
        "plans": {run.prefixes[j]: plan_digest(p) for j, p in run.plans.items()},
        "thesis_rows_match": all(r.match for r in thesis_rows),
        "diff_clean": td.clean,
        "rows": summary_rows,
    }
    notes = "; ".join(filter(None, [run.target_problem, *run.analyses.notes])) or None
    _write(out / "index.html", page("ctrlgen review report", _index_body(meta, notes), nav, SIGNOFF_CSS))
    meta["seconds"] = round(time.perf_counter() - run.t0, 2)
    meta["phases_done_at"] = {k: round(v, 2) for k, v in run.phases.items()}
    _write(
        out / "report.json",
        dumps(meta | {"rows": [{k: v for k, v in r.items() if not k.endswith("_html")} for r in meta["rows"]]}),
    )
    return meta


def _c_names(job) -> list[str]:
    p = prefix_for(*job)
    return [f"{p}.h", f"{p}.c"]


def _same(path: Path, text: str) -> bool:
    """``path`` is a regular file holding ``text`` (a link, a pipe or a larger file is not)."""
    try:
        return path.stat().st_size == len(text.encode()) and read_nofollow(path) == text.encode()
    except OSError:
        return False


def _c_text(files: dict, generated: Path, rel: str) -> str:
    return files[rel]  # the bytes of generated/rel when fresh (see _same)


def _inputs(config, files, target_json) -> dict:
    out = {}
    if config is not None:
        out[f"config {config}"] = _sha_bytes(Path(config).read_bytes())
    else:
        out["config"] = "defaults (the thesis designs)"
    tdir = template_dir()
    if tdir.is_dir():
        for t in sorted(p for p in tdir.rglob("*") if p.suffix in (".j2", ".h", ".c")):  # templates, static C
            out[f"templates/{t.relative_to(tdir).as_posix()}"] = _sha_bytes(t.read_bytes())
    for rel, text in sorted(files.items()):
        out[f"generated/{rel}"] = _sha_bytes(text.encode())
    if target_json is not None and Path(target_json).is_file():
        out[f"target table {target_json}"] = _sha_bytes(Path(target_json).read_bytes())
    return out


def _summary_row(job, prefix, plan, ev, trows) -> dict:
    row = {
        "controller": job[0],
        "word": job[1],
        "prefix": prefix,
        "realization": getattr(plan, "realization", None) or getattr(plan.program, "realization", None) or "as planned",
        "error_bound_u": plan.error_bound["u"],
        "error_bound_y2": plan.error_bound["y2"],
        "bound_u_ideal": plan.error_bound["u"] + plan.coefficient_error_bound["u"],
        "linear_guarantee": plan.linear_guarantee,
    }
    if ev is not None:
        r = ev.result
        row |= {
            k: r[k]
            for k in (
                "max_abs_diff_bittrue",
                "max_abs_err_u",
                "max_abs_err_y2",
                "max_abs_err_u_ideal",
                "within_bounds",
                "saturations",
                "steps",
            )
        }
        row["steady_error"] = ev.steady_error
    row["targets"] = [
        {"target": t.get("target"), "opt": t.get("opt"), "mean": (t.get("instructions") or {}).get("mean"), "text": t.get("text")}
        for t in trows
    ]
    return row


def _analysis_row(a: Analyses, prefix: str, name: str, word: int) -> dict:
    """The index's static-analysis and campaign cells (HTML) and their facts for report.json."""
    eva = a.eva.get(prefix)
    misra = a.misra.get(prefix)
    return {
        "eva_alarms": sum(r["alarms"] for r in eva) if eva else None,
        "misra_required": misra.get("required") if misra else None,
        "wp_goals": [a.wp[prefix]["proved"], a.wp[prefix]["goals"]] if prefix in a.wp else None,
        "static_html": index_cell(a, prefix),
        "campaign_html": campaign_cell(a, name, word),
    }


def _pair(observed, bound) -> str:
    return f"{num(observed, '.3g')} / {num(bound, '.3g')}"


# The columns of the index's table of controllers (one row per controller and word: _index_row).
_INDEX_HEAD = [
    "controller",
    "verdict",
    "thesis",
    "word",
    "realization",
    f"|Δu| same coef. ({SIGNAL_UNITS['u']}): observed / bound",
    f"|Δu| vs ideal ({SIGNAL_UNITS['u']}): observed / bound",
    f"|Δy2| ({SIGNAL_UNITS['y2']}): observed / bound",
    f"steady-state |r-y2| ({SIGNAL_UNITS['y2']})",
    "bit-true",
    "limits",
    "targets: instr./step, .text",
    "static analysis",
    "campaign",
]


def _index_row(r: dict) -> list[str]:
    """The cells of one controller and word on the index (a row of report.json)."""
    tg = (
        "<br>".join(
            f"{esc(t['target'])} {esc(t['opt'] or '')}: {num(t['mean'], '.0f')} instr., {esc(t['text'])} B" for t in r["targets"]
        )
        or '<span class="muted">—</span>'
    )
    so = r["signoff"]
    return [
        f'<a href="{esc(r["prefix"])}.html">{esc(r["prefix"])}</a>',
        f'<a href="{esc(r["prefix"])}.html#signoff" title="{esc(so["reason"])}">'
        + verdict(so["verdict"] == "pass", "pass", "FAIL")
        + "</a>",
        esc(THESIS_REF.get(r["controller"], ("",))[0]),
        str(r["word"]),
        esc(r["realization"]),
        _pair(r.get("max_abs_err_u"), r["error_bound_u"]),
        _pair(r.get("max_abs_err_u_ideal"), r["bound_u_ideal"]),
        _pair(r.get("max_abs_err_y2"), r["error_bound_y2"]),
        num(r.get("steady_error"), ".3g"),
        verdict(r.get("max_abs_diff_bittrue") == 0 if "max_abs_diff_bittrue" in r else None, "equal", "DIFFERS"),
        verdict(r["linear_guarantee"], "inactive", "can engage"),
        tg,
        r["static_html"],
        r["campaign_html"],
    ]


def _index_body(meta: dict, target_problem: str | None) -> str:
    inputs = table(["input", "sha256"], [[esc(k), f"<code>{esc(v)}</code>"] for k, v in meta["inputs"].items()], left=2)
    plans = table(
        ["plan", "digest (integer content)"], [[esc(k), f"<code>{esc(v)}</code>"] for k, v in meta["plans"].items()], left=2
    )
    tp = f'<p class="bad">{esc(target_problem)}</p>' if target_problem else ""
    return (
        site_box(meta["rows"])
        + f"<p>{esc(meta['generator'])}, commit <code>{esc(meta['commit'] or 'not a git checkout')}</code>; config "
        f"{esc(meta['config_file'] or 'defaults (the thesis designs)')}. Thesis table: {verdict(meta['thesis_rows_match'], 'all rows match', 'MISMATCH')}; "
        f"generated tree: {verdict(meta['diff_clean'], 'up to date', 'differs (see diff)')}.</p>{tp}"
        "<h2>Controllers</h2><p>Errors of the generated C in closed loop with the exact plant on the thesis scenario, "
        "against the float program with the same coefficients and against the ideal design.</p>"
        + table(_INDEX_HEAD, [_index_row(r) for r in meta["rows"]], left=5)
        + f"<h2>Config</h2><pre>{esc(json.dumps(meta['config'], indent=1, sort_keys=True))}</pre>"
        + "<h2>Inputs (digests; no dates)</h2>"
        + inputs
        + plans
    )


def _thesis_body(rows) -> str:
    body = []
    for r in rows:
        j = r.to_json()
        body.append(
            [
                esc(j["quantity"]),
                esc(j["source"]),
                esc(j["printed"]),
                esc(j.get("corrected", "")),
                esc(j["reproduced"]),
                verdict(j["match"], "match", "MISMATCH"),
                '<span class="bad">typo</span>' if j["typo"] else "",
                esc(j.get("note", "")),
            ]
        )
    return "<p>Every number the thesis prints beside the value ctrlgen reproduces (at the printed precision).</p>" + table(
        ["quantity", "section", "printed", "corrected", "reproduced", "", "typo", "note"], body, left=2
    )


def _figures_body(figs) -> str:
    parts = [
        "<p>Chapters 3-5: every figure that shows a simulation or a frequency response (the root loci, Fig. 3.5 and 3.6, "
        "and the block diagram, Fig. 4.1, are not among them). Float runs of the designs; where the figure's controller is "
        "the nominal design the generated C's trajectories (32 and 16 bit, run against the exact plant) are overlaid dotted, "
        "and the panels below draw their residuals: C minus the nominal float design at the samples, positions in m "
        "and u in sqrt(N m).</p>"
    ]
    parts.append(
        "<ul>"
        + "".join(f'<li><a href="#fig-{esc(f.number)}">Fig. {esc(f.number)}</a>: {esc(f.caption)}</li>' for f in figs)
        + "</ul>"
    )
    for f in figs:
        note = f'<p class="muted">{esc(f.note)}</p>' if f.note else ""
        parts.append(
            f'<h2 id="fig-{esc(f.number)}">Fig. {esc(f.number)}</h2><p>{esc(f.caption)}</p>{note}<img src="plots/{esc(f.file)}" alt="Fig. {esc(f.number)}">'
        )
    return "\n".join(parts)
