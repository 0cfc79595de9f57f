"""Robustness: margins of the sampled loops checked against the closed loop's eigenvalues, and
the stability region in (k, m2), float beside fixed point."""

import numpy as np
import pytest

from ctrlgen.fixed.linear import loop_model
from ctrlgen.pipeline import realize
from ctrlgen.sil.batch import LoopRadius
from ctrlgen.sil.effects import PlantEffects
from ctrlgen.sil.robust import controller_ss, margins, plant_ss, region, stable_interval


def _rho_scaled(d, name, g):
    """Spectral radius with the controller's output scaled by g (loop broken at the plant input)."""
    p = realize(d, name)
    Ap, Bp, Cp, _ = plant_ss(d, p)
    Ac, Bc, Cc, Dc = controller_ss(p)
    A = np.block([[Ap + g * Bp @ Dc @ Cp, g * Bp @ Cc], [Bc @ Cp, Ac]])
    return max(abs(np.linalg.eigvals(A)))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pi", "pid", "zoh_lqg", "pfoh_lqg"])
def test_broken_loop_is_the_closed_loop_and_gain_margins_are_where_it_goes_unstable(nominal, name):
    p = realize(nominal, name)
    # the loop assembled from the two halves has the closed-loop model's poles
    a = np.sort_complex(np.linalg.eigvals(loop_model(p, nominal.plant).A))
    Ap, Bp, Cp, _ = plant_ss(nominal, p)
    Ac, Bc, Cc, Dc = controller_ss(p)
    b = np.linalg.eigvals(np.block([[Ap + Bp @ Dc @ Cp, Bp @ Cc], [Bc @ Cp, Ac]]))
    big = lambda z: np.sort_complex(z[abs(z) > 1e-9])  # noqa: E731  (the PFOH's extra state adds a pole at 0)
    assert np.allclose(big(a), big(b), atol=1e-9)
    m = margins(nominal, name)
    assert _rho_scaled(nominal, name, 1.0) < 1.0
    up = m["gain_margin_up"]
    assert _rho_scaled(nominal, name, up * (1 - 1e-4)) < 1.0 < _rho_scaled(nominal, name, up * (1 + 1e-4))
    if m["gain_margin_down"] > 0:
        dn = m["gain_margin_down"]
        assert _rho_scaled(nominal, name, dn * (1 - 1e-4)) > 1.0 > _rho_scaled(nominal, name, dn * (1 + 1e-4))
    assert m["sensitivity_peak"] >= 1.0 and 0 < m["phase_margin_deg"] < 90 and m["delay_margin_s"] > 0


@pytest.mark.slow
def test_sensitivity_peak_on_a_frequency_grid(nominal):
    """Ms from python-control against |1 / (1 + L(e^{jwh}))| evaluated directly."""
    for name in ("pid", "zoh_lqg"):
        p = realize(nominal, name)
        Ap, Bp, Cp, _ = plant_ss(nominal, p)
        Ac, Bc, Cc, Dc = controller_ss(p)
        w = np.logspace(-4, np.log10(np.pi / p.h), 3000)
        S = []
        for z in np.exp(1j * w * p.h):
            P = Cp @ np.linalg.solve(z * np.eye(len(Ap)) - Ap, Bp)
            K = Cc @ np.linalg.solve(z * np.eye(len(Ac)) - Ac, Bc) + Dc
            S.append(abs(1.0 / (1.0 - (K @ P)[0, 0])))
        assert margins(nominal, name)["sensitivity_peak"] == pytest.approx(max(S), rel=1e-2)


@pytest.mark.slow
def test_stability_region_zoh_soft_spring_and_16_bits_agree(nominal):
    """The ZOH state feedback loses stability when the spring softens by 13.6 % (the Monte Carlo's
    unstable plants are the soft-spring ones); the quantized loops have the same edges."""
    r = {w: region(nominal, "zoh_lqg", w, n=9) for w in ("float", 16)}
    lo = r["float"]["k_interval"][0]
    assert -0.14 < lo < -0.13
    assert r[16]["k_interval"][0] == pytest.approx(lo, abs=2e-3)
    radius = LoopRadius(realize(nominal, "zoh_lqg"), nominal.plant)
    plant = lambda x: PlantEffects(mismatch=(("k", x),)).plant(nominal.config.plant)  # noqa: E731
    assert radius(plant(lo + 1e-6)) < 1.0 < radius(plant(lo - 1e-6))
    assert stable_interval(LoopRadius(realize(nominal, "pi"), nominal.plant), nominal, "k") == (-0.6, 2.0)


@pytest.mark.slow
def test_ctrlgen_robust_json(capsys, tmp_path):
    import json

    from ctrlgen.cli import main

    assert main(["robust", "--controller", "pid", "--grid", "3", "--json", "--plot", str(tmp_path)]) == 0
    r = json.loads(capsys.readouterr().out)["pid"]
    assert set(r["region"]) == {"float", "32", "16"} and r["margins"]["gain_margin_up"] == pytest.approx(1.423, abs=1e-3)
    assert (tmp_path / "stability_regions.png").stat().st_size > 0
