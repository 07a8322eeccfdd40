"""The paper's results table, reproduced side by side: ``shh paper-table``.

Iwasaki & Dobashi (2025) report, per scene, an adaptive grid and uniform grids of finest level
N = 3..6 (2^N cells per side): the grid points (all / occupied), the build time Tg (a dense grid of
every point of the box / an occupancy grid of the cells holding shading points), the render time
Tr (1024x768 pixels from the grid) and PSNR against the per-pixel reference.  This module measures
the same columns on a scene of ours:

* uniform rows: the dense grid (grid.uniform_cells = "all", every cell of the box) and the
  occupancy grid (the cells that meet a receiver) at each N; both hold the same vertices around
  every shading point, so they give the same image (both PSNRs are kept in the JSON);
* the adaptive row: the scene's adaptive grid (max_depth N = 6), given as its time budget the
  dense grid's build time at the scene's uniform_depth (the paper's headline setup: its adaptive
  grid and its dense 16^3 grid take the same 1.5 s);
* the gains at equal time, per baseline (dense, occupancy): the headline is the adaptive PSNR
  against the uniform curve's PSNR at the adaptive build's time, interpolated in log time between
  the two uniform grids around it; beside it, the rule the paper's own comparisons follow (the
  coarsest uniform grid whose build takes at least as long as the adaptive build, to
  EQUAL_TIME_SLACK: +23.8 dB against dense 16^3, +6.2 and +17.7 dB against occupied 32^3), whose
  pick jumps with timing noise;
* reruns: the equal-time measurement (the uniform grids near the adaptive time rebuilt, the adaptive
  grid rebuilt with its budget) is repeated until both figures of the last RERUNS_STABLE reruns lie
  within +-STABLE_DB of their median (at most MAX_RERUNS); the headline figures are the medians;
* the budget: each adaptive build's time over its budget (a time-budgeted build ends within 10%);
* equal vertices: the adaptive grid at the 16^3 and 32^3 occupancy grids' lit vertex counts;
* threshold refinement, as in the paper: adaptive grids split while the estimate exceeds a tolerance
  (no budget), PSNR and build time against the tolerance, halved each row;
* the curve: adaptive grids given each occupancy grid's build time, for the PSNR-against-Tg plot.

Occupancy is the paper's: a cell is kept where a shaded pixel's first hit lies (grid.occupancy =
"pixels"). Build times are the median of ``repeats`` builds (one build where a build takes over
``REPEAT_BELOW_SECONDS``); builds, reference and Tr use ``threads`` (0: every core).  The committed
report is ``paper_checks/paper_table.md`` (and ``.json``, figures under ``paper_checks/paper_table/``),
written by ``make paper-table`` (``make reproduce``).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..render import figures, render
from ..grid import lighting, lookup, packed
from ..run import simulate
from ..model.receivers import Mesh
from ..run.results import finite_json
from ..run.planner import make_plan

REPEAT_BELOW_SECONDS = 2.0
TR_RUNS = 3
# a uniform grid counts as built in the adaptive grid's time from (1 - EQUAL_TIME_SLACK) of it: an
# adaptive build finishes the refinement pass its budget ends in (measured: up to 11% over)
EQUAL_TIME_SLACK = 0.15
MAX_RERUNS = 7
RERUNS_STABLE = 3
STABLE_DB = 1.0
THRESHOLD_ROWS = 5          # tolerances: 4x the scene's, then halved each row
THRESHOLD_PAPER_METRIC = "eigen_absolute"   # threshold rows also for the paper's metric
RERUN_REACH = 8.0           # a rerun rebuilds the uniform grids built within this factor of the budget

# The paper's table (its public description: 16 coefficients, 1024x768, Apple M1 Max CPU): per
# scene class, (N, points K all, points K occupied, Tg s dense, Tg s occupancy, Tr ms, PSNR dB);
# the adaptive row has one point count and one Tg.
PAPER = {
    "object": {"title": "dragon, 937K triangles, 2,516 lights",
               "adaptive": (6, 2.68, None, 1.532, None, 56.8, 59.0),
               "uniform": [(3, 0.73, 0.40, 0.227, 0.128, 48.4, 21.0), (4, 4.91, 1.53, 1.532, 0.481, 48.6, 35.2),
                           (5, 35.94, 4.79, 11.208, 1.542, 48.6, 52.8)]},
    "room": {"title": "living room, 1.88M triangles",
             "adaptive": (6, 5.76, None, 4.36, None, 87.5, 70.2),
             "uniform": [(3, 0.73, 0.47, 0.23, 0.15, 76.8, 26.8), (4, 4.91, 2.17, 1.61, 0.77, 76.9, 31.3),
                         (5, 35.94, 8.84, 13.05, 4.70, 77.5, 52.5), (6, 274.63, 38.39, 122.93, 30.36, 78.2, 70.9)]},
}


@dataclass
class GridRow:
    grid: str                         # "adaptive" or "uniform"
    n: int                            # the finest level
    points: int                       # the dense grid's vertices (uniform), or the adaptive grid's
    points_occupied: Optional[int]    # the occupancy grid's vertices (uniform)
    tg_dense: Optional[float]         # seconds
    tg_occupancy: Optional[float]     # seconds (uniform); the adaptive grid's build time is tg_dense
    tr_ms: float
    psnr: float                       # the occupancy grid's image (uniform)
    psnr_dense: Optional[float] = None
    tg_runs: dict = field(default_factory=dict)
    stopped_by: Optional[str] = None
    # where the (occupancy grid's, or the adaptive grid's) build time went, and its light-vertex pairs
    lighting_seconds: Optional[float] = None
    occupancy_seconds: Optional[float] = None
    pairs: Optional[int] = None
    points_lit: Optional[int] = None   # the occupancy grid's lit vertices (what equal-vertex grids are given)


@dataclass
class Gain:
    baseline: str                     # "dense" or "occupancy"
    n: Optional[int]                  # the uniform grid given at least the adaptive grid's time
    tg: Optional[float]
    psnr: Optional[float]
    gain_db: Optional[float]
    below_n: Optional[int]            # the finest uniform grid built in less time
    interpolated_psnr: Optional[float]  # the uniform PSNR at the adaptive Tg, log-time interpolated
    note: str = ""
    reruns: list = field(default_factory=list)   # per rerun: {"tg", "psnr", "gain_db", "interpolated_gain_db", "n"}
    median_gain_db: Optional[float] = None            # over the reruns: the rule's figure
    median_interpolated_gain_db: Optional[float] = None   # and the headline


@dataclass
class SceneTable:
    scene: str
    paper_class: str
    triangles: int
    lights: int
    bands: int
    image: list
    shaded_pixels: int
    threads: int
    reference_seconds: float
    adaptive_budget_seconds: float
    rows: list
    gains: list
    curve: list                       # (budget s, Tg s, vertices, PSNR) of adaptive grids
    images: dict
    # the adaptive grid at the occupancy grid's vertex count (level uniform_depth), no time limit:
    # the estimate's placement apart from the cost of Hessian-level vertices
    equal_vertices: Optional[dict] = None
    metric: str = ""
    occupancy: str = "pixels"
    reruns: int = 0                   # equal-time reruns it took for both figures to be stable
    stable: bool = False              # whether they were (within +-STABLE_DB over RERUNS_STABLE reruns)
    budget_ratios: list = field(default_factory=list)   # each adaptive build's Tg over its budget
    equal_vertices_by_level: list = field(default_factory=list)   # as equal_vertices, at 16^3 and 32^3
    threshold: list = field(default_factory=list)   # threshold refinement rows: tolerance, vertices, Tg, PSNR
    per_pair_cost: Optional[float] = None   # a Hessian-level light-vertex pair over a gradient-level one, in builds

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _median_build(build, repeats: int):
    """(the grid, its median build time, every build time): ``build()`` repeated while cheap."""
    grid = build()
    times = [grid.stats.build_seconds]
    while len(times) < repeats and grid.stats.build_seconds < REPEAT_BELOW_SECONDS:
        grid = build()
        times.append(grid.stats.build_seconds)
    return grid, float(np.median(times)), times


class _Scene:
    """A scene's reference image and what each grid's image is measured with."""

    def __init__(self, scene, threads: int):
        self.scene, self.threads = scene, threads
        self.plan = make_plan(scene, compare=True)
        self.kernels = lighting.KernelCalls()
        self.shader = render.Shader(scene, self.plan, self.kernels)
        self.hits = render.trace(scene)
        start = time.perf_counter()
        self.reference = simulate.reference_radiance(scene, self.plan, self.hits, self.kernels, self.shader, threads)
        self.reference_seconds = time.perf_counter() - start
        self.display = self._display(self.reference)
        self.pixels = packed.pack_pixels(self.hits, scene, self.plan)
        self.builder = simulate._builder(scene, self.plan, self.kernels, None, threads)

    def _display(self, radiance):
        return render.tone_map(render.assemble(self.hits, radiance, self.scene), self.scene.camera.exposure)

    def image(self, grid):
        """(PSNR, display image, Tr in ms: the best of TR_RUNS shadings of every pixel)."""
        grid_buffers = packed.pack(grid)
        best = math.inf
        for _ in range(TR_RUNS):
            rgb, _, seconds = lookup.native_shade(grid_buffers, self.pixels, self.threads)
            best = min(best, seconds)
        display = self._display(rgb)
        return render.image_error(display, self.display, self.hits)["psnr"], display, 1e3 * best


def _gain(baseline: str, rows: list, adaptive: GridRow, times: Optional[dict] = None) -> Gain:
    """The adaptive grid against the coarsest uniform grid of ``baseline`` built in at least its time,
    and against the uniform curve interpolated in log time at its time; ``times``: {(baseline, n): Tg}
    in place of the rows' (a rerun's)."""
    key = "tg_dense" if baseline == "dense" else "tg_occupancy"
    if times is not None:
        rows = [dataclasses.replace(r, **{key: times.get((baseline, r.n), getattr(r, key))}) if r.grid == "uniform"
                else r for r in rows]
    uniform = sorted((r for r in rows if r.grid == "uniform"), key=lambda r: r.n)
    tg = adaptive.tg_dense
    equal = (1 - EQUAL_TIME_SLACK) * tg
    above = next((r for r in uniform if getattr(r, key) >= equal), None)
    below = next((r for r in reversed(uniform) if getattr(r, key) < equal), None)
    interpolated = None
    if above is not None and below is not None:
        t0, t1 = math.log(getattr(below, key)), math.log(getattr(above, key))
        w = (math.log(tg) - t0) / (t1 - t0) if t1 > t0 else 1.0
        interpolated = below.psnr + w * (above.psnr - below.psnr)
    if above is None:
        note = f"every {baseline} grid measured was built in less than the adaptive grid's {tg:.3g} s"
        return Gain(baseline, None, None, None, None, below.n if below else None, None, note)
    return Gain(baseline, above.n, getattr(above, key), above.psnr, adaptive.psnr - above.psnr,
                below.n if below else None, interpolated)


def measure(scene, paper_class: str, levels=(3, 4, 5, 6), threads: int = 0, repeats: int = 3,
            images: Optional[Path] = None, progress=None) -> SceneTable:
    """The paper's table for ``scene``: uniform rows at ``levels`` (finest levels; the box's root
    lattice refined that often), the adaptive row, the equal-time gains and the adaptive curve."""
    say = progress or (lambda text: None)
    if tuple(scene.grid.root) != (1, 1, 1):
        raise ValueError(f"scene {scene.name!r}: the paper's table counts 2^N cells per side, so grid.root "
                         f"must be [1, 1, 1], got {list(scene.grid.root)}")
    if max(levels) > scene.grid.max_depth:
        raise ValueError(f"scene {scene.name!r}: level {max(levels)} exceeds grid.max_depth {scene.grid.max_depth}")
    s = _Scene(scene, threads)
    say(f"{scene.name}: reference in {s.reference_seconds:.1f} s, {len(s.hits.shaded)} shaded pixels")
    rows, pictures = [], {"reference": s.display}
    for n in levels:
        dense, tg_dense, dense_runs = _median_build(lambda: s.builder.uniform(n, dense=True), repeats)
        occupied, tg_occupied, occupied_runs = _median_build(lambda: s.builder.uniform(n, dense=False), repeats)
        psnr_dense, dense_picture, _ = s.image(dense)
        psnr, picture, tr = s.image(occupied)
        rows.append(GridRow("uniform", n, dense.stats.vertices, occupied.stats.vertices, tg_dense, tg_occupied, tr,
                            psnr, psnr_dense, {"dense": dense_runs, "occupancy": occupied_runs}, None,
                            occupied.stats.lighting_seconds, occupied.stats.occupancy_seconds,
                            occupied.stats.evaluated_pairs, occupied.stats.lit_vertices))
        pictures[f"uniform_{n}"] = picture
        say(f"{scene.name}: N = {n}: {dense.stats.vertices} / {occupied.stats.vertices} points, Tg {tg_dense:.3g} / "
            f"{tg_occupied:.3g} s, Tr {tr:.1f} ms, PSNR {psnr:.2f} dB")
    budget_row = next((r for r in rows if r.n == scene.grid.uniform_depth), None)
    budget = None if budget_row is None else budget_row.tg_dense
    tolerance, most = scene.grid.tolerance, scene.grid.max_vertices
    grid, tg, runs = _median_build(lambda: s.builder.adaptive(tolerance, most, budget), repeats)
    psnr, pictures["adaptive"], tr = s.image(grid)
    adaptive = GridRow("adaptive", int(grid.leaf_level.max()) if len(grid.leaf_level) else 0, grid.stats.lit_vertices,
                       None, tg, None, tr, psnr, None, {"adaptive": runs}, grid.stats.stopped_by,
                       grid.stats.lighting_seconds, grid.stats.occupancy_seconds, grid.stats.evaluated_pairs)
    rows.insert(0, adaptive)
    say(f"{scene.name}: adaptive: {grid.stats.lit_vertices} lit points ({grid.stats.vertices} stored), Tg {tg:.3g} s, "
        f"PSNR {psnr:.2f} dB")
    gains = [_gain(b, rows, adaptive) for b in ("dense", "occupancy")]
    ratios = [t / budget for t in runs] if budget else []
    # reruns until both figures are stable: the uniform grids near the budget and the adaptive grid again
    reruns = 0
    stable = budget is None
    while budget is not None and reruns < MAX_RERUNS:
        reruns += 1
        times = {}
        for r in rows[1:]:
            for kind, key in (("dense", "tg_dense"), ("occupancy", "tg_occupancy")):
                if getattr(r, key) <= RERUN_REACH * budget:
                    times[(kind, r.n)] = s.builder.uniform(r.n, dense=kind == "dense").stats.build_seconds
        rerun_budget = times.get(("dense", budget_row.n), budget)
        g = s.builder.adaptive(tolerance, most, rerun_budget)
        ratios.append(g.stats.build_seconds / rerun_budget)
        again = dataclasses.replace(adaptive, tg_dense=g.stats.build_seconds, psnr=s.image(g)[0])
        for gain in gains:
            other = _gain(gain.baseline, rows, again, times)
            gain.reruns.append({"tg": again.tg_dense, "psnr": again.psnr, "n": other.n, "gain_db": other.gain_db,
                                "interpolated_gain_db": None if other.interpolated_psnr is None
                                else again.psnr - other.interpolated_psnr})
        last = [x for gain in gains for run in gain.reruns[-RERUNS_STABLE:]
                for x in (run["gain_db"], run["interpolated_gain_db"])]
        if reruns >= RERUNS_STABLE and all(v is not None for v in last):
            spread = [np.array([run[k] for run in gain.reruns[-RERUNS_STABLE:]])
                      for gain in gains for k in ("gain_db", "interpolated_gain_db")]
            if all(np.abs(x - np.median(x)).max() <= STABLE_DB for x in spread):
                stable = True
                break
    for gain in gains:
        figures_ = [run for run in gain.reruns if run["gain_db"] is not None]
        if figures_:
            gain.median_gain_db = float(np.median([run["gain_db"] for run in figures_]))
        inter = [run["interpolated_gain_db"] for run in gain.reruns if run["interpolated_gain_db"] is not None]
        if inter:
            gain.median_interpolated_gain_db = float(np.median(inter))
    say(f"{scene.name}: equal time: " + ", ".join(
        f"{g.baseline} {g.median_interpolated_gain_db if g.median_interpolated_gain_db is not None else float('nan'):+.2f} dB "
        f"interpolated, {g.median_gain_db if g.median_gain_db is not None else float('nan'):+.2f} dB by the rule"
        for g in gains) + f" ({reruns} reruns, {'stable' if stable else 'not stable'})")
    equal_vertices, by_level = None, []
    for n in (scene.grid.uniform_depth, scene.grid.uniform_depth + 1):
        at = next((r for r in rows[1:] if r.n == n), None)
        if at is None:
            continue
        g = s.builder.adaptive(0.0, at.points_lit)
        entry = {"n": at.n, "vertices": g.stats.lit_vertices, "stored": g.stats.vertices, "psnr": s.image(g)[0],
                 "uniform_psnr": at.psnr, "tg": g.stats.build_seconds,
                 "depths": {str(k): v for k, v in g.stats.depth_histogram.items()}}
        by_level.append(entry)
        if n == scene.grid.uniform_depth:
            equal_vertices = entry
        say(f"{scene.name}: adaptive at the {2 ** n}^3 occupancy grid's {at.points_lit} lit vertices: "
            f"{entry['psnr']:.2f} dB against {at.psnr:.2f}")
    threshold = []
    for metric in dict.fromkeys((scene.grid.metric, THRESHOLD_PAPER_METRIC)):
        builder = s.builder if metric == scene.grid.metric else simulate._builder(
            dataclasses.replace(scene, grid=dataclasses.replace(scene.grid, metric=metric)), s.plan, s.kernels, None,
            threads, hits=s.hits)
        for k in range(THRESHOLD_ROWS):
            eps = tolerance * 2.0 ** (2 - k)
            g = builder.adaptive(eps, most)
            threshold.append({"metric": metric, "tolerance": eps, "vertices": g.stats.lit_vertices,
                              "stored": g.stats.vertices, "tg": g.stats.build_seconds, "psnr": s.image(g)[0],
                              "stopped_by": g.stats.stopped_by, "max_estimate": g.stats.max_estimate})
            say(f"{scene.name}: threshold ({metric}) {eps:.3g}: {g.stats.lit_vertices} lit vertices, "
                f"{g.stats.build_seconds:.3g} s, {threshold[-1]['psnr']:.2f} dB ({g.stats.stopped_by})")
    curve = []
    for r in rows[1:]:
        g = s.builder.adaptive(scene.grid.tolerance, scene.grid.max_vertices, r.tg_occupancy)
        curve.append((r.tg_occupancy, g.stats.build_seconds, g.stats.vertices, s.image(g)[0]))
    files = {}
    if images is not None:
        files = write_figures(Path(images), scene, pictures, rows, gains, curve)
    triangles = sum(rec.triangles for rec in scene.receivers if isinstance(rec, Mesh))
    at = next((r for r in rows[1:] if r.n == scene.grid.uniform_depth), None)
    per_pair = None
    if at is not None and at.pairs and adaptive.pairs:
        per_pair = (adaptive.lighting_seconds / adaptive.pairs) / (at.lighting_seconds / at.pairs)
    return SceneTable(scene.name, paper_class, triangles, len(scene.lights), s.plan.bands,
                      [scene.camera.width, scene.camera.height], int(len(s.hits.shaded)), threads,
                      s.reference_seconds, budget, rows, gains, curve, files, equal_vertices,
                      metric=scene.grid.metric, occupancy=scene.grid.occupancy, reruns=reruns, stable=stable,
                      budget_ratios=ratios, equal_vertices_by_level=by_level, threshold=threshold,
                      per_pair_cost=per_pair)


def write_figures(folder: Path, scene, pictures: dict, rows: list, gains: list, curve: list) -> dict:
    """The reference, the adaptive grid and the equal-time dense and occupancy grids with their error
    images on one shared scale (``compare.png`` and one PNG each), and the PSNR-against-Tg plot."""
    folder.mkdir(parents=True, exist_ok=True)
    chosen = {g.baseline: g.n for g in gains}
    tiles = [("reference", pictures["reference"]), ("adaptive", pictures["adaptive"])]
    for baseline in ("occupancy", "dense"):
        if chosen.get(baseline) is not None:
            tiles.append((f"{baseline} {2 ** chosen[baseline]}^3 (equal time)", pictures[f"uniform_{chosen[baseline]}"]))
    errors = [np.abs(img - pictures["reference"]).mean(axis=2) for _, img in tiles[1:]]
    vmax = max((float(e.max()) for e in errors), default=0.0)
    files = {"error_scale_max": vmax}
    for (title, img), name in zip(tiles, ["reference", "adaptive", "occupancy", "dense"]):
        render.write_png(folder / f"{name}.png", img)
        files[name] = f"{name}.png"
    for (title, _), err, name in zip(tiles[1:], errors, ["adaptive", "occupancy", "dense"]):
        render.write_png(folder / f"{name}_error.png", render.heat_map(err, vmax))
        files[f"{name}_error"] = f"{name}_error.png"
    plt = render.pyplot()
    fig, axes = plt.subplots(2, len(tiles), figsize=(4 * len(tiles), 6.4), dpi=100, squeeze=False)
    for k, (title, img) in enumerate(tiles):
        axes[0, k].imshow(np.clip(img, 0, 1), interpolation="nearest")
        axes[0, k].set_title(title, fontsize=10)
        if k:
            axes[1, k].imshow(render.heat_map(errors[k - 1], vmax), interpolation="nearest")
            axes[1, k].set_title(f"|{title.split(' (')[0]} - reference| (0..{vmax:.2g})", fontsize=9)
        for ax in axes[:, k]:
            ax.axis("off")
    fig.suptitle(f"{scene.name}: {len(scene.lights)} lights", fontsize=11)
    fig.tight_layout()
    fig.savefig(folder / "compare.png", metadata={"Software": None})
    plt.close(fig)
    files["compare"] = "compare.png"
    fig, ax = plt.subplots(figsize=(5.6, 3.8), dpi=100)
    uniform = [r for r in rows if r.grid == "uniform"]
    ax.plot([r.tg_dense for r in uniform], [r.psnr_dense for r in uniform], "o-", label="dense uniform grid")
    ax.plot([r.tg_occupancy for r in uniform], [r.psnr for r in uniform], "^-", label="occupancy uniform grid")
    ax.plot([c[1] for c in curve], [c[3] for c in curve], "s-", label="adaptive grid")
    for r in uniform:
        ax.annotate(f"{2 ** r.n}^3", (r.tg_dense, r.psnr_dense), textcoords="offset points", xytext=(4, -10), fontsize=8)
    figures.finish_psnr_time_plot(fig, ax, folder / "psnr_vs_tg.png", f"{scene.name}: PSNR against build time",
                                  "grid construction time Tg (s)")
    files["psnr_vs_tg"] = "psnr_vs_tg.png"
    return files


# --- the report ----------------------------------------------------------------------------

def _k(points) -> str:
    return "—" if points is None else f"{points / 1000:.2f}"


def _t(seconds) -> str:
    return "—" if seconds is None else (f"{seconds * 1e3:.0f} ms" if seconds < 10 else f"{seconds:.1f} s")


def _paper_row(p) -> list:
    n, all_k, occ_k, tg_d, tg_o, tr, psnr = p
    points = f"{all_k:.2f}" + ("" if occ_k is None else f" / {occ_k:.2f}")
    tg = _t(tg_d) + ("" if tg_o is None else f" / {_t(tg_o)}")
    return [str(n), points, tg, f"{tr:.1f}", f"{psnr:.1f}"]


def _paper_gain(paper: dict, baseline: str) -> Optional[tuple]:
    """The paper's own gain by the same rule (the coarsest uniform grid built in at least the adaptive time)."""
    tg = paper["adaptive"][3]
    index = 3 if baseline == "dense" else 4
    above = next((u for u in paper["uniform"] if u[index] >= (1 - EQUAL_TIME_SLACK) * tg), None)
    return None if above is None else (above[0], paper["adaptive"][6] - above[6])


