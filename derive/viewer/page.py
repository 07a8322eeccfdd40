"""The viewer's folder: a static page that shades a scene from its lighting grids in WebGL2.

:func:`write_page` builds the grids as ``shh scene`` does (the C++ builder; with both grids, the
equal-time comparison), and writes into one folder everything the page reads, so that any static
file server can host it:

======================  ==========================================================================
``index.html``          the page, ``viewer.js`` its script (``derive/viewer/static``, copied)
``scene.json``          camera, grid box, bands, exposure, receivers, lights, and the paths below
``scene.bin``           the triangle surfaces: float32 positions and normals, uint32 indices
``grids/*.shhgrid``     the grids (:mod:`derive.scene.grid.gridfile`): ``adaptive``, ``uniform``
``shaders/``            the emitted GLSL ES 3.00 value kernels and grid lookup of the scene's
                        bands (``shh_kernels.get_glsl_dir()/es``) and the viewer's own shaders
``images/``             what ``shh scene`` writes for the scene file's camera: the per-pixel
                        reference, each grid's image through the C++ lookup, and their errors
======================  ==========================================================================

The surfaces are what the ray caster hits (:mod:`derive.scene.render.render`): a plane as the
polygon the grid's box cuts from it (no pixel outside the box is shaded), a mesh as its
triangles with their vertex normals; spheres, receivers and lights, stay analytic (the page
ray-casts them), so that every pixel the page shades is the pixel ``shh scene`` shades.
"""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
import numpy as np

from ..conventions import band_tag
from ..scene.grid import gridfile, packed
from ..scene.run import simulate

STATIC = Path(__file__).resolve().parent / "static"
PAGE_FILES = ("index.html", "viewer.js")
SHADER_FILES = ("shade.vert", "shade.frag", "lines.vert", "lines.frag")
GRID_CHOICES = ("both", "adaptive", "uniform")


class ViewError(ValueError):
    """A page that cannot be written for this scene; the message says why."""


def glsl_es_dir() -> Path:
    """The emitted GLSL ES 3.00 files: ``es/`` in the runtime's GLSL folder (installed or checkout)."""
    import shh_kernels
    return Path(shh_kernels.get_glsl_dir()) / "es"


def _surfaces(scene) -> tuple[list, list, bytes]:
    """(surfaces, spheres, the binary buffer): each triangle surface's offsets into the buffer."""
    lo, hi = np.array(scene.grid.min, float), np.array(scene.grid.max, float)
    chunks, surfaces, spheres, offset = [], [], [], 0

    def put(array: np.ndarray) -> int:
        nonlocal offset
        data = np.ascontiguousarray(array).tobytes()
        data += b"\0" * (-len(data) % 16)
        chunks.append(data)
        start, offset = offset, offset + len(data)
        return start

    for k, rec in enumerate(scene.receivers):
        if rec.kind == "sphere":
            spheres.append(dict(name=rec.name, material=k, center=[float(v) for v in rec.center],
                                radius=float(rec.radius)))
            continue
        if rec.kind == "plane":
            polygon = rec.polygon(lo, hi)
            if len(polygon) < 3:
                continue   # the plane misses the box: nothing of it is shaded
            positions = polygon
            normals = np.tile(np.asarray(rec.normal, float), (len(polygon), 1))
            faces = np.array([[0, i, i + 1] for i in range(1, len(polygon) - 1)])
        elif rec.kind == "mesh":
            positions, normals, faces = rec.soup.vertices, rec.soup.vertex_normals, rec.soup.faces
        else:
            raise ViewError(f"receiver {rec.name!r}: the viewer draws planes, spheres and meshes, not {rec.kind!r}")
        surfaces.append(dict(name=rec.name, material=k, vertices=int(len(positions)), triangles=int(len(faces)),
                             positions=put(np.asarray(positions, np.float32)),
                             normals=put(np.asarray(normals, np.float32)),
                             indices=put(np.asarray(faces, np.uint32))))
    return surfaces, spheres, b"".join(chunks)


def write_page(scene, out, grid: str = "both", threads: int = 0, progress=None, equal_time: bool = True) -> dict:
    """Build ``scene``'s grids (``grid``: both, adaptive or uniform) and write the page to the
    folder ``out``; returns what ``scene.json`` says.  With both grids the adaptive one gets the
    uniform one's build time (``equal_time``), or its own tolerance and vertex limit."""
    if grid not in GRID_CHOICES:
        raise ViewError(f"--grid must be one of {', '.join(GRID_CHOICES)}, got {grid!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # the page compares with the per-pixel reference: the camera's image is always rendered
    outputs = dataclasses.replace(scene.outputs, image=True)
    settings = scene.grid if grid == "both" else dataclasses.replace(scene.grid, mode=grid)
    scene = dataclasses.replace(scene, outputs=outputs, grid=settings)
    result = simulate.run(scene, compare=grid == "both", images=out / "images", export_grid=out / "grids",
                          progress=progress, repeats=1, threads=threads, equal_time=equal_time)
    shaders = out / "shaders"
    shaders.mkdir(exist_ok=True)
    es = glsl_es_dir()
    kernel, lookup = f"shh_{band_tag(result.bands)}.glsl", f"shh_grid_{band_tag(result.bands)}.glsl"
    for name in (kernel, lookup):
        if not (es / name).is_file():
            raise ViewError(f"{es / name} is missing: the viewer needs the GLSL ES files `shh generate` emits")
        shutil.copyfile(es / name, shaders / name)
    for name in SHADER_FILES:
        shutil.copyfile(STATIC / name, shaders / name)
    for name in PAGE_FILES:
        shutil.copyfile(STATIC / name, out / name)
    surfaces, spheres, binary = _surfaces(scene)
    (out / "scene.bin").write_bytes(binary)
    cam = scene.camera
    grids = {kind: str(Path(path).relative_to(out)) for kind, path in result.grid_files.items()}
    description = dict(
        name=scene.name, bands=result.bands, exposure=float(cam.exposure), schemes=list(packed.SCHEMES),
        camera=dict(position=list(cam.position), target=list(cam.target), up=list(cam.up), fov=float(cam.fov),
                    width=int(cam.width), height=int(cam.height)),
        box=dict(lo=list(scene.grid.min), hi=list(scene.grid.max)),
        grids=grids, default_grid="adaptive" if "adaptive" in grids else next(iter(grids)),
        surfaces=surfaces, spheres=spheres,
        lights=[dict(center=list(l.center), radius=float(l.radius), radiance=list(l.radiance)) for l in scene.lights],
        shaders=dict(kernel=f"shaders/{kernel}", lookup=f"shaders/{lookup}"),
        images={name: f"images/{file}" for name, file in (result.images or {}).items() if isinstance(file, str)})
    (out / "scene.json").write_text(json.dumps(description, indent=1) + "\n")
    return description
