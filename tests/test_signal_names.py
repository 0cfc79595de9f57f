"""A plant of one's own names its input, load and outputs and gives their units; the C header
says them, and none of the thesis's units or names (sqrt(N m), m, y2) appears in its C."""

import re
from pathlib import Path

import pytest

from ctrlgen.cli import main
from ctrlgen.config import load_config
from ctrlgen.errors import ConfigError
from ctrlgen.pipeline import design_all, generate_files

ROOT = Path(__file__).resolve().parent.parent
MOTOR = (ROOT / "examples" / "dc_motor_pid.toml").read_text()
NAMED = MOTOR.replace(
    "C = [[1.0, 0.0]]\n",
    'C = [[1.0, 0.0]]\nu = {name = "voltage", unit = "V"}\nload = {name = "torque", unit = "N m"}\n'
    'outputs = [{name = "angle", unit = "rad"}]\n',
)


def _files(text: str, tmp_path) -> dict[str, str]:
    f = tmp_path / "c.toml"
    f.write_text(text)
    cfg = load_config(f)
    files, _ = generate_files(cfg, design_all(cfg), controllers=["motor_pid"], words=[16])
    return {k: v for k, v in files.items() if k.endswith(("motor_pid16.h", "motor_pid16.c"))}


def test_the_header_says_the_declared_names_and_units(tmp_path):
    h = _files(NAMED, tmp_path)["int16/motor_pid16.h"]
    units = dict(re.findall(r"#define MOTOR_PID16_(\w+)_UNIT \"([^\"]*)\"", h))
    assert units == {"R": "rad", "Y": "rad", "U": "V"}
    assert "reference for angle" in h and "measured angle" in h and "control signal voltage" in h
    assert "the unit, as a string (as [plant] declares them)" in h


def test_no_thesis_unit_or_name_in_a_user_plants_c(tmp_path):
    for text in (MOTOR, NAMED):
        for name, c in _files(text, tmp_path).items():
            for thesis in ("sqrt(N m)", "y2", "thesis", "ECP"):
                assert thesis not in c, (name, thesis)
    units = dict(re.findall(r"#define MOTOR_PID16_(\w+)_UNIT \"([^\"]*)\"", _files(MOTOR, tmp_path)["int16/motor_pid16.h"]))
    assert units == {"R": "", "Y": "", "U": ""}  # none declared: none printed


@pytest.mark.parametrize(
    "line, message",
    [
        ('u = {name = "v", unit = "V */ int x; /*"}', "config: plant.u.unit = 'V */ int x; /*': must be up to 24 ASCII"),
        ('u = {name = "1v"}', "config: plant.u.name = '1v': must be a letter, then"),
        ('u = {unit = "V"}', "config: plant.u needs a name"),
        ('u = {name = "v", colour = "red"}', "config: plant.u.colour is not a known key (known: name, unit)"),
        ('u = "voltage"', "config: plant.u must be a table, got str"),
        ('outputs = [{name = "a"}, {name = "b"}]', "config: plant.outputs names 2 output(s): the plant has 1"),
    ],
)
def test_bad_names_are_one_line_naming_the_field(tmp_path, line, message):
    f = tmp_path / "c.toml"
    f.write_text(MOTOR.replace("C = [[1.0, 0.0]]\n", f"C = [[1.0, 0.0]]\n{line}\n"))
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert str(e.value).startswith(message), str(e.value)


def test_two_outputs_of_one_name_are_refused(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[plant]\nk = 175.0\noutputs = [{name = "cart"}, {name = "cart"}]\n')
    with pytest.raises(ConfigError, match="plant.outputs: the name 'cart' is given twice"):
        load_config(f)


def test_the_thesis_plant_may_name_its_outputs_and_the_default_config_is_unchanged(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text('[plant]\noutputs = [{name = "cart", unit = "m"}, {name = "tip", unit = "m"}]\n')
    cfg = load_config(f)
    assert design_all(cfg).plant.tracked_name == "tip"
    assert "outputs" not in load_config(None).to_dict()["plant"]  # the thesis config's digest stays
    assert cfg.to_dict()["plant"]["outputs"] == [{"name": "cart", "unit": "m"}, {"name": "tip", "unit": "m"}]
    assert main(["generate", "--check"]) == 0


def test_a_user_plants_plan_json_speaks_of_the_tracked_output(capsys):
    assert main(["plan", "--config", str(ROOT / "examples" / "dc_motor_pid.toml"), "--json"]) == 0
    text = capsys.readouterr().out
    assert "y2" not in text and "sqrt(N m)" not in text
    assert '"bound_tracked"' in text and '"peak_tracked"' in text
