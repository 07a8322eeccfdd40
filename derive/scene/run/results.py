"""The figures of a scene run, as dataclasses; ``to_dict()`` is the JSON of ``shh scene``.

:func:`derive.scene.run.simulate.run` returns one :class:`SceneResult` per scene; its
``to_dict()`` (``shh scene --format json``, ``paper_checks/scenes.json``) is

    {"scene", "source", "bands", "lights", "receivers", "image": [width, height],
     "shaded_pixels", "reference_seconds",          # with an image
     "adaptive_time_budget",                        # with an adaptive grid (null: no time limit)
     "uniform", "adaptive", "adaptive_equal_vertices": {...},   # the grids built (GridResult)
     "claim": {...},                                # with --compare (Claim)
     "sweep": [{"uniform_depth", "uniform", "adaptive", "claim"}, ...],   # with --sweep
     "visible": {"uniform_depth", "uniform_psnr", "psnr_gain_db", "in_band"},   # with --sweep (Visible)
     "metrics": [{"metric", "vertices", "rmse", "psnr", "build_seconds"}, ...],  # with --metrics
     "irradiance": [{"position", "normal", "exact", <grid>: RGB or null}, ...],
     "truncation": {"pixels", "bands", "rmse", "psnr", "rmse_linear", "max_abs_error_linear",
                    "relative_rms_linear"},         # with an image (TruncationError)
     "threads",                                     # the lighting kernel's threads (0: all cores)
     "vertex_cost": {"vertices", "lights", "threads", "gradient_us", "hessian_us",
                     "hessian_over_gradient", "gradient_pairs_per_second",
                     "hessian_pairs_per_second"},   # with --compare (VertexCost)
     "kernel_calls": {"<kernel>/L<bands>": {"calls", "points"}}, "plan": [{"topic", "choice", "reason"}],
     "images": {<picture>: file name, "error_scale_max": ...}}     # when images are written

A key whose entry is absent (None, or an empty sweep) is left out; numbers are as measured.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Optional

ESSENTIAL = ("rmse", "psnr", "build_seconds", "vertices", "bytes")
"""What a plain run reports of a grid when the scene asks for no grid statistics."""

GRID_NAMES = ("uniform", "adaptive", "adaptive_equal_vertices")
"""The grids a run may build, in the order they are built and reported."""


def finite_json(value):
    """``value`` (dicts, lists, tuples, numbers) with every non-finite float as None: what the studies'
    JSON reports write (JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: finite_json(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(x) for x in value]
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _fields(obj) -> dict:
    """The dataclass's fields in declaration order (no deep copy, unlike dataclasses.asdict)."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


@dataclass(frozen=True)
class ImageError:
    """A grid's image against the reference, over the shaded pixels."""
    rmse: float                      # tone-mapped display values in [0, 1]
    psnr: float                      # dB, peak 1
    rmse_linear: float               # linear shaded radiance
    max_abs_error_linear: float

    def to_dict(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class GridStatistics:
    """What building a grid cost and made (from :class:`derive.scene.grid.grid.GridStats`)."""
    build_seconds: float
    vertices: int                    # stored (used by a leaf)
    evaluated_vertices: int          # lit during the build
    leaves: int
    bytes: int
    depth_histogram: dict            # depth -> leaves
    stopped_by: str
    max_estimate: Optional[float]    # None without an estimate (uniform grid)
    light_vertex_pairs_evaluated: int
    light_vertex_pairs_skipped: int
    seconds_per_vertex: float        # build seconds per lit vertex
    constrained_vertices: int = 0    # hanging vertices set from a coarser leaf (continuity across depths)
    limited_vertices: int = 0        # vertices whose slopes the slope limiter scaled (stability near lights)
    lighting_seconds: float = 0.0    # of build_seconds: the lighting kernel (the profile's share)
    occupancy_seconds: float = 0.0   # of build_seconds: the cells' receiver tests
    finish_seconds: float = 0.0      # of build_seconds: the limiter, the constraints, the arrays
    builder: str = "cpp"             # cpp (shh_grid.hpp) or numpy (the tests' oracle)

    @property
    def lighting_share(self) -> float:
        """The share of the build in the lighting kernel."""
        return self.lighting_seconds / self.build_seconds if self.build_seconds > 0 else 0.0

    @classmethod
    def of(cls, stats) -> "GridStatistics":
        return cls(build_seconds=stats.build_seconds, vertices=stats.vertices,
                   evaluated_vertices=stats.evaluated_vertices, leaves=stats.leaves, bytes=stats.bytes,
                   depth_histogram=stats.depth_histogram, stopped_by=stats.stopped_by,
                   max_estimate=None if math.isnan(stats.max_estimate) else stats.max_estimate,
                   light_vertex_pairs_evaluated=stats.evaluated_pairs,
                   light_vertex_pairs_skipped=stats.skipped_pairs,
                   seconds_per_vertex=stats.build_seconds / max(stats.evaluated_vertices, 1),
                   constrained_vertices=stats.constrained_vertices, limited_vertices=stats.limited_vertices,
                   lighting_seconds=stats.lighting_seconds, occupancy_seconds=stats.occupancy_seconds,
                   finish_seconds=stats.finish_seconds, builder=stats.builder)

    def to_dict(self) -> dict:
        return {**_fields(self), "lighting_share": self.lighting_share}


@dataclass(frozen=True)
class Runs:
    """The repeated builds behind a reported grid (``--repeats``): one entry per build."""
    psnr: Optional[list] = None
    build_seconds: Optional[list] = None
    vertices: Optional[list] = None

    def to_dict(self) -> dict:
        return {f"{name}_runs": value for name, value in _fields(self).items() if value is not None}


@dataclass(frozen=True)
class GridResult:
    """One built grid: its statistics, its image error and the runs behind it."""
    statistics: GridStatistics
    error: Optional[ImageError] = None       # None: no image (outputs.image = false)
    shading_seconds: Optional[float] = None  # shading the image from the grid
    runs: Runs = Runs()
    detailed: bool = True                    # False: only ESSENTIAL is reported (outputs.grid_stats = false)

    def to_dict(self) -> dict:
        out = {} if self.error is None else self.error.to_dict()
        out.update(self.statistics.to_dict())
        if self.shading_seconds is not None:
            out["shading_seconds"] = self.shading_seconds
        out.update(self.runs.to_dict())
        return out if self.detailed else {k: v for k, v in out.items() if k in ESSENTIAL}


@dataclass(frozen=True)
class Claim:
    """Does the adaptive grid beat the uniform grid at equal construction time, by how much."""
    holds: bool
    psnr_gain_db: float
    rmse_ratio_uniform_over_adaptive: float
    build_time_ratio_adaptive_over_uniform: Optional[float]    # None when the uniform grid took no time

    @classmethod
    def of(cls, uniform: GridResult, adaptive: GridResult) -> "Claim":
        u, a = uniform, adaptive
        ut, at = u.statistics.build_seconds, a.statistics.build_seconds
        return cls(holds=a.error.rmse < u.error.rmse,
                   psnr_gain_db=a.error.psnr - u.error.psnr,
                   rmse_ratio_uniform_over_adaptive=u.error.rmse / a.error.rmse if a.error.rmse > 0 else float("inf"),
                   build_time_ratio_adaptive_over_uniform=at / ut if ut else None)

    def to_dict(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class TruncationError:
    """The SH reference (the planned bands) against the exact unshadowed shading
    (:mod:`derive.scene.render.exact`), on ``pixels`` shaded pixels spread over the image."""
    pixels: int
    bands: int
    rmse: float                      # tone-mapped display values in [0, 1]
    psnr: float                      # dB, peak 1
    rmse_linear: float
    max_abs_error_linear: float
    relative_rms_linear: float       # rmse_linear / rms of the exact radiance

    def to_dict(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class VertexCost:
    """One grid vertex's lighting at the gradient level (a uniform vertex) and at the Hessian
    level (an adaptive vertex), every light, no skipping, measured on the same vertices."""
    vertices: int
    lights: int
    threads: int
    gradient_us: float
    hessian_us: float
    gradient_pairs_per_second: float
    hessian_pairs_per_second: float

    @property
    def hessian_over_gradient(self) -> float:
        return self.hessian_us / self.gradient_us

    def to_dict(self) -> dict:
        return {**_fields(self), "hessian_over_gradient": self.hessian_over_gradient}


@dataclass(frozen=True)
class RenderTime:
    """The paper's Tr: the time to shade width x height pixels from a grid (the C++ lookup,
    shh::grid::shade), beside the reference image's time at that size and the lookup's
    arithmetic bound (its operation count over the machine's peak floating-point rate)."""
    width: int
    height: int
    shaded_pixels: int
    threads: int
    grid: str                        # which grid was looked up
    scheme: str
    shading_ms: float                # the best of the runs
    shading_runs_ms: list
    reference_ms: float              # estimated from reference_sample_pixels pixels
    reference_sample_pixels: int
    flops_per_pixel: int             # derive.scene.grid.lookup.lookup_flops, SH kernels included
    peak_flops_per_ns: float         # per core, FMA = 2 (derive.machine)
    arithmetic_bound_ms: float       # shaded pixels x flops / (peak x threads)

    @property
    def over_bound(self) -> float:
        return self.shading_ms / self.arithmetic_bound_ms if self.arithmetic_bound_ms > 0 else float("inf")

    def to_dict(self) -> dict:
        return {**_fields(self), "over_bound": self.over_bound}


@dataclass(frozen=True)
class SweepPoint:
    """The equal-time comparison at one uniform depth."""
    uniform_depth: int
    uniform: GridResult
    adaptive: GridResult
    claim: Claim

    def to_dict(self) -> dict:
        return {"uniform_depth": self.uniform_depth, "uniform": self.uniform.to_dict(),
                "adaptive": self.adaptive.to_dict(), "claim": self.claim.to_dict()}


# Where errors are visible: the band of uniform PSNR for the equal-time comparison
VISIBLE_PSNR = (30.0, 45.0)


@dataclass(frozen=True)
class Visible:
    """The equal-time comparison at the swept uniform depth whose PSNR lies in VISIBLE_PSNR (the
    lowest such depth), or, when none does, at the depth whose PSNR is nearest to that band
    (``in_band`` False)."""
    uniform_depth: int
    uniform_psnr: float
    psnr_gain_db: float
    in_band: bool

    @classmethod
    def of(cls, sweep) -> Optional["Visible"]:
        if not sweep:
            return None
        lo, hi = VISIBLE_PSNR
        distance = lambda p: max(lo - p.uniform.error.psnr, p.uniform.error.psnr - hi, 0.0)
        point = min(sweep, key=lambda p: (distance(p), p.uniform_depth))
        return cls(point.uniform_depth, point.uniform.error.psnr, point.claim.psnr_gain_db, distance(point) == 0.0)

    def to_dict(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class MetricPoint:
    """An adaptive grid split by one error metric until a vertex budget (tolerance 0), no time
    limit: how well the metric places a given number of vertices."""
    metric: str
    vertices: int
    rmse: float
    psnr: float
    build_seconds: float

    def to_dict(self) -> dict:
        return _fields(self)


@dataclass(frozen=True)
class IrradianceResult:
    """Irradiance (RGB) at one of the scene's points: exact, and from each grid (None: the
    point is in no kept cell of that grid)."""
    position: list
    normal: list
    exact: list
    grids: dict = field(default_factory=dict)   # grid name -> RGB list or None, in GRID_NAMES order

    def to_dict(self) -> dict:
        return {"position": self.position, "normal": self.normal, "exact": self.exact, **self.grids}


@dataclass(frozen=True)
class SceneResult:
    """Everything one scene's run measured (see the module docstring for its JSON)."""
    scene: str
    source: str
    bands: int
    lights: int
    receivers: int
    image: list                                   # [width, height]
    kernel_calls: dict                            # lighting.KernelCalls.summary()
    plan: tuple                                   # planner.Decision, in order
    shaded_pixels: Optional[int] = None           # with an image
    reference_seconds: Optional[float] = None     # with an image
    adaptive_time_budget: Optional[float] = None  # with an adaptive grid; None: no time limit
    uniform: Optional[GridResult] = None
    adaptive: Optional[GridResult] = None
    adaptive_equal_vertices: Optional[GridResult] = None
    claim: Optional[Claim] = None                 # with --compare
    sweep: tuple = ()                             # SweepPoint per uniform depth, with --sweep
    irradiance: Optional[list] = None             # IrradianceResult, with outputs.irradiance
    images: Optional[dict] = None                 # picture -> file name, and error_scale_max
    threads: int = 1                              # the lighting kernel's threads (0: all cores)
    vertex_cost: Optional[VertexCost] = None      # with --compare
    truncation: Optional[TruncationError] = None  # with an image
    metrics: tuple = ()                           # MetricPoint per error metric, with --metrics
    render_time: Optional[RenderTime] = None      # Tr, with --compare and an image
    uniform_cells: str = "occupied"               # the uniform grid's cells: occupied, or all (dense)
    grid_files: dict = field(default_factory=dict)   # kind -> path of the grid file, with --export-grid

    @property
    def visible(self) -> Optional[Visible]:
        return Visible.of(self.sweep)

    @property
    def has_image(self) -> bool:
        return self.reference_seconds is not None

    def grids(self) -> list:
        """(name, GridResult) of the grids built, in GRID_NAMES order."""
        return [(name, getattr(self, name)) for name in GRID_NAMES if getattr(self, name) is not None]

    def to_dict(self) -> dict:
        out = {"scene": self.scene, "source": self.source, "bands": self.bands, "lights": self.lights,
               "receivers": self.receivers, "image": self.image}
        if self.has_image:
            out.update(shaded_pixels=self.shaded_pixels, reference_seconds=self.reference_seconds)
        if self.adaptive is not None:
            out["adaptive_time_budget"] = self.adaptive_time_budget
        out.update((name, grid.to_dict()) for name, grid in self.grids())
        if self.uniform is not None:
            out["uniform_cells"] = self.uniform_cells
        if self.claim is not None:
            out["claim"] = self.claim.to_dict()
        if self.sweep:
            out["sweep"] = [point.to_dict() for point in self.sweep]
            out["visible"] = self.visible.to_dict()
        if self.metrics:
            out["metrics"] = [point.to_dict() for point in self.metrics]
        if self.irradiance is not None:
            out["irradiance"] = [point.to_dict() for point in self.irradiance]
        if self.truncation is not None:
            out["truncation"] = self.truncation.to_dict()
        out["threads"] = self.threads
        if self.vertex_cost is not None:
            out["vertex_cost"] = self.vertex_cost.to_dict()
        if self.render_time is not None:
            out["render_time"] = self.render_time.to_dict()
        out["kernel_calls"] = self.kernel_calls
        out["plan"] = [{"topic": d.topic, "choice": d.choice, "reason": d.reason} for d in self.plan]
        if self.images is not None:
            out["images"] = self.images
        if self.grid_files:
            out["grid_files"] = dict(self.grid_files)
        return out
