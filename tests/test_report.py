"""The review report: diff of one changed LSB (terminal and page), the site in headless
Chromium (console errors, links, reachability, the C of each page against generated/,
screenshots, kept in report/screenshots/), the thesis figures by number, the input digests."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest

from ctrlgen.cli import main
from ctrlgen.codegen.render import cint
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.pipeline import generate_files

GENERATED = Path(__file__).resolve().parents[1] / "generated"
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
# chapters 3-5: every figure showing a simulation or a frequency response (3.5, 3.6 are root loci, 4.1 a block diagram)
THESIS_FIGURES = [
    "3.1",
    "3.2",
    "3.3",
    "3.4",
    "3.7",
    "3.8",
    "3.9",
    "3.10",
    "3.11",
    "3.12",
    "3.13",
    "4.2",
    "4.3",
    "4.4",
    "4.5",
    "4.6",
    "5.1",
]


def _one_lsb_copy(plans, dest: Path):
    """generated/ copied to ``dest`` with pi32's bi coefficient (r's term of I_next) one LSB up."""
    shutil.copytree(GENERATED, dest)
    plan = plans[("pi", 32)]
    term = next(t for t in plan.assign("I_next").terms if t.var == "r")
    f = dest / "int32" / "pi32.c"
    text = f.read_text()
    needle = f"{cint(term.coef, 32)}, in->r"
    assert text.count(needle) == 1
    f.write_text(text.replace(needle, f"{cint(term.coef + 1, 32)}, in->r"))
    return plan, term


@pytest.fixture(scope="module")
def site(nominal, plans32_16):
    from ctrlgen.sil.review.site import build_report

    with tempfile.TemporaryDirectory(prefix="ctrlgen-report-test-") as tmp:
        tmp = Path(tmp)
        plan, term = _one_lsb_copy(plans32_16, tmp / "edited")
        meta = build_report(None, tmp / "report", GENERATED, against=tmp / "edited")
        yield tmp / "report", meta, plan, term


def test_recomputed_bounds_reproduce_the_plan(nominal, plans32_16):
    from ctrlgen.codegen.diff import bounds_with, plan_bounds

    for job in (("pi", 32), ("pfoh_lqg", 16)):
        plan = plans32_16[job]
        got, want = bounds_with(nominal, plan, []), plan_bounds(plan)
        assert got is not None
        for k, v in want.items():
            assert got[k] == pytest.approx(v, rel=1e-9), k


def test_generate_check_names_the_changed_integer_and_bound(nominal, plans32_16, tmp_path, capsys):
    plan, term = _one_lsb_copy(plans32_16, tmp_path / "g")
    assert main(["generate", "--check", "--out", str(tmp_path / "g")]) == 1
    err = capsys.readouterr().err
    assert "changed int32/pi32.c" in err
    assert f"integer {term.coef} -> {term.coef + 1} (+1 LSB), I_next := ... + ({term.source}) * r" in err
    m = re.search(r"pi32: coefficient_error_bound_u (\S+) -> (\S+)", err)
    assert m and float(m.group(1)) == pytest.approx(plan.coefficient_error_bound["u"], rel=1e-5)
    assert float(m.group(2)) != pytest.approx(float(m.group(1)), rel=1e-6)
    assert "pid32" not in err and "int16" not in err


def test_generate_check_is_silent_on_the_committed_tree(capsys):
    assert main(["generate", "--check"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_index_records_version_commit_and_digests(site, nominal):
    out, meta, _, _ = site
    files, _ = generate_files(nominal.config, nominal)
    for rel, text in files.items():
        assert meta["inputs"][f"generated/{rel}"] == hashlib.sha256(text.encode()).hexdigest()
        assert (GENERATED / rel).read_bytes() == text.encode()
    assert meta["commit"] is None or re.fullmatch(r"[0-9a-f]{40}(-dirty)?", meta["commit"])
    assert meta["generator"].startswith("ctrlgen ")
    assert len(meta["rows"]) == 2 * len(CONTROLLERS)
    for r in meta["rows"]:
        assert r["max_abs_diff_bittrue"] == 0 and r["within_bounds"]
        assert 0 < r["max_abs_err_u"] <= r["error_bound_u"]
    assert json.loads((out / "report.json").read_text())["plans"] == meta["plans"]


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_diff_page_shows_the_changed_lsb_and_bound(site):
    out, meta, plan, term = site
    assert meta["diff_clean"] is False
    page = re.sub(r' class="[^"]*"', "", (out / "diff.html").read_text())
    assert f"<td>{term.coef}</td><td>{term.coef + 1}</td><td>+1</td>" in page
    assert 'id="bounds-pi32"' in page
    assert f"{plan.coefficient_error_bound['u']:.6g}" in page


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_controller_page_splits_the_rounding_bound_by_source(site, plans32_16):
    from ctrlgen.fixed.plan_report import sources_text
    from ctrlgen.sil.review.html import esc

    out, _, _, _ = site
    plan = plans32_16[("pfoh_lqg", 16)]
    text = sources_text(plan)
    assert text.startswith(plan.bound_sources[0][0][2:])  # the largest part first, by its target's name
    assert f"Its parts on y2, largest first: {esc(text)}." in (out / "pfoh_lqg16.html").read_text()


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_every_thesis_figure_is_drawn(site):
    out, _, _, _ = site
    page = (out / "figures.html").read_text()
    for n in THESIS_FIGURES:
        assert f'id="fig-{n}"' in page, n
        src = re.search(rf'id="fig-{re.escape(n)}".*?<img src="([^"]+)"', page, re.S).group(1)
        assert (out / src).read_text().lstrip().startswith("<?xml"), n


def _browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; make setup installs it)")
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    return sync_playwright


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_site_in_headless_chromium(site):
    sync_playwright = _browser()
    out, _, _, _ = site
    shots = out / "screenshots"
    shots.mkdir()
    seen, queue, errors, broken = set(), ["index.html"], [], []
    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS, viewport={"width": 1400, "height": 900}
        )
        page = ctx.new_page()
        page.on("console", lambda m: errors.append(f"{page.url}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"{page.url}: {e}"))
        page.on("requestfailed", lambda r: broken.append(r.url))
        while queue:
            name = queue.pop(0)
            if name in seen:
                continue
            seen.add(name)
            page.goto((out / name).as_uri())
            missing = page.evaluate(
                "() => [...document.querySelectorAll('a[href^=\"#\"]')].map(a => a.getAttribute('href').slice(1))"
                ".filter(id => !document.getElementById(id))"
            )
            broken += [f"{name}#{m}" for m in missing]
            for href in page.evaluate("() => [...document.querySelectorAll('a[href]:not([href^=\"#\"])')].map(a => a.href)"):
                u = urlparse(href)
                assert u.scheme == "file", f"{name}: external link {href}"
                target = Path(unquote(u.path))
                if not target.is_file():
                    broken.append(f"{name} -> {href}")
                    continue
                queue.append(target.relative_to(out).as_posix())
            if "/" not in name and name.endswith(".html") and name[:-5].rstrip("0123456789") in CONTROLLERS:
                word = name[:-5][-2:]
                for fname, text in page.evaluate(
                    "() => [...document.querySelectorAll('pre.code')].map(e => [e.dataset.file, e.textContent])"
                ):
                    assert text == (GENERATED / f"int{word}" / fname).read_text(), f"{name}: {fname} differs from generated/"
                titles = page.evaluate("() => [...document.querySelectorAll('a.coef')].map(a => a.title)")
                assert titles and all("ideal" in t for t in titles)
            if name == "index.html" or name[:-5].rstrip("0123456789") in CONTROLLERS:
                # the sign-off box, verdict and all, on the first screen at 1400 x 900
                r = page.evaluate(
                    "() => { const b = document.getElementById('signoff').getBoundingClientRect(); return [b.bottom, b.right]; }"
                )
                assert r[0] <= 900 and r[1] <= 1400, f"{name}: sign-off box ends at {r}"
            if name == "index.html":
                width = page.evaluate("() => document.documentElement.scrollWidth")
                assert width <= 1400, f"index.html is {width} px wide"
            page.screenshot(path=str(shots / f"{name[:-5]}.png"), full_page=False)
        ctx.close()
    assert not errors, errors
    assert not broken, broken[:10]
    pages = {f"{n}{w}.html" for n in CONTROLLERS for w in (32, 16)}
    assert pages <= seen, pages - seen
    assert {"thesis.html", "figures.html", "diff.html"} <= seen
    assert len(list(shots.glob("*.png"))) == len([s for s in seen if s.endswith(".html")])
    keep = GENERATED.parent / "report" / "screenshots"  # for the reviewer (report/ is not committed)
    keep.mkdir(parents=True, exist_ok=True)
    for png in shots.glob("*.png"):
        shutil.copyfile(png, keep / png.name)


def test_report_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "t.json"
    bad.write_text("{not json")
    out = tmp_path / "site"
    assert main(["report", "--out", str(out), "--target-json", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ctrlgen: error: --target-json") and err.count("\n") == 1
    assert main(["report", "--out", str(out), "--against", str(tmp_path / "nowhere")]) == 2
    assert "--against" in capsys.readouterr().err
    assert not out.exists()


def test_highlighted_c_is_the_file_and_links_every_coefficient(plans32_16):
    import html as html_mod

    from ctrlgen.codegen.render import prefix_for
    from ctrlgen.sil.review.ccode import highlight

    for (name, word), plan in plans32_16.items():
        prefix = prefix_for(name, word)
        text = (GENERATED / f"int{word}" / f"{prefix}.c").read_text()
        page, lines_of = highlight(text, plan, "c")
        assert html_mod.unescape(re.sub(r"<[^>]+>", "", page)) == text, prefix
        linked = set(re.findall(r'class="coef" href="#(t-[^"]+)"', page))
        for a in plan.assigns:
            if a.copy_of is None:
                assert {f"t-{a.target}-{j}" for j in range(len(a.terms))} <= linked, (prefix, a.target)
            assert lines_of.get(a.target), (prefix, a.target)


def test_listings_say_whether_they_are_generated_s_bytes(plans32_16):
    from ctrlgen.codegen.render import render
    from ctrlgen.fixed.plan_json import plan_to_json
    from ctrlgen.sil.review.controller_page import controller_page

    plan = plans32_16[("pi", 32)]
    files = render(plan).files
    texts = {n: files[n] for n in ("pi32.h", "pi32.c")}
    _, fresh = controller_page("pi32", plan, plan_to_json(plan), {}, texts, None, {}, [], [])
    assert '<h3 id="file-c">int32/pi32.c</h3>' in fresh and "The text is that of generated/int32, byte for byte." in fresh
    _, stale = controller_page("pi32", plan, plan_to_json(plan), {}, texts, None, {}, [], ["generated/int32 holds other C"])
    assert '<h3 id="file-c">int32/pi32.c (rendered from the config)</h3>' in stale
    assert "byte for byte" not in stale and "generated/ holds other C" in stale


def test_every_coefficient_names_a_design_quantity_with_its_value(nominal, plans32_16):
    """Each coefficient that is not a constant of the realization (1, -1, 1/M) links to a design
    quantity; where its source is the quantity itself, the design value is its ideal value."""
    from ctrlgen.pipeline import design_to_json
    from ctrlgen.sil.review.controller_page import design_value

    dj = design_to_json(nominal)
    valued = 0
    for (name, _word), plan in plans32_16.items():
        for a in plan.assigns:
            for t in a.terms:
                key, value = design_value(dj[name], t.source)
                if re.fullmatch(r"-?1(/\d+)?( \((fine part|low word)\))?", t.source):
                    continue
                assert key is not None, (name, t.source)
                if value is not None:
                    valued += 1
                    assert value == pytest.approx(t.ideal, rel=1e-9), (name, t.source)
    assert valued > 100


def svg_text_outside(svg: str) -> list[str]:
    """The texts of an SVG drawn (in part) outside its view box: the baseline and the body of
    each line of text (0.75 em above, 0.22 em below), across its direction."""
    x0, y0, w, h = (float(v) for v in re.search(r'viewBox="([^"]+)"', svg).group(1).split())
    bad = []
    texts = re.finditer(
        r'<text style="([^"]*)" x="([-\d.e]+)" y="([-\d.e]+)"(?: transform="rotate\(([-\d.e]+)[^"]*\)")?>([^<]*)', svg
    )
    for m in texts:
        style, x, y, rot, txt = m.groups()
        fs = float(re.search(r"font-size: ([\d.]+)px", style).group(1))
        upright = abs(float(rot or 0)) < 1
        across, along = (float(y), float(x)) if upright else (float(x), float(y))
        lo, hi = (y0, y0 + h) if upright else (x0, x0 + w)
        lo2, hi2 = (x0, x0 + w) if upright else (y0, y0 + h)
        if across - 0.75 * fs < lo or across + 0.22 * fs > hi or not lo2 <= along <= hi2:
            bad.append(txt)
    return bad


def test_the_text_check_finds_a_clipped_axis_label():
    clipped = (
        '<svg viewBox="0 0 576 288"><text style="font-size: 8px; text-anchor: middle" x="308" y="288.6" '
        'transform="rotate(-0 308 288.6)">frequency (rad/s)</text></svg>'
    )
    assert svg_text_outside(clipped) == ["frequency (rad/s)"]
    assert svg_text_outside(clipped.replace('y="288.6"', 'y="280"')) == []


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_every_figure_keeps_its_text_inside_and_every_page_stays_light(site):
    out, _, _, _ = site
    svgs = sorted((out / "plots").glob("*.svg"))
    assert len(svgs) >= 27
    for p in svgs:
        text = p.read_text()
        assert not svg_text_outside(text), (p.name, svg_text_outside(text))
        assert len(text) < 300_000, (p.name, len(text))
    for p in sorted(out.glob("*.html")):
        assert p.stat().st_size < 300_000, (p.name, p.stat().st_size)


def test_log_axes_label_their_decades_in_plain_text():
    from ctrlgen.sil.review.svg import _decade

    assert [_decade(x) for x in (1e-12, 1e-5, 1.0, 10.0, 1e3)] == ["10⁻¹²", "10⁻⁵", "10⁰", "10¹", "10³"]
    assert _decade(3e-5) == "" and _decade(0.0) == ""


def test_the_view_box_holds_names_left_of_the_axes(tmp_path):
    """A chart's long names drawn left of its axes as texts: every text inside the view box
    (measured while drawing), every name once, in the rows' order."""
    from ctrlgen.sil.review.pictures import coefficient_chart

    rows = [(f"a_very_long_target_name_{k}: Phi_m[{k}][{k}] - (K C_z)[{k}][{k}] (low word)", 10.0**-k) for k in range(6)]
    svg = coefficient_chart(rows, tmp_path / "c.svg", "names wider than the margin").read_text()
    assert not svg_text_outside(svg)
    assert [t for t in svg_texts(svg) if ": " in t] == [name for name, _ in rows]


