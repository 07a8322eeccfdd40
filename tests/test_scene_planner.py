"""The planner (derive/scene/run/planner.py), the simulation (simulate.py), its results and report, and `shh scene`.

Small scenes (tiny images, shallow grids) keep this file to a few seconds.  Kernel calls are
counted by lighting.KernelCalls, the only way the scene code reaches the generated kernels.
"""
from __future__ import annotations

import dataclasses
import io
import json
import math

import numpy as np
import pytest

from derive.cli import main
from derive.conventions import MAX_BANDS, Level
from derive.scene.grid import lighting
from derive.scene.run import planner, report, simulate
from derive.scene.render import render
from derive.scene.model.schema import load_scene, packaged_scenes, parse_scene

TINY = """
name = "tiny"
[camera]
position = [0.0, -2.5, 1.6]
target = [0.0, 0.0, 0.0]
fov = 50
width = 24
height = 18
[sh]
bands = "auto"
[grid]
min = [-1.0, -1.0, -0.05]
max = [1.0, 1.0, 0.05]
root = [2, 2, 1]
mode = "{mode}"
uniform_depth = 2
max_depth = 4
tolerance = 0.01
max_vertices = 3000
cull_tolerance = {cull}
[outputs]
irradiance = [ {{ position = [0.1, 0.0, 0.0], normal = [0.0, 0.0, 1.0] }} ]
{lights}
[[receivers]]
type = "plane"
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = {material}
"""

ONE_LIGHT = """
[[lights]]
center = [0.2, 0.1, 0.4]
radius = 0.1
radiance = [4.0, 3.0, 2.0]
"""

MANY_LIGHTS = """
[[light_arrays]]
min = [-0.9, -0.9, 0.3]
max = [0.9, 0.9, 0.3]
count = [6, 6, 1]
radius = 0.02
radiance = [[6.0, 2.0, 1.0], [1.0, 5.0, 2.0]]
"""

DIFFUSE = "{ albedo = [0.8, 0.8, 0.8] }"


def tiny(mode="uniform", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE):
    return parse_scene(TINY.format(mode=mode, cull=cull, lights=lights, material=material), "tiny.toml")


def with_grid(scene, **changes):
    return dataclasses.replace(scene, grid=dataclasses.replace(scene.grid, **changes))


# ------------------------------------------------------------------ bands


def test_diffuse_needs_three_bands():
    # Ramamoorthi & Hanrahan: Lambda_2/Lambda_0 = 1/4 > 0.05 >= |Lambda_4|/Lambda_0 = 1/24
    plan = planner.make_plan(tiny())
    assert plan.bands == 3
    assert plan.materials["floor"].diffuse_bands == 3 and plan.materials["floor"].glossy_bands == 0


def test_sharper_glossy_lobes_need_more_bands():
    bands = []
    for exponent in (2, 8, 32, 128):
        material = f"{{ albedo = [0.5, 0.5, 0.5], specular = [0.3, 0.3, 0.3], exponent = {exponent} }}"
        plan = planner.make_plan(tiny(material=material))
        bands.append(plan.materials["floor"].glossy_bands)
        assert plan.bands == max(3, bands[-1])
    assert bands == sorted(bands) and bands[0] < bands[-1]
    # the lobe exp(-l^2/(2n)) of n = 128 needs about sqrt(2 n ln 20) = 39 bands: capped
    assert bands[-1] == MAX_BANDS
    assert any("capped at 16" in d.reason for d in planner.make_plan(tiny(material=material)).decisions)


def test_explicit_bands_override_the_choice():
    scene = tiny()
    scene = dataclasses.replace(scene, sh=dataclasses.replace(scene.sh, bands=6))
    plan = planner.make_plan(scene)
    assert plan.bands == 6 and plan.materials["floor"].diffuse_bands == 6
    assert any("sh.bands is set" in d.reason for d in plan.decisions)


# ------------------------------------------------------------------ levels: count kernel calls


