"""The pictures of a scene run: PNG images, the comparison panel and the sweep plot (matplotlib).

* :func:`write_images`: ``<name>.png`` per picture (reference and grids),
  ``<grid>_error.png`` heat maps on one shared scale, ``<grid>_cells.png`` (colour = depth),
  and ``compare.png`` (the six-tile panel) when both grids are built;
* :func:`sweep_plot`: PSNR against construction time, one point per equal-time budget;
* :func:`finish_psnr_time_plot`: the axes every PSNR-against-time plot shares (also paper_table's).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import render


def write_images(folder: Path, pictures: dict, built: dict, leaves_of: dict, hits, scene) -> dict:
    """Write the pictures (name -> display image) and each grid's (``built``: name -> Grid,
    ``leaves_of``: name -> each pixel's leaf) error and cell images; returns name -> file
    name, with the error images' shared scale as ``error_scale_max``."""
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


def sweep_plot(path: Path, scene_name: str, sweep) -> None:
    """PSNR against construction time, uniform and adaptive, one point per budget
    (``sweep``: :class:`derive.scene.run.results.SweepPoint`)."""
    plt = render.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.6), dpi=100)
    for name, marker in (("uniform", "o-"), ("adaptive", "s-")):
        t = [getattr(point, name).statistics.build_seconds for point in sweep]
        q = [getattr(point, name).error.psnr for point in sweep]
        ax.plot(t, q, marker, label=f"{name} grid")
    for point in sweep:
        ax.annotate(f"d={point.uniform_depth}", (point.uniform.statistics.build_seconds, point.uniform.error.psnr),
                    textcoords="offset points", xytext=(4, -10), fontsize=8)
    finish_psnr_time_plot(fig, ax, path, f"{scene_name}: equal-time budgets", "grid construction time (s)")


def finish_psnr_time_plot(fig, ax, path, title: str, xlabel: str) -> None:
    """Log time axis, PSNR axis, title, grid and legend of a PSNR-against-build-time plot; saved
    to ``path`` (no software tag, so the bytes do not name the matplotlib version) and closed."""
    plt = render.pyplot()
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("PSNR against the reference (dB)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
