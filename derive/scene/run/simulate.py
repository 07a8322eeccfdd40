"""Run a scene: the reference image, the planned grids and the equal-time comparison.

``run(scene, compare=True)`` builds a uniform grid, then an adaptive grid given the uniform
grid's measured construction time as its time budget (same run, same process), and measures
the error of each grid's image against the reference image, with construction times, vertex
counts and memory.  It returns a :class:`derive.scene.run.results.SceneResult`; the report is
:mod:`.report`'s, the pictures and plots :mod:`.figures`'.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ... import progress as progress_bars
from ...conventions import Level
from ..render import exact, figures, render
from ..grid import gridfile, lighting, lookup, native_grid, packed
from ..geometry import occupancy
from ..grid.grid import GridBuilder, GridDomain
from ..grid.strategies import METRICS
from .grid_options import GridOptions
from .planner import Plan, make_plan
from .results import (Claim, GridResult, GridStatistics, ImageError, IrradianceResult, MetricPoint, Runs,
                      RenderTime, SceneResult, SweepPoint, TruncationError, VertexCost)

PIXEL_CHUNK = 4096


class BuildProgress:
    """The vertices each grid build lights, on one :func:`derive.progress.bar` per build.

    ``enabled`` as for the bar: None draws only on a terminal, False never (``--quiet``),
    True always (``stream``, e.g. a StringIO in tests)."""

    def __init__(self, enabled: Optional[bool] = None, stream=None):
        self.enabled, self.stream = enabled, stream
        self._bar = None

    def advance(self, n: int) -> None:
        """The grid builder's callback: ``n`` more vertices lit."""
        if self._bar is not None:
            self._bar.update(n)

    @contextmanager
    def phase(self, desc: str, total: Callable[[], int], unit: str = "vertices"):
        """A bar for one build; ``total()`` estimates its vertices and is called only when the
        bar draws (the estimate walks the cells).  Yields the bar (``set_postfix_str`` adds a
        note).  A finished build ends at 100% of the vertices it lit: the total was an estimate."""
        length = max(int(total()), 1) if progress_bars.draws(self.enabled, self.stream) else None
        with progress_bars.bar(length, desc, unit=unit, enabled=self.enabled, stream=self.stream) as bar:
            self._bar = bar
            try:
                yield bar
            finally:
                self._bar = None
            if bar.n:
                bar.total = bar.n


_QUIET = BuildProgress(enabled=False)


def grid_inputs(scene, plan: Plan) -> tuple:
    """(domain, lights with their clearances, the receivers' occupancy of the domain): what a grid
    builder needs of a scene besides the plan."""
    domain = GridDomain(np.array(scene.grid.min), np.array(scene.grid.max), tuple(scene.grid.root),
                        scene.grid.max_depth)
    lights = lighting.Lights.from_scene(scene.lights, scene.receivers)
    occupied = occupancy.Occupancy.merge(rec.occupancy(domain.lo, domain.hi) for rec in scene.receivers)
    return domain, lights, occupied


def shading_points(scene, hits=None) -> Optional[np.ndarray]:
    """The points whose cells a grid keeps under ``grid.occupancy = "pixels"``: the first hits of the
    camera's shaded pixels (``hits``, else traced now) and the scene's irradiance points
    (``outputs.irradiance``), every point the grid is ever asked for; None under "surfaces"."""
    if scene.grid.occupancy != "pixels":
        return None
    hits = render.trace(scene) if hits is None else hits
    extra = np.array([p.position for p in scene.outputs.irradiance], float).reshape(-1, 3)
    return np.concatenate([hits.position, extra])


def _builder(scene, plan: Plan, kernels, progress: Optional[BuildProgress], threads: int = 1,
             oracle: bool = False, hits=None, **options):
    """The scene's grid builder: the C++ one (derive.scene.grid.native_grid), or with ``oracle`` its
    NumPy form (derive.scene.grid.grid.GridBuilder, for tests at small sizes). ``hits``: the camera's
    (for occupancy from its shading points; traced when needed and not given); ``options``: the
    builders' study switches (hanging, twist_limit, slope_limiter, shell_support)."""
    domain, lights, occupied = grid_inputs(scene, plan)
    settings = GridOptions.of(scene)
    if oracle and settings.dense:
        raise ValueError("the NumPy oracle builds occupancy grids only (grid.uniform_cells = \"occupied\")")
    kind = GridBuilder if oracle else native_grid.NativeGridBuilder
    return kind(domain, kernels, lights, plan.bands, plan.band_weights, occupied, plan.cull,
                progress=None if progress is None else progress.advance, threads=threads,
                **settings.keywords(shading_points(scene, hits)), **options)


