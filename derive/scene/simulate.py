"""Run a scene: the reference image, the planned grids, images, figures and the report.

``compare`` builds a uniform grid, then an adaptive grid given the uniform grid's measured
construction time as its time budget (same run, same process), and reports the error of
each grid's image against the reference image, with construction times, vertex counts and
memory.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from . import lighting, render
from .grid import GridBuilder, GridDomain
from .planner import Plan, make_plan

PIXEL_CHUNK = 4096


class Progress:
    """A one-line progress bar on a stream (stderr); silent when disabled."""

    def __init__(self, stream=None, enabled: bool = True, width: int = 30):
        self.stream = sys.stderr if stream is None else stream
        self.enabled, self.width = enabled, width
        self.label, self.total, self.done, self._last = "", 1, 0, -1

    def start(self, label: str, total: int) -> None:
        self.label, self.total, self.done, self._last = label, max(int(total), 1), 0, -1
        self._draw()

    def advance(self, n: int) -> None:
        self.done += n
        self._draw()

    def finish(self, note: str = "") -> None:
        if self.enabled:
            self.done = max(self.done, self.total)
            self._draw(force=True, note=note)
            self.stream.write("\n")
            self.stream.flush()

    def _draw(self, force: bool = False, note: str = "") -> None:
        if not self.enabled:
            return
        percent = min(100, int(100 * self.done / self.total))
        if percent == self._last and not force:
            return
        self._last = percent
        filled = self.width * percent // 100
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {percent:3d}% {self.done} vertices {note}")
        self.stream.flush()


def _builder(scene, plan: Plan, kernels, progress: Optional[Progress]) -> GridBuilder:
    domain = GridDomain(np.array(scene.grid.min), np.array(scene.grid.max), tuple(scene.grid.root),
                        scene.grid.max_depth)
    return GridBuilder(domain, kernels, lighting.Lights.from_scene(scene.lights), plan.bands,
                       plan.band_weights, render.cells_meeting_receivers(scene.receivers),
                       plan.cull, progress=None if progress is None else progress.advance)


def reference_radiance(scene, plan: Plan, hits, kernels, shader) -> np.ndarray:
    """Exact per-pixel SH lighting (every light, no grid), shaded."""
    lights = lighting.Lights.from_scene(scene.lights)
    out = np.zeros((len(hits.shaded), 3))
    for start in range(0, len(hits.shaded), PIXEL_CHUNK):
        rows = np.arange(start, min(start + PIXEL_CHUNK, len(hits.shaded)))
        sample = lighting.evaluate(kernels, lights, hits.position[rows], plan.bands, "value")
        out[rows] = shader.shade(hits, sample.values, rows)
    return out


def grid_radiance(grid, hits, shader):
    """Shaded radiance of every shaded pixel from the grid, and each pixel's leaf."""
    leaves = grid.locate(hits.position)
    out = np.zeros((len(hits.shaded), 3))
    for start in range(0, len(hits.shaded), PIXEL_CHUNK):
        rows = np.arange(start, min(start + PIXEL_CHUNK, len(hits.shaded)))
        coeff = grid.interpolate(hits.position[rows], leaves[rows])
        out[rows] = shader.shade(hits, coeff, rows)
    return out, leaves


# what a plain run reports of a grid when the scene asks for no grid statistics
_ESSENTIAL = ("rmse", "psnr", "build_seconds", "vertices", "bytes")


def _timed_shading(grid, hits, shader):
    """(radiance, leaves, seconds) of shading every pixel from ``grid``."""
    start = time.perf_counter()
    radiance, leaves = grid_radiance(grid, hits, shader)
    return radiance, leaves, time.perf_counter() - start


def _grid_statistics(grid) -> dict:
    s = grid.stats
    return {
        "build_seconds": s.build_seconds, "vertices": s.vertices, "evaluated_vertices": s.evaluated_vertices,
        "leaves": s.leaves, "bytes": s.bytes, "depth_histogram": s.depth_histogram, "stopped_by": s.stopped_by,
        "max_estimate": None if math.isnan(s.max_estimate) else s.max_estimate,
        "light_vertex_pairs_evaluated": s.evaluated_pairs, "light_vertex_pairs_skipped": s.skipped_pairs,
        "seconds_per_vertex": s.build_seconds / max(s.evaluated_vertices, 1),
    }


