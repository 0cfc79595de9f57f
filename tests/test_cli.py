import json
import subprocess
import sys
from pathlib import Path

import pytest

from ctrlgen.cli import main


def test_design_json_has_the_documented_keys(capsys):
    assert main(["design", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    need = {
        "plant": {"A", "B", "Kp", "a", "omega_p", "zeta_p"},
        "zoh": {"Phi", "Gamma"},
        "pfoh": {"Phi", "Gamma", "Gamma1"},
        "pi": {"Kc", "Ti", "alpha", "closed_loop_poles", "Smax"},
        "pid": {"Kc", "Td", "Ti", "N", "closed_loop_poles", "Kc_max", "Smax"},
        "zoh_lqg": {"L", "K", "controller_poles", "observer_poles", "Phi_m", "Gamma_m", "C_m", "D_m"},
        "pfoh_lqg": {
            "L",
            "l_u",
            "s",
            "Kx",
            "Kxi",
            "Phi_E",
            "Gamma_E",
            "controller_poles",
            "observer_poles",
            "estimator_error_poles",
        },
    }
    for section, keys in need.items():
        assert keys <= set(j[section]), section
    assert j["h"] == 0.0274 and j["pid"]["N"] == "inf"
    poles = j["pfoh_lqg"]["controller_poles"]
    mods = [abs(complex(*p)) for p in poles]
    assert mods == sorted(mods) and all(len(p) == 2 for p in poles)
    assert len(j["pfoh_lqg"]["Gamma_E"]) == 5 and len(j["pfoh_lqg"]["Gamma_E"][0]) == 9


@pytest.mark.slow
def test_simulate_json_and_plots(tmp_path, capsys):
    assert main(["simulate", "--json", "--plot", str(tmp_path)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert set(m) == {"pi", "pid", "zoh_lqg", "pfoh_lqg", "pi_continuous", "pid_continuous"}
    assert {"overshoot", "settling_time", "peak_u", "load_peak", "load_recovery", "noise_u"} <= set(m["pid"])
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "pfoh_lqg.png" in pngs and "compare_zoh_pfoh.png" in pngs
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in tmp_path.glob("*.png"))


@pytest.mark.slow
def test_console_script_and_usage_errors():
    exe = Path(sys.executable).with_name("ctrlgen")
    if not exe.exists():
        pytest.skip("console script not installed")
    ok = subprocess.run([exe, "thesis"], capture_output=True, text=True)
    assert ok.returncode == 0 and "rows match" in ok.stdout
    bad = subprocess.run([exe, "design", "--colour"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stdout == ""
