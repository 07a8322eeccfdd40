"""A lighting grid and the shaded pixels as flat buffers: what the emitted lookups read.

The C++ lookup (``generated/cpp/shh_grid_lookup.hpp``), the GLSL and HLSL ones
(``generated/{glsl,hlsl}/shh_grid_lNN.*``) and :func:`locate` here all read exactly these arrays:

* scalars ``lo``, ``hi`` (3 each), ``root`` (3 ints), ``max_depth`` D, ``bands`` L,
  ``scheme`` (the index into :data:`SCHEMES`) and ``stored_twists``; a shader reads them from
  two small buffers, :meth:`PackedGrid.header` (int32, the fields of :data:`HEADER`) and
  :meth:`PackedGrid.domain` (lo then hi);
* ``nodes`` (int32): entries 0 .. root_x*root_y*root_z - 1 are the root cells, cell (i, j, k)
  at i + root_x (j + root_y k).  An entry e >= 0 is an internal node whose 8 children are
  nodes[e .. e+8), child i + 2j + 4l (x fastest, :data:`derive.scene.grid.interpolation.CORNERS`);
  e == -1 (:data:`NO_CELL`): no kept cell there; e <= -2: leaf number -e - 2 (:func:`leaf_entry`),
  an index into ``leaf_corners`` and the grid's leaf arrays;
* ``leaf_corners`` (int32, (n, 8)): each leaf's vertices, corner order as above;
* ``values`` (V, 3, B), ``gradients`` (V, 3, B, 3; empty (0, 3, B, 3) for trilinear) and
  ``twists`` (V, 3, B, 3, [f_yz, f_xz, f_xy]; empty unless stored), B = L*L, float64 or float32.

Traversal (:func:`locate`, the reference of the emitted ones; it finds ``Grid.locate``'s leaf
in double precision): a point outside [lo, hi] is not located; else, with h_D = (hi - lo) /
root / 2^D, q = clamp(floor((p - lo) / h_D), 0, root 2^D - 1), the root cell is q >> D and each
level down takes the next bit of q on each axis (child bx + 2 by + 4 bz), until a leaf or -1.
A leaf found at level k has ijk = q >> (D - k), and the point's local coordinates are
t = clamp((p - lo - ijk h_k) / h_k, 0, 1), h_k = (hi - lo) / root / 2^k, as in ``Grid.interpolate``.
The same h, exactly: (p - lo) / h_k is (p - lo) / h_D scaled by a power of two, so its floor is
floor((p - lo) / h_D) >> (D - k).

Pixels (:func:`pack_pixels`): per shaded pixel position, normal and reflected direction
(``geometry``, (n, 9)) and a material index (``material``, int32, the receiver's index);
``materials`` ((M, 6 + 2 B)): albedo (3), specular (3), then the diffuse and the glossy factor
of every coefficient, zero beyond the material's own bands, so a lookup can sum over all B.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import interpolation, strategies
from .grid import _key

SCHEMES = tuple(strategies.SCHEMES)   # the ids: the registry's order
"""The scheme ids of the flat format: id = index here (the emitted lookups print this table)."""

HEADER = ("root_x", "root_y", "root_z", "max_depth", "bands", "scheme", "stored_twists")
"""The int32 header buffer of a shader, in this order."""

NO_CELL = -1
MATERIAL_FIXED = 6
"""A materials row: albedo (3), specular (3), then diffuse (B) and glossy (B)."""


def leaf_entry(leaf):
    """The node entry of leaf number ``leaf`` (and back: the same map)."""
    return -np.asarray(leaf) - 2


@dataclass(frozen=True)
class PackedGrid:
    lo: np.ndarray             # (3,) float64
    hi: np.ndarray             # (3,) float64
    root: tuple
    max_depth: int
    bands: int
    scheme: int                # index into SCHEMES
    stored_twists: bool
    nodes: np.ndarray          # int32
    leaf_corners: np.ndarray   # (n, 8) int32
    values: np.ndarray         # (V, 3, B)
    gradients: np.ndarray      # (V, 3, B, 3), or (0, 3, B, 3) for trilinear
    twists: np.ndarray         # (V, 3, B, 3) when stored_twists, else (0, 3, B, 3)

    @property
    def scheme_name(self) -> str:
        return SCHEMES[self.scheme]

    def header(self) -> np.ndarray:
        """The int32 buffer of :data:`HEADER`."""
        return np.array([*self.root, self.max_depth, self.bands, self.scheme, int(self.stored_twists)], np.int32)

    def domain(self, dtype=np.float64) -> np.ndarray:
        """lo then hi, (6,)."""
        return np.concatenate([self.lo, self.hi]).astype(dtype)


@dataclass(frozen=True)
class PackedPixels:
    geometry: np.ndarray       # (n, 9): position, normal, reflected
    material: np.ndarray       # (n,) int32: row of materials
    materials: np.ndarray      # (M, 6 + 2 B)

    def __len__(self) -> int:
        return len(self.material)


def _nodes(domain, level: np.ndarray, ijk: np.ndarray) -> np.ndarray:
    """The node table of the leaves (level, ijk), breadth first; a level's internal nodes in key order."""
    root = np.array(domain.root, np.int64)
    level = np.asarray(level, np.int64)
    ijk = np.asarray(ijk, np.int64)
    depth = int(level.max(initial=0))
    # the internal nodes of each level: the ancestors there of the deeper leaves, by key
    internal = []
    for m in range(depth):
        deeper = level > m
        cells = ijk[deeper] >> (level[deeper] - m)[:, None]
        keys, first = np.unique(_key(cells), return_index=True)
        internal.append((keys, cells[first]))
    n_roots = int(root.prod())
    starts, size = [], n_roots
    for keys, _ in internal:
        starts.append(size + 8 * np.arange(len(keys), dtype=np.int64))
        size += 8 * len(keys)
    if size >= 2 ** 31:
        raise ValueError(f"the grid's node table ({size} entries) exceeds int32")
    nodes = np.full(size, NO_CELL, np.int64)

    def entry(m: int, cells: np.ndarray) -> np.ndarray:
        if m == 0:
            return cells[:, 0] + root[0] * (cells[:, 1] + root[1] * cells[:, 2])
        keys, _ = internal[m - 1]
        parent = np.searchsorted(keys, _key(cells >> 1))
        return starts[m - 1][parent] + (cells & 1) @ np.array([1, 2, 4])

    for m in range(depth + 1):
        here = np.flatnonzero(level == m)
        nodes[entry(m, ijk[here])] = leaf_entry(here)
        if m < depth:
            nodes[entry(m, internal[m][1])] = starts[m]
    return nodes.astype(np.int32)