@pytest.mark.parametrize("mode, expect", [
    ("none", {"sh": True, "sh_grad": False, "sh_hessian": False}),
    ("uniform", {"sh": True, "sh_grad": True, "sh_hessian": False}),
    ("adaptive", {"sh": True, "sh_grad": False, "sh_hessian": True}),
])
def test_only_the_planned_levels_are_evaluated(mode, expect):
    kernels = lighting.KernelCalls()
    result = simulate.run(tiny(mode=mode), kernels=kernels)
    for kernel, called in expect.items():
        assert (kernels.count(kernel) > 0) == called, (kernel, kernels.summary())
    plan = planner.make_plan(tiny(mode=mode))
    planned = {name for name, _, _ in plan.kernels()}
    assert {name for (name, _) in kernels.calls} == planned
    assert (result.uniform is not None) == (mode == "uniform") and (result.adaptive is not None) == (mode == "adaptive")
    assert set(plan.levels.values()) <= set(Level)


def test_compare_evaluates_hessians_only_for_the_adaptive_grid():
    kernels = lighting.KernelCalls()
    scene = tiny(mode="none")
    plan = planner.make_plan(scene, compare=True)
    builder = simulate._builder(scene, plan, kernels, None)
    builder.uniform(2)
    assert kernels.count("sh_hessian") == 0 and kernels.count("sh_grad") > 0
    builder.adaptive(scene.grid.tolerance, 500)
    assert kernels.count("sh_hessian") > 0


# ------------------------------------------------------------------ skipped lights


def test_skipping_lights_stays_within_the_cull_tolerance():
    """The planned grid (lights skipped by their bound) against the same grid with every light."""
    cull = 0.02
    scene = tiny(mode="uniform", cull=cull, lights=MANY_LIGHTS)
    full_scene = with_grid(scene, cull_tolerance=0.0)
    hits = render.trace(scene)
    out = {}
    for name, s in (("planned", scene), ("full", full_scene)):
        kernels = lighting.KernelCalls()
        plan = planner.make_plan(s)
        grid = simulate._builder(s, plan, kernels, None).uniform(s.grid.uniform_depth)
        radiance, _ = simulate.grid_radiance(grid, hits, render.Shader(s, plan, kernels))
        out[name] = (grid, radiance)
    planned, full = out["planned"], out["full"]
    assert planned[0].stats.skipped_pairs > 0, "nothing was skipped: the test would be vacuous"
    assert full[0].stats.skipped_pairs == 0
    diff = np.abs(planned[1] - full[1]).max()
    assert diff <= cull, diff
    assert diff > 0


def test_reference_is_never_culled():
    scene = tiny(mode="none", cull=0.5, lights=MANY_LIGHTS)
    kernels = lighting.KernelCalls()
    simulate.run(scene, kernels=kernels)
    n_lights = len(scene.lights)
    shaded = len(render.trace(scene).shaded)
    # value-level lighting points = (pixels + irradiance points) x lights: every pair evaluated
    value_points = sum(n for (name, b), n in kernels.points.items() if name == "sh" and b == 3)
    assert value_points >= (shaded + 1) * n_lights


# ------------------------------------------------------------------ compare and its JSON


