"""What a receiver occupies inside a box, as primitives a grid builder tests its cells against.

Every receiver (:mod:`derive.scene.model.receivers`) says which part of its surface lies inside a box
as an :class:`Occupancy`: triangles (a plane's polygon clipped to the box, a mesh's triangles)
and sphere surfaces (centre, radius).  These two primitives are all a grid builder needs, in
NumPy here or in C++, to decide which cells to keep: :func:`cells_meeting`.

A cell meets a triangle when no separating axis parts them (the triangle's normal and the nine
cross products of box axes and triangle edges, after a bounding-box test), and a sphere's
surface when its nearest point is within the radius and its farthest corner beyond it; every
test is on closed sets with a slack of ``SLACK`` times the cell's size, so that a surface
passing exactly through cell faces keeps the cells on both sides.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

__all__ = ["Occupancy", "cells_meeting", "SLACK"]

# relative slack of every cell test: rounding in the cell boxes must not drop a touching surface
SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class Occupancy:
    """Triangles (k, 3 corners, 3) and spheres (k, 4: centre, radius), float64."""
    triangles: np.ndarray
    spheres: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "triangles", np.asarray(self.triangles, np.float64).reshape(-1, 3, 3))
        object.__setattr__(self, "spheres", np.asarray(self.spheres, np.float64).reshape(-1, 4))

    @classmethod
    def of_triangles(cls, triangles) -> Occupancy:
        return cls(triangles, np.zeros((0, 4)))

    @classmethod
    def of_spheres(cls, spheres) -> Occupancy:
        return cls(np.zeros((0, 3, 3)), spheres)

    @classmethod
    def merge(cls, parts: Iterable[Occupancy]) -> Occupancy:
        parts = list(parts)
        return cls(np.concatenate([p.triangles for p in parts] + [np.zeros((0, 3, 3))]),
                   np.concatenate([p.spheres for p in parts] + [np.zeros((0, 4))]))

    def __len__(self) -> int:
        return len(self.triangles) + len(self.spheres)


def cells_meeting(occupancy: Occupancy, lo: np.ndarray, hi: np.ndarray, chunk: int = 1 << 20,
                  lattice: tuple | None = None) -> np.ndarray:
    """bool (m,): the boxes lo..hi (m, 3) that meet a triangle or a sphere's surface of
    ``occupancy``.  Boxes tested against triangles must all be of one size on one lattice (as
    the grid asks, one level at a time); ``chunk`` bounds the (triangle, box) pairs held at once.
    ``lattice`` = (origin, cell size), each (3,), names that lattice exactly (a grid passes its
    domain's lo and the level's cell size, as the C++ builder computes them: the same arithmetic,
    the same cells); by default it is found from the boxes."""
    lo, hi = np.asarray(lo, np.float64).reshape(-1, 3), np.asarray(hi, np.float64).reshape(-1, 3)
    out = _spheres_meeting(occupancy.spheres, lo, hi)
    rest = np.flatnonzero(~out)
    if len(occupancy.triangles) and len(rest):
        out[rest] = _triangles_meeting(occupancy.triangles, lo[rest], hi[rest], chunk, lattice)
    return out


def _spheres_meeting(spheres: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    out = np.zeros(len(lo), bool)
    slack = SLACK * np.linalg.norm((hi - lo) / 2, axis=1)
    for c, radius in zip(spheres[:, :3], spheres[:, 3]):
        nearest = np.linalg.norm(np.clip(c, lo, hi) - c, axis=1)
        farthest = np.linalg.norm(np.maximum(np.abs(lo - c), np.abs(hi - c)), axis=1)
        out |= (nearest <= radius + slack) & (farthest >= radius - slack)
    return out


def _box_meets_triangle(centre, half, tri, normal, slack):
    """Separating-axis test of boxes (centre (n, 3), half extents (3,)) against triangles
    (n, 3, 3) whose bounding boxes they already meet: the triangle's normal and the nine cross
    products of box axes and triangle edges (Akenine-Moller), each with ``slack``."""
    v = tri - centre[:, None, :]
    reach = lambda axis: np.abs(axis) @ half + slack * np.linalg.norm(axis, axis=1)
    meets = np.abs(np.einsum("ij,ij->i", v[:, 0], normal)) <= reach(normal)
    for j in range(3):
        edge = v[:, (j + 1) % 3] - v[:, j]
        for i in range(3):
            axis = np.zeros_like(edge)                      # e_i x edge
            axis[:, (i + 1) % 3] = -edge[:, (i + 2) % 3]
            axis[:, (i + 2) % 3] = edge[:, (i + 1) % 3]
            p = np.einsum("ikj,ij->ik", v, axis)
            r = reach(axis)
            meets &= (p.min(axis=1) <= r) & (p.max(axis=1) >= -r)
    return meets


class _Lattice:
    """Boxes of one size h on one lattice: integer coordinates and a sorted key per box."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, lattice: tuple | None = None):
        if lattice is None:
            self.h = hi[0] - lo[0]
            self.origin = lo.min(axis=0)
        else:
            self.origin, self.h = (np.asarray(v, np.float64) for v in lattice)
        self.box = np.rint((lo - self.origin) / self.h).astype(np.int64)
        if not np.allclose(self.origin + self.box * self.h, lo, rtol=0, atol=1e-9 * np.abs(self.h).max()) \
                or not np.allclose(hi - lo, self.h, rtol=1e-9, atol=0):
            raise ValueError("cells_meeting: the boxes are not on one lattice of one cell size")
        self.bmin, self.bmax = self.box.min(axis=0), self.box.max(axis=0)
        span = self.bmax - self.bmin + 1
        self._stride = np.array([span[1] * span[2], span[2], 1])
        self.order = np.argsort(self.key(self.box))
        self.sorted_keys = self.key(self.box)[self.order]

    def key(self, cell: np.ndarray) -> np.ndarray:
        return ((cell - self.bmin) * self._stride).sum(axis=1)

    def find(self, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(found, box index) of lattice cells (n, 3) among the boxes."""
        key = self.key(cell)
        pos = np.minimum(np.searchsorted(self.sorted_keys, key), len(self.sorted_keys) - 1)
        return self.sorted_keys[pos] == key, self.order[pos]


def _candidate_pairs(lattice: _Lattice, tmin: np.ndarray, tmax: np.ndarray, live: np.ndarray,
                     chunk: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(triangle, box index) pairs whose lattice ranges meet, at most about ``chunk`` at a time.
    A triangle spans the lattice cells tmin..tmax; where those outnumber the boxes asked about,
    every box is looked at instead (a big polygon over a sparse set of boxes)."""
    m = len(lattice.box)
    counts = np.prod(tmax[live] - tmin[live] + 1, axis=1)
    wide = counts > m
    narrow, spread = live[~wide], live[wide]
    counts = counts[~wide]
    starts = np.concatenate([[0], np.cumsum(counts)])
    first = 0
    while first < len(narrow):                      # enumerate each triangle's lattice cells
        last = max(int(np.searchsorted(starts, starts[first] + chunk, side="right")) - 1, first + 1)
        sel, cnt = narrow[first:last], counts[first:last]
        tri_of = np.repeat(sel, cnt)
        local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        s = np.repeat(tmax[sel] - tmin[sel] + 1, cnt, axis=0)
        cell = np.repeat(tmin[sel], cnt, axis=0) + np.stack(
            [local // (s[:, 1] * s[:, 2]), (local // s[:, 2]) % s[:, 1], local % s[:, 2]], axis=1)
        found, index = lattice.find(cell)
        yield tri_of[found], index[found]
        first = last
    per_batch = max(1, chunk // max(m, 1))
    for start in range(0, len(spread), per_batch):  # test every box against each wide triangle
        sel = spread[start:start + per_batch]
        tri_of = np.repeat(sel, m)
        index = np.tile(np.arange(m), len(sel))
        cell = lattice.box[index]
        inside = np.all((cell >= tmin[tri_of]) & (cell <= tmax[tri_of]), axis=1)
        yield tri_of[inside], index[inside]


def _triangles_meeting(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, chunk: int,
                       lattice_of: tuple | None = None) -> np.ndarray:
    """bool (m,): the boxes (one lattice) that meet a triangle (closed sets, relative slack
    ``SLACK``): candidate pairs from the triangles' bounding boxes, then the separating-axis test."""
    out = np.zeros(len(lo), bool)
    if not len(lo) or not len(tri):
        return out
    lattice = _Lattice(lo, hi, lattice_of)
    h, origin = lattice.h, lattice.origin
    slack = SLACK * np.linalg.norm(h)
    tmin = np.floor((tri.min(axis=1) - slack - origin) / h).astype(np.int64)
    tmax = np.floor((tri.max(axis=1) + slack - origin) / h).astype(np.int64)
    tmin, tmax = np.maximum(tmin, lattice.bmin), np.minimum(tmax, lattice.bmax)
    live = np.flatnonzero(np.all(tmin <= tmax, axis=1))
    if not len(live):
        return out
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    for tri_of, index in _candidate_pairs(lattice, tmin, tmax, live, chunk):
        centre = origin + (lattice.box[index] + 0.5) * h
        meets = _box_meets_triangle(centre, h / 2, tri[tri_of], normal[tri_of], slack)
        out[index[meets]] = True
    return out


# --- occupancy from shading points (the paper's) ------------------------------------------------------

def _spread_bits(v: np.ndarray) -> np.ndarray:
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton(q: np.ndarray) -> np.ndarray:
    """Morton codes of lattice coordinates (n, 3), each < 2^21: bits interleaved x, y, z from the lowest,
    so that the finest cells inside any coarser cell are one contiguous range of codes."""
    q = np.asarray(q, np.int64)
    return _spread_bits(q[..., 0]) | (_spread_bits(q[..., 1]) << np.uint64(1)) | (_spread_bits(q[..., 2]) << np.uint64(2))


@dataclass(frozen=True, eq=False)
class ShadingPoints:
    """The cells that hold a shading point (the camera's first hit of a pixel): the paper's occupancy.

    ``codes``: the sorted Morton codes of the finest cells of a grid's lattice that hold a point (box
    ``lo``, root cells ``root``, depth ``max_depth``); a point within SLACK of the finest step of a cell
    face counts in the cells on both sides, as a surface through a face does, so that a lookup that
    rounds it either way finds a kept leaf. The C++ builder bins them the same way (Builder::bin_points)."""
    codes: np.ndarray
    max_depth: int

    @classmethod
    def bin(cls, points: np.ndarray, lo: np.ndarray, hi: np.ndarray, root, max_depth: int) -> "ShadingPoints":
        points = np.asarray(points, np.float64).reshape(-1, 3)
        limit = np.array(root, np.int64) << max_depth
        step = (np.asarray(hi, float) - np.asarray(lo, float)) / np.array(root, float) / 2.0 ** max_depth
        u = (points - lo) / step
        slack = SLACK * np.maximum(1.0, np.abs(u))
        inside = np.all((u >= -slack) & (u <= limit + slack), axis=1)
        first = np.maximum(0, np.floor(u - slack).astype(np.int64))[inside]
        last = np.minimum(limit - 1, np.floor(u + slack).astype(np.int64))[inside]
        codes = []
        for octant in np.array([[k & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)]):
            q = np.minimum(first + octant, last)   # the 1 or 2 cells per axis, each combination
            codes.append(morton(q))
        return cls(np.unique(np.concatenate(codes)) if codes else np.zeros(0, np.uint64), int(max_depth))

    def cells_holding(self, level: int, ijk: np.ndarray) -> np.ndarray:
        """bool (n,): the cells (level, ijk (n, 3)) that hold a shading point."""
        shift = np.uint64(3 * (self.max_depth - level))
        first = morton(ijk) << shift
        end = first + (np.uint64(1) << shift)
        at = np.searchsorted(self.codes, first)
        return (at < len(self.codes)) & (self.codes[np.minimum(at, max(len(self.codes) - 1, 0))] < end) \
            if len(self.codes) else np.zeros(len(ijk), bool)
