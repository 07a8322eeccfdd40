"""Which error estimate places an adaptive grid's vertices best: ``shh estimators``.

Per scene (the four paper-class scenes and near_lights), per metric (the paper's eigenvalue
metric, the linear blend's diagonal, the Hermite consistency, the light-distance bound, their
combination, the default for hermite, and the oracle: the true error at sample points, which
shows how much placement can win at all), per hanging-vertex rule (subdivide, constrain),
twist limiter (separate, joint) and twist source (estimated per cell, lit per vertex) kept in the builders:

* at equal lit vertices: the adaptive grid given the lit vertex count of the uniform occupancy
  grid at each of three levels (the 16^3, 32^3 and 64^3 grids for a 1x1x1 root), its PSNR against
  the per-pixel reference and the gain over the uniform grid; the rule variants at the first two
  levels with the default metric;
* at equal time: the adaptive grid given the uniform grid's build time at each level as its
  budget, its PSNR against the uniform curve's, interpolated in log time at the adaptive build's
  time (every metric but the oracle, which lights its sample points, with the default rules);
* the oracle's headroom: the gain of each metric at equal vertices as a share of the oracle's;
* negative pixels and the brightest pixel against the reference, per grid;
* pictures: the default metric's adaptive cells over the scene, coloured by depth, beside its
  error image and the uniform grid's, at the second level's vertex count.

Images are ``width`` pixels wide (the camera's aspect kept): occupancy is the paper's, the cells
that hold a shaded pixel's first hit, so the study sees the cells the image uses. The committed
report is ``paper_checks/estimators.md`` (and ``.json``, pictures under ``paper_checks/estimators/``),
written by ``make estimators`` (``make reproduce``).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..grid import lookup, packed, strategies
from ..render import render
from ..run import simulate
from ..run.planner import make_plan
from ..grid import lighting
from ..run.results import finite_json

SCENES = ("paper_regime_object", "paper_regime_room", "paper_object", "paper_room", "near_lights")
METRICS = ("eigen_absolute", "diagonal", "hermite_consistency", "light_distance", "hermite_combined", "oracle")
DEFAULT_RULES = (strategies.DEFAULT_HANGING, strategies.DEFAULT_TWIST_LIMIT, strategies.DEFAULT_TWIST_SOURCE)
# (hanging, twist limiter, twists): the default, then lit twists under each hanging rule and the separate
# and joint limiters (constrain needs lit twists; the gradients limiter is measured in stability.md)
RULES = (DEFAULT_RULES,) + tuple((h, t, "lit") for h in strategies.HANGING_RULES[::-1]
                                 for t in ("separate", "joint"))
TIMED_VARIANT = (strategies.DEFAULT_HANGING, "separate", "lit")
"""The variant also measured at equal time (the method before twists were estimated)."""
WIDTH = 512
REPEATS = 3


@dataclass
class Row:
    scene: str
    metric: str
    hanging: str
    twist_limit: str
    level: int                  # the uniform grid's level whose lit vertex count (or build time) it was given
    mode: str                   # "vertices" or "time"
    vertices: int               # lit
    stored: int                 # lit and derived
    psnr: float
    uniform_psnr: float         # the uniform grid's at equal vertices; at equal time the curve's at its time
    gain_db: float
    tg: float
    negative_pixels: int
    brightest_over_reference: float
    stopped_by: str
    twists: str = strategies.DEFAULT_TWIST_SOURCE   # lit or estimated (strategies.TWIST_SOURCES)

    @property
    def rules(self) -> tuple:
        return self.hanging, self.twist_limit, self.twists


@dataclass
class UniformRow:
    scene: str
    level: int
    vertices: int
    tg: float
    psnr: float
    negative_pixels: int
    brightest_over_reference: float


@dataclass
class SceneStudy:
    scene: str
    bands: int
    lights: int
    image: list
    levels: list
    uniform: list
    rows: list
    images: dict = field(default_factory=dict)

    def headroom(self, level: int) -> dict:
        """Per metric (default rules), its equal-vertex gain as a share of the oracle's at ``level``."""
        at = {r.metric: r.gain_db for r in self.rows if r.mode == "vertices" and r.level == level
              and r.rules == DEFAULT_RULES}
        oracle = at.get("oracle")
        if oracle is None or not oracle > 0:
            return {}
        return {m: g / oracle for m, g in at.items() if m != "oracle"}


