"""The viewer's frame time: pages written by ``shh view --out`` opened in headless Chromium, each grid
drawn at the scene file's camera, the median of a number of frames (``window.shh.measure``: a
frame's draw calls until a one-pixel read returns, so the GPU's or SwiftShader's work is in it).

``shh view-timing DIR ... --out paper_checks/viewer.md`` (``make viewer``, part of ``make
reproduce``) writes the report beside Tr, the C++ lookup's time for the same pixels.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from . import serve

PAPER_FRAME_MS = "48–88 ms"
"""The paper's frame times (its Table 1), on a 10-core CPU."""


@dataclass
class FrameTime:
    scene: str
    grid: str
    width: int
    height: int
    bands: int
    lights: int
    frames: int
    median_ms: float
    first_ms: float      # the page's first frame: the grid's textures' first use included
    renderer: str        # WebGL's RENDERER (unmasked where the browser says it)
    psnr_vs_cpp: Optional[float] = None   # dB, the canvas against images/<grid>.png (the C++ lookup), both 8-bit


def measure(folder, frames: int = 5, screenshot=None, seconds: float = 3600.0) -> list[FrameTime]:
    """Each grid of the page in ``folder``: its frame time; with ``screenshot`` (a path), the
    canvas of the page's default grid is written there as PNG."""
    scene = json.loads((Path(folder) / "scene.json").read_text())
    cam = scene["camera"]
    rows = []
    with serve.serving(folder) as url, serve.Browser(cam["width"] + 600, cam["height"] + 200) as browser:
        for grid in scene["grids"]:
            state = browser.open(f"{url}?grid={grid}", seconds)
            if state.get("error"):
                raise serve.BrowserError(f"{folder}: {state['error']}")
            first = float(state["frameMs"])
            canvas = browser.canvas_png()
            if screenshot is not None and grid == scene["default_grid"]:
                Path(screenshot).write_bytes(canvas)
            cpp = Path(folder) / scene["images"].get(grid, "missing")
            psnr = _psnr(canvas, cpp.read_bytes()) if cpp.is_file() else None
            browser.run(f"window.shh.measure({int(frames)});")
            median = float(browser.poll("window.shh.measured", seconds))
            rows.append(FrameTime(scene["name"], grid, cam["width"], cam["height"], scene["bands"],
                                  len(scene["lights"]), frames, median, first, browser.run("return window.shh.renderer;"),
                                  psnr))
    return rows


def _psnr(a: bytes, b: bytes) -> float:
    import io

    import matplotlib.image
    x, y = (matplotlib.image.imread(io.BytesIO(data), format="png")[..., :3].astype(np.float64) for data in (a, b))
    return float(10 * np.log10(1 / np.mean((x - y) ** 2)))


def report(rows: list[FrameTime]) -> str:
    lines = ["# The viewer's frame time (`shh view`, headless Chromium)", "",
             "Each page written by `shh view SCENE --out DIR`, opened in headless Chromium at the scene file's "
             "camera; per grid, the median of the frames measured (draw calls until a one-pixel read returns) "
             "and the first frame, and the canvas against the C++ lookup's image of the same grid (`images/<grid>.png`, "
             "both 8-bit). Software rendering here: Chromium's WebGL2 on SwiftShader, on the machine's "
             f"CPU cores. The paper renders {PAPER_FRAME_MS} per frame on a 10-core CPU.", "",
             "| scene | grid | pixels | bands | lights | frame (median) | first frame | frames | canvas vs C++ | renderer |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.scene} | {r.grid} | {r.width}×{r.height} | {r.bands} | {r.lights:,} | "
                     f"{r.median_ms:.0f} ms | {r.first_ms:.0f} ms | {r.frames} | "
                     f"{'-' if r.psnr_vs_cpp is None else f'{r.psnr_vs_cpp:.1f} dB'} | {r.renderer} |")
    return "\n".join(lines) + "\n"


def to_json(rows: list[FrameTime]) -> str:
    return json.dumps([asdict(r) for r in rows], indent=1) + "\n"
