"""README.md and docs/: a short README that links every page, relative links that resolve, and
measured tables that are what ``python -m ctrlgen.sil.docs_tables`` computes from the
committed tree (as ``ctrlgen generate --check`` holds generated/ to the sources)."""

from __future__ import annotations

import re
import shutil

import pytest

from ctrlgen.sil import docs_tables as D

ROOT = D.ROOT
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)

FROM_PLANS = ("realizations", "steady", "accuracy", "wp-unproven")
SLOW = ("robust",)
EMULATED = ("cost", "word16", "avr")
FIRMWARE = [(n, w) for w in (32, 16) for n in D.CONTROLLERS]


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path) -> set[str]:
    text = FENCE.sub("", path.read_text())
    seen: dict[str, int] = {}
    out = set()
    for h in re.findall(r"^#{1,6} (.+)$", text, re.M):
        s = slug(h)
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def links(path) -> list[str]:
    return [t for t in LINK.findall(FENCE.sub("", path.read_text())) if not re.match(r"[a-z]+:", t)]


def test_readme_is_short_and_starts_with_the_two_commands():
    lines = README.read_text().splitlines()
    assert len(lines) <= 150, len(lines)
    assert lines[0].split()[:2] == ["make", "run"] and lines[1].split()[:2] == ["make", "test"]


def test_readme_links_every_page():
    linked = {(README.parent / t.split("#")[0]).resolve() for t in links(README)}
    assert PAGES and {p.resolve() for p in PAGES} <= linked, [p.name for p in PAGES if p.resolve() not in linked]


@pytest.mark.parametrize("path", [README, *PAGES], ids=lambda p: p.name)
def test_relative_links_resolve(path):
    bad = []
    for target in links(path):
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no such heading")
    assert not bad, bad


def test_every_table_stands_once_in_docs():
    assert sorted(D.committed()) == sorted(D.TABLES)
    assert sorted((*FROM_PLANS, *SLOW, *EMULATED, "avr-firmware")) == sorted(D.TABLES)


def _check(name: str) -> None:
    why = D.missing_tools(name)
    if why:
        pytest.skip(why)
    assert D.committed()[name] == D.TABLES[name].compute(), f"docs: table {name} is stale (make docs)"


@pytest.mark.parametrize("name", FROM_PLANS)
def test_tables_from_the_plans_are_current(name):
    _check(name)


@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("name", SLOW)
def test_slow_tables_are_current(name):
    _check(name)


# the ARM tables need QEMU and arm-none-eabi-gcc (target), the AVR ones avr-gcc and simavr
EMULATED_CASES = [pytest.param(n, marks=[pytest.mark.target] if n in ("cost", "word16") else []) for n in EMULATED]


@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("name", EMULATED_CASES)
def test_emulated_tables_are_current(name):
    _check(name)


def test_firmware_table_has_its_head_and_a_row_each():
    body = D.committed()["avr-firmware"]
    assert body.startswith(D.avr_firmware_head()) and body.count("\n") == 2 + len(FIRMWARE)


# each row runs the example firmware over the whole thesis scenario on simavr (a minute or more
# each): one test each, in make docs-check
@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("name, word", FIRMWARE, ids=[f"{n}{w}" for n, w in FIRMWARE])
def test_firmware_table_rows_are_current(name, word):
    why = D.missing_tools("avr-firmware")
    if why:
        pytest.skip(why)
    assert D.avr_firmware_row(name, word) in D.committed()["avr-firmware"], "docs: table avr-firmware is stale (make docs)"


def test_check_finds_a_stale_table_and_make_docs_rewrites_it(tmp_path, capsys):
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs)
    page = next(p for p in docs.glob("*.md") if "<!-- table:wp-unproven -->" in p.read_text())
    page.write_text(page.read_text().replace("| `pi16` | 1:", "| `pi16` | 2:"))
    assert D.main(["--check", "--only", "wp-unproven", "--docs", str(docs)]) == 1
    assert "stale: table wp-unproven" in capsys.readouterr().out
    assert D.main(["--only", "wp-unproven", "--docs", str(docs)]) == 0
    assert page.read_text() == (ROOT / "docs" / page.name).read_text()
    assert D.main(["--check", "--only", "wp-unproven", "--docs", str(docs)]) == 0


def test_unknown_table_is_refused(capsys):
    assert D.main(["--check", "--only", "nonesuch"]) == 2
    assert "nonesuch not one of" in capsys.readouterr().err