def reference_radiance(scene, plan: Plan, hits, kernels, shader, threads: int = 1,
                       progress: Optional[Callable[[int], None]] = None) -> np.ndarray:
    """Exact per-pixel SH lighting (every light, no grid), shaded; ``progress(n)`` after each
    chunk of n pixels."""
    lights = lighting.Lights.from_scene(scene.lights)
    out = np.zeros((len(hits.shaded), 3))
    for start in range(0, len(hits.shaded), PIXEL_CHUNK):
        rows = np.arange(start, min(start + PIXEL_CHUNK, len(hits.shaded)))
        sample = lighting.evaluate(kernels, lights, hits.position[rows], plan.bands, Level.VALUE, threads=threads)
        out[rows] = shader.shade(hits, sample.values, rows)
        if progress is not None:
            progress(len(rows))
    return out


def grid_radiance(grid, hits, shader, threads: int = 1):
    """Shaded radiance of every shaded pixel from the grid, and each pixel's leaf: the C++ lookup
    (shh::grid::shade through derive.scene.grid.lookup.native_shade; Grid.interpolate and Shader.shade
    are its oracle in the tests)."""
    pixels = packed.pack_pixels(hits, shader.scene, shader.plan)
    rgb, leaves, _ = lookup.native_shade(packed.pack(grid), pixels, threads)
    return rgb, leaves


def _timed_shading(grid, hits, shader):
    """(radiance, leaves, seconds) of shading every pixel from ``grid``."""
    start = time.perf_counter()
    radiance, leaves = grid_radiance(grid, hits, shader)
    return radiance, leaves, time.perf_counter() - start


def _image_error(display_error: dict, radiance: np.ndarray, ref_radiance: np.ndarray) -> ImageError:
    """The figures of an image against its reference: ``display_error`` (render.image_error or
    render.display_error) and the linear radiance (pixels, 3) against the reference's."""
    linear = radiance - ref_radiance
    return ImageError(rmse=display_error["rmse"], psnr=display_error["psnr"],
                      rmse_linear=float(np.sqrt(np.mean(linear**2))) if len(linear) else 0.0,
                      max_abs_error_linear=float(np.abs(linear).max()) if len(linear) else 0.0)


class _Image:
    """What a grid's image is measured against: the reference (display and linear radiance)."""

    def __init__(self, scene, hits, shader, reference, ref_radiance):
        self.scene, self.hits, self.shader = scene, hits, shader
        self.reference, self.ref_radiance = reference, ref_radiance

    def error(self, radiance):
        """(ImageError, tone-mapped display) of a grid's shaded ``radiance``."""
        scene, hits = self.scene, self.hits
        display = render.tone_map(render.assemble(hits, radiance, scene), scene.camera.exposure)
        return _image_error(render.image_error(display, self.reference, hits), radiance, self.ref_radiance), display

    def result(self, grid, shading, runs: Runs, detailed: bool = True):
        """(GridResult, display) of ``grid`` with its ``shading`` (radiance, leaves, seconds)."""
        radiance, _, seconds = shading
        error, display = self.error(radiance)
        return GridResult(GridStatistics.of(grid.stats), error, seconds, runs, detailed), display


