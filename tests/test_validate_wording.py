"""One validator, one wording: the same bad value sent through every reader of TOML (the config,
a scenario file, a scenario's [effects], a campaign and its [effects]) is refused in the same
words, after the name of the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctrlgen.config import load_config
from ctrlgen.errors import ConfigError
from ctrlgen.sil.campaign.spec import load_campaign
from ctrlgen.sil.scenario_file import load_scenario_file

EFFECTS = "mismatch, bumpers, counts_per_m, delay, faults"

# reader, file name, the TOML around the value, the field, the words of its range, the keys known
# beside the field, and where the file is named
READERS = {
    "config": (load_config, "c.toml", "[signals]\nr_max = {}\n", "signals.r_max", "in [1e-06, 1e+06]"),
    "scenario": (load_scenario_file, "s.toml", "t_end = {}\n", "t_end", "in [1e-06, 100000]"),
    "scenario effects": (load_scenario_file, "s.toml", "[effects]\ncounts_per_m = {}\n", "effects.counts_per_m", "in [1, 1e+12]"),
    "campaign": (
        load_campaign,
        "k.toml",
        "[plants]\nkind = 'monte_carlo'\n[plants.spread]\nk = {}\n",
        "plants.spread.k",
        "in [0, 0.9)",
    ),
    "campaign effects": (load_campaign, "k.toml", "[effects]\ncounts_per_m = {}\n", "effects.counts_per_m", "in [1, 1e+12]"),
}
WHERE = {"c.toml": "config", "s.toml": "scenario {}", "k.toml": "campaign {}"}


def _refusal(tmp_path: Path, reader: str, value: str) -> tuple[str, str, str]:
    """(message, where, field) of the reader refusing ``value``."""
    load, name, body, field, _ = READERS[reader]
    path = tmp_path / name
    path.write_text(body.format(value))
    with pytest.raises(ConfigError) as exc:
        load(path)
    return str(exc.value), WHERE[name].format(path), field


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize(
    "value, words",
    [
        ('"0.5"', "must be a number, got str '0.5'"),
        ("true", "must be a number, got bool True"),
        ("[0.5]", "must be a number, got list [0.5]"),
    ],
)
def test_a_value_of_the_wrong_type(tmp_path, reader, value, words):
    message, where, field = _refusal(tmp_path, reader, value)
    assert message == f"{where}: {field} {words}"


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize(
    "value, shown",
    [
        ("inf", "inf"),
        ("-inf", "-inf"),
        ("nan", "nan"),
        ("-3", "-3"),  # an integer: accepted as a number, refused for its range
        ("-3.0", "-3.0"),
        ("1" + "0" * 400, "an integer of 401 digits"),  # beyond the float range
    ],
)
def test_a_number_out_of_range_or_not_finite(tmp_path, reader, value, shown):
    message, where, field = _refusal(tmp_path, reader, value)
    assert message == f"{where}: {field} = {shown}: must be {READERS[reader][4]}"


@pytest.mark.parametrize(
    "reader, body, key, known",
    [
        ("config", "[signals]\nr_maximum = 1.0\n", "signals.r_maximum", "r_max, d_max, n_max, u_min, u_max"),
        (
            "config",
            "[io]\nadc = 12\n",
            "io.adc",
            "counts_per_unit, adc_bits, adc_signed, dac_bits, dac_signed, dac_min, dac_max",
        ),
        ("scenario", "t_stop = 1.0\n", "t_stop", "effects, load, name, noise, reference, t_end"),
        ("scenario", "[[reference]]\nkind = 'step'\nvalue = 1.0\nslope = 2.0\n", "reference[0].slope", "kind, t, value"),
        ("scenario effects", "[effects]\nlag = 0.5\n", "effects.lag", EFFECTS),
        ("campaign", "runs = 3\n", "runs", "name, config, controllers, words, scenarios, chunk, plants, effects, criteria"),
        (
            "campaign",
            "[criteria]\novershoot = 0.1\n",
            "criteria.overshoot",
            "overshoot_max, settling_time_max, load_peak_max, u_within_limits",
        ),
        ("campaign effects", "[effects]\nlag = 0.5\n", "effects.lag", EFFECTS),
    ],
)
def test_an_unknown_key(tmp_path, reader, body, key, known):
    load, name, *_ = READERS[reader]
    path = tmp_path / name
    path.write_text(body)
    with pytest.raises(ConfigError) as exc:
        load(path)
    assert str(exc.value) == f"{WHERE[name].format(path)}: {key} is not a known key (known: {known})"


def test_a_controller_key_names_its_kind(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[[controller]]\nname = 'loop'\nkind = 'pid'\nKc = 1.0\nTi = 1.0\nKp = 2.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert (
        str(exc.value)
        == "config: controller.loop.Kp is not a known key for kind 'pid' (known: Kc, Ti, Td, N, beta, gamma, Tt, h)"
    )


def test_an_unknown_section_is_named_as_written(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[signal]\nr_max = 1.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    sections = "[plant], [sampling], [pi], [pid], [lqg], [pfoh], [signals], [fixed], [prefix], [target], [io], [[controller]]"
    assert str(exc.value) == f"config: [signal] is not a known section (known: {sections})"


def test_a_csv_cell_is_refused_in_the_same_words(tmp_path):
    path = tmp_path / "s.csv"
    for cell in ("x", "inf", "2e6"):
        path.write_text(f"r,d,n1,n2\n1,2,{cell},0\n0,0,0,0\n")
        with pytest.raises(ConfigError) as exc:
            load_scenario_file(path)
        assert str(exc.value) == f"scenario {path}: line 2 column n1 = '{cell}': must be a number in [-1e+06, 1e+06]"