def _at_width(scene, width: Optional[int]):
    if width is None or width >= scene.camera.width:
        return scene
    height = max(1, round(scene.camera.height * width / scene.camera.width))
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


class _Setup:
    """A scene's reference image, and each grid's image and its figures against it."""

    def __init__(self, scene, width: Optional[int], threads: int):
        self.scene = _at_width(scene, width)
        self.threads = threads
        self.plan = make_plan(self.scene, compare=True)
        self.kernels = lighting.KernelCalls()
        self.shader = render.Shader(self.scene, self.plan, self.kernels)
        self.hits = render.trace(self.scene)
        self.reference = simulate.reference_radiance(self.scene, self.plan, self.hits, self.kernels, self.shader, threads)
        self.display = self._display(self.reference)
        self.pixels = packed.pack_pixels(self.hits, self.scene, self.plan)
        # where the reference is this close to 0, SH ringing can make it negative: no pixel there counts
        self.ringing = 1e-3 * float(np.abs(self.reference).max())

    def _display(self, radiance):
        return render.tone_map(render.assemble(self.hits, radiance, self.scene), self.scene.camera.exposure)

    def builder(self, metric: str, hanging: str, twist_limit: str, twists: str):
        scene = dataclasses.replace(self.scene, grid=dataclasses.replace(self.scene.grid, metric=metric))
        return simulate._builder(scene, self.plan, self.kernels, None, self.threads, hits=self.hits, hanging=hanging,
                                 twist_limit=twist_limit, twists=twists)

    def measure(self, grid):
        """(PSNR, negative pixels, brightest over the reference's, display image, each pixel's leaf)."""
        rgb, leaves, _ = lookup.native_shade(packed.pack(grid), self.pixels, self.threads)
        display = self._display(rgb)
        negative = int(((rgb < 0) & (self.reference > self.ringing)).any(axis=1).sum())
        brightest = float(rgb.max() / self.reference.max()) if len(rgb) else 0.0
        return render.image_error(display, self.display, self.hits)["psnr"], negative, brightest, display, leaves


def _median_uniform(builder, level: int, repeats: int):
    grids = [builder.uniform(level) for _ in range(repeats)]
    return grids[0], float(np.median([g.stats.build_seconds for g in grids]))


def _curve_psnr(uniform: list, tg: float) -> Optional[float]:
    """The uniform curve's PSNR at build time ``tg``, interpolated in log time (None outside it)."""
    pts = sorted((u.tg, u.psnr) for u in uniform)
    for (t0, p0), (t1, p1) in zip(pts, pts[1:]):
        if t0 <= tg <= t1:
            w = (math.log(tg) - math.log(t0)) / (math.log(t1) - math.log(t0)) if t1 > t0 else 1.0
            return p0 + w * (p1 - p0)
    return None