def run(scene, compare: bool = False, images: Optional[Path] = None, progress: Optional[BuildProgress] = None,
        kernels: Optional[lighting.KernelCalls] = None,
        sweep: tuple = (), repeats: int = 1, threads: int = 1, metrics: bool = False,
        export_grid: Optional[Path] = None, equal_time: bool = True) -> SceneResult:
    """Simulate ``scene`` as planned; returns what it measured and writes images to ``images``
    when given.  ``progress``: a :class:`BuildProgress` (None: none).
    ``sweep`` (with ``compare``): further uniform depths, each compared with an adaptive grid
    of the same construction time.  ``repeats`` (with ``compare``): the uniform grid's time is
    the median of that many builds, and the adaptive grid reported is the median (by error)
    of that many builds with that budget; the runs' figures are kept, to show the noise.
    ``threads``: the lighting kernel's threads (grid vertices and the reference; 0: all cores).
    ``metrics`` (with ``compare``): every error metric's adaptive grid at the uniform grid's
    vertex count (:func:`metric_comparison`). ``export_grid``: a folder to write each built grid
    to, as ``<kind>.shhgrid`` (:mod:`derive.scene.grid.gridfile`, float32, with the materials).
    ``equal_time`` (with ``compare``): False builds the adaptive grid to its own tolerance and
    vertex limit instead of the uniform grid's time, so that it does not depend on the machine."""
    plan = make_plan(scene, compare=compare)
    kernels = lighting.KernelCalls() if kernels is None else kernels
    shader = render.Shader(scene, plan, kernels)
    bars = _QUIET if progress is None else progress
    # outputs.image = false: no rays, no reference, no images (only grid figures and points)
    render_image = scene.outputs.image or compare
    pictures = {}
    hits = image = reference_seconds = truncation = None
    if render_image:
        hits = render.trace(scene)
        with bars.phase("reference image", lambda: len(hits.shaded), unit="pixels") as bar:
            start = time.perf_counter()
            ref_radiance = reference_radiance(scene, plan, hits, kernels, shader, threads, bar.update)
            reference_seconds = time.perf_counter() - start
        reference = render.tone_map(render.assemble(hits, ref_radiance, scene), scene.camera.exposure)
        pictures["reference"] = reference
        image = _Image(scene, hits, shader, reference, ref_radiance)
        truncation = truncation_error(scene, plan, hits, ref_radiance)

    builder = _builder(scene, plan, kernels, progress, threads)
    built, runs = {}, {}              # grid name -> Grid, Runs
    shaded = {}                       # grid name -> (radiance, leaves, seconds), once computed
    builds = repeats if compare else 1  # repeated builds only for the comparison
    budget = None
    if "uniform" in plan.grids:
        depth = scene.grid.uniform_depth
        with bars.phase(f"uniform grid (depth {depth})",
                        lambda: _uniform_vertex_estimate(builder, scene) * builds) as bar:
            built["uniform"], runs["uniform"] = _median_uniform(builder, depth, builds)
            bar.set_postfix_str(f"{built['uniform'].stats.build_seconds:.2f} s")
    if "adaptive" in plan.grids:
        # equal construction time with the uniform grid when both are built; otherwise no limit
        budget = built["uniform"].stats.build_seconds if "uniform" in built and equal_time else None
        # with a time budget, against the uniform grid's vertex count
        total = (lambda: built["uniform"].stats.vertices * builds) if "uniform" in built else \
            (lambda: scene.grid.max_vertices)
        with bars.phase("adaptive grid", total) as bar:
            if compare:
                built["adaptive"], shaded["adaptive"], runs["adaptive"] = _median_adaptive(
                    builder, scene, budget, repeats, image)
            else:
                built["adaptive"] = builder.adaptive(scene.grid.tolerance, scene.grid.max_vertices, budget)
            stats = built["adaptive"].stats
            bar.set_postfix_str(f"{stats.build_seconds:.2f} s, stopped by {stats.stopped_by}")
    if compare:
        # the same estimate at the uniform grid's vertex count: separates the estimate's quality
        # from the cost of Hessian-level vertices
        with bars.phase("adaptive grid, equal vertices", lambda: built["uniform"].stats.vertices) as bar:
            built["adaptive_equal_vertices"] = builder.adaptive(scene.grid.tolerance,
                                                                built["uniform"].stats.evaluated_vertices)
            bar.set_postfix_str(f"{built['adaptive_equal_vertices'].stats.build_seconds:.2f} s")

    exported = export_grids(Path(export_grid), scene, plan, built) if export_grid is not None else {}
    detailed = compare or scene.outputs.grid_stats     # outputs.grid_stats = false: the essentials
    grids, leaves_of = {}, {}
    for name, grid in built.items():
        if not render_image:
            grids[name] = GridResult(GridStatistics.of(grid.stats), detailed=detailed)
            continue
        if name not in shaded:
            shaded[name] = _timed_shading(grid, hits, shader)
        grids[name], pictures[name] = image.result(grid, shaded[name], runs.get(name, Runs()), detailed)
        leaves_of[name] = shaded[name][1]
    claim = sweep_points = None
    if compare:
        claim = Claim.of(grids["uniform"], grids["adaptive"])
        if sweep:
            sweep_points = _sweep(scene, builder, sweep, image, grids, claim, bars, repeats)
    metric_points = ()
    if compare and metrics:
        metric_points = metric_comparison(scene, plan, kernels, image, built["uniform"].stats.evaluated_vertices,
                                          bars, threads)
    irradiance = irradiance_points(scene, plan, kernels, built) if scene.outputs.irradiance else None
    cost = vertex_cost(builder, built["uniform"].positions) if compare else None
    tr = render_time(scene, plan, built["adaptive"], "adaptive", RENDER_THREADS) \
        if compare and render_image else None
    kernel_calls = kernels.summary()
    files = None
    if images is not None and render_image:
        files = figures.write_images(Path(images), pictures, built, leaves_of, hits, scene)
        if sweep_points:
            figures.sweep_plot(Path(images) / "sweep.png", scene.name, sweep_points)
            files["sweep"] = "sweep.png"
    return SceneResult(
        scene=scene.name, source=str(scene.source), bands=plan.bands, lights=len(scene.lights),
        receivers=len(scene.receivers), image=[scene.camera.width, scene.camera.height],
        kernel_calls=kernel_calls, plan=tuple(plan.decisions),
        shaded_pixels=int(len(hits.shaded)) if render_image else None, reference_seconds=reference_seconds,
        adaptive_time_budget=budget, uniform=grids.get("uniform"), adaptive=grids.get("adaptive"),
        adaptive_equal_vertices=grids.get("adaptive_equal_vertices"), claim=claim,
        sweep=tuple(sweep_points or ()), irradiance=irradiance, images=files, threads=threads,
        vertex_cost=cost, truncation=truncation, metrics=metric_points, render_time=tr,
        uniform_cells=scene.grid.uniform_cells, grid_files=exported)