def test_compare_json_has_the_documented_fields(tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(mode="adaptive", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE))
    assert main(["scene", str(path), "--compare", "--format", "json", "--images", str(tmp_path / "img")]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["scene"] == "tiny" and data["reference_seconds"] > 0
    for grid in ("uniform", "adaptive"):
        for key in ("rmse", "psnr", "build_seconds", "vertices", "bytes"):
            assert isinstance(data[grid][key], (int, float)), (grid, key)
        assert data[grid]["vertices"] > 0 and data[grid]["bytes"] > 0
        assert math.isclose(data[grid]["psnr"], 20 * math.log10(1 / data[grid]["rmse"]))
    # equal construction time: the adaptive grid's budget is the uniform grid's measured time,
    # the median of the repeated builds (3 by default), and the median adaptive run is reported
    assert data["adaptive_time_budget"] == pytest.approx(data["uniform"]["build_seconds"])
    assert data["uniform"]["build_seconds"] == pytest.approx(float(np.median(data["uniform"]["build_seconds_runs"])))
    runs = data["adaptive"]["psnr_runs"]
    assert len(runs) == 3 and data["adaptive"]["psnr"] == pytest.approx(sorted(runs)[1])
    assert data["claim"]["holds"] == (data["adaptive"]["rmse"] < data["uniform"]["rmse"])
    for name in ("reference", "uniform", "adaptive", "uniform_error", "adaptive_error", "adaptive_cells", "compare"):
        assert (tmp_path / "img" / "tiny" / f"{name}.png").stat().st_size > 0
    # stderr is not a terminal here: no progress bar, no carriage returns
    assert "\r" not in captured.err and "adaptive grid" not in captured.err


def test_grid_images_converge_to_the_reference():
    """A deeper uniform grid is closer to the reference; the grid image is not the reference itself."""
    scene = tiny(mode="uniform")
    errors = [simulate.run(with_grid(scene, uniform_depth=d, max_depth=4)).uniform.error.rmse_linear for d in (0, 2, 4)]
    assert errors[0] > errors[1] > errors[2] > 0


def test_irradiance_points_converge_to_the_exact_lighting():
    errors = []
    for depth in (2, 3, 4):
        point = simulate.run(with_grid(tiny(mode="uniform"), uniform_depth=depth)).irradiance[0]
        assert all(v > 0 for v in point.exact)
        errors.append(np.abs(np.subtract(point.grids["uniform"], point.exact)).max() / max(point.exact))
    # O(h^2): half the cell size, about a quarter of the error (the point lies on a face of the
    # finer lattices, where the error of depth 4 is close to that of depth 3: it only has to fall)
    assert errors[1] < errors[0] / 4 and errors[2] <= errors[1] and errors[2] < 0.01, errors


# ------------------------------------------------------------------ CLI


def test_explain_prints_every_decision_without_running(capsys, monkeypatch):
    def no_kernels(*args):
        raise AssertionError("--explain evaluated a kernel")
    monkeypatch.setattr(lighting.KernelCalls, "__call__", no_kernels)
    assert main(["scene", "--explain", "--compare"]) == 0
    text = capsys.readouterr().out
    for topic in ("bands[floor]", "level[reference]", "level[uniform grid]", "level[adaptive grid]", "lights", "cells"):
        assert topic in text, topic
    assert "because" in text and "sh_hessian L=" in text
    assert "grad (sh_grad)" in text and "gradient (" not in text       # one spelling of the levels


def test_bad_scene_file_names_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.format(mode="sideways", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE))
    with pytest.raises(SystemExit) as err:
        main(["scene", str(path), "--explain"])
    assert "grid.mode" in str(err.value) and "sideways" in str(err.value)


def test_packaged_scenes_are_listed_and_cover_the_issue(capsys):
    assert main(["scene", "--list"]) == 0
    listed = capsys.readouterr().out.split()
    assert listed == packaged_scenes() and "default" in listed and len(listed) >= 4
    scenes = [load_scene(name) for name in listed]
    assert 256 in [len(s.lights) for s in scenes]
    # one at the paper's scale: >= 2,000 lights, >= 100K triangles, 1024x768, L = 4
    from derive.scene.model.schema import Mesh
    paper = [s for s in scenes if len(s.lights) >= 2000 and (s.camera.width, s.camera.height) == (1024, 768)
             and s.sh.bands == 4 and sum(r.triangles for r in s.receivers if isinstance(r, Mesh)) >= 100_000]
    assert [s.name for s in paper] == ["paper_object", "paper_regime_object", "paper_regime_room", "paper_room",
                                       "paper_scale"]
    # the paper's two scene classes (issue 22): one object of >= 500K triangles with >= 2,500 lights,
    # a room of >= 1M triangles; both on a 1x1x1 root lattice (2^N cells per side)
    triangles = {s.name: sum(r.triangles for r in s.receivers if isinstance(r, Mesh)) for s in paper}
    by_name = {s.name: s for s in paper}
    assert triangles["paper_object"] >= 500_000 and len(by_name["paper_object"].lights) >= 2500
    assert triangles["paper_room"] >= 1_000_000
    assert all(tuple(by_name[n].grid.root) == (1, 1, 1)
               for n in ("paper_object", "paper_room", "paper_regime_object", "paper_regime_room"))
    radii = [l.radius for s in scenes for l in s.lights]
    assert max(radii) / min(radii) > 10
    # a light close to a receiver: within a few radii of a plane
    close = min(abs(np.dot(np.subtract(l.center, r.point), r.normal)) / l.radius
                for s in scenes for l in s.lights for r in s.receivers if hasattr(r, "normal"))
    assert close < 5


