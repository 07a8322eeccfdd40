"""What keeps a lighting grid bounded near small lights, measured: ``shh stability``.

In the paper's regime (many small lights close to geometry) an interpolated grid showed black and
white blotches: the lighting went negative, or far above the reference, where lights sit close to
a surface, and a uniform grid's PSNR fell as it was refined.  This module measures the causes one
rule at a time, on uniform grids of a scene at a range of depths (the grid's own interpolation):

* ``guard``: the rule before: a vertex closer than 1.25 r to a light takes it from there, nothing
  else (its clearance set to 1.25 r, no slope limiter);
* ``shells``: the guard shells of derive.scene.lighting, R = min(clearance, max(1.25 r, support)),
  no slope limiter;
* ``limiter``: the 1.25 r guard and the slope limiter (derive.scene.grid.limit_slopes);
* ``both``: the shells and the limiter, the grids' method.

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

from . import lighting, native_grid, render, simulate
from .planner import make_plan
from .schema import load_scene, packaged_scenes

VARIANTS = {
    "guard": dict(shells=False, limiter=False, title="guard 1.25 r only (the rule before)"),
    "shells": dict(shells=True, limiter=False, title="guard shells, no limiter"),
    "limiter": dict(shells=False, limiter=True, title="guard 1.25 r and the slope limiter"),
    "both": dict(shells=True, limiter=True, title="guard shells and the slope limiter (the method)"),
}


@dataclass(frozen=True)
class Row:
    scene: str
    variant: str
    scheme: str
    depth: int
    vertices: int
    psnr: float
    negative_pixels: int
    brightest_over_reference: float
    limited_vertices: int
    vertices_within_1_25_r: int      # vertices closer than 1.25 radii to a light
    vertices_within_clearance: int   # vertices closer to a light than any receiver is
    psnr_without_culling: float      # the same grid with every light at every vertex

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
        lights = self.lights if rule["shells"] else dataclasses.replace(
            self.lights, clearance=np.minimum(self.lights.clearance, lighting.GUARD_SHELL * self.lights.radii))
        return native_grid.NativeGridBuilder(self.domain, self.kernels, lights, self.plan.bands, self.plan.band_weights,
                                             self.occupied, self.plan.cull if cull else None, scheme=self.scene.grid.interpolation,
                                             metric=self.scene.grid.metric, threads=self.threads,
                                             slope_limiter=rule["limiter"])

    def _image(self, grid):
        radiance, _ = simulate.grid_radiance(grid, self.hits, self.shader)
        display = render.tone_map(render.assemble(self.hits, radiance, self.scene), self.scene.camera.exposure)
        return radiance, render.image_error(display, self.display, self.hits)

    def row(self, variant: str, depth: int) -> Row:
        grid = self.builder(variant).uniform(depth)
        radiance, error = self._image(grid)
        _, uncull = self._image(self.builder(variant, cull=False).uniform(depth)) if self.plan.cull is not None \
            else (None, error)
        negative = ((radiance < 0) & (self.reference > self.ringing)).any(axis=1)
        d = np.linalg.norm(grid.positions[:, None, :] - self.lights.centers[None], axis=2)
        return Row(self.scene.name, variant, self.scene.grid.interpolation, depth, grid.stats.vertices,
                   error["psnr"], int(negative.sum()),
                   float(radiance.max() / self.reference.max()) if len(radiance) else 0.0,
                   grid.stats.limited_vertices,
                   int((d < lighting.GUARD_SHELL * self.lights.radii[None]).any(axis=1).sum()),
                   int((d < self.lights.clearance[None]).any(axis=1).sum()), uncull["psnr"])


def measure(scene, depths=range(5), variants=tuple(VARIANTS), threads: int = 0, width: int | None = None,
            progress=None) -> list[Row]:
    """Every variant's uniform grids of ``scene`` at ``depths`` (an image ``width`` pixels wide at most)."""
    setup = _Setup(scene, threads, width)
    rows = []
    for variant in variants:
        for depth in depths:
            rows.append(setup.row(variant, depth))
            if progress is not None:
                progress(rows[-1])
    return rows


