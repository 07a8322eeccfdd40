"""The C++ lighting grid builder (generated/cpp/shh_grid.hpp, shh::grid) for ``shh scene``.

:class:`NativeGridBuilder` has the interface of :class:`derive.scene.grid.grid.GridBuilder` (its NumPy
form, the test oracle) and returns the same :class:`~derive.scene.grid.grid.Grid`: one call of the
compiled builder per grid, with no Python inside the refinement loop.  Receivers reach it as
occupancy primitives (triangles and spheres, :mod:`derive.scene.geometry.occupancy`), lights with their
clearances (the guard shells), the shading's band weights, culling, the strategies
(:mod:`derive.scene.grid.strategies`) by the ids the extension gives them (:func:`option_ids`: the
generated shh_grid_enums.hpp) and the budgets; the extension fills the builder's own
``shh::grid::Settings`` with them (shh_grid_settings.hpp), which its C table passes as it is.
"""
from __future__ import annotations

import functools
import math
from typing import Optional

import numpy as np

import shh_kernels

from ...conventions import Level
from . import lighting, strategies
from .grid import Grid, GridDomain, GridStats



@functools.lru_cache(maxsize=None)
def option_ids() -> dict:
    """{enum: {name: id}} of the builder's options (Metric, Scheme, Hanging, TwistLimit, TwistSource), as
    the extension numbers them (shh_grid_enums.hpp, generated from the strategy registries): Python
    numbers none itself."""
    return shh_kernels.native.grid_enums()


def available() -> bool:
    """Whether the compiled builder can run here (the extension shh_native is built)."""
    return shh_kernels.native.available()