def test_progress_bar_reaches_the_total():
    stream = io.StringIO()
    progress = simulate.BuildProgress(enabled=True, stream=stream)
    with progress.phase("grid", lambda: 10) as bar:
        progress.advance(4)                                 # the grid builder's callback
        bar.set_postfix_str("done")
    text = stream.getvalue()
    # the estimate (10) was the total while building; the finished build is 100% of what it lit
    assert "grid:  40%" in text and "4/10 [" in text and "grid: 100%" in text and "4/4 [" in text
    assert "vertices/s" in text and "grid: 0" not in text          # the total is known from the start
    assert "done" in text and text.endswith("\n")
    progress.advance(3)                                     # between phases: nothing drawn
    assert stream.getvalue() == text


def test_progress_bar_is_quiet_off_a_terminal_and_when_disabled():
    def no_estimate():
        raise AssertionError("a bar that does not draw needs no estimate")
    for enabled in (None, False):                           # a StringIO is not a terminal
        stream = io.StringIO()
        progress = simulate.BuildProgress(enabled=enabled, stream=stream)
        with progress.phase("grid", no_estimate) as bar:
            progress.advance(4)
            bar.set_postfix_str("done")
        assert stream.getvalue() == ""

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    terminal = Terminal()
    with simulate.BuildProgress(stream=terminal).phase("grid", lambda: 10):   # enabled=None, on a terminal
        pass
    assert "grid:   0%" in terminal.getvalue()


def test_a_run_draws_one_bar_per_build_and_one_for_the_reference():
    stream = io.StringIO()
    simulate.run(tiny(mode="adaptive"), progress=simulate.BuildProgress(enabled=True, stream=stream))
    final = stream.getvalue().rstrip("\n").split("\r")[-1]
    assert final.startswith("adaptive grid: 100%") and "vertices/s" in final and "stopped by" in final
    # and one for the reference image, in pixels
    reference = stream.getvalue().split("\n")[0].split("\r")[-1]
    assert reference.startswith("reference image: 100%") and "pixels/s" in reference
    assert stream.getvalue().count("\n") == 2


def test_no_image_means_no_rays_and_no_reference(capsys, tmp_path):
    text = TINY.format(mode="uniform", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE).replace(
        "[outputs]\n", "[outputs]\nimage = false\n")
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    assert main(["scene", str(path), "--images", str(tmp_path / "img"), "--quiet"]) == 0
    report = capsys.readouterr().out
    assert "no image" in report and "| uniform | - | - |" in report
    assert not (tmp_path / "img" / "tiny").exists()


def test_planned_bands_stay_within_the_truncation_bound():
    """The planner's 3 bands for a diffuse floor against 9 bands, on the reference image: the
    difference is bounded by the dropped bands, sum_{l=3}^{8} albedo |D_l| sum_j rad_j Omega_j
    (2l+1)/(4 pi), since |sum_m L_lm Y_lm(n)| <= Omega (2l+1)/(4 pi) per unit radiance."""
    from derive import shading
    scene = tiny(mode="none", lights=MANY_LIGHTS)
    full_scene = dataclasses.replace(scene, sh=dataclasses.replace(scene.sh, bands=9))
    hits = render.trace(scene)
    images = {}
    for name, s in (("planned", scene), ("full", full_scene)):
        kernels = lighting.KernelCalls()
        plan = planner.make_plan(s)
        images[name] = simulate.reference_radiance(s, plan, hits, kernels, render.Shader(s, plan, kernels))
    assert planner.make_plan(scene).bands == 3
    lights = lighting.Lights.from_scene(scene.lights)
    distance = np.linalg.norm(hits.position[:, None, :] - lights.centers[None], axis=2)
    flux = (lights.radiance[None, :, :] * lighting.solid_angle(lights.radii, distance)[:, :, None]).sum(axis=1)
    dropped = sum(abs(shading.diffuse_factors(9)[l]) * (2 * l + 1) / (4 * np.pi) for l in range(3, 9))
    bound = 0.8 * dropped * flux                                   # albedo 0.8
    diff = np.abs(images["planned"] - images["full"])
    assert np.all(diff <= bound * (1 + 1e-9)) and diff.max() > 0


