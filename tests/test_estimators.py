"""Issue 29: ``shh estimators`` (derive/scene/studies/estimators.py) on a small paper-class scene: every metric
asked for at equal lit vertices and equal time, the rule variants, the oracle's headroom, and the
pictures; the committed study is paper_checks/estimators.md."""
import json

import pytest

from derive import cli
from derive.scene.studies import estimators
from derive.scene.grid import native_grid

from test_paper_table import SMALL

pytestmark = pytest.mark.skipif(not native_grid.available(), reason="needs the compiled extension shh_native")


def test_the_estimators_command_writes_every_metric_and_rule(tmp_path):
    scene_file = tmp_path / "small_paper_object.toml"
    scene_file.write_text(SMALL.replace("{cells}", "occupied"))
    md, js, images = tmp_path / "study.md", tmp_path / "study.json", tmp_path / "images"
    assert cli.main(["estimators", str(scene_file), "--metrics", "diagonal,hermite_combined,oracle", "--width", "48",
                     "--repeats", "1", "--threads", "1", "--out", str(md), "--json", str(js), "--images", str(images),
                     "--quiet"]) == 0
    data = json.loads(js.read_text())["scenes"][0]
    levels = data["levels"]
    assert levels == [2, 3]                       # uniform_depth 2 and the levels above it, to max_depth 3
    assert [u["level"] for u in data["uniform"]] == [1, 2, 3]
    rows = data["rows"]
    rule = lambda r: (r["hanging"], r["twist_limit"], r["twists"])
    default = [r for r in rows if rule(r) == tuple(estimators.DEFAULT_RULES)]
    for metric in ("diagonal", "hermite_combined", "oracle"):
        for mode in ("vertices", "time") if metric != "oracle" else ("vertices",):
            assert sorted(r["level"] for r in default if r["metric"] == metric and r["mode"] == mode) == levels
    assert not [r for r in rows if r["metric"] == "oracle" and r["mode"] == "time"]
    # equal vertices: no more lit vertices than the uniform grid's
    lit = {u["level"]: u["vertices"] for u in data["uniform"]}
    for r in rows:
        if r["mode"] == "vertices":
            assert r["vertices"] <= lit[r["level"]] and r["stored"] >= r["vertices"]
            assert r["gain_db"] == pytest.approx(r["psnr"] - r["uniform_psnr"])
    # the rule variants, with the scene's metric at the first two levels
    variants = {rule(r) for r in rows if r["metric"] == "hermite_combined"}
    assert variants == set(estimators.RULES)
    # the lit-twist variant is timed too, at every level
    assert sorted(r["level"] for r in rows if rule(r) == estimators.TIMED_VARIANT and r["mode"] == "time") == levels
    assert set(data["headroom"]) == {str(n) for n in levels}
    text = md.read_text()
    for words in ("| `oracle` |", "The rules, with `hermite_combined`", "Negative pixels over every grid",
                  "estimators/small_paper_object/cells.png"):
        assert words in text, words
    assert (images / "small_paper_object" / "cells.png").stat().st_size > 0


def test_a_bad_metric_is_named(tmp_path):
    with pytest.raises(SystemExit, match="'max' is not one of"):
        cli.main(["estimators", "default", "--metrics", "max", "--quiet"])