def export_grids(folder: Path, scene, plan: Plan, built: dict) -> dict:
    """Write the adaptive and the uniform grid of ``built`` to ``folder`` as grid files; their
    paths by kind."""
    folder.mkdir(parents=True, exist_ok=True)
    return {kind: str(gridfile.write_grid(folder / f"{kind}.shhgrid",
                                          gridfile.from_grid(built[kind], kind, scene, plan)))
            for kind in gridfile.KINDS if kind in built}


def metric_comparison(scene, plan: Plan, kernels, image: _Image, vertices: int, bars: BuildProgress,
                      threads: int = 1) -> tuple:
    """Each error metric of :data:`derive.scene.grid.grid.METRICS` splits an adaptive grid with
    tolerance 0 (largest estimate first) until ``vertices`` are lit, with no time limit: the same
    budget for every metric, so the PSNR says which places vertices better."""
    out = []
    for metric in METRICS:
        settings = dataclasses.replace(scene, grid=dataclasses.replace(scene.grid, metric=metric))
        builder = _builder(settings, plan, kernels, bars, threads)
        with bars.phase(f"metric {metric}, equal vertices", lambda: vertices) as bar:
            grid = builder.adaptive(0.0, vertices)
            bar.set_postfix_str(f"{grid.stats.build_seconds:.2f} s")
        error, _ = image.error(_timed_shading(grid, image.hits, image.shader)[0])
        out.append(MetricPoint(metric, grid.stats.vertices, error.rmse, error.psnr, grid.stats.build_seconds))
    return tuple(out)


TRUNCATION_PIXELS = 4096


def truncation_error(scene, plan: Plan, hits, ref_radiance: np.ndarray) -> TruncationError:
    """What the band choice costs: the SH reference against the exact unshadowed shading on at most
    TRUNCATION_PIXELS shaded pixels, evenly spaced in the list of shaded pixels (deterministic)."""
    count = len(hits.shaded)
    rows = np.unique(np.linspace(0, count - 1, min(count, TRUNCATION_PIXELS)).round().astype(np.int64)) \
        if count else np.zeros(0, np.int64)
    truth = exact.unshadowed_radiance(scene, hits, rows)
    sh = ref_radiance[rows]
    exposure = scene.camera.exposure
    error = _image_error(render.display_error(render.tone_map(sh, exposure), render.tone_map(truth, exposure)),
                         sh, truth)
    rms_truth = float(np.sqrt(np.mean(truth ** 2))) if len(rows) else 0.0
    return TruncationError(pixels=len(rows), bands=plan.bands, **error.to_dict(),
                           relative_rms_linear=error.rmse_linear / rms_truth if rms_truth > 0 else 0.0)


VERTEX_COST_POINTS = 2048