def _grid_figures(grid, radiance, reference, ref_radiance, hits, scene, shading_seconds) -> dict:
    display = render.tone_map(render.assemble(hits, radiance, scene), scene.camera.exposure)
    err = render.image_error(display, reference, hits)
    linear = radiance - ref_radiance
    return {
        "rmse": err["rmse"], "psnr": err["psnr"],
        "rmse_linear": float(np.sqrt(np.mean(linear**2))) if len(linear) else 0.0,
        "max_abs_error_linear": float(np.abs(linear).max()) if len(linear) else 0.0,
        **_grid_statistics(grid), "shading_seconds": shading_seconds,
    }, display


def run(scene, compare: bool = False, images: Optional[Path] = None, progress: Optional[Progress] = None,
        kernels: Optional[lighting.KernelCalls] = None,
        sweep: tuple = (), repeats: int = 1) -> dict:
    """Simulate ``scene`` as planned; returns the figures (JSON-ready) and writes images to
    ``images`` when given.
    ``sweep`` (with ``compare``): further uniform depths, each compared with an adaptive grid
    of the same construction time.  ``repeats`` (with ``compare``): the uniform grid's time is
    the median of that many builds, and the adaptive grid reported is the median (by error)
    of that many builds with that budget; the runs' figures are kept, to show the noise."""
    plan = make_plan(scene, compare=compare)
    kernels = lighting.KernelCalls() if kernels is None else kernels
    shader = render.Shader(scene, plan, kernels)
    result = {"scene": scene.name, "source": str(scene.source), "bands": plan.bands,
              "lights": len(scene.lights), "receivers": len(scene.receivers),
              "image": [scene.camera.width, scene.camera.height]}
    # outputs.image = false: no rays, no reference, no images (only grid figures and points)
    render_image = scene.outputs.image or compare
    pictures = {}
    if render_image:
        hits = render.trace(scene)
        result["shaded_pixels"] = int(len(hits.shaded))
        start = time.perf_counter()
        ref_radiance = reference_radiance(scene, plan, hits, kernels, shader)
        result["reference_seconds"] = time.perf_counter() - start
        reference = render.tone_map(render.assemble(hits, ref_radiance, scene), scene.camera.exposure)
        pictures["reference"] = reference

    builder = _builder(scene, plan, kernels, progress)
    built = {}
    shaded = {}                       # grid name -> (radiance, leaves, seconds), once computed
    builds = repeats if compare else 1  # repeated builds only for the comparison
    if "uniform" in plan.grids:
        if progress:
            progress.start(f"uniform grid (depth {scene.grid.uniform_depth})",
                           _uniform_vertex_estimate(builder, scene) * builds)
        built["uniform"] = _median_uniform(builder, scene.grid.uniform_depth, builds)
        if progress:
            progress.finish(f"{built['uniform'].stats.build_seconds:.2f} s")
    if "adaptive" in plan.grids:
        # equal construction time with the uniform grid when both are built; otherwise no limit
        budget = built["uniform"].stats.build_seconds if "uniform" in built else None
        if progress:   # with a time budget, against the uniform grid's vertex count
            progress.start("adaptive grid", built["uniform"].stats.vertices * builds
                           if "uniform" in built else scene.grid.max_vertices)
        if compare:
            built["adaptive"], shaded["adaptive"] = _median_adaptive(builder, scene, budget, repeats, hits, shader,
                                                                     reference, ref_radiance)
        else:
            built["adaptive"] = builder.adaptive(scene.grid.tolerance, scene.grid.max_vertices, budget)
        if progress:
            progress.finish(f"{built['adaptive'].stats.build_seconds:.2f} s, stopped by {built['adaptive'].stats.stopped_by}")
        result["adaptive_time_budget"] = budget
    if compare:
        # the same estimate at the uniform grid's vertex count: separates the estimate's quality
        # from the cost of Hessian-level vertices
        if progress:
            progress.start("adaptive grid, equal vertices", built["uniform"].stats.vertices)
        built["adaptive_equal_vertices"] = builder.adaptive(scene.grid.tolerance,
                                                            built["uniform"].stats.evaluated_vertices)
        if progress:
            progress.finish(f"{built['adaptive_equal_vertices'].stats.build_seconds:.2f} s")

    leaves_of = {}
    for name, grid in built.items():
        if not render_image:
            result[name] = _grid_statistics(grid)
            continue
        if name not in shaded:
            shaded[name] = _timed_shading(grid, hits, shader)
        radiance, leaves, seconds = shaded[name]
        figures, display = _grid_figures(grid, radiance, reference, ref_radiance, hits, scene, seconds)
        figures.update(grid.runs)
        result[name] = figures
        pictures[name] = display
        leaves_of[name] = leaves
    if not compare and not scene.outputs.grid_stats:       # outputs.grid_stats = false
        for name in built:
            result[name] = {k: v for k, v in result[name].items() if k in _ESSENTIAL}
    if compare:
        result["claim"] = claim(result)
        if sweep:
            result["sweep"] = _sweep(scene, builder, sweep, hits, shader, reference, ref_radiance, result, progress,
                                     repeats)
    if scene.outputs.irradiance:
        result["irradiance"] = irradiance_points(scene, plan, kernels, built)
    result["kernel_calls"] = kernels.summary()
    result["plan"] = [{"topic": d.topic, "choice": d.choice, "reason": d.reason} for d in plan.decisions]
    if images is not None and render_image:
        result["images"] = write_images(Path(images), pictures, built, leaves_of, hits, scene)
        if result.get("sweep"):
            _sweep_plot(Path(images) / "sweep.png", result)
            result["images"]["sweep"] = "sweep.png"
    return result