def test_the_envelope_keeps_every_peak_in_time_order():
    from ctrlgen.sil.review.svg import envelope

    rng = np.random.default_rng(3)
    t = np.arange(100_000) * 1e-3
    e = rng.standard_normal(t.size)
    te, ee = envelope(t, e, 500)
    assert len(te) <= 1000 and np.all(np.diff(te) > 0)
    assert ee.max() == e.max() and ee.min() == e.min()
    assert set(ee) <= set(e)


def svg_texts(svg: str) -> list[str]:
    """The texts of an SVG, in drawing order, stripped."""
    return [html_unescape(t).strip() for t in re.findall(r"<text[^>]*>([^<]*)", svg)]


def html_unescape(s: str) -> str:
    import html as html_mod

    return html_mod.unescape(s)


def test_headroom_chart_draws_the_plans_headroom(plans32_16, tmp_path):
    import math

    from ctrlgen.sil.review.pictures import headroom_chart, headroom_data

    plan = plans32_16[("pfoh_lqg", 16)]
    variables, accs = headroom_data(plan)
    assert {v for v, _ in variables} == {v for v in plan.formats if math.isfinite(plan.headroom_bits(v))}
    assert all(b == plan.headroom_bits(v) for v, b in variables)
    assert [b for _, b in variables] == sorted(b for _, b in variables)
    assert [(a.target, plan.acc_headroom_bits(a)) for a in plan.assigns] == sorted(
        accs, key=lambda x: [a.target for a in plan.assigns].index(x[0])
    )
    assert accs[0][1] == pytest.approx(plan.acc_headroom_bits())  # the smallest on top
    texts = svg_texts(headroom_chart(variables, accs, plan.margin_bits, tmp_path / "h.svg", "t").read_text())
    bars = [t for t in texts if re.fullmatch(r"\d+\.\d\d", t)]
    assert bars == [f"{b:.2f}" for _, b in variables] + [f"{b:.2f}" for _, b in accs]
    assert "headroom (bits)" in texts and f"plan margin {plan.margin_bits} bit(s)" in texts