def measure(scene, width: Optional[int] = WIDTH, metrics=METRICS, rules=RULES, threads: int = 0,
            repeats: int = REPEATS, images: Optional[Path] = None, progress=None) -> SceneStudy:
    """The study of one scene (module docstring)."""
    say = progress or (lambda text: None)
    s = _Setup(scene, width, threads)
    g = s.scene.grid
    levels = [n for n in (g.uniform_depth, g.uniform_depth + 1, g.uniform_depth + 2) if n <= g.max_depth]
    timed = sorted(set([max(g.uniform_depth - 1, 0)] + levels))
    base = s.builder(g.metric, *DEFAULT_RULES)
    uniform, pictures = [], {"reference": s.display}
    for n in timed:
        grid, tg = _median_uniform(base, n, repeats)
        psnr, negative, brightest, display, leaves = s.measure(grid)
        uniform.append(UniformRow(s.scene.name, n, grid.stats.lit_vertices, tg, psnr, negative, brightest))
        if n == levels[min(1, len(levels) - 1)]:
            pictures["uniform"] = (display, leaves, grid)
        say(f"{s.scene.name}: uniform level {n}: {grid.stats.lit_vertices} vertices, {tg:.3g} s, {psnr:.2f} dB")
    by_level = {u.level: u for u in uniform}
    rows = []

    def add(metric, rule, n, mode, grid, target_psnr):
        psnr, negative, brightest, display, leaves = s.measure(grid)
        hanging, twist, twists = rule
        rows.append(Row(s.scene.name, metric, hanging, twist, n, mode, grid.stats.lit_vertices, grid.stats.vertices,
                        psnr, target_psnr, psnr - target_psnr if target_psnr is not None else float("nan"),
                        grid.stats.build_seconds, negative, brightest, grid.stats.stopped_by, twists))
        say(f"{s.scene.name}: {metric} ({hanging}, {twist}, {twists} twists) level {n} at equal {mode}: "
            f"{psnr:.2f} dB ({rows[-1].gain_db:+.2f})")
        return display, leaves

    for metric in metrics:
        for rule in rules:
            default = rule == DEFAULT_RULES
            if not default and metric != g.metric:
                continue
            builder = s.builder(metric, *rule)
            for n in levels if default else levels[:2]:
                grid = builder.adaptive(0.0, by_level[n].vertices)
                shown = add(metric, rule, n, "vertices", grid, by_level[n].psnr)
                if default and metric == g.metric and n == levels[min(1, len(levels) - 1)]:
                    pictures["adaptive"] = (shown[0], shown[1], grid)
            timed_rule = default or (rule == TIMED_VARIANT and metric == g.metric)
            if timed_rule and not strategies.metric(metric).oracle:   # the oracle's time is not the method's
                for n in levels:
                    grid = builder.adaptive(0.0, g.max_vertices, by_level[n].tg)
                    add(metric, rule, n, "time", grid, _curve_psnr(uniform, grid.stats.build_seconds))
    files = write_pictures(Path(images) / s.scene.name, s, pictures) if images is not None else {}
    return SceneStudy(s.scene.name, s.plan.bands, len(s.scene.lights), [s.scene.camera.width, s.scene.camera.height],
                      levels, uniform, rows, files)


