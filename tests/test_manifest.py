"""One integrity check of a generated tree, used by ``sil --from`` and the target runs alike:
bytes, not text, so a CRLF-damaged file is caught everywhere."""

from __future__ import annotations

import shutil
from pathlib import Path

from ctrlgen.cli import main
from ctrlgen.codegen.generate import manifest_problems
from ctrlgen.sil.target import vectors as target_vectors

GENERATED = Path(__file__).resolve().parent.parent / "generated"


def _copy_with_crlf(tmp_path: Path) -> Path:
    tree = tmp_path / "g"
    shutil.copytree(GENERATED, tree)
    c = tree / "int32" / "pi32.c"
    c.write_bytes(c.read_bytes().replace(b"\n", b"\r\n"))
    return tree


def test_the_committed_tree_is_intact():
    assert manifest_problems(GENERATED, [target_vectors.plan_for("pid", 16)]) == []
    assert target_vectors.manifest_problems(GENERATED) == []


def test_crlf_damage_is_caught_by_every_user_of_the_check(tmp_path, capsys):
    tree = _copy_with_crlf(tmp_path)
    assert manifest_problems(tree) == ["int32/pi32.c: differs from its manifest (edited)"]
    assert target_vectors.manifest_problems(tree) == ["int32/pi32.c: differs from its manifest (edited)"]
    assert main(["sil", "--from", str(tree), "--controller", "pid"]) == 2
    assert capsys.readouterr().err == f"ctrlgen: error: --from {tree}: int32/pi32.c: differs from its manifest (edited)\n"


def test_a_plan_the_tree_was_not_made_from_is_named(tmp_path):
    from ctrlgen.config import load_config
    from ctrlgen.fixed.plan import make_plan
    from ctrlgen.pipeline import design_all, realize_controller

    cfg = tmp_path / "c.toml"
    cfg.write_text("[pi]\nzeta = 0.8\n")
    plan = make_plan(realize_controller(design_all(load_config(cfg)), "pi"), 32)
    assert manifest_problems(GENERATED, [plan]) == [
        "pi32: generated from another plan (the plan digest differs: another config, or stale)"
    ]
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "manifest.json").write_text("{}")
    assert target_vectors.manifest_problems(tmp_path / "g") == [
        f"{tmp_path / 'g' / 'manifest.json'}: not a ctrlgen manifest (needs generator, files, controllers)"
    ]
