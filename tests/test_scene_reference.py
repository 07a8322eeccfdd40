"""The scene reference (derive/scene/model/scenes/schema.md): its tables of keys are those the
scene model renders (derive/scene/model/reference.py), every declared table has one, every key
a row, the defaults they give are those a scene gets, and ``shh scene-reference`` finds a stale
table and renders it afresh."""
from __future__ import annotations

import difflib
import shutil
from pathlib import Path

import msgspec
import pytest
from msgspec import inspect

from derive import cli
from derive.scene.model import reference, tables
from derive.scene.model.schema import parse_scene
from test_scene_schema import scene_text


def test_the_reference_tables_are_current():
    text = reference.REFERENCE.read_text(encoding="utf-8")
    fresh = reference.render(text)
    diff = "".join(difflib.unified_diff(text.splitlines(True), fresh.splitlines(True), "schema.md", "rendered"))
    assert fresh == text, f"schema.md is stale; run `shh scene-reference`:\n{diff}"


def test_every_declared_table_has_one_table_in_the_reference():
    text = reference.REFERENCE.read_text(encoding="utf-8")
    assert sorted(reference.sections_in(text)) == sorted(reference.SECTIONS)


@pytest.mark.parametrize("section", list(reference.SECTIONS))
def test_every_key_has_a_row(section):
    model, _ = reference.SECTIONS[section]
    rows = reference.table(section).splitlines()[2:]
    keys = [row.split("|")[1].strip().strip("`[]").rsplit(".", 1)[-1] for row in rows]
    declared = [f.name for f in inspect.type_info(model).fields]
    own = [k for k in declared if k in keys]
    assert len(keys) == len(set(keys)) and set(keys) - {"type"} <= set(declared) and own == [k for k in keys
                                                                                            if k != "type"]
    # a receiver type's table lists its own keys; the common ones are in "receivers"
    assert set(declared) - set(keys) <= {"name", "material"}


def _row(section: str, key: str) -> list[str]:
    for row in reference.table(section).splitlines()[2:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        if cells[0].strip("`[]").rsplit(".", 1)[-1] == key:
            return cells
    raise AssertionError(f"no row for {key} in {section}")


def test_the_defaults_in_the_reference_are_those_a_scene_gets():
    scene = parse_scene(scene_text(), "scene.toml")
    sections = {"camera": scene.camera, "grid": scene.grid, "outputs": scene.outputs,
                "material": scene.receivers[0].material}
    checked = 0
    for section, values in sections.items():
        for field in inspect.type_info(reference.SECTIONS[section][0]).fields:
            default = _row(section, field.name)[2]
            if field.default is msgspec.NODEFAULT or default == "none":   # required, a default that depends
                continue                                                 # (metric), or no table
            assert default == f"`{tables.show(getattr(values, field.name))}`", (section, field.name)
            checked += 1
    assert checked >= 12
    assert _row("grid", "metric")[2].endswith(f'else `"{scene.grid.metric}"`')


def test_ranges_and_choices_are_rendered_from_the_declared_types():
    assert _row("camera", "fov")[1:] == ["number", "required", "in (0, 180) degrees; the **vertical** field of view"]
    assert _row("camera", "width")[3] == "1..4096 pixels"
    assert _row("grid", "mode")[3] == '`"adaptive"`, `"uniform"` or `"none"`'
    assert _row("grid", "root")[1:3] == ["3 integers", "`[4, 4, 4]`"]
    assert _row("material", "albedo")[3] == "every component in [0, 1]"
    assert _row("receivers", "type")[3] == '`"plane"`, `"sphere"` or `"mesh"`'
    assert _row("mesh", "subdivisions")[2:] == ["`3`", "0..7; icosphere only"]


def test_shh_scene_reference_finds_a_stale_table_and_renders_it_afresh(tmp_path: Path, capsys):
    path = tmp_path / "schema.md"
    shutil.copy(reference.REFERENCE, path)
    current = path.read_text(encoding="utf-8")
    assert cli.main(["scene-reference", "--check", "--path", str(path)]) == 0
    stale = current.replace("| `exposure` | number  | `1.0`             | > 0 |",
                            "| `exposure` | number  | `2.0`             | > 0 |")
    assert stale != current
    path.write_text(stale, encoding="utf-8")
    assert cli.main(["scene-reference", "--check", "--path", str(path)]) == 1
    assert path.read_text(encoding="utf-8") == stale                 # --check writes nothing
    assert "not current" in capsys.readouterr().err
    assert cli.main(["scene-reference", "--path", str(path)]) == 0
    assert path.read_text(encoding="utf-8") == current
