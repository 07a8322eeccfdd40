"""The grid file (``.shhgrid``): a packed lighting grid that another renderer can load.

One file, laid out like glTF's binary container so that a browser can map its arrays without
copying: a 16-byte preamble, a JSON header, then the arrays, each little-endian and aligned to
16 bytes from the start of the file (a ``Float64Array`` over the file's ``ArrayBuffer`` needs 8).

======  ======  ============================================================================
offset  bytes   content
======  ======  ============================================================================
0       8       magic ``b"SHHGRID\\n"``
8       4       format version, uint32 little-endian (:data:`VERSION`)
12      4       J, the JSON header's length in bytes, uint32 little-endian (a multiple of 16)
16      J       the header, UTF-8 JSON, padded with spaces
16 + J  ...     the arrays, at ``16 + J + offset`` each
======  ======  ============================================================================

The header (every key always present unless marked optional):

* ``format`` ``"shh-grid"``, ``version``, ``convention`` (the SH basis and flat index, in words),
  ``channels`` ``"rgb"``;
* ``bands`` L (B = L*L coefficients per channel), ``scheme`` (``trilinear``, ``taylor_blend``,
  ``hermite``: :mod:`derive.scene.grid.interpolation`), ``stored_twists``;
* ``domain``: ``lo``, ``hi`` (3 floats each), ``root`` (root cells per axis), ``max_depth`` D;
* ``kind`` (``adaptive`` or ``uniform``), ``scene`` (its name; optional, may be null);
* ``materials`` (optional): one entry per receiver, ``name``, ``albedo``, ``specular``;
* ``arrays``: per array name, ``dtype`` (numpy's spelling: ``<i4``, ``<f4``, ``<f8``), ``shape``,
  ``offset`` (from the end of the header) and ``bytes``.

The arrays, with the meaning of :mod:`derive.scene.grid.packed` (its docstring gives the traversal):

* ``nodes`` (int32): the octree, root cells first; e >= 0 internal (children at e .. e+8),
  -1 no kept cell, e <= -2 leaf number -e - 2;
* ``leaf_corners`` (int32, (n, 8)): each leaf's vertices, x fastest;
* ``leaf_level`` (int32, (n,)) and ``leaf_ijk`` (int32, (n, 3)): each leaf's depth and its cell
  at that depth (what an overlay of the leaves draws; the traversal does not need them);
* ``values`` ((V, 3, B)), ``gradients`` ((V, 3, B, 3), (0, 3, B, 3) for trilinear) and ``twists``
  ((V, 3, B, 3) as [f_yz, f_xz, f_xy], (0, 3, B, 3) unless stored): float32 or float64;
* ``materials`` (optional, (M, 6 + 2 B), the lighting's dtype): per receiver albedo (3),
  specular (3), then the diffuse and the glossy factor of every coefficient, zero beyond the
  material's bands: the band weights of the shading (:func:`packed.materials_table`).

:func:`write_grid` writes one, :func:`read_grid` reads it back and checks every field, raising
:class:`GridFileError` that names what is wrong.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from . import packed as packed_grid

MAGIC = b"SHHGRID\n"
VERSION = 1
ALIGN = 16
PREAMBLE = struct.Struct("<8sII")   # magic, version, header length
CONVENTION = ("orthonormal real SH, Condon-Shortley phase included (Y_1^1 = -0.4886 x); "
              "index i = l*(l+1) + m")
"""The basis of every lighting grid ``shh scene`` builds (its kernels' default phase)."""

LIGHTING_DTYPES = ("<f4", "<f8")
KINDS = ("adaptive", "uniform")


class GridFileError(ValueError):
    """A grid file that cannot be read, or a grid that cannot be written; the message says why."""


@dataclass(frozen=True)
class GridFile:
    """What a grid file holds: the packed grid, the leaves' depths and cells, and the shading."""
    grid: packed_grid.PackedGrid
    leaf_level: np.ndarray                    # (n,) int32
    leaf_ijk: np.ndarray                      # (n, 3) int32
    kind: str
    scene: Optional[str] = None
    materials: Optional[np.ndarray] = None    # (M, 6 + 2 B) or None
    material_names: tuple = ()
    header: dict = field(default_factory=dict, compare=False)


def from_grid(grid, kind: str, scene=None, plan=None, dtype=np.float32) -> GridFile:
    """The file's content for ``grid`` (:class:`derive.scene.grid.grid.Grid`), its lighting as
    ``dtype``; with ``scene`` its name, and with its ``plan`` (:mod:`derive.scene.run.planner`) its
    materials' band weights (:func:`packed.materials_table`)."""
    if kind not in KINDS:
        raise GridFileError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if plan is not None and scene is None:
        raise GridFileError("materials need their scene (the plan's receivers)")
    if plan is not None and plan.bands != grid.bands:
        raise GridFileError(f"the plan shades {plan.bands} bands, the grid holds {grid.bands}")
    materials = None if plan is None else packed_grid.materials_table(scene, plan, dtype)
    return GridFile(grid=packed_grid.pack(grid, dtype),
                    leaf_level=np.ascontiguousarray(grid.leaf_level, np.int32),
                    leaf_ijk=np.ascontiguousarray(grid.leaf_ijk, np.int32),
                    kind=kind, scene=None if scene is None else scene.name, materials=materials,
                    material_names=() if plan is None else tuple(r.name for r in scene.receivers))


def _arrays(content: GridFile) -> dict:
    g = content.grid
    arrays = dict(nodes=g.nodes, leaf_corners=g.leaf_corners, leaf_level=content.leaf_level,
                  leaf_ijk=content.leaf_ijk, values=g.values, gradients=g.gradients, twists=g.twists)
    if content.materials is not None:
        arrays["materials"] = content.materials
    return arrays


def _header(content: GridFile, directory: dict) -> dict:
    g = content.grid
    header = dict(format="shh-grid", version=VERSION, convention=CONVENTION, channels="rgb",
                  bands=int(g.bands), scheme=g.scheme_name, stored_twists=bool(g.stored_twists),
                  domain=dict(lo=[float(v) for v in g.lo], hi=[float(v) for v in g.hi],
                              root=[int(r) for r in g.root], max_depth=int(g.max_depth)),
                  kind=content.kind, scene=content.scene)
    if content.materials is not None:
        rows = content.materials
        header["materials"] = [dict(name=name, albedo=[float(v) for v in rows[k, 0:3]],
                                    specular=[float(v) for v in rows[k, 3:6]])
                               for k, name in enumerate(content.material_names)]
    header["arrays"] = directory
    return header


def write_grid(path, content: GridFile) -> Path:
    """Write ``content`` to ``path`` (the parent folder must exist); the same content gives the
    same bytes."""
    lighting = content.grid.values.dtype.str
    if lighting not in LIGHTING_DTYPES:
        raise GridFileError(f"the lighting must be float32 or float64, got {content.grid.values.dtype}")
    directory, chunks, offset = {}, [], 0
    for name, array in _arrays(content).items():
        data = np.ascontiguousarray(array, array.dtype.newbyteorder("<")).tobytes()
        directory[name] = dict(dtype=array.dtype.newbyteorder("<").str, shape=[int(s) for s in array.shape],
                               offset=offset, bytes=len(data))
        pad = -len(data) % ALIGN
        chunks.append(data + b"\0" * pad)
        offset += len(data) + pad
    text = json.dumps(_header(content, directory), indent=1, sort_keys=True).encode("utf-8")
    text += b" " * (-(PREAMBLE.size + len(text)) % ALIGN)
    path = Path(path)
    with open(path, "wb") as out:
        out.write(PREAMBLE.pack(MAGIC, VERSION, len(text)))
        out.write(text)
        for chunk in chunks:
            out.write(chunk)
    return path


def _expect(condition: bool, path, what: str) -> None:
    if not condition:
        raise GridFileError(f"{path}: {what}")


def read_grid(path) -> GridFile:
    """The grid file at ``path``, every field checked (:class:`GridFileError` names the first fault)."""
    raw = Path(path).read_bytes()
    _expect(len(raw) >= PREAMBLE.size and raw[:8] == MAGIC, path, "not a grid file (no SHHGRID magic)")
    _, version, length = PREAMBLE.unpack_from(raw)
    _expect(version == VERSION, path, f"format version {version}; this reader knows {VERSION}")
    _expect(PREAMBLE.size + length <= len(raw), path, f"the header's length {length} runs past the file's end")
    try:
        header = json.loads(raw[PREAMBLE.size:PREAMBLE.size + length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GridFileError(f"{path}: the header is not JSON ({exc})") from None
    _expect(isinstance(header, dict) and header.get("format") == "shh-grid", path, "the header's format is not shh-grid")
    for key in ("bands", "scheme", "stored_twists", "domain", "kind", "arrays"):
        _expect(key in header, path, f"the header lacks {key!r}")
    bands, scheme = header["bands"], header["scheme"]
    _expect(isinstance(bands, int) and bands >= 1, path, f"bands must be an integer >= 1, got {bands!r}")
    _expect(scheme in packed_grid.SCHEMES, path, f"scheme {scheme!r} is not one of {', '.join(packed_grid.SCHEMES)}")
    _expect(header["kind"] in KINDS, path, f"kind {header['kind']!r} is not one of {', '.join(KINDS)}")
    domain = header["domain"]
    for key, size in (("lo", 3), ("hi", 3), ("root", 3)):
        _expect(isinstance(domain.get(key), list) and len(domain[key]) == size, path, f"domain.{key} must list {size} numbers")
    lo, hi = np.array(domain["lo"], np.float64), np.array(domain["hi"], np.float64)
    _expect(bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)), path,
            "domain: lo and hi must be finite with lo < hi on every axis")
    root = tuple(domain["root"])
    _expect(all(isinstance(r, int) and r >= 1 for r in root), path, "domain.root must be integers >= 1")
    depth = domain.get("max_depth")
    _expect(isinstance(depth, int) and depth >= 0, path, "domain.max_depth must be an integer >= 0")

    body = PREAMBLE.size + length
    arrays = {}
    for name, entry in header["arrays"].items():
        dtype, shape = np.dtype(entry["dtype"]), tuple(entry["shape"])
        start, size = body + int(entry["offset"]), int(entry["bytes"])
        _expect(size == dtype.itemsize * int(np.prod(shape)), path, f"array {name}: {size} bytes for shape {shape}")
        _expect(start + size <= len(raw), path, f"array {name} runs past the file's end")
        arrays[name] = np.frombuffer(raw, dtype, int(np.prod(shape)), start).reshape(shape).astype(dtype.newbyteorder("="))
    required = ("nodes", "leaf_corners", "leaf_level", "leaf_ijk", "values", "gradients", "twists")
    for name in required:
        _expect(name in arrays, path, f"the array {name!r} is missing")
    b = bands * bands
    values = arrays["values"]
    _expect(values.dtype.str in ("<f4", "<f8") and values.ndim == 3 and values.shape[1:] == (3, b), path,
            f"values must be float32 or float64 of shape (V, 3, {b}), got {values.dtype} {values.shape}")
    n = arrays["leaf_corners"].shape[0]
    _expect(arrays["leaf_corners"].shape == (n, 8), path, "leaf_corners must have shape (n, 8)")
    _expect(arrays["leaf_level"].shape == (n,) and arrays["leaf_ijk"].shape == (n, 3), path,
            "leaf_level and leaf_ijk must have one row per leaf")
    vertices = values.shape[0]
    _expect(n == 0 or (arrays["leaf_corners"].min() >= 0 and arrays["leaf_corners"].max() < vertices), path,
            "leaf_corners index vertices that values does not hold")
    for name in ("gradients", "twists"):
        a = arrays[name]
        _expect(a.dtype == values.dtype and a.ndim == 4 and a.shape[0] in (0, vertices) and a.shape[1:] == (3, b, 3),
                path, f"{name} must be (0 or V, 3, {b}, 3) in the values' dtype, got {a.dtype} {a.shape}")
    _expect((arrays["gradients"].shape[0] == 0) == (scheme == "trilinear"), path,
            "gradients must be stored exactly when the scheme is not trilinear")
    _expect((arrays["twists"].shape[0] > 0) == bool(header["stored_twists"]), path,
            "twists must be stored exactly when stored_twists is true")
    nodes = arrays["nodes"]
    _expect(nodes.ndim == 1 and len(nodes) >= int(np.prod(root)), path, "nodes must hold at least the root cells")
    _expect(bool(np.all((nodes >= packed_grid.NO_CELL) | (packed_grid.leaf_entry(nodes) < n)))
            and bool(np.all(nodes[nodes >= 0] + 8 <= len(nodes))), path, "nodes point outside the node table or the leaves")
    grid = packed_grid.PackedGrid(lo=lo, hi=hi, root=root, max_depth=depth, bands=bands,
                                  scheme=packed_grid.SCHEMES.index(scheme),
                                  stored_twists=bool(header["stored_twists"]), nodes=nodes,
                                  leaf_corners=arrays["leaf_corners"], values=values,
                                  gradients=arrays["gradients"], twists=arrays["twists"])
    materials = arrays.get("materials")
    names = tuple(m["name"] for m in header.get("materials", ()))
    if materials is not None:
        _expect(materials.ndim == 2 and materials.shape[1] == packed_grid.MATERIAL_FIXED + 2 * b
                and len(names) == materials.shape[0], path,
                f"materials must be (M, {packed_grid.MATERIAL_FIXED + 2 * b}) with one named entry per row")
    return GridFile(grid=grid, leaf_level=arrays["leaf_level"], leaf_ijk=arrays["leaf_ijk"], kind=header["kind"],
                    scene=header.get("scene"), materials=materials, material_names=names, header=header)
