"""Issue 22: the dense uniform grid beside the occupancy grid, and ``shh paper-table`` (the paper's
results table) on a small scene (derive/scene/studies/paper_table.py; the committed table is
paper_checks/paper_table.md)."""
import json

import numpy as np
import pytest

from derive import cli
from derive.scene.grid import lighting, native_grid
from derive.scene.studies import paper_table
from derive.scene.render import render
from derive.scene.run import simulate
from derive.scene.run.planner import make_plan
from derive.scene.model.schema import SceneError, parse_scene

pytestmark = pytest.mark.skipif(not native_grid.available(), reason="needs the compiled extension shh_native")

# a small paper-class scene: lights scattered near a mesh on a floor, root 1x1x1 (2^N cells per side)
SMALL = """
name = "small_paper_object"
[camera]
position = [0.0, -3.0, 2.2]
target = [0.0, 0.0, 0.25]
fov = 42
width = 64
height = 48
[sh]
bands = 3
[grid]
interpolation = "hermite"
min = [-1.3, -1.2, -0.05]
max = [1.3, 1.2, 0.8]
root = [1, 1, 1]
uniform_depth = 2
max_depth = 3
tolerance = 0.001
max_vertices = 5000
cull_tolerance = 0.0001
uniform_cells = "{cells}"
[[light_scatter]]
around = "object"
count = 40
radius = 0.03
distance = [0.06, 0.2]
seed = 5
radiance = [[0.6, 0.3, 0.2], [0.2, 0.5, 0.6]]
[[receivers]]
type = "plane"
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[[receivers]]
type = "mesh"
name = "object"
shape = "torus"
minor_radius = 0.3
sections = 24
scale = 0.9
translate = [0.0, 0.0, 0.3]
"""


def small(cells="occupied", root=None):
    text = SMALL.replace("{cells}", cells)
    if root is not None:
        text = text.replace("root = [1, 1, 1]", f"root = {root}")
    return parse_scene(text, "small_paper_object.toml")


@pytest.mark.parametrize("depth", [0, 1, 3])
def test_the_dense_grid_has_every_vertex_of_the_box(depth):
    scene = small("all", root="[2, 1, 3]")
    plan = make_plan(scene, compare=True)
    builder = simulate._builder(scene, plan, lighting.KernelCalls(), None)
    dense = builder.uniform(depth)
    expected = [(r << depth) + 1 for r in (2, 1, 3)]
    assert dense.stats.vertices == int(np.prod(expected))
    assert len(dense.leaf_level) == int(np.prod([r << depth for r in (2, 1, 3)]))
    # the vertices are the full lattice of the box, each once
    lattice = np.round((dense.positions - np.array(scene.grid.min)) /
                       ((np.array(scene.grid.max) - np.array(scene.grid.min)) / (np.array(expected) - 1))).astype(int)
    assert len({tuple(p) for p in lattice}) == dense.stats.vertices
    assert lattice.min(axis=0).tolist() == [0, 0, 0] and (lattice.max(axis=0) + 1).tolist() == expected
    occupied = builder.uniform(depth, dense=False)
    if depth == 3:   # the occupancy grid keeps only the cells that meet a receiver
        assert occupied.stats.vertices < dense.stats.vertices


def test_the_dense_and_the_occupancy_grid_give_the_same_image():
    scene = small()
    plan = make_plan(scene, compare=True)
    kernels = lighting.KernelCalls()
    shader = render.Shader(scene, plan, kernels)
    hits = render.trace(scene)
    builder = simulate._builder(scene, plan, kernels, None)
    images = [simulate.grid_radiance(builder.uniform(2, dense=dense), hits, shader)[0] for dense in (True, False)]
    np.testing.assert_allclose(images[0], images[1], rtol=1e-12, atol=1e-15)


def test_uniform_cells_is_checked_in_the_scene_file():
    assert small("all").grid.uniform_cells == "all"
    assert small().grid.uniform_cells == "occupied"
    with pytest.raises(SceneError, match="uniform_cells"):
        small("every")


def test_the_numpy_oracle_refuses_a_dense_grid_by_name():
    scene = small("all")
    with pytest.raises(ValueError, match="occupancy grids only"):
        simulate._builder(scene, make_plan(scene, compare=True), lighting.KernelCalls(), None, oracle=True)


def test_the_table_needs_a_root_lattice_of_one_cell():
    scene = small(root="[2, 2, 1]")
    with pytest.raises(ValueError, match="root must be"):
        paper_table.measure(scene, "object", levels=(1,), threads=1, repeats=1)


