"""Shared fixtures: the nominal design and its float simulations are computed once."""

from __future__ import annotations

import pytest
from ctrlgen.config import Config
from ctrlgen.design.designs import design_all


@pytest.fixture(scope="session")
def nominal():
    return design_all(Config())


@pytest.fixture(scope="session")
def thesis_runs(nominal):
    from ctrlgen.sil.simulate import simulate_all

    return simulate_all(nominal)


@pytest.fixture(scope="session")
def plans32_16(nominal):
    from ctrlgen.design.designs import CONTROLLERS
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.realization.spec import realize_controller

    return {(n, w): make_plan(realize_controller(nominal, n), w) for w in (32, 16) for n in CONTROLLERS}


@pytest.fixture(scope="session")
def built(nominal, plans32_16):
    """Every controller compiled once (the C keeps no global state, so sharing is safe)."""
    from concurrent.futures import ThreadPoolExecutor

    from ctrlgen.sil.build import build

    with ThreadPoolExecutor(max_workers=2) as pool:
        mods = list(pool.map(lambda k: build(plans32_16[k]), plans32_16))
    return dict(zip(plans32_16, mods))
