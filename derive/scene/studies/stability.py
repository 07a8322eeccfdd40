"""What keeps a lighting grid bounded near small lights, measured: ``shh stability``.

In the paper's regime (many small lights close to geometry) an interpolated grid showed black and
white blotches: the lighting went negative, or far above the reference, where lights sit close to
a surface, and a uniform grid's PSNR fell as it was refined.  This module measures the causes one
rule at a time, on uniform grids of a scene at a range of depths (the grid's own interpolation):

* ``guard``: the rule before: a vertex closer than R = min(clearance, 1.25 r) to a light takes
  it from there, no slope limiter;
* ``shells``: the guard shells of derive.scene.grid.lighting, R = min(clearance, max(1.25 r, support)),
  the support the diagonal of the coarsest cell using the vertex; no slope limiter;
* ``limiter``: the 1.25 r guard and the slope limiter (derive.scene.grid.grid.limit_slopes);
* ``both``: the shells and the limiter, the grids' method;
* ``gradients``: the shells and the limiter's gradients rule (strategies.TWIST_LIMITS), which limits an
  adaptive grid as a uniform one; it is not the default (strategies.DEFAULT_TWIST_LIMIT says why).

Each depth has a uniform grid and an adaptive one at the uniform grid's vertex count (tolerance 0,
largest estimate first), so that both kinds of grid are measured.

Per grid: PSNR against the reference, the shaded pixels where the grid's radiance is negative
in a channel whose reference is positive beyond the reference's own SH ringing (the most
negative reference value: a truncated SH shading rings, and a pixel below that level is not
"positive" in any measurable sense), the brightest grid pixel over the brightest reference pixel,
and the vertices limited.  :func:`packaged_rows` repeats the method's row for every packaged
scene (the stability targets hold there too).  The committed report is
``paper_checks/stability.md`` (and ``.json``), written by ``make stability`` (``make reproduce``).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

import numpy as np

from ..grid import lighting, native_grid, strategies
from ..render import render
from ..run import simulate
from ..run.planner import make_plan
from ..model.schema import load_scene, packaged_scenes

VARIANTS = {
    "guard": dict(shell_support=False, limiter=False, title="guard 1.25 r only (the rule before)"),
    "shells": dict(shell_support=True, limiter=False, title="guard shells, no limiter"),
    "limiter": dict(shell_support=False, limiter=True, title="guard 1.25 r and the slope limiter"),
    "both": dict(shell_support=True, limiter=True, title="guard shells and the slope limiter (the method)"),
    "gradients": dict(shell_support=True, limiter=True, twist_limit="gradients",
                      title="guard shells and the limiter's gradients rule (a uniform grid's, for every grid)"),
}
METHOD = "both"


@dataclass(frozen=True)
class Row:
    scene: str
    variant: str
    scheme: str
    grid: str                        # uniform, or adaptive at the uniform grid's lit vertex count
    depth: int
    vertices: int                    # lit (what the adaptive grid was given)
    psnr: float
    negative_pixels: int
    brightest_over_reference: float
    limited_vertices: int
    vertices_within_1_25_r: int      # vertices closer than 1.25 radii to a light
    vertices_within_clearance: int   # vertices closer to a light than any receiver is
    psnr_without_culling: float      # the same grid with every light at every vertex
    stored_vertices: int = 0         # lit and derived (the adaptive grid's continuity across depths)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class _Setup:
    """A scene's reference image and what its grids need, computed once for every variant."""

    def __init__(self, scene, threads: int, width: int | None):
        if width is not None and width < scene.camera.width:
            height = max(1, round(scene.camera.height * width / scene.camera.width))
            scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))
        self.scene, self.threads = scene, threads
        self.plan = make_plan(scene, compare=True)
        self.kernels = lighting.KernelCalls()
        self.shader = render.Shader(scene, self.plan, self.kernels)
        self.hits = render.trace(scene)
        self.reference = simulate.reference_radiance(scene, self.plan, self.hits, self.kernels, self.shader, threads)
        self.display = render.tone_map(render.assemble(self.hits, self.reference, scene), scene.camera.exposure)
        self.ringing = max(0.0, -float(self.reference.min())) if len(self.reference) else 0.0
        self.domain, self.lights, self.occupied = simulate.grid_inputs(scene, self.plan)

    def builder(self, variant: str, cull: bool = True):
        rule = VARIANTS[variant]
        return native_grid.NativeGridBuilder(self.domain, self.kernels, self.lights, self.plan.bands, self.plan.band_weights,
                                             self.occupied, self.plan.cull if cull else None, scheme=self.scene.grid.interpolation,
                                             metric=self.scene.grid.metric, threads=self.threads,
                                             slope_limiter=rule["limiter"], shell_support=rule["shell_support"],
                                             twist_limit=rule.get("twist_limit", strategies.DEFAULT_TWIST_LIMIT))

    def _image(self, grid):
        radiance, _ = simulate.grid_radiance(grid, self.hits, self.shader)
        display = render.tone_map(render.assemble(self.hits, radiance, self.scene), self.scene.camera.exposure)
        return radiance, render.image_error(display, self.display, self.hits)

    def rows(self, variant: str, depth: int) -> list[Row]:
        """The uniform grid at ``depth`` and the adaptive grid of as many vertices."""
        uniform = self.builder(variant).uniform(depth)
        adaptive = self.builder(variant).adaptive(0.0, uniform.stats.evaluated_vertices)
        out = []
        for kind, grid in (("uniform", uniform), ("adaptive", adaptive)):
            radiance, error = self._image(grid)
            again = (self.builder(variant, cull=False).uniform(depth) if kind == "uniform" else
                     self.builder(variant, cull=False).adaptive(0.0, uniform.stats.evaluated_vertices))
            uncull = self._image(again)[1] if self.plan.cull is not None else error
            negative = ((radiance < 0) & (self.reference > self.ringing)).any(axis=1)
            d = np.linalg.norm(grid.positions[:, None, :] - self.lights.centers[None], axis=2)
            out.append(Row(self.scene.name, variant, self.scene.grid.interpolation, kind, depth, grid.stats.lit_vertices,
                           error["psnr"], int(negative.sum()),
                           float(radiance.max() / self.reference.max()) if len(radiance) else 0.0,
                           grid.stats.limited_vertices,
                           int((d < lighting.GUARD_SHELL * self.lights.radii[None]).any(axis=1).sum()),
                           int((d < self.lights.clearance[None]).any(axis=1).sum()), uncull["psnr"],
                           grid.stats.vertices))
        return out


