import json

import pytest

from ctrlgen.cli import main
from ctrlgen.design.thesis import _parse, reproduction_table


@pytest.mark.slow
def test_every_printed_number_matches(nominal):
    rows = reproduction_table(nominal)
    assert len(rows) >= 120
    bad = [(r.quantity, r.printed, r.reproduced_text()) for r in rows if not r.match]
    assert not bad


@pytest.mark.slow
def test_typos_are_real_typos(nominal):
    """A row flagged as a typo must not match its printed value (else the flag hides nothing)."""
    rows = [r for r in reproduction_table(nominal) if r.typo]
    assert {r.quantity for r in rows} >= {"Phi (2.3)(2,1)", "Phi (2.3)(2,3)", "Phi (2.4)(3,1)", "Gamma1 (2.4)(4)", "C_m(2)"}
    for r in rows:
        (value, tol), *_ = _parse(r.printed)
        assert abs(r.reproduced.real - value) > tol, r.quantity


@pytest.mark.slow
def test_thesis_cli_json(capsys):
    assert main(["thesis", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all({"quantity", "printed", "reproduced", "match"} <= set(r) for r in rows)
    assert all(r["match"] for r in rows)
    assert sum(r["typo"] for r in rows) == 8
