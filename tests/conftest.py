"""Shared fixtures: the nominal design and its float simulations are computed once."""

from __future__ import annotations

import pytest

from generator.config import Config
from generator.design import design_all


@pytest.fixture(scope="session")
def nominal():
    return design_all(Config())


@pytest.fixture(scope="session")
def thesis_runs(nominal):
    from sil.simulate import simulate_all

    return simulate_all(nominal)