def measure(scene, depths=range(5), variants=tuple(VARIANTS), threads: int = 0, width: int | None = None,
            progress=None) -> list[Row]:
    """Every variant's uniform grids of ``scene`` at ``depths`` (an image ``width`` pixels wide at most)."""
    setup = _Setup(scene, threads, width)
    rows = []
    for variant in variants:
        for depth in depths:
            for row in setup.rows(variant, depth):
                rows.append(row)
                if progress is not None:
                    progress(row)
    return rows


def packaged_rows(depth_offsets=(-2, -1, 0, 1), threads: int = 0, width: int = 256, progress=None) -> list[Row]:
    """The method's uniform grids of every packaged scene, at its uniform depth and the offsets."""
    rows = []
    for name in packaged_scenes():
        scene = load_scene(name)
        depths = sorted({min(max(scene.grid.uniform_depth + k, 0), scene.grid.max_depth) for k in depth_offsets})
        rows += measure(scene, depths, (METHOD,), threads, width, progress)
    return rows


def rises(rows: list[Row], culled: bool = False) -> bool:
    """Whether PSNR rises with depth, to 0.05 dB: the interpolation's error, so by default the grids
    without culling (a scene's cull_tolerance sets an error floor of its own, which refining does
    not lower: there PSNR stays level, up or down by rounding, see the report)."""
    rows = [r for r in rows if r.grid == "uniform"]
    psnr = [r.psnr if culled else r.psnr_without_culling for r in sorted(rows, key=lambda r: r.depth)]
    return all(b >= a - 0.05 for a, b in zip(psnr, psnr[1:]))


def _verdict(rows: list[Row]) -> str:
    uncull, culled = rises(rows), rises(rows, culled=True)
    text = f"uniform PSNR without culling {'rises' if uncull else '**falls**'} with depth"
    if uncull and not culled:
        text += (f"; with the scene's culling it stops at the culling floor "
                 f"({max(r.psnr for r in rows if r.grid == 'uniform'):.2f} dB at most)")
    negative = {kind: sum(r.negative_pixels for r in rows if r.grid == kind) for kind in ("uniform", "adaptive")}
    return text + f"; negative pixels: {negative['uniform']} uniform, {negative['adaptive']} adaptive"


_HEAD = ("| depth | grid | lit vertices | PSNR (dB) | PSNR, no culling | negative pixels | brightest / reference | "
         "limited |")


def _cells(r: Row) -> str:
    return (f"| {r.depth} | {r.grid} | {r.vertices} | {r.psnr:.2f} | {r.psnr_without_culling:.2f} | "
            f"{r.negative_pixels} | {r.brightest_over_reference:.2f} | {r.limited_vertices} |")


def report(study: list[Row], packaged: list[Row], source: str) -> str:
    scene = study[0].scene if study else ""
    lines = ["# What keeps a lighting grid bounded near small lights", "",
             f"Generated by `shh stability` (derive/scene/studies/stability.py) on `{scene}` ({source}): at every depth a "
             "uniform grid and an adaptive grid of as many vertices, the scene's interpolation, one rule at a time. "
             "PSNR against the exact per-pixel reference (display values, peak 1), with the scene's light culling "
             "and without it (the culling's own error is a floor that refining does not lower); *negative*: shaded "
             "pixels where the grid's radiance is below 0 in a channel whose reference is positive beyond the "
             "reference's own SH ringing; *brightest*: the grid's brightest pixel over the reference's; *limited*: "
             "vertices the slope limiter scaled; *near*: vertices closer than 1.25 radii to a light / closer to a "
             "light than any receiver (its clearance).", ""]
    for variant in dict.fromkeys(r.variant for r in study):
        rows = [r for r in study if r.variant == variant]
        lines += [f"## {VARIANTS[variant]['title']}", "", _HEAD + " near: 1.25 r / clearance |",
                  "|---|---|---|---|---|---|---|---|---|"]
        lines += [_cells(r) + f" {r.vertices_within_1_25_r} / {r.vertices_within_clearance} |" for r in rows]
        lines += ["", _verdict(rows) + ".", ""]
    lines += ["## Every packaged scene, with the method (an image 256 pixels wide)", "",
              "| scene | " + _HEAD[2:], "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r.scene} " + _cells(r) for r in packaged]
    lines.append("")
    for name in dict.fromkeys(r.scene for r in packaged):
        lines.append(f"- `{name}`: {_verdict([r for r in packaged if r.scene == name])}.")
    return "\n".join(lines) + "\n"


def to_json(study: list[Row], packaged: list[Row]) -> str:
    clean = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v
    return json.dumps({"study": [{k: clean(v) for k, v in r.to_dict().items()} for r in study],
                       "packaged": [{k: clean(v) for k, v in r.to_dict().items()} for r in packaged]}, indent=2) + "\n"