def report(tables: list) -> str:
    lines = ["# The paper's results table, side by side", "",
             "Generated by `shh paper-table` (derive/scene/studies/paper_table.py). Per scene: the adaptive grid (finest "
             "level 6, given the dense 16^3 grid's build time as its budget, as in the paper) and uniform grids "
             "of finest level N (2^N cells per side); *points*: the dense grid's (every vertex of the box) / the "
             "occupancy grid's (the paper's occupancy: cells that hold a shaded pixel's first hit); the adaptive "
             "grid's are its lit vertices (the vertices it stores, with those derived for continuity across "
             "depths, are in the JSON); *Tg*: their build times; *Tr*: shading 1024x768 "
             "pixels from the grid (C++ lookup, best of 3); PSNR of the image against the per-pixel SH "
             "reference (display values, peak 1; the dense and the occupancy grid give the same image). The "
             "paper's figures (Iwasaki & Dobashi 2025, 16 coefficients, 1024x768, a 10-core Apple M1 Max) "
             "stand in the adjacent columns.", ""]
    for t in tables:
        paper = PAPER[t.paper_class]
        lines += [f"## `{t.scene}` beside the paper's {paper['title']}", "",
                  f"{t.triangles:,} triangles, {t.lights:,} lights, L = {t.bands}, {t.image[0]}x{t.image[1]} "
                  f"pixels ({t.shaded_pixels:,} shaded); {t.threads or 'all'} threads; the reference took "
                  f"{t.reference_seconds:.1f} s; the adaptive budget is {_t(t.adaptive_budget_seconds)}.", "",
                  "| grid | N | points (K) | Tg | Tr (ms) | PSNR (dB) | paper: N | points (K) | Tg | Tr (ms) | PSNR (dB) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        paper_uniform = {u[0]: u for u in paper["uniform"]}
        for r in t.rows:
            if r.grid == "adaptive":
                ours = [f"adaptive ({r.stopped_by})", str(r.n), _k(r.points), _t(r.tg_dense), f"{r.tr_ms:.1f}",
                        f"{r.psnr:.2f}"]
                theirs = _paper_row(paper["adaptive"])
            else:
                ours = [f"{2 ** r.n}^3", str(r.n), f"{_k(r.points)} / {_k(r.points_occupied)}",
                        f"{_t(r.tg_dense)} / {_t(r.tg_occupancy)}", f"{r.tr_ms:.1f}", f"{r.psnr:.2f}"]
                theirs = _paper_row(paper_uniform[r.n]) if r.n in paper_uniform else ["—"] * 5
            lines.append("| " + " | ".join(ours + theirs) + " |")
        f = lambda v: "—" if v is None else f"{v:+.2f}"
        lines += ["", f"At equal time (metric `{t.metric}`; {t.reruns} reruns, "
                  f"{'stable' if t.stable else 'not stable'} to ±{STABLE_DB:g} dB over the last {RERUNS_STABLE}; "
                  f"each adaptive build's time over its budget: "
                  f"{', '.join(f'{r:.2f}' for r in t.budget_ratios)}):", "",
                  "| against | **log-time interpolated gain (dB), median of reruns** | gain by the rule (dB), median | "
                  f"first run: uniform grid built in at least {1 - EQUAL_TIME_SLACK:.2f}x the adaptive time | its PSNR (dB) "
                  "| the paper's gain by the rule |",
                  "|---|---|---|---|---|---|"]
        for g in t.gains:
            pg = _paper_gain(paper, g.baseline)
            theirs = "—" if pg is None else f"{pg[1]:+.1f} ({2 ** pg[0]}^3)"
            first = f"none: {g.note}" if g.n is None else f"{2 ** g.n}^3 in {_t(g.tg)}"
            lines.append(f"| {g.baseline} | **{f(g.median_interpolated_gain_db)}** | {f(g.median_gain_db)} | {first} | "
                         f"{'—' if g.psnr is None else f'{g.psnr:.2f}'} | {theirs} |")
        if t.equal_vertices_by_level:
            lines += ["", "| at equal lit vertices, the occupancy grid of | vertices | adaptive PSNR (dB) | uniform PSNR (dB) "
                      "| gain (dB) | stored (with derived) |", "|---|---|---|---|---|---|"]
            lines += [f"| {2 ** e['n']}^3 | {e['vertices']:,} | {e['psnr']:.2f} | {e['uniform_psnr']:.2f} | "
                      f"{e['psnr'] - e['uniform_psnr']:+.2f} | {e['stored']:,} |" for e in t.equal_vertices_by_level]
        if t.threshold:
            lines += ["", "Threshold refinement (split while the estimate exceeds the tolerance, no budget; the "
                      "default metric's tolerance is in display units, the paper's in radiance):", "",
                      "| metric | tolerance | lit vertices | Tg | PSNR (dB) | stopped by | largest estimate |",
                      "|---|---|---|---|---|---|---|"]
            lines += [f"| `{r['metric']}` | {r['tolerance']:.3g} | {r['vertices']:,} | {_t(r['tg'])} | {r['psnr']:.2f} | "
                      f"{r['stopped_by']} | {r['max_estimate']:.3g} |" for r in t.threshold]
        lines += ["", _why(t)]
        if t.images:
            lines += ["", f"![{t.scene}: reference, adaptive and equal-time grids, with errors]"
                          f"(paper_table/{t.scene}/compare.png)",
                      "", f"![{t.scene}: PSNR against build time](paper_table/{t.scene}/psnr_vs_tg.png)"]
        lines.append("")
    return "\n".join(lines) + "\n"


def _why(t: SceneTable) -> str:
    """The measured reasons beside the gains: where the build time went, what a Hessian-level pair
    costs against a gradient-level one, and the estimate's placement at equal vertices."""
    adaptive = t.rows[0]
    parts = []
    at = next((r for r in t.rows[1:] if t.equal_vertices and r.n == t.equal_vertices["n"]), None)
    if at is not None and at.pairs and adaptive.pairs:
        per_pair = (adaptive.lighting_seconds / adaptive.pairs) / (at.lighting_seconds / at.pairs)
        parts.append(f"A light-vertex pair costs {per_pair:.2f}x at the Hessian level (adaptive) what it costs at "
                     f"the gradient level (the {2 ** at.n}^3 occupancy grid), the paper's +44-77% being 1.44-1.77x.")
        parts.append(f"Of the adaptive build's {_t(adaptive.tg_dense)}, {adaptive.lighting_seconds / adaptive.tg_dense:.0%} "
                     f"went to lighting and {adaptive.occupancy_seconds / adaptive.tg_dense:.1%} to binning the "
                     f"{t.shaded_pixels:,} shading points and testing cells against them; of the {2 ** at.n}^3 "
                     f"occupancy grid's {_t(at.tg_occupancy)}, {at.lighting_seconds / at.tg_occupancy:.0%} and "
                     f"{at.occupancy_seconds / at.tg_occupancy:.1%}.")
    if t.equal_vertices:
        e = t.equal_vertices
        depths = ", ".join(f"{k}: {v}" for k, v in e["depths"].items())
        verdict = "better" if e["psnr"] > e["uniform_psnr"] else "worse"
        parts.append(f"At the {2 ** e['n']}^3 occupancy grid's lit vertex count, with no time limit, the adaptive grid "
                     f"reaches {e['psnr']:.2f} dB against {e['uniform_psnr']:.2f} dB ({e['psnr'] - e['uniform_psnr']:+.2f} "
                     f"dB; leaves per level {depths}): the estimate places vertices {verdict} than the "
                     f"uniform lattice here.")
    return " ".join(parts)


def to_json(tables: list) -> str:
    return json.dumps({"paper": PAPER, "scenes": [finite_json(t.to_dict()) for t in tables]}, indent=2) + "\n"