def test_coefficient_chart_has_one_bar_per_term_largest_first(plans32_16, tmp_path):
    from ctrlgen.sil.review.pictures import coefficient_chart, coefficient_errors

    plan = plans32_16[("pfoh_lqg", 16)]
    rows = coefficient_errors(plan)
    terms = [(f"{a.target}: {t.source}", t.rel_error) for a in plan.assigns for t in a.terms]
    assert sorted(rows) == sorted(terms) and len(rows) == sum(len(a.terms) for a in plan.assigns)
    assert [e for _, e in rows] == sorted((e for _, e in rows), reverse=True)
    assert rows[0] == ("dxm_2: Gamma_m[2]", max(e for _, e in terms))  # the 32 % coefficient on top
    texts = svg_texts(coefficient_chart(rows, tmp_path / "c.svg", "t").read_text())
    values = [t for t in texts if re.fullmatch(r"exact|[\d.]+(e-\d+)?", t) and t not in {"0", "1"}]
    assert values[-len(rows) :] == [f"{e:.2g}" if e > 0 else "exact" for _, e in rows]
    assert [t for t in texts if ": " in t] == [name for name, _ in rows]


def test_bound_chart_parts_sum_to_the_tracked_bound(plans32_16):
    from ctrlgen.sil.review.pictures import bound_parts

    for plan in plans32_16.values():
        tracked, total, parts = bound_parts(plan)
        assert tracked == plan.tracked and total == plan.error_bound[plan.tracked]
        assert sum(v for _, v in parts) == pytest.approx(total, rel=1e-9)
        assert [v for _, v in parts] == [v for _, v in plan.bound_sources]