def pack(grid, dtype=np.float64) -> PackedGrid:
    """The flat form of ``grid`` (:class:`derive.scene.grid.grid.Grid`), its lighting as ``dtype``."""
    scheme = SCHEMES.index(strategies.scheme(grid.scheme).name)
    stored = grid.scheme == "hermite" and grid.twists is not None
    b = grid.bands * grid.bands
    empty = np.zeros((0, 3, b, 3), dtype)
    dom = grid.domain
    return PackedGrid(
        lo=np.asarray(dom.lo, np.float64).copy(), hi=np.asarray(dom.hi, np.float64).copy(),
        root=tuple(int(r) for r in dom.root), max_depth=int(dom.max_depth), bands=int(grid.bands),
        scheme=scheme, stored_twists=bool(stored),
        nodes=_nodes(dom, grid.leaf_level, grid.leaf_ijk),
        leaf_corners=np.ascontiguousarray(grid.leaf_corners, np.int32),
        values=np.ascontiguousarray(grid.values, dtype),
        gradients=empty if grid.scheme == "trilinear" else np.ascontiguousarray(grid.gradients, dtype),
        twists=np.ascontiguousarray(grid.twists, dtype) if stored else empty)


def locate(packed: PackedGrid, points: np.ndarray):
    """(leaf (P,), level (P,), ijk (P, 3)) of each point by the traversal rule (module
    docstring), in double; leaf -1 where none holds it (level and ijk are then 0)."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    depth, root = packed.max_depth, np.array(packed.root, np.int64)
    base = (packed.hi - packed.lo) / root.astype(np.float64)
    h_finest = base / 2.0 ** depth
    leaf = np.full(len(p), NO_CELL, np.int64)
    level = np.zeros(len(p), np.int64)
    ijk = np.zeros((len(p), 3), np.int64)
    rows = np.flatnonzero(np.all((p >= packed.lo) & (p <= packed.hi), axis=1))
    q = np.clip(np.floor((p[rows] - packed.lo) / h_finest).astype(np.int64), 0, (root << depth) - 1)
    r = q >> depth
    e = packed.nodes[r[:, 0] + root[0] * (r[:, 1] + root[1] * r[:, 2])].astype(np.int64)
    at = np.zeros(len(rows), np.int64)
    for k in range(1, depth + 1):
        down = np.flatnonzero(e >= 0)
        if not len(down):
            break
        bits = (q[down] >> (depth - k)) & 1
        e[down] = packed.nodes[e[down] + bits @ np.array([1, 2, 4])]
        at[down] = k
    found = e <= -2
    leaf[rows[found]] = leaf_entry(e[found])
    level[rows[found]] = at[found]
    ijk[rows[found]] = q[found] >> (depth - at[found])[:, None]
    return leaf, level, ijk


def local_coordinates(packed: PackedGrid, points: np.ndarray, level: np.ndarray, ijk: np.ndarray):
    """(t, h): the points' local coordinates in their cells (level, ijk) and the cells' sizes,
    the arithmetic of ``Grid.interpolate``."""
    base = (packed.hi - packed.lo) / np.array(packed.root, np.float64)
    h = base / np.power(2.0, np.asarray(level, np.float64))[:, None]
    lo = packed.lo + ijk * h
    return np.clip((np.asarray(points, np.float64) - lo) / h, 0.0, 1.0), h


def pack_pixels(hits, scene, plan, dtype=np.float64) -> PackedPixels:
    """The shaded pixels of ``hits`` (:func:`derive.scene.render.render.trace`) and one materials row
    per receiver of ``scene``, with the factors of ``plan`` (:mod:`derive.scene.run.planner`) at the
    lighting's B = plan.bands^2 coefficients."""
    geometry = np.concatenate([hits.position, hits.normal, hits.reflected], axis=1)
    return PackedPixels(np.ascontiguousarray(geometry, dtype), np.ascontiguousarray(hits.receiver, np.int32),
                        materials_table(scene, plan, dtype))


def materials_table(scene, plan, dtype=np.float64) -> np.ndarray:
    """One materials row per receiver of ``scene`` ((M, 6 + 2 B), the layout of the module
    docstring), with the band factors of ``plan`` at B = plan.bands^2 coefficients."""
    b = plan.bands * plan.bands
    rows = []
    for rec in scene.receivers:
        m = plan.materials[rec.name]
        row = np.zeros(MATERIAL_FIXED + 2 * b)
        row[0:3] = rec.material.albedo
        row[3:6] = rec.material.specular
        row[6:6 + len(m.diffuse)] = m.diffuse
        row[6 + b:6 + b + len(m.glossy)] = m.glossy
        rows.append(row)
    return np.ascontiguousarray(np.array(rows).reshape(len(rows), -1), dtype)