def test_a_vertex_budget_run_is_reproducible():
    """Without a time budget, two runs give the same grids and images (timings aside)."""
    runs = [simulate.run(tiny(mode="adaptive")) for _ in range(2)]
    assert runs[0].adaptive.error == runs[1].adaptive.error
    for key in ("vertices", "leaves", "bytes", "depth_histogram", "max_estimate"):
        assert getattr(runs[0].adaptive.statistics, key) == getattr(runs[1].adaptive.statistics, key), key
    assert runs[0].irradiance == runs[1].irradiance


def test_grid_statistics_only_when_asked_for():
    scene = tiny(mode="uniform")
    full = simulate.run(scene).uniform
    terse = simulate.run(dataclasses.replace(scene, outputs=dataclasses.replace(scene.outputs, grid_stats=False)))
    assert {"depth_histogram", "leaves", "stopped_by"} <= set(full.to_dict())
    assert set(terse.uniform.to_dict()) == {"rmse", "psnr", "build_seconds", "vertices", "bytes"}
    assert "| uniform |" in report.to_markdown([terse], compare=False)


def test_json_has_the_readme_schema():
    """The keys README.md and derive/scene/run/results.py document, from the dataclasses."""
    result = simulate.run(tiny(mode="adaptive"), compare=True, sweep=(1, 3))
    data = json.loads(report.to_json(result))
    assert list(data)[:8] == ["scene", "source", "bands", "lights", "receivers", "image", "shaded_pixels",
                              "reference_seconds"]
    assert {"adaptive_time_budget", "uniform", "adaptive", "adaptive_equal_vertices", "claim", "sweep",
            "irradiance", "kernel_calls", "plan"} <= set(data) and "images" not in data
    assert [row["uniform_depth"] for row in data["sweep"]] == [1, 2, 3]
    assert data["sweep"][1]["uniform"] == data["uniform"] and data["sweep"][1]["claim"] == data["claim"]
    assert set(data["irradiance"][0]) == {"position", "normal", "exact", "uniform", "adaptive",
                                          "adaptive_equal_vertices"}
    assert data["plan"][0] == dataclasses.asdict(result.plan[0])
    assert json.loads(report.to_json([result, result])) == [data, data]
    assert data["threads"] == 1
    cost = data["vertex_cost"]
    assert set(cost) == {"vertices", "lights", "threads", "gradient_us", "hessian_us", "hessian_over_gradient",
                         "gradient_pairs_per_second", "hessian_pairs_per_second"}
    assert cost["lights"] == result.lights and cost["vertices"] > 0
    assert cost["hessian_over_gradient"] == pytest.approx(cost["hessian_us"] / cost["gradient_us"])
    assert cost["gradient_pairs_per_second"] == pytest.approx(
        cost["vertices"] * cost["lights"] / (cost["gradient_us"] * 1e-6 * cost["vertices"]))
    assert "light-vertex pairs per second" in report.to_markdown([result], compare=True)
    visible = data["visible"]
    assert set(visible) == {"uniform_depth", "uniform_psnr", "psnr_gain_db", "in_band"}
    chosen = next(row for row in data["sweep"] if row["uniform_depth"] == visible["uniform_depth"])
    assert visible["psnr_gain_db"] == chosen["claim"]["psnr_gain_db"]
    assert "metrics" not in data                       # only with metrics=True


def _sweep_point(depth, psnr):
    from derive.scene.run.results import Claim, GridResult, ImageError, SweepPoint
    error = ImageError(rmse=10 ** (-psnr / 20), psnr=psnr, rmse_linear=0.0, max_abs_error_linear=0.0)
    grid = GridResult(None, error)
    return SweepPoint(depth, grid, grid, Claim(False, -1.0 * depth, 1.0, 1.0))