def test_zplane_draws_the_plans_poles_as_the_header_prints_them(plans32_16, tmp_path):
    from ctrlgen.design.poles import format_poles
    from ctrlgen.sil.review.controller_figs import page_figures
    from ctrlgen.sil.review.pictures import z_poles, zplane_chart

    plan = plans32_16[("pfoh_lqg", 16)]
    zi, zq = z_poles(plan)
    h = plan.program.h
    finite = np.isfinite(plan.quantized_poles.real)
    assert np.array_equal(zq[finite], np.exp(plan.quantized_poles[finite] * h)) and np.all(zq[~finite] == 0)
    assert np.array_equal(
        zi[np.isfinite(plan.ideal_poles.real)], np.exp(plan.ideal_poles[np.isfinite(plan.ideal_poles.real)] * h)
    )
    assert np.max(np.abs(zq)) < 1
    calls, pics = page_figures("pfoh_lqg16", plan, {}, None, tmp_path, set())
    (fn_args,) = [args for path, fn, args in calls if fn is zplane_chart]
    assert fn_args[0] is not None and np.array_equal(fn_args[1], zq) and np.array_equal(fn_args[0], zi)
    header = (GENERATED / "int16" / "pfoh_lqg16.h").read_text()
    line = re.search(r"Closed-loop poles with the quantized coefficients: (.*)\.\n", header).group(1)
    assert line == format_poles(plan.quantized_poles, h)
    assert f"quantized {line}." in html_unescape(pics["proofs"])
    texts = svg_texts(zplane_chart(zi, zq, tmp_path / "z.svg", "t").read_text())
    assert f"near z = 1: max |z| float {np.max(np.abs(zi)):.6f}, quantized {np.max(np.abs(zq)):.6f}" in texts