def vertex_cost(builder, positions: np.ndarray) -> VertexCost:
    """The lighting of one grid vertex at the gradient level (what a uniform vertex needs) and at
    the Hessian level (an adaptive vertex: of its Hessians what the builder's metric and scheme keep),
    every light, no skipping, on the builder's threads, as the C++ builder lights its vertices:
    timed on the same (at most VERTEX_COST_POINTS) vertices, the better of two runs each."""
    pts = np.ascontiguousarray(positions[:VERTEX_COST_POINTS])
    seconds = {name: min(builder.vertex_seconds(pts, level) for _ in range(2))
               for name, level in (("gradient", Level.GRAD), ("hessian", Level.HESSIAN))}
    pairs = len(pts) * len(builder.lights)
    return VertexCost(vertices=len(pts), lights=len(builder.lights), threads=builder.threads,
                      gradient_us=seconds["gradient"] / len(pts) * 1e6, hessian_us=seconds["hessian"] / len(pts) * 1e6,
                      gradient_pairs_per_second=pairs / seconds["gradient"],
                      hessian_pairs_per_second=pairs / seconds["hessian"])


RENDER_SIZE = (1024, 768)   # the paper's Tr: ms to shade 1024 x 768 pixels from the grid
RENDER_REPEATS = 5
RENDER_THREADS = 0          # Tr on every core (the paper: a 10-core M1 Max), whatever the builds use
REFERENCE_SAMPLE_PIXELS = 4096


@functools.lru_cache(maxsize=1)
def _peak_flops_per_ns() -> float:
    """One core's peak double rate, FMA = 2 flops (derive.machine, measured once per process;
    a small stream buffer: only the floating-point rate is read here)."""
    from ... import compile_cache, machine
    return float(machine.measure(compile_cache.default_cache_dir() / "bench" / "machine",
                                 stream_bytes=32 << 20, reps=3)["flops_per_ns"]["double"])


def render_time(scene, plan: Plan, grid, name: str, threads: int = 0) -> RenderTime:
    """Tr as the paper reports it: ``grid`` looked up and shaded at every pixel of a 1024 x 768 image
    of the scene's camera by the C++ lookup on ``threads`` threads (0: every core), the best of
    RENDER_REPEATS runs; the reference image's time at that size, from REFERENCE_SAMPLE_PIXELS of its
    pixels; and the arithmetic bound of the lookup on those cores."""
    import os
    width, height = RENDER_SIZE
    big = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))
    hits = render.trace(big)
    pixels = packed.pack_pixels(hits, scene, plan)
    flat = packed.pack(grid)
    runs = [lookup.native_shade(flat, pixels, threads)[2] * 1e3 for _ in range(RENDER_REPEATS)]
    count = len(hits.shaded)
    rows = np.unique(np.linspace(0, count - 1, min(count, REFERENCE_SAMPLE_PIXELS)).round().astype(np.int64)) \
        if count else np.zeros(0, np.int64)
    sample = dataclasses.replace(hits, shaded=hits.shaded[rows], receiver=hits.receiver[rows],
                                 position=hits.position[rows], normal=hits.normal[rows],
                                 reflected=hits.reflected[rows])
    # its own kernel counter: the scene's kernel calls stay those of its images and grids
    kernels = lighting.KernelCalls()
    shader = render.Shader(scene, plan, kernels)
    reference_radiance(big, plan, sample, kernels, shader, threads)   # warm: a first call may compile
    start = time.perf_counter()
    reference_radiance(big, plan, sample, kernels, shader, threads)
    reference_ms = (time.perf_counter() - start) * 1e3 * count / max(len(rows), 1)
    cores = threads if threads > 0 else (os.cpu_count() or 1)
    flops = lookup.lookup_flops(grid.bands, grid.scheme, flat.stored_twists)
    peak = _peak_flops_per_ns()
    return RenderTime(width=width, height=height, shaded_pixels=count, threads=cores, grid=name, scheme=grid.scheme,
                      shading_ms=min(runs), shading_runs_ms=runs, reference_ms=reference_ms,
                      reference_sample_pixels=len(rows), flops_per_pixel=flops, peak_flops_per_ns=peak,
                      arithmetic_bound_ms=count * flops / (peak * cores) / 1e6)


def _median_uniform(builder, depth: int, repeats: int):
    """The uniform grid (deterministic), timed as the median of ``repeats`` builds; and the runs."""
    grids = [builder.uniform(depth) for _ in range(max(repeats, 1))]
    times = [g.stats.build_seconds for g in grids]
    grid = grids[-1]
    grid.stats.build_seconds = float(np.median(times))
    return grid, Runs(build_seconds=times)