def write_pictures(folder: Path, s: _Setup, pictures: dict) -> dict:
    """The default metric's adaptive cells (coloured by depth) beside its error image and the uniform
    grid's, on one error scale."""
    folder.mkdir(parents=True, exist_ok=True)
    plt = render.pyplot()
    errors = {k: np.abs(pictures[k][0] - s.display).mean(axis=2) for k in ("uniform", "adaptive") if k in pictures}
    vmax = max((float(e.max()) for e in errors.values()), default=0.0)
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6), dpi=100)
    panels = [("reference", s.display)]
    if "adaptive" in pictures:
        display, leaves, grid = pictures["adaptive"]
        panels.append((f"adaptive cells by depth ({grid.stats.lit_vertices} lit vertices)",
                       render.cell_picture(s.hits, leaves, grid.leaf_level, s.scene.grid.max_depth)))
        panels.append(("|adaptive - reference|", render.heat_map(errors["adaptive"], vmax)))
    if "uniform" in pictures:
        panels.append(("|uniform - reference|", render.heat_map(errors["uniform"], vmax)))
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(np.clip(img, 0, 1), interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    for ax in axes[len(panels):]:
        ax.axis("off")
    fig.suptitle(f"{s.scene.name}: metric {s.scene.grid.metric}, errors on one scale (0..{vmax:.2g})", fontsize=10)
    fig.tight_layout()
    fig.savefig(folder / "cells.png", metadata={"Software": None})
    plt.close(fig)
    return {"cells": "cells.png", "error_scale_max": vmax}


def report(studies: list, width: Optional[int]) -> str:
    lines = ["# Error estimates for the adaptive grid: which places its vertices best", "",
             "Generated by `shh estimators` (derive/scene/studies/estimators.py). Images "
             f"{width or 'full'} pixels wide; occupancy from shading points; every grid built by the C++ builder. "
             "*Gain*: adaptive PSNR minus the uniform occupancy grid's with as many lit vertices (equal vertices), "
             "or minus the uniform curve's PSNR at the adaptive build's time, interpolated in log time (equal "
             f"time). Default rules: hanging vertices `{DEFAULT_RULES[0]}`, twist limiter `{DEFAULT_RULES[1]}`, "
             f"twists `{DEFAULT_RULES[2]}` (from each cell's corner gradients; `lit`: each vertex's from its Hessian). "
             "*Vertices* are lit vertices; the adaptive grids also store vertices derived from a coarser leaf "
             "for continuity across depths (JSON: `stored`). The oracle lights its 27 sample points per cell, "
             "so it has no equal-time figures.", ""]
    for st in studies:
        lines += [f"## `{st.scene}`", "", f"{st.lights:,} lights, L = {st.bands}, {st.image[0]}x{st.image[1]}.", "",
                  "| uniform level | lit vertices | Tg | PSNR (dB) |", "|---|---|---|---|"]
        lines += [f"| {u.level} | {u.vertices:,} | {u.tg * 1e3:.0f} ms | {u.psnr:.2f} |" for u in st.uniform]
        head = " | ".join(f"level {n}" for n in st.levels)
        lines += ["", f"Gain (dB) at equal lit vertices, then at equal time (default rules):", "",
                  f"| metric | {head} | {head} (time) |", "|---|" + "---|" * (2 * len(st.levels))]
        for metric in dict.fromkeys(r.metric for r in st.rows):
            cell = lambda mode, n: next((f"{r.gain_db:+.2f}" for r in st.rows if r.metric == metric and r.mode == mode
                                         and r.level == n and r.rules == DEFAULT_RULES
                                         and math.isfinite(r.gain_db)), "—")
            lines.append(f"| `{metric}` | " + " | ".join(cell("vertices", n) for n in st.levels) + " | " +
                         " | ".join(cell("time", n) for n in st.levels) + " |")
        variants = [r for r in st.rows if r.rules != DEFAULT_RULES]
        if variants:
            metric = variants[0].metric
            timed = [n for n in st.levels if any(r.mode == "time" and r.level == n and r.metric == metric
                                                 for r in st.rows)]
            lines += ["", f"The rules, with `{metric}`: gain (dB; negative pixels) at equal lit vertices, then at "
                          "equal time where measured:", "",
                      "| hanging | twist limiter | twists | " + " | ".join(f"level {n}" for n in st.levels[:2]) +
                      " | " + " | ".join(f"level {n} (time)" for n in timed) + " |",
                      "|---|---|---|" + "---|" * (len(st.levels[:2]) + len(timed))]
            for rule in RULES:
                cells = []
                for mode, ns in (("vertices", st.levels[:2]), ("time", timed)):
                    for n in ns:
                        r = next((r for r in st.rows if r.metric == metric and r.mode == mode and r.level == n
                                  and r.rules == rule and math.isfinite(r.gain_db)), None)
                        cells.append("—" if r is None else f"{r.gain_db:+.2f}; {r.negative_pixels}")
                lines.append(f"| {rule[0]} | {rule[1]} | {rule[2]} | " + " | ".join(cells) + " |")
        room = st.headroom(st.levels[min(1, len(st.levels) - 1)])
        if room:
            lines += ["", "Share of the oracle's equal-vertex gain at level "
                      f"{st.levels[min(1, len(st.levels) - 1)]}: " +
                      ", ".join(f"`{m}` {v:.0%}" for m, v in room.items()) + "."]
        negative = sum(r.negative_pixels for r in st.rows) + sum(u.negative_pixels for u in st.uniform)
        brightest = max([r.brightest_over_reference for r in st.rows] + [u.brightest_over_reference for u in st.uniform])
        lines += ["", f"Negative pixels over every grid of the scene: {negative}; the brightest pixel: "
                      f"{brightest:.3f}x the reference's."]
        if st.images:
            lines += ["", f"![{st.scene}: the adaptive cells by depth and the errors](estimators/{st.scene}/cells.png)"]
        lines.append("")
    return "\n".join(lines) + "\n"


def to_json(studies: list) -> str:
    out = []
    for st in studies:
        d = dataclasses.asdict(st)
        d["headroom"] = {str(n): st.headroom(n) for n in st.levels}
        out.append(finite_json(d))
    return json.dumps({"default_rules": list(DEFAULT_RULES), "scenes": out}, indent=2) + "\n"