def test_a_matrix_grid_prints_each_value_in_its_cell(nominal, tmp_path):
    from ctrlgen.pipeline import design_to_json
    from ctrlgen.sil.review.matrices import heatmap, matrices

    dj = design_to_json(nominal)["pfoh_lqg"]
    grids = matrices(dj)
    assert "Gamma_E" in grids and "L" in grids and not any(k.endswith("poles") for k in grids)
    assert grids["L"].shape == (1, 4) and grids["Gamma_E"].shape == (5, 9)
    a = grids["Gamma_E"]
    assert np.array_equal(a, np.array(dj["Gamma_E"]))
    texts = svg_texts(heatmap(a, tmp_path / "g.svg", "Gamma_E").read_text())
    cells = [f"{x + 0.0:.3g}" for x in a.ravel()]
    i = texts.index(cells[0])
    assert texts[i : i + a.size] == cells


@pytest.mark.slow
@pytest.mark.xdist_group("report-site")
def test_controller_pages_show_their_pictures(site, nominal):
    from ctrlgen.pipeline import design_to_json
    from ctrlgen.sil.review.matrices import file_name, matrices

    out, _, _, _ = site
    dj = design_to_json(nominal)
    for name in CONTROLLERS:
        for word in (32, 16):
            prefix = f"{name}{word}"
            page = (out / f"{prefix}.html").read_text()
            for kind in ("headroom", "coef", "bound", "zplane", "errlog"):
                assert f'src="plots/{kind}_{prefix}.svg"' in page, (prefix, kind)
                assert (out / "plots" / f"{kind}_{prefix}.svg").is_file()
            for k in matrices(dj[name]):
                assert f'<figure id="q-{k}"><img src="plots/{file_name(name, k)}"' in page, (prefix, k)
                assert (out / "plots" / file_name(name, k)).is_file()
    pi = (out / "pi32.html").read_text()
    assert "reference for y2 (in m)" in pi and "measured y2 (in m)" in pi and "(in sqrt(N m))" in pi
    assert "|Δu| vs same coefficients (sqrt(N m))" in pi and "|Δy2| vs ideal design (m)" in pi
    # the residual panels only under the figures that draw the C
    assert "Δ position (m)" in svg_texts((out / "plots" / "fig3_1.svg").read_text())
    assert "Δ position (m)" not in svg_texts((out / "plots" / "fig3_4.svg").read_text())
    log = svg_texts((out / "plots" / "errlog_pfoh_lqg16.svg").read_text())
    assert any(t.startswith("proven bound ") and t.endswith(" m") for t in log) and "|Δy2| (m)" in log