def _median_adaptive(builder, scene, budget, repeats: int, image: _Image):
    """Of ``repeats`` adaptive builds with the same time budget, the one of median error, with
    its shading (radiance, leaves, seconds) and the runs."""
    builds = []
    for _ in range(max(repeats, 1)):
        grid = builder.adaptive(scene.grid.tolerance, scene.grid.max_vertices, budget)
        shading = _timed_shading(grid, image.hits, image.shader)
        builds.append((image.error(shading[0])[0].rmse, grid, shading))
    order = sorted(range(len(builds)), key=lambda k: builds[k][0])
    _, grid, shading = builds[order[len(order) // 2]]
    runs = Runs(psnr=[20 * math.log10(1 / r) if r > 0 else float("inf") for r, _, _ in builds],
                build_seconds=[g.stats.build_seconds for _, g, _ in builds],
                vertices=[g.stats.vertices for _, g, _ in builds])
    return grid, shading, runs


def _sweep(scene, builder, depths, image: _Image, grids: dict, claim: Claim, bars: BuildProgress,
           repeats: int = 1) -> list:
    """Uniform vs adaptive at equal construction time for each uniform depth in ``depths``
    (the scene's own depth reuses the main comparison, ``grids`` and ``claim``)."""
    points = []
    for depth in sorted(set(depths) | {scene.grid.uniform_depth}):
        if depth == scene.grid.uniform_depth:
            points.append(SweepPoint(depth, grids["uniform"], grids["adaptive"], claim))
            continue
        with bars.phase(f"sweep: uniform grid (depth {depth})",
                        lambda: _uniform_vertex_estimate(builder, scene, depth) * max(repeats, 1)) as bar:
            uniform, uniform_runs = _median_uniform(builder, depth, repeats)
            bar.set_postfix_str(f"{uniform.stats.build_seconds:.2f} s")
        with bars.phase(f"sweep: adaptive grid ({uniform.stats.build_seconds:.2f} s)",
                        lambda: uniform.stats.vertices * max(repeats, 1)) as bar:
            adaptive, adaptive_shading, adaptive_runs = _median_adaptive(builder, scene, uniform.stats.build_seconds,
                                                                         repeats, image)
            bar.set_postfix_str(f"stopped by {adaptive.stats.stopped_by}")
        u = image.result(uniform, _timed_shading(uniform, image.hits, image.shader), uniform_runs)[0]
        a = image.result(adaptive, adaptive_shading, adaptive_runs)[0]
        points.append(SweepPoint(depth, u, a, Claim.of(u, a)))
    return points


def _uniform_vertex_estimate(builder, scene, depth: Optional[int] = None) -> int:
    """A progress bar's guess of a uniform grid's vertices: the root lattice's vertices refined to
    ``depth`` (the occupied cells are fewer; the bar ends at what was lit)."""
    depth = scene.grid.uniform_depth if depth is None else depth
    return int(np.prod([(r << depth) + 1 for r in builder.domain.root]))


def irradiance_points(scene, plan: Plan, kernels, built: dict) -> list:
    """Irradiance E(n) = sum_lm Lambda_l L_lm Y_lm(n) (clamped cosine, every light) at the
    scene's points, exact and from each grid (``built``: grid name -> Grid)."""
    from ... import shading
    pts = np.array([p.position for p in scene.outputs.irradiance], float)
    normals = np.array([p.normal for p in scene.outputs.irradiance], float)
    lb = min(plan.bands, max(m.diffuse_bands for m in plan.materials.values()))
    factors = shading.per_coefficient(shading.diffuse_factors(lb)) * np.pi
    y = kernels(Level.VALUE.kernel, normals, lb)[0]
    lights = lighting.Lights.from_scene(scene.lights)
    exact = lighting.evaluate(kernels, lights, pts, plan.bands, Level.VALUE).values
    exact_rgb = np.einsum("pci,i,pi->pc", exact[:, :, :lb * lb], factors, y)
    by_grid = [{} for _ in pts]
    for name, grid in built.items():
        leaves = grid.locate(pts)
        inside = leaves >= 0
        values = np.full((len(pts), 3), np.nan)
        if inside.any():
            coeff = grid.interpolate(pts[inside], leaves[inside])
            values[inside] = np.einsum("pci,i,pi->pc", coeff[:, :, :lb * lb], factors, y[inside])
        for k in range(len(pts)):
            by_grid[k][name] = values[k].tolist() if inside[k] else None   # None: the point is in no kept cell
    return [IrradianceResult(list(p), list(n), exact_rgb[k].tolist(), by_grid[k])
            for k, (p, n) in enumerate(zip(pts.tolist(), normals.tolist()))]
