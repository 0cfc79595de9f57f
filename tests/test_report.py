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

import pytest

from ctrlgen.cli import main
from ctrlgen.codegen.generate import generate_files
from ctrlgen.codegen.render import cint
from ctrlgen.design.designs import CONTROLLERS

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
        ctx = p.chromium.launch_persistent_context(profile, executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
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
                for fid, text in page.evaluate(
                    "() => [...document.querySelectorAll('pre.code')].map(e => [e.dataset.file, e.textContent])"
                ):
                    fname = fid[::-1].replace("-", ".", 1)[::-1]
                    assert text == (GENERATED / f"int{word}" / fname).read_text(), f"{name}: {fname} differs from generated/"
                titles = page.evaluate("() => [...document.querySelectorAll('a.coef')].map(a => a.title)")
                assert titles and all("ideal" in t for t in titles)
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