def test_the_visible_point_is_the_lowest_depth_in_30_to_45_db_or_else_the_nearest():
    from derive.scene.run.results import Visible
    picked = Visible.of([_sweep_point(d, p) for d, p in ((0, 25.0), (1, 33.0), (2, 44.0), (3, 60.0))])
    assert (picked.uniform_depth, picked.in_band, picked.psnr_gain_db) == (1, True, -1.0)
    picked = Visible.of([_sweep_point(d, p) for d, p in ((0, 48.0), (1, 60.0))])
    assert (picked.uniform_depth, picked.in_band, picked.uniform_psnr) == (0, False, 48.0)
    picked = Visible.of([_sweep_point(d, p) for d, p in ((0, 20.0), (1, 29.0), (2, 50.0))])
    assert (picked.uniform_depth, picked.in_band) == (1, False)
    assert Visible.of(()) is None


def test_metrics_compare_every_metric_at_the_uniform_vertex_count():
    from derive.scene.grid.strategies import METRICS
    result = simulate.run(tiny(mode="adaptive"), compare=True, metrics=True)
    assert [m.metric for m in result.metrics] == list(METRICS)
    budget = result.uniform.statistics.evaluated_vertices
    for m in result.metrics:
        assert 0 < m.vertices <= budget and math.isclose(m.psnr, 20 * math.log10(1 / m.rmse))
    data = json.loads(report.to_json(result))
    assert [row["metric"] for row in data["metrics"]] == list(METRICS)
    text = report.to_markdown([result])
    assert "| metric | vertices | PSNR (dB) | against uniform (dB) | build (s) |" in text
    assert "places vertices best here" in text


def test_metrics_need_compare(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(mode="adaptive", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE))
    with pytest.raises(SystemExit, match="--metrics needs --compare"):
        main(["scene", str(path), "--metrics"])


def test_threads_give_the_same_grid_bit_for_bit():
    """The lighting kernel splits points over threads; each point's sum is one thread's, in one order."""
    scene = tiny(mode="uniform")
    one, two = simulate.run(scene, threads=1), simulate.run(scene, threads=2)
    assert one.uniform.error == two.uniform.error and two.threads == 2
    plan = planner.make_plan(scene)
    kernels = lighting.KernelCalls()
    grids = [simulate._builder(scene, plan, kernels, None, threads).uniform(scene.grid.uniform_depth)
             for threads in (1, 2, 0)]
    for g in grids[1:]:
        np.testing.assert_array_equal(g.values, grids[0].values)
        np.testing.assert_array_equal(g.gradients, grids[0].gradients)


def _cells_decision(scene, compare=False):
    plan = planner.make_plan(scene, compare=compare)
    (cells,) = [d for d in plan.decisions if d.topic == "cells"]
    return cells, planner.explain(plan)


def test_the_cells_decision_reads_the_builders_grid_settings():
    """A dense uniform grid (grid.uniform_cells = "all") is explained as dense, from the same
    GridOptions the builders take; an occupancy grid by the cells it keeps (grid.occupancy)."""
    def scene(mode="uniform", extra=""):
        text = TINY.format(mode=mode, cull=0.001, lights=ONE_LIGHT, material=DIFFUSE)
        return parse_scene(text.replace("[outputs]\n", extra + "[outputs]\n"), "tiny.toml")
    dense, text = _cells_decision(scene(extra='uniform_cells = "all"\n'))
    assert dense.choice == "every cell of the box (a dense uniform grid)" and dense.choice in text
    assert 'grid.uniform_cells = "all"' in dense.reason
    both, _ = _cells_decision(scene(extra='uniform_cells = "all"\noccupancy = "surfaces"\n'), compare=True)
    assert both.choice == ("uniform grid: every cell of the box (a dense grid); adaptive grid: only cells that "
                           "meet a receiver surface")
    pixels, _ = _cells_decision(scene())
    assert pixels.choice == "only cells that hold a camera pixel's first hit or an irradiance point"
    assert "dense" not in pixels.choice
    surfaces, _ = _cells_decision(scene(mode="adaptive", extra='uniform_cells = "all"\noccupancy = "surfaces"\n'))
    assert surfaces.choice == "only cells that meet a receiver surface"     # dense applies to uniform grids only
    # the builders read the same settings
    options = simulate.GridOptions.of(scene(extra='uniform_cells = "all"\n'))
    assert options.dense and options.keywords(None)["dense"] is True
    assert "dense" not in simulate.GridOptions.of(scene()).keywords(None)
