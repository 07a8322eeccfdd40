"""A scene's dense uniform-grid PSNR curve, and nothing adaptive: what a paper-class scene's lights
are calibrated by.

The paper-class scenes (Iwasaki & Dobashi 2025: L = 4, 1024x768, root lattice 1x1x1 so that level
N has 2^N cells per side) choose their lights' radius, distance band and count so that the dense
uniform grid (every cell of the box, ``grid.uniform_cells = "all"``) lands where the paper's does
at levels 3, 4 and 5.  :func:`dense_curve` measures that curve the way ``shh paper-table``
measures its uniform rows (derive/scene/studies/paper_table.py): the camera traced
(:func:`derive.scene.render.render.trace`), the exact per-pixel reference
(:func:`derive.scene.run.simulate.reference_radiance`, with the plan of ``make_plan(scene,
compare=True)``), the scene's grid builder (:func:`derive.scene.run.simulate._builder`) asked for
uniform grids only (``uniform(n, dense=...)``), each shaded by the C++ lookup
(:func:`derive.scene.grid.lookup.native_shade` on :func:`derive.scene.grid.packed.pack`), tone mapped and
compared over the shaded pixels (:func:`derive.scene.render.render.image_error`, display values, peak 1).
It never builds an adaptive grid nor evaluates a Hessian-level grid vertex, so a calibration
cannot see how the adaptive grid fares (``tests/test_calibration.py`` checks that).

``width`` renders a smaller image (the camera's width and height scaled alike, as
derive/scene/studies/stability.py does) for fast iteration; the figures in the scene files are at the
scene's own size.  From the shell::

    .venv/bin/python -m derive.scene.studies.calibration paper_regime_object [--width 256] [--levels 3,4,5]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time
from typing import Optional

from ..grid import lighting, lookup, packed
from ..render import render
from ..run import simulate
from ..run.planner import make_plan
from ..model.schema import load_scene


def at_width(scene, width: Optional[int]):
    """``scene`` with its camera ``width`` pixels wide at most (the height scaled alike)."""
    if width is None or width >= scene.camera.width:
        return scene
    height = max(1, round(scene.camera.height * width / scene.camera.width))
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


def dense_curve(scene, levels=(3, 4, 5), threads: int = 2, width: Optional[int] = None, dense: bool = True,
                progress=None) -> list[dict]:
    """The uniform grids of ``scene`` (a Scene, or a packaged name or path as ``shh scene`` takes
    it) at ``levels``, against the per-pixel reference: one dict per level with ``level``,
    ``cells`` (per axis), ``vertices``, ``build_seconds``, ``psnr``, ``rmse``, and the image's
    ``width``, ``height``, ``shaded_pixels`` and ``reference_seconds``.  ``dense`` builds every
    cell of the box (the paper's dense grid); False builds the occupancy grid, which gives the same
    image.  ``progress(row)`` is called after each level."""
    if isinstance(scene, (str, os.PathLike)):
        scene = load_scene(scene)
    scene = at_width(scene, width)
    plan = make_plan(scene, compare=True)
    kernels = lighting.KernelCalls()
    shader = render.Shader(scene, plan, kernels)
    hits = render.trace(scene)
    start = time.perf_counter()
    reference = simulate.reference_radiance(scene, plan, hits, kernels, shader, threads)
    reference_seconds = time.perf_counter() - start
    exposure = scene.camera.exposure
    reference_display = render.tone_map(render.assemble(hits, reference, scene), exposure)
    pixels = packed.pack_pixels(hits, scene, plan)
    builder = simulate._builder(scene, plan, kernels, None, threads)
    rows = []
    for n in levels:
        grid = builder.uniform(n, dense=dense)
        rgb, _, _ = lookup.native_shade(packed.pack(grid), pixels, threads)
        display = render.tone_map(render.assemble(hits, rgb, scene), exposure)
        error = render.image_error(display, reference_display, hits)
        row = {"scene": scene.name, "level": int(n), "cells": [int(r) * 2 ** int(n) for r in scene.grid.root],
               "dense": bool(dense), "vertices": int(grid.stats.vertices),
               "build_seconds": float(grid.stats.build_seconds), "psnr": float(error["psnr"]),
               "rmse": float(error["rmse"]), "width": scene.camera.width, "height": scene.camera.height,
               "shaded_pixels": int(len(hits.shaded)), "reference_seconds": reference_seconds,
               "lights": len(scene.lights)}
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derive.scene.studies.calibration",
                                     description="A scene's dense uniform-grid PSNR curve (no adaptive grid).")
    parser.add_argument("scenes", nargs="+", help="packaged scene names or scene file paths")
    parser.add_argument("--levels", default="3,4,5", help="comma-separated uniform levels (default 3,4,5)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--width", type=int, default=None, help="render at most this many pixels wide")
    parser.add_argument("--occupied", action="store_true", help="occupancy grids instead of dense ones (same image)")
    args = parser.parse_args(argv)
    levels = tuple(int(v) for v in args.levels.split(","))
    for spec in args.scenes:
        rows = dense_curve(spec, levels, args.threads, args.width, dense=not args.occupied)
        r0 = rows[0]
        print(f"{spec}: {r0['width']}x{r0['height']} ({r0['shaded_pixels']} shaded), {r0['lights']} lights, "
              f"reference {r0['reference_seconds']:.1f} s; " +
              ", ".join(f"N={r['level']}: {r['psnr']:.2f} dB ({r['vertices']} vertices, {r['build_seconds']:.2f} s)"
                        for r in rows), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