class NativeGridBuilder:
    """Builds grids over ``domain`` with the C++ builder; the arguments of GridBuilder, with the
    receivers as ``occupancy`` (an Occupancy over the domain) instead of a cell test."""

    def __init__(self, domain: GridDomain, kernels: lighting.KernelCalls, lights: lighting.Lights, bands: int,
                 band_weights: np.ndarray, occupancy, cull: Optional[tuple], progress=None,
                 scheme: str = strategies.DEFAULT_SCHEME, metric: str = strategies.DEFAULT_METRIC, threads: int = 1,
                 slope_limiter: bool = True, shell_support: bool = True, dense: bool = False,
                 points: Optional[np.ndarray] = None, hanging: str = strategies.DEFAULT_HANGING,
                 twist_limit: str = strategies.DEFAULT_TWIST_LIMIT, display: tuple = (0.0, 2.2),
                 hessian_reach: float = strategies.HESSIAN_REACH, twists: str = strategies.DEFAULT_TWIST_SOURCE):
        if not available():
            raise RuntimeError("shh scene builds its grids with the compiled builder, and the extension shh_native "
                               f"is not built ({shh_kernels.native.IMPORT_ERROR}); reinstall with a C++17 compiler")
        if lights.clearance is None:
            raise ValueError("the grid builder needs the lights' clearances (Lights.from_scene(lights, receivers))")
        domain.check()
        self.domain, self.kernels, self.lights, self.bands = domain, kernels, lights, bands
        self.band_weights = np.ascontiguousarray(band_weights, np.float64)
        self.scheme, self.metric = strategies.scheme(scheme), strategies.metric(metric)
        self.occupancy, self.cull, self.progress, self.threads = occupancy, cull, progress, threads
        self.slope_limiter = slope_limiter     # False only to measure what the limiter does (stability report)
        self.shell_support = shell_support     # False only to measure what the shells' support does (same)
        self.dense = dense                     # uniform grids of every cell of the box (grid.uniform_cells = "all")
        # occupancy from shading points (the camera's first hits) instead of the receivers' surfaces
        self.points = None if points is None else np.ascontiguousarray(points, np.float64).reshape(-1, 3)
        self.hanging = strategies.hanging_rule(hanging)
        self.twist_limit = strategies.twist_limit(twist_limit)
        self.twist_source = strategies.twist_source(twists)
        self.display = (float(display[0]), float(display[1]))   # (exposure, gamma) of display-referred metrics
        self.hessian_reach = float(hessian_reach)
        self.finish_seconds_per_vertex = 0.0
        self.builder = "cpp"
        self._budget = None

    @property
    def hessian_form(self) -> str:
        return strategies.hessian_form(self.metric, self.scheme, self.twist_source)

    def _call(self, uniform_depth: int, tolerance: float = 0.0, max_vertices: int = 0,
              time_budget: Optional[float] = None, dense: bool = False):
        c = lambda a, dtype=np.float64: np.ascontiguousarray(a, dtype)
        ids = option_ids()
        peaks, cull_tolerance = (None, 0.0) if self.cull is None else (c(self.cull[0]), float(self.cull[1]))
        return shh_kernels.native.grid_builder(
            self.bands, centers=c(self.lights.centers).reshape(-1, 3), radii=c(self.lights.radii),
            radiance=c(self.lights.radiance).reshape(-1, 3), clearance=c(self.lights.clearance),
            triangles=c(self.occupancy.triangles).reshape(-1, 3, 3), spheres=c(self.occupancy.spheres).reshape(-1, 4),
            lo=c(self.domain.lo), hi=c(self.domain.hi), root=np.array(self.domain.root, np.int32),
            max_depth=int(self.domain.max_depth), metric=ids["Metric"][self.metric.name],
            scheme=ids["Scheme"][self.scheme.name], uniform_depth=uniform_depth, threads=int(self.threads),
            band_weights=self.band_weights, tolerance=float(tolerance), max_vertices=int(max_vertices),
            time_budget=-1.0 if time_budget is None else float(time_budget),
            finish_seconds_per_vertex=float(self.finish_seconds_per_vertex), cull_peaks=peaks,
            cull_tolerance=cull_tolerance, shell_floor=lighting.GUARD_SHELL, slope_limiter=bool(self.slope_limiter),
            shell_support=bool(self.shell_support), dense=bool(dense), points=self.points,
            hanging=ids["Hanging"][self.hanging], twist_limit=ids["TwistLimit"][self.twist_limit],
            display_exposure=self.display[0], display_gamma=self.display[1], hessian_reach=self.hessian_reach,
            twist_source=ids["TwistSource"][self.twist_source])

    def _grid(self, out: dict) -> Grid:
        level = out["leaf_level"].astype(np.int64)
        estimate = out["leaf_estimate"]
        gradients = out["gradients"]
        if gradients is None:                        # trilinear: values only (stored as zero, as the oracle does)
            gradients = np.zeros(out["values"].shape + (3,))
        grid = Grid(self.domain, self.bands, out["positions"], out["values"], gradients, level,
                    out["leaf_ijk"].astype(np.int64), out["leaf_corners"].astype(np.int64), estimate,
                    scheme=self.scheme.name, twists=out["twists"])
        levels, counts = np.unique(level, return_counts=True)
        grid.stats = GridStats(
            vertices=len(grid.positions), evaluated_vertices=int(out["evaluated_vertices"]), leaves=len(level),
            depth_histogram={int(a): int(b) for a, b in zip(levels, counts)}, bytes=grid.storage_bytes(),
            build_seconds=float(out["build_seconds"]), max_estimate=float(out["max_estimate"]),
            evaluated_pairs=int(out["evaluated_pairs"]), skipped_pairs=int(out["skipped_pairs"]),
            stopped_by=str(out["stopped_by"]), constrained_vertices=len(out["constrained"]),
            limited_vertices=int(out["limited_vertices"]), lighting_seconds=float(out["lighting_seconds"]),
            occupancy_seconds=float(out["occupancy_seconds"]), finish_seconds=float(out["finish_seconds"]),
            builder="cpp", lit_vertices=int(out["used_vertices"]), derived_vertices=int(out["derived_vertices"]),
            real_leaves=int(out["real_leaves"]), oracle_pairs=int(out["oracle_pairs"]), passes=int(out["passes"]),
            estimate_seconds=float(out["estimate_seconds"]), time_budget=self._budget)
        grid.constrained = out["constrained"].astype(np.int64)
        self.finish_seconds_per_vertex = float(out["finish_seconds"]) / max(int(out["evaluated_vertices"]), 1)
        self._count(grid, Level.HESSIAN if estimate is not None else self.scheme.uniform_level)
        if self.progress is not None:
            self.progress(int(out["evaluated_vertices"]))
        return grid

    def _count(self, grid: Grid, level: Level) -> None:
        """The kernel calls of the build, for the planner's accounting: its lit pairs, one call."""
        self.kernels.count_call(level.kernel, self.bands, grid.stats.evaluated_pairs)

    def uniform(self, depth: int, dense: Optional[bool] = None) -> Grid:
        """The uniform grid at ``depth``: the cells that meet a receiver (an occupancy grid), or with
        ``dense`` every cell of the box (the paper's dense grid: (2^depth root + 1) vertices per axis);
        by default as the builder was made."""
        dense = self.dense if dense is None else dense
        if not 0 <= depth <= self.domain.max_depth:
            raise ValueError(f"uniform depth must be in 0..{self.domain.max_depth}, got {depth}")
        build, _ = self._call(depth, dense=dense)
        self._budget = None
        return self._grid(build())

    def adaptive(self, tolerance: float, max_vertices: int, time_budget: Optional[float] = None) -> Grid:
        build, _ = self._call(-1, tolerance, max_vertices, time_budget)
        self._budget = time_budget
        try:
            return self._grid(build())
        finally:
            self._budget = None

    def vertex_seconds(self, points: np.ndarray, level: Level) -> float:
        """Seconds to light ``points`` as this builder's vertices at ``level`` (the Hessian level keeps
        what the metric and scheme read)."""
        _, time = self._call(0)
        return time(points, Level.parse(level).order)