def test_the_paper_table_command_writes_every_column(tmp_path):
    scene_file = tmp_path / "small_paper_object.toml"
    scene_file.write_text(SMALL.replace("{cells}", "occupied"))
    md, js, images = tmp_path / "table.md", tmp_path / "table.json", tmp_path / "images"
    assert cli.main(["paper-table", f"{scene_file}=object", "--levels", "1,2,3", "--repeats", "1", "--threads", "1",
                     "--out", str(md), "--json", str(js), "--images", str(images), "--quiet"]) == 0
    text = md.read_text()
    for column in ("| grid | N | points (K) | Tg | Tr (ms) | PSNR (dB) | paper: N |", "dense", "occupancy",
                   "log-time interpolated gain (dB), median of reruns", "the paper's gain by the rule",
                   "at equal lit vertices", "Threshold refinement"):
        assert column in text, column
    for label in ("| 2^3 | 1 |", "| 4^3 | 2 |", "| 8^3 | 3 |", "| adaptive ("):
        assert label in text, label
    assert "A light-vertex pair costs" in text and "At the 4^3 occupancy grid's lit vertex count" in text
    data = json.loads(js.read_text())
    table = data["scenes"][0]
    assert table["paper_class"] == "object" and table["triangles"] == 24 * 12 * 2
    uniform = [r for r in table["rows"] if r["grid"] == "uniform"]
    adaptive = [r for r in table["rows"] if r["grid"] == "adaptive"]
    assert [r["n"] for r in uniform] == [1, 2, 3] and len(adaptive) == 1
    for r in uniform:
        for key in ("points", "points_occupied", "tg_dense", "tg_occupancy", "tr_ms", "psnr", "psnr_dense"):
            assert r[key] is not None and r[key] > 0, (key, r)
        assert r["points"] == (2 ** r["n"] + 1) ** 3
        assert r["points_occupied"] <= r["points"]
        assert r["psnr"] == pytest.approx(r["psnr_dense"], abs=1e-9)
    for key in ("points", "tg_dense", "tr_ms", "psnr"):
        assert adaptive[0][key] is not None and adaptive[0][key] > 0
    # the adaptive budget is the dense grid's time at the scene's uniform depth
    assert table["adaptive_budget_seconds"] == pytest.approx(next(r["tg_dense"] for r in uniform if r["n"] == 2))
    assert {g["baseline"] for g in table["gains"]} == {"dense", "occupancy"}
    for g in table["gains"]:
        if g["n"] is not None:
            assert g["gain_db"] == pytest.approx(adaptive[0]["psnr"] - g["psnr"])
    assert len(table["curve"]) == 3
    assert table["equal_vertices"]["n"] == 2 and table["equal_vertices"]["psnr"] > 0
    assert [e["n"] for e in table["equal_vertices_by_level"]] == [2, 3]
    # reruns until the equal-time figures are stable, each with its build's time over its budget
    assert 1 <= table["reruns"] <= paper_table.MAX_RERUNS
    assert len(table["budget_ratios"]) == table["reruns"] + 1 and all(r > 0 for r in table["budget_ratios"])
    for g in table["gains"]:
        assert len(g["reruns"]) == table["reruns"]
        if table["stable"]:
            last = [r["interpolated_gain_db"] for r in g["reruns"][-paper_table.RERUNS_STABLE:]]
            assert max(last) - min(last) <= 2 * paper_table.STABLE_DB
    # threshold refinement: halving the tolerance each row
    for metric in {r["metric"] for r in table["threshold"]}:
        tolerances = [r["tolerance"] for r in table["threshold"] if r["metric"] == metric]
        assert len(tolerances) == paper_table.THRESHOLD_ROWS and all(b == a / 2 for a, b in zip(tolerances, tolerances[1:]))
    assert {r["metric"] for r in table["threshold"]} == {table["metric"], paper_table.THRESHOLD_PAPER_METRIC}
    assert table["occupancy"] == "pixels" and table["metric"]
    for name in ("compare.png", "psnr_vs_tg.png", "reference.png", "adaptive.png", "adaptive_error.png"):
        assert (images / "small_paper_object" / name).stat().st_size > 0, name


def test_the_paper_gain_rule_reads_the_papers_own_table():
    # the coarsest uniform grid built in at least the adaptive time: dense 16^3 and occupied 32^3 for
    # the dragon (+23.8, +6.2 dB), occupied 32^3 for the living room (+17.7 dB)
    assert paper_table._paper_gain(paper_table.PAPER["object"], "dense") == (4, pytest.approx(23.8))
    assert paper_table._paper_gain(paper_table.PAPER["object"], "occupancy") == (5, pytest.approx(6.2))
    assert paper_table._paper_gain(paper_table.PAPER["room"], "occupancy") == (5, pytest.approx(17.7))


def test_shh_scene_compare_takes_the_dense_grid_from_the_command_line(tmp_path):
    scene_file = tmp_path / "small_paper_object.toml"
    scene_file.write_text(SMALL.replace("{cells}", "occupied"))
    out = tmp_path / "scene.json"
    assert cli.main(["scene", str(scene_file), "--compare", "--uniform-cells", "all", "--repeats", "1",
                     "--format", "json", "--out", str(out), "--images", "", "--quiet"]) == 0
    result = json.loads(out.read_text())
    assert result["uniform_cells"] == "all"
    assert result["uniform"]["vertices"] == (2 ** 2 + 1) ** 3       # every vertex of the box at depth 2
