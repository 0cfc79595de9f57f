"""`ctrlgen design` prints the registry's design lines (those of the C headers); `report`
reads its config once."""

from __future__ import annotations

from ctrlgen.cli import main
from ctrlgen.config import Config, load_config
from ctrlgen.kinds import header_lines, plant_lines
from ctrlgen.pipeline import design_all


def test_design_text_is_the_header_lines(capsys):
    assert main(["design"]) == 0
    out = capsys.readouterr().out.splitlines()
    d = design_all(Config())
    plant = plant_lines(d)
    assert out[: len(plant)] == plant
    for name in d.names:
        for line in header_lines(d, name)[len(plant) :]:
            assert f"    {line}" in out, line
    # thesis 3.2: Kc = 2.4 with Ti from the pole-cancelling condition (Ti = 1.25 / a)
    assert "    design: Kc = 2.4, Td = 0.155701 s, Ti = 0.973134 s (cancels s = -a), N = inf, beta = 0, gamma = 0" in out
    assert sum("closed-loop |z| max" in x for x in out) == 4


def test_report_reads_its_config_once(monkeypatch, tmp_path, capsys):
    import ctrlgen.sil.commands
    import ctrlgen.sil.review.site

    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text("[signals]\nr_max = 0.5\n")
    loads, seen = [], []

    def counting(path):
        loads.append(path)
        return load_config(path)

    def site(config, out, *args, cfg=None, **_):
        seen.append((config, cfg))
        return {"commit": "", "diff_clean": True, "rows": [{"within_bounds": True}], "seconds": 0.0, "thesis_rows_match": True}

    monkeypatch.setattr(ctrlgen.sil.commands, "load_config", counting)
    monkeypatch.setattr(ctrlgen.sil.review.site, "load_config", counting)
    monkeypatch.setattr(ctrlgen.sil.review.site, "build_report", site)
    assert main(["report", "--config", str(cfg_file), "--out", str(tmp_path / "r")]) == 0
    assert loads == [cfg_file]
    assert seen[0][0] == cfg_file and seen[0][1].signals.r_max == 0.5