def _sweep_plot(path: Path, result: dict) -> None:
    """PSNR against construction time, uniform and adaptive, one point per budget."""
    plt = render.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.6), dpi=100)
    for name, marker in (("uniform", "o-"), ("adaptive", "s-")):
        t = [row[name]["build_seconds"] for row in result["sweep"]]
        q = [row[name]["psnr"] for row in result["sweep"]]
        ax.plot(t, q, marker, label=f"{name} grid")
    for row in result["sweep"]:
        ax.annotate(f"d={row['uniform_depth']}", (row["uniform"]["build_seconds"], row["uniform"]["psnr"]),
                    textcoords="offset points", xytext=(4, -10), fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("grid construction time (s)")
    ax.set_ylabel("PSNR against the reference (dB)")
    ax.set_title(f"{result['scene']}: equal-time budgets", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def _median_uniform(builder: GridBuilder, depth: int, repeats: int):
    """The uniform grid (deterministic), timed as the median of ``repeats`` builds."""
    grids = [builder.uniform(depth) for _ in range(max(repeats, 1))]
    times = [g.stats.build_seconds for g in grids]
    grid = grids[-1]
    grid.stats.build_seconds = float(np.median(times))
    grid.runs = {"build_seconds_runs": times}
    return grid


def _median_adaptive(builder: GridBuilder, scene, budget, repeats: int, hits, shader, reference, ref_radiance):
    """Of ``repeats`` adaptive builds with the same time budget, the one of median error, with
    its shading (radiance, leaves, seconds)."""
    runs = []
    for _ in range(max(repeats, 1)):
        grid = builder.adaptive(scene.grid.tolerance, scene.grid.max_vertices, budget)
        shading = _timed_shading(grid, hits, shader)
        rmse = _grid_figures(grid, shading[0], reference, ref_radiance, hits, scene, 0.0)[0]["rmse"]
        runs.append((rmse, grid, shading))
    order = sorted(range(len(runs)), key=lambda k: runs[k][0])
    _, grid, shading = runs[order[len(order) // 2]]
    grid.runs = {"psnr_runs": [20 * math.log10(1 / r) if r > 0 else float("inf") for r, _, _ in runs],
                 "build_seconds_runs": [g.stats.build_seconds for _, g, _ in runs],
                 "vertices_runs": [g.stats.vertices for _, g, _ in runs]}
    return grid, shading


def _sweep(scene, builder, depths, hits, shader, reference, ref_radiance, result, progress, repeats=1) -> list:
    """Uniform vs adaptive at equal construction time for each uniform depth in ``depths``
    (the scene's own depth reuses the main comparison)."""
    rows = []
    for depth in sorted(set(depths) | {scene.grid.uniform_depth}):
        if depth == scene.grid.uniform_depth:
            pair = {"uniform": result["uniform"], "adaptive": result["adaptive"]}
        else:
            pair = {}
            if progress:
                progress.start(f"sweep: uniform grid (depth {depth})",
                               _uniform_vertex_estimate(builder, scene, depth) * max(repeats, 1))
            uniform = _median_uniform(builder, depth, repeats)
            if progress:
                progress.finish(f"{uniform.stats.build_seconds:.2f} s")
                progress.start(f"sweep: adaptive grid ({uniform.stats.build_seconds:.2f} s)",
                               uniform.stats.vertices * max(repeats, 1))
            adaptive, adaptive_shading = _median_adaptive(builder, scene, uniform.stats.build_seconds, repeats,
                                                          hits, shader, reference, ref_radiance)
            if progress:
                progress.finish(f"stopped by {adaptive.stats.stopped_by}")
            for name, grid, shading in (("uniform", uniform, _timed_shading(uniform, hits, shader)),
                                        ("adaptive", adaptive, adaptive_shading)):
                radiance, _, seconds = shading
                pair[name] = _grid_figures(grid, radiance, reference, ref_radiance, hits, scene, seconds)[0]
                pair[name].update(grid.runs)
        rows.append({"uniform_depth": depth, **pair, "claim": claim(pair)})
    return rows


def _uniform_vertex_estimate(builder: GridBuilder, scene, depth: Optional[int] = None) -> int:
    depth = scene.grid.uniform_depth if depth is None else depth
    ijk = builder.root_cells()
    for level in range(depth):
        ijk = builder.children(level, ijk)
    return builder.new_vertex_count(np.full(len(ijk), depth), ijk)


def irradiance_points(scene, plan: Plan, kernels, built) -> list:
    """Irradiance E(n) = sum_lm Lambda_l L_lm Y_lm(n) (clamped cosine, every light) at the
    scene's points, exact and from each grid."""
    from .. import shading
    pts = np.array([p.position for p in scene.outputs.irradiance], float)
    normals = np.array([p.normal for p in scene.outputs.irradiance], float)
    lb = min(plan.bands, max(m.diffuse_bands for m in plan.materials.values()))
    factors = shading.per_coefficient(shading.diffuse_factors(lb)) * np.pi
    y = kernels("sh", normals, lb)[0]
    lights = lighting.Lights.from_scene(scene.lights)
    exact = lighting.evaluate(kernels, lights, pts, plan.bands, "value").values
    out = [{"position": list(p), "normal": list(n), "exact": np.einsum("pci,i,pi->pc", exact[:, :, :lb * lb], factors, y)[k].tolist()}
           for k, (p, n) in enumerate(zip(pts.tolist(), normals.tolist()))]
    for name, grid in built.items():
        leaves = grid.locate(pts)
        inside = leaves >= 0
        values = np.full((len(pts), 3), np.nan)
        if inside.any():
            coeff = grid.interpolate(pts[inside], leaves[inside])
            values[inside] = np.einsum("pci,i,pi->pc", coeff[:, :, :lb * lb], factors, y[inside])
        for k in range(len(pts)):
            out[k][name] = values[k].tolist() if inside[k] else None   # None: the point is in no kept cell
    return out


def claim(result: dict) -> dict:
    """Does the adaptive grid beat the uniform grid at equal construction time, by how much."""
    u, a = result["uniform"], result["adaptive"]
    return {
        "holds": a["rmse"] < u["rmse"],
        "psnr_gain_db": a["psnr"] - u["psnr"],
        "rmse_ratio_uniform_over_adaptive": u["rmse"] / a["rmse"] if a["rmse"] > 0 else float("inf"),
        "build_time_ratio_adaptive_over_uniform": a["build_seconds"] / u["build_seconds"] if u["build_seconds"] else None,
    }


def write_images(folder: Path, pictures: dict, built: dict, leaves_of: dict, hits, scene) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, img in pictures.items():
        if name == "adaptive_equal_vertices":
            continue
        render.write_png(folder / f"{name}.png", img)
        files[name] = f"{name}.png"
    errors = {name: np.abs(pictures[name] - pictures["reference"]).mean(axis=2) for name in built
              if name != "adaptive_equal_vertices"}
    vmax = max((float(e.max()) for e in errors.values()), default=0.0)
    for name, err in errors.items():
        render.write_png(folder / f"{name}_error.png", render.heat_map(err, vmax))
        files[f"{name}_error"] = f"{name}_error.png"
        grid = built[name]
        render.write_png(folder / f"{name}_cells.png",
                         render.cell_picture(hits, leaves_of[name], grid.leaf_level, scene.grid.max_depth))
        files[f"{name}_cells"] = f"{name}_cells.png"
    files["error_scale_max"] = vmax
    if {"uniform", "adaptive"} <= set(built):
        _panel(folder / "compare.png", pictures, errors, vmax, hits, leaves_of, built, scene)
        files["compare"] = "compare.png"
    return files


def _panel(path, pictures, errors, vmax, hits, leaves_of, built, scene) -> None:
    plt = render.pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.0), dpi=100)
    tiles = [("reference (per pixel)", pictures["reference"]),
             ("uniform grid", pictures["uniform"]), ("adaptive grid", pictures["adaptive"]),
             ("adaptive cells (colour = depth)", render.cell_picture(hits, leaves_of["adaptive"],
                                                                  built["adaptive"].leaf_level, scene.grid.max_depth)),
             (f"|uniform - reference| (0..{vmax:.2g})", render.heat_map(errors["uniform"], vmax)),
             (f"|adaptive - reference| (0..{vmax:.2g})", render.heat_map(errors["adaptive"], vmax))]
    for ax, (title, img) in zip(axes.ravel(), tiles):
        ax.imshow(np.clip(img, 0, 1), interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.suptitle(f"scene {scene.name}: {len(scene.lights)} lights", fontsize=11)
    fig.tight_layout(h_pad=2.0)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


# ------------------------------------------------------------------ reports


def to_json(results) -> str:
    return json.dumps(results, indent=2, sort_keys=False, default=float) + "\n"


def _fmt_bytes(n: int) -> str:
    return f"{n / 2**20:.2f} MiB" if n >= 2**20 else f"{n / 2**10:.1f} KiB"


def to_markdown(results: list, image_root: Optional[str] = None, compare: bool = True) -> str:
    if compare:
        out = ["# Uniform vs adaptive SH lighting grids at equal construction time", "",
               "Generated by `shh scene --compare` (derive/scene/simulate.py). Per scene: a uniform grid",
               "(gradient-level vertices; every cell that meets a receiver split to `grid.uniform_depth`), then",
               "an adaptive grid (Hessian-level vertices; octree split by the Hessian error estimate) whose time",
               "budget is the uniform grid's measured construction time, in the same run. Errors are over the",
               "shaded pixels, on tone-mapped display values in [0, 1] (PSNR with peak 1), against the exact",
               "per-pixel SH lighting with every light (no grid, no skipped light).", ""]
    else:
        out = ["# shh scene", ""]
    for r in results:
        out += _scene_markdown(r, image_root)
    return "\n".join(out) + "\n"


_GRID_HEADER = ["| grid | RMSE | PSNR (dB) | build (s) | vertices | leaves | memory | depths | stopped by |",
                "|---|---|---|---|---|---|---|---|---|"]


def _grid_row(name: str, g: dict) -> str:
    """One table row; figures a scene did not ask for (outputs.grid_stats = false) show as -."""
    depths = ", ".join(f"{k}: {v}" for k, v in g["depth_histogram"].items()) if "depth_histogram" in g else "-"
    error = f"{g['rmse']:.3g} | {g['psnr']:.2f}" if "rmse" in g else "- | -"
    lit = g.get("evaluated_vertices", g["vertices"])
    vertices = str(g["vertices"]) if g["vertices"] == lit else f"{g['vertices']} ({lit} lit)"
    return (f"| {name.replace('_', ' ')} | {error} | {g['build_seconds']:.2f} | {vertices} | "
            f"{g.get('leaves', '-')} | {_fmt_bytes(g['bytes'])} | {depths} | {g.get('stopped_by', '-')} |")


def _scene_markdown(r: dict, image_root: Optional[str]) -> list:
    if "reference_seconds" in r:
        what = (f"{r['image'][0]}x{r['image'][1]} pixels ({r['shaded_pixels']} shaded), L = {r['bands']} bands; "
                f"the reference image took {r['reference_seconds']:.2f} s.")
    else:
        what = f"L = {r['bands']} bands; no image (outputs.image = false)."
    out = [f"## {r['scene']}", "", f"{r['lights']} lights, {r['receivers']} receivers, {what}", ""]
    grids = [name for name in ("uniform", "adaptive", "adaptive_equal_vertices") if name in r]
    if grids:
        out += _GRID_HEADER + [_grid_row(name, r[name]) for name in grids] + [""]
    if "claim" in r:
        u, a, c = r["uniform"], r["adaptive"], r["claim"]
        verdict = "**holds**" if c["holds"] else "**does not hold**"
        better = "lower" if c["holds"] else "higher"
        ratio = c["rmse_ratio_uniform_over_adaptive"] if c["holds"] else 1 / c["rmse_ratio_uniform_over_adaptive"]
        out += [f"The paper's claim {verdict} here: in {c['build_time_ratio_adaptive_over_uniform']:.2f}x the uniform "
                f"grid's construction time, the adaptive grid's RMSE is {ratio:.2f}x {better} "
                f"({c['psnr_gain_db']:+.2f} dB PSNR), with {a['vertices']} vertices against {u['vertices']}.", ""]
        if "psnr_runs" in a and len(a["psnr_runs"]) > 1:
            times = u["build_seconds_runs"]
            out += [f"Noise: {len(times)} uniform builds took {min(times):.3g}-{max(times):.3g} s (the budget is their "
                    f"median); {len(a['psnr_runs'])} adaptive builds with that budget reached "
                    f"{min(a['psnr_runs']):.2f}-{max(a['psnr_runs']):.2f} dB (the median one is reported).", ""]
        if "adaptive_equal_vertices" in r:
            e = r["adaptive_equal_vertices"]
            per = a["seconds_per_vertex"] / u["seconds_per_vertex"]
            out += [f"At the uniform grid's vertex count, with no time limit, the adaptive grid reaches "
                    f"{e['psnr']:.2f} dB ({e['psnr'] - u['psnr']:+.2f} dB against uniform), so the Hessian estimate "
                    f"{'does' if e['rmse'] < u['rmse'] else 'does not'} place vertices better than the uniform grid; "
                    f"a vertex of the adaptive grid costs {per:.2f}x one of the uniform grid "
                    f"(Hessian level, coarse vertices that see more lights, refinement passes).", ""]
        if r.get("sweep"):
            out += ["Equal construction time at other budgets (uniform depth; PSNR in dB):", "",
                    "| uniform depth | build (s) | uniform vertices | uniform PSNR | adaptive vertices | adaptive PSNR | gain (dB) |",
                    "|---|---|---|---|---|---|---|"]
            for row in r["sweep"]:
                ru, ra = row["uniform"], row["adaptive"]
                out.append(f"| {row['uniform_depth']} | {ru['build_seconds']:.2f} | {ru['vertices']} | {ru['psnr']:.2f} | "
                           f"{ra['vertices']} | {ra['psnr']:.2f} | {row['claim']['psnr_gain_db']:+.2f} |")
            out.append("")
        if image_root is not None and "images" in r:
            out += [f"![{r['scene']}: reference, grids, cells and errors]({image_root}/{r['scene']}/compare.png)", ""]
    calls = ", ".join(f"{k} x{v['calls']} ({v['points']} points)" for k, v in r["kernel_calls"].items())
    out += [f"Kernel calls: {calls}.", ""]
    if r.get("irradiance"):
        out += ["| irradiance at | normal | exact (RGB) | " + " | ".join(grids) + " |",
                "|---|---|---|" + "---|" * len(grids)]
        for p in r["irradiance"]:
            cells = [("in no cell" if p[g] is None else ", ".join(f"{v:.4g}" for v in p[g])) for g in grids]
            out.append(f"| {p['position']} | {p['normal']} | {', '.join(f'{v:.4g}' for v in p['exact'])} | "
                       + " | ".join(cells) + " |")
        out.append("")
    return out
