"""The one number formatter (ctrlgen.numbers): the C comments, the design lines, the plan report,
the campaign summary and the review pages print numbers through it."""

from __future__ import annotations

import math

import pytest

from ctrlgen.codegen import render
from ctrlgen.fixed import plan_report
from ctrlgen.numbers import number_text
from ctrlgen.sil.review import controller_page


@pytest.mark.parametrize(
    "x, digits, text",
    [
        (1.2345678901, 6, "1.23457"),
        (1.2345678901, 10, "1.23456789"),
        (0.5, 6, "0.5"),
        (3, 4, "3"),
        (1e-9, 4, "1e-09"),
        (123456789.0, 4, "1.235e+08"),
        (-0.000123456, 3, "-0.000123"),
        (math.inf, 6, "inf"),
        (-math.inf, 6, "-inf"),
        (None, 5, "-"),
    ],
)
def test_number_text(x, digits, text):
    assert number_text(x, digits) == text


def test_missing_value_text():
    assert number_text(None, missing="n/a") == "n/a"
    assert number_text(0.0, missing="n/a") == "0"


def test_every_stage_formats_with_it():
    assert render.number_text is number_text and not hasattr(render, "_g")
    assert plan_report.number_text is number_text and not hasattr(plan_report, "_g")
    assert controller_page._short([0.1 + 0.2, "x", 2, [2.0 / 3.0]]) == "[0.3, x, 2, [0.6666666667]]"