def packaged_rows(depth_offsets=(-2, -1, 0, 1), threads: int = 0, width: int = 256, progress=None) -> list[Row]:
    """The method's uniform grids of every packaged scene, at its uniform depth and the offsets."""
    rows = []
    for name in packaged_scenes():
        scene = load_scene(name)
        depths = sorted({min(max(scene.grid.uniform_depth + k, 0), scene.grid.max_depth) for k in depth_offsets})
        rows += measure(scene, depths, ("both",), threads, width, progress)
    return rows


def rises(rows: list[Row], culled: bool = False) -> bool:
    """Whether PSNR rises with depth, to 0.05 dB: the interpolation's error, so by default the grids
    without culling (a scene's cull_tolerance sets an error floor of its own, which refining does
    not lower: there PSNR stays level, up or down by rounding, see the report)."""
    psnr = [r.psnr if culled else r.psnr_without_culling for r in sorted(rows, key=lambda r: r.depth)]
    return all(b >= a - 0.05 for a, b in zip(psnr, psnr[1:]))


def _verdict(rows: list[Row]) -> str:
    uncull, culled = rises(rows), rises(rows, culled=True)
    text = f"PSNR without culling {'rises' if uncull else '**falls**'} with depth"
    if uncull and not culled:
        text += (f"; with the scene's culling it stops at the culling floor "
                 f"({max(r.psnr for r in rows):.2f} dB at most)")
    return text


def report(study: list[Row], packaged: list[Row], source: str) -> str:
    scene = study[0].scene if study else ""
    lines = ["# What keeps a lighting grid bounded near small lights", "",
             f"Generated by `shh stability` (derive/scene/stability.py) on `{scene}` ({source}): uniform grids at "
             "every depth, the scene's interpolation, one rule at a time. PSNR against the exact per-pixel reference "
             "(display values, peak 1), with the scene's light culling and without it (the culling's own error is a "
             "floor that refining does not lower); *negative*: shaded pixels where the grid's radiance is below 0 "
             "in a channel whose reference is positive beyond the reference's own SH ringing; *brightest*: the "
             "grid's brightest pixel over the reference's; *limited*: vertices the slope limiter scaled; *near*: "
             "vertices closer than 1.25 radii to a light / closer to a light than any receiver (its clearance).", ""]
    head = ("| depth | vertices | PSNR (dB) | PSNR, no culling | negative pixels | brightest / reference | limited |")
    for variant in dict.fromkeys(r.variant for r in study):
        rows = [r for r in study if r.variant == variant]
        lines += [f"## {VARIANTS[variant]['title']}", "", head + " near: 1.25 r / clearance |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r.depth} | {r.vertices} | {r.psnr:.2f} | {r.psnr_without_culling:.2f} | "
                         f"{r.negative_pixels} | {r.brightest_over_reference:.2f} | {r.limited_vertices} | "
                         f"{r.vertices_within_1_25_r} / {r.vertices_within_clearance} |")
        lines += ["", f"{_verdict(rows)}; {sum(r.negative_pixels for r in rows)} negative pixels over the depths.", ""]
    lines += ["## Every packaged scene, with the method (an image 256 pixels wide)", "",
              "| scene | scheme | " + head[2:], "|---|---|---|---|---|---|---|---|---|"]
    for r in packaged:
        lines.append(f"| {r.scene} | {r.scheme} | {r.depth} | {r.vertices} | {r.psnr:.2f} | "
                     f"{r.psnr_without_culling:.2f} | {r.negative_pixels} | {r.brightest_over_reference:.2f} | "
                     f"{r.limited_vertices} |")
    lines.append("")
    for name in dict.fromkeys(r.scene for r in packaged):
        rows = [r for r in packaged if r.scene == name]
        lines.append(f"- `{name}`: {_verdict(rows)}; {sum(r.negative_pixels for r in rows)} negative pixels.")
    return "\n".join(lines) + "\n"


def to_json(study: list[Row], packaged: list[Row]) -> str:
    clean = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v
    return json.dumps({"study": [{k: clean(v) for k, v in r.to_dict().items()} for r in study],
                       "packaged": [{k: clean(v) for k, v in r.to_dict().items()} for r in packaged]}, indent=2) + "\n"
