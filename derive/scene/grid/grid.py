"""SH lighting grids: uniform, and adaptive (octree) by a Hessian-based error estimate.

Vertices store the RGB SH coefficients L (3, B) and their spatial gradients (3, B, 3).
Inside a cell, a point p takes the trilinear blend of the corners' first-order Taylor
expansions (gradient-based interpolation):

    L(p) = sum_v w_v(p) [L_v + grad L_v . (p - v)],   w_v = prod_a (t_a or 1 - t_a).

For a quadratic field with Hessian H this is exact up to

    L(p) - f(p) = -1/2 sum_v w_v (p - v)^T H (p - v) = -1/2 sum_a H_aa h_a^2 t_a (1 - t_a)

(the mixed terms cancel: sum over the two corners of an axis of w (p - v)_a is 0), so the
leading error in a cell of size h is at most  1/8 sum_a |H_aa| h_a^2,  the estimate used
here with the largest corner value of |H_aa|.  (Plain trilinear interpolation of values has
the same leading term with the opposite sign; gradients pay off beyond leading order.)
For shading, the per-coefficient estimate is weighted band by band with the scene's shading
weights W_cl, |sum_m dL_lm Y_lm| <= sqrt((2l+1)/(4 pi)) |dL_l.|:

    estimate = max_c 1/8 sum_a h_a^2 max_v sum_l W_cl sqrt((2l+1)/(4 pi)) |H_aa,l.,c|_2.

Other schemes (derive/scene/grid/interpolation.py) use the same corners: plain trilinear, and
tricubic Hermite, which in an adaptive grid also reads the twists each vertex stores from its
Hessian.  For those two, :func:`constrain_hanging_vertices` makes the adaptive grid continuous
across leaves of different depth.

Only cells that meet a receiver surface are kept: no other cell is ever shaded.  The
adaptive grid starts from the root cells and splits the leaves with the largest estimate
until every estimate is below the tolerance, or the vertex or time budget is spent, or the
maximum depth is reached.  The uniform grid splits every kept cell to a fixed depth and needs
no Hessian at all.  Schemes and metrics are named strategies (:mod:`derive.scene.grid.strategies`).

Near lights (the paper's regime: many small lights close to geometry), two rules keep a grid
bounded (measured, paper_checks/stability.md):

* guard shells (:mod:`derive.scene.grid.lighting`): a vertex samples a light no closer than
  min(clearance, max(1.25 r, support)), the light as seen from that distance in the actual
  direction, the support the diagonal of the coarsest cell using the vertex: no vertex holds more
  of a light than a receiver, or the cells that use it, can see;
* the slope limiter (:func:`limit_slopes`): where a cell cannot resolve the falloff, a vertex's
  derivative data are scaled down to the bound under which its scheme stays positive.

:class:`GridBuilder` is the NumPy form of the C++ builder (generated/cpp/shh_grid.hpp), which
``shh scene`` runs (:mod:`derive.scene.grid.native_grid`); this one is its test oracle at small sizes.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ...conventions import Level
from . import interpolation, lighting, strategies
from ..geometry import occupancy

CORNERS = interpolation.CORNERS   # the 8 corners of a cell, x fastest
_KEY_BITS = 21


def _key(coords: np.ndarray) -> np.ndarray:
    c = coords.astype(np.int64)
    return (c[..., 0] << (2 * _KEY_BITS)) | (c[..., 1] << _KEY_BITS) | c[..., 2]


@dataclass(frozen=True)
class GridDomain:
    lo: np.ndarray           # (3,)
    hi: np.ndarray           # (3,)
    root: tuple              # root cells per axis
    max_depth: int

    def cell_size(self, level) -> np.ndarray:
        """(3,) for a scalar level, (n, 3) for an array of levels."""
        base = (self.hi - self.lo) / np.array(self.root, float)
        return base / np.power(2.0, np.asarray(level, float))[..., None]

    def check(self) -> None:
        if max(self.root) << self.max_depth >= 1 << _KEY_BITS:
            raise ValueError(f"grid root {self.root} at depth {self.max_depth} exceeds the vertex lattice "
                             f"(2^{_KEY_BITS} per axis)")


@dataclass
class GridStats:
    vertices: int                # stored: lit vertices some leaf uses, and derived ones (subdivide)
    evaluated_vertices: int      # lit during the build (used or not; the vertex budget counts the used ones)
    leaves: int
    depth_histogram: dict
    bytes: int
    build_seconds: float
    max_estimate: float
    evaluated_pairs: int
    skipped_pairs: int
    stopped_by: str
    constrained_vertices: int = 0   # hanging vertices set from a coarser leaf (constrain_hanging_vertices)
    limited_vertices: int = 0       # vertices whose derivative data the slope limiter scaled (limit_slopes)
    lighting_seconds: float = 0.0   # of build_seconds, in the lighting kernel
    occupancy_seconds: float = 0.0  # of build_seconds, in the cells' receiver tests (C++ builder)
    finish_seconds: float = 0.0     # of build_seconds, in the limiter, the constraints and the grid's arrays
    builder: str = "numpy"          # "numpy" (derive.scene.grid.grid, the oracle) or "cpp" (shh_grid.hpp)
    lit_vertices: int = 0           # of vertices, those lit (the rest: derived from a coarser leaf, subdivide)
    derived_vertices: int = 0       # stored vertices set from a coarser leaf's interpolant, not lit
    real_leaves: int = 0            # leaves of the refinement (the rest of ``leaves``: virtual, for lookup only)
    oracle_pairs: int = 0           # light-point pairs the oracle metric lit at its sample points
    passes: int = 0                 # refinement passes
    estimate_seconds: float = 0.0   # of build_seconds, in the cells' estimates
    time_budget: Optional[float] = None   # the budget the build was given (seconds), if any

    @property
    def lit_unused(self) -> int:
        """Vertices lit during the build that no leaf uses (corners of split cells whose octant holds
        no receiver): the work the build could not avoid doing for the estimates."""
        return self.evaluated_vertices - self.lit_vertices


@dataclass
class Grid:
    """A built grid: vertices (with lighting) and leaf cells (with their corners)."""
    domain: GridDomain
    bands: int
    positions: np.ndarray                # (V, 3)
    values: np.ndarray                   # (V, 3, B)
    gradients: np.ndarray                # (V, 3, B, 3)
    leaf_level: np.ndarray               # (n,)
    leaf_ijk: np.ndarray                 # (n, 3) in the leaf's level
    leaf_corners: np.ndarray             # (n, 8) vertex indices
    leaf_estimate: Optional[np.ndarray]  # (n,) or None (uniform)
    stats: GridStats = field(default=None)
    scheme: str = strategies.DEFAULT_SCHEME   # the interpolation scheme interpolate() uses unless told
    twists: Optional[np.ndarray] = None  # (V, 3, B, 3) [f_yz, f_xz, f_xy]: hermite grids built with Hessians
    constrained: Optional[np.ndarray] = None   # the hanging vertices set from a coarser leaf (the C++ builder says)

    def storage_bytes(self) -> int:
        """What rendering from the grid needs: vertex lighting, gradients (where the scheme reads
        them), twists (where stored) and the leaf table."""
        gradients = self.gradients.nbytes if strategies.scheme(self.scheme).uses_gradients else 0
        twists = self.twists.nbytes if self.twists is not None and strategies.scheme(self.scheme).stores_twists else 0
        return int(self.values.nbytes + gradients + twists + self.positions.nbytes
                   + self.leaf_level.astype(np.int8).nbytes + self.leaf_ijk.astype(np.int32).nbytes
                   + self.leaf_corners.astype(np.int32).nbytes)

    # ---------------------------------------------------------- queries

    def locate(self, points: np.ndarray) -> np.ndarray:
        """Leaf index of each point (-1 where no kept leaf contains it)."""
        dom = self.domain
        out = np.full(len(points), -1, np.int64)
        inside = np.all((points >= dom.lo) & (points <= dom.hi), axis=1)
        out[~inside] = -2                                   # marks "outside": never located
        for level in np.unique(self.leaf_level):
            at_level = np.flatnonzero(self.leaf_level == level)
            keys = _key(self.leaf_ijk[at_level])
            order = np.argsort(keys)
            sorted_keys = keys[order]
            todo = np.flatnonzero(out == -1)
            if not len(todo):
                break
            h = dom.cell_size(level)
            limit = np.array(dom.root, np.int64) << int(level)
            # points on the domain's upper faces belong to the last cells (the clip); points
            # outside the domain were excluded above and stay at -1
            ijk = np.clip(np.floor((points[todo] - dom.lo) / h).astype(np.int64), 0, limit - 1)
            q = _key(ijk)
            pos = np.minimum(np.searchsorted(sorted_keys, q), len(sorted_keys) - 1)
            hit = sorted_keys[pos] == q
            out[todo[hit]] = at_level[order[pos[hit]]]
        out[out == -2] = -1
        return out

    def interpolate(self, points: np.ndarray, leaves: np.ndarray, scheme: Optional[str] = None) -> np.ndarray:
        """(P, 3, B) at ``points`` in ``leaves``, by ``scheme`` (default: the grid's own,
        :mod:`derive.scene.grid.interpolation`)."""
        if np.any(leaves < 0):
            raise ValueError(f"{int((leaves < 0).sum())} points lie in no cell of the grid")
        chosen = strategies.scheme(scheme or self.scheme)
        h = self.domain.cell_size(self.leaf_level[leaves])
        lo = self.domain.lo + self.leaf_ijk[leaves] * h
        t = np.clip((points - lo) / h, 0.0, 1.0)
        corners = self.leaf_corners[leaves]                                   # (P, 8)
        gradients = self.gradients[corners] if chosen.uses_gradients else None
        twists = self.twists[corners] if chosen.stores_twists and self.twists is not None else None
        return chosen.interpolate(t, h, self.values[corners], gradients, twists)

    def lattice(self) -> np.ndarray:
        """(V, 3) the vertices on the finest lattice (integer coordinates at ``max_depth``)."""
        step = self.domain.cell_size(self.domain.max_depth)
        return np.rint((self.positions - self.domain.lo) / step).astype(np.int64)


def hanging_vertices(grid: Grid) -> tuple:
    """(vertex indices, leaf indices): each vertex that lies on the boundary of a leaf without
    being one of its corners (a *hanging* vertex: it sits on a face or edge of a coarser
    neighbour), with the coarsest such leaf.  A vertex is tested against the leaf that holds
    each of the 8 points half a finest-lattice step from it diagonally."""
    dom, depth = grid.domain, grid.domain.max_depth
    lattice = grid.lattice()
    best_leaf = np.full(len(lattice), -1, np.int64)
    best_level = np.full(len(lattice), depth + 1, np.int64)
    for level in np.unique(grid.leaf_level):
        at_level = np.flatnonzero(grid.leaf_level == level)
        keys = _key(grid.leaf_ijk[at_level])
        order = np.argsort(keys)
        sorted_keys = keys[order]
        shift = depth - int(level)
        off_corner = np.any(lattice % (1 << shift) != 0, axis=1)       # not a corner of any cell of this level
        candidates = np.flatnonzero(off_corner & (level < best_level))
        if not len(candidates):
            continue
        limit = np.array(dom.root, np.int64) << int(level)
        for octant in CORNERS:
            # the cell of this level holding q + (octant - 1/2) finest steps: floor((2q + 2 octant - 1) / 2^(shift + 1))
            ijk = np.floor_divide(2 * lattice[candidates] + 2 * octant - 1, 1 << (shift + 1))
            inside = np.all((ijk >= 0) & (ijk < limit), axis=1)
            q = _key(np.where(inside[:, None], ijk, 0))
            pos = np.minimum(np.searchsorted(sorted_keys, q), len(sorted_keys) - 1)
            hit = inside & (sorted_keys[pos] == q)
            rows = candidates[hit]
            better = level < best_level[rows]
            best_leaf[rows[better]] = at_level[order[pos[hit][better]]]
            best_level[rows[better]] = level
    vertices = np.flatnonzero(best_leaf >= 0)
    return vertices, best_leaf[vertices]


def constrain_hanging_vertices(grid: Grid) -> int:
    """Make ``grid``'s interpolant continuous across leaves of different depth: every hanging
    vertex takes the value of its coarsest neighbour leaf's interpolant there (and, for hermite,
    its gradient and twists too).  Returns the number of vertices set.

    Why this makes it continuous: on a face, a trilinear leaf is the bilinear interpolant of the
    face's corners, and a hermite leaf is the bicubic Hermite interpolant of their values,
    in-face slopes and in-face twist (every other basis vanishes there; f_xyz's on every face).
    A fine face inside a coarse leaf's face has, at every corner, the coarse interpolant's own
    data, and bilinear (bicubic Hermite) interpolation reproduces a bilinear (bicubic) function
    from them, so the fine face is the coarse face's restriction.  Leaves are processed from the
    coarsest: a vertex hangs only on a leaf coarser than every leaf it is a corner of, so the
    coarse leaf's corners are final when its hanging vertices are set.  Hermite needs the twists
    stored at the vertices (a grid built with Hessians); the per-cell estimate from gradients
    differs between a coarse face and its fine parts.  ``taylor_blend`` is left as it is: its
    face restriction is not reproduced by the fine faces, whatever the vertex data."""
    scheme = strategies.scheme(grid.scheme)
    if not scheme.continuous:
        return 0
    vertices, leaves = hanging_vertices(grid)
    if scheme.uses_gradients and len(vertices) and grid.twists is None:
        raise ValueError(f"a {grid.scheme} grid with hanging vertices needs twists at its vertices (build it with "
                         "Hessians)")
    levels = grid.leaf_level[leaves]
    for level in np.unique(levels):
        rows = levels == level
        v, leaf = vertices[rows], leaves[rows]
        h = grid.domain.cell_size(grid.leaf_level[leaf])
        lo = grid.domain.lo + grid.leaf_ijk[leaf] * h
        t = np.clip((grid.positions[v] - lo) / h, 0.0, 1.0)
        corners = grid.leaf_corners[leaf]
        if not scheme.uses_gradients:
            grid.values[v] = interpolation.trilinear(t, grid.values[corners])
            continue
        jet = interpolation.hermite_jet(t, h, grid.values[corners], grid.gradients[corners], grid.twists[corners],
                                        derivatives=interpolation.JET[:7])
        grid.values[v] = jet[..., 0]
        grid.gradients[v] = jet[..., 1:4]
        grid.twists[v] = jet[..., 4:7]
    return len(vertices)


def coarsest_levels(grid: Grid, vertices: int) -> np.ndarray:
    """(vertices,) the level of the coarsest leaf that has each of the first ``vertices`` vertices as a
    corner (max_depth + 1 where none does)."""
    coarsest = np.full(vertices, grid.domain.max_depth + 1)
    corners = grid.leaf_corners.ravel()
    levels = np.repeat(grid.leaf_level, 8)
    mine = corners < vertices
    np.minimum.at(coarsest, corners[mine], levels[mine])
    return coarsest


def limit_slopes(grid: Grid, band_weights: np.ndarray, coarsest: Optional[np.ndarray] = None,
                 twist_limit: str = strategies.DEFAULT_TWIST_LIMIT) -> int:
    """The slope limiter (strategies.SCHEMES, slope_bound): where the grid cannot resolve the field
    (a light's falloff steeper than its cells), a vertex's derivative data are scaled down so that
    its scheme cannot overshoot into negative or far excessive lighting: per vertex v and channel c,

        theta = min(1, bound S_vc / sum_a h_a G_vca),

    S the shaded size of its value and G_a of its a-derivative (strategies.shaded_size: bounds on
    the shaded radiance and its a-derivative over every normal and material), h the size of the
    coarsest leaf using v (``coarsest``: its level per vertex; default: over the grid's leaves).
    Where the vertex stores twists [f_yz, f_xz, f_xy] (an adaptive hermite grid), their reach
    h_b h_c T_bc either adds to the same denominator (``twist_limit`` "joint", the rule before) or
    adds strategies.TWIST_WEIGHT of it there ("separate") or nothing ("gradients") and gets a theta
    of its own, min(1, bound S / sum h_b h_c T_bc), that scales the twists alone (twists steep beside
    a light flatten the gradients only as far as they could move the interpolant). Under "gradients"
    a grid with estimated twists has none yet here: they come after, from the limited gradients.  A resolved field has
    h G <~ S and is untouched, so the scheme's order is kept; the blotches of an unresolved light
    go (their measured cause, paper_checks/stability.md).  Returns the vertices limited."""
    scheme = strategies.scheme(grid.scheme)
    if scheme.slope_bound is None or not len(grid.positions):
        return 0
    if coarsest is None:
        coarsest = coarsest_levels(grid, len(grid.positions))
    rows = np.flatnonzero(coarsest <= grid.domain.max_depth)
    h = grid.domain.cell_size(coarsest[rows])                                   # (V, 3)
    size = strategies.shaded_size(band_weights, grid.values[rows])              # (V, 3 channels)
    reach = np.einsum("va,vca->vc", h, strategies.shaded_size(band_weights, grid.gradients[rows]))
    twist_reach = None
    if grid.twists is not None:
        pairs = np.stack([h[:, 1] * h[:, 2], h[:, 0] * h[:, 2], h[:, 0] * h[:, 1]], axis=1)
        twist_reach = np.einsum("va,vca->vc", pairs, strategies.shaded_size(band_weights, grid.twists[rows]))
        if twist_limit != "gradients":
            reach = reach + (twist_reach if twist_limit == "joint" else strategies.TWIST_WEIGHT * twist_reach)
    bound = scheme.slope_bound * size
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.where(reach > 0, np.minimum(1.0, bound / reach), 1.0)
        theta_twist = theta if twist_reach is None or twist_limit == "joint" else \
            np.where(twist_reach > 0, np.minimum(1.0, bound / twist_reach), 1.0)
    grid.gradients[rows] *= theta[:, :, None, None]
    limited = theta < 1
    if grid.twists is not None:
        grid.twists[rows] *= theta_twist[:, :, None, None]
        limited = limited | (theta_twist < 1)
    return int(limited.any(axis=1).sum())


def _on_box_not_corner(q: np.ndarray, first: np.ndarray, size: int) -> np.ndarray:
    inside = np.all((q >= first) & (q <= first + size), axis=-1)
    corner = np.all((q == first) | (q == first + size), axis=-1)
    return inside & ~corner


def subdivide_hanging(grid: Grid, kept: Optional[Callable] = None) -> int:
    """Make ``grid``'s interpolant continuous across leaves of different depth without overwriting any
    lit vertex (strategies.HANGING_RULES "subdivide"): a leaf on whose boundary a vertex lies without
    being its corner is split into 8 virtual children, for lookup only. Their new corners are the lit
    vertices there, with their own data, or vertices derived from the leaf's interpolant (its jet:
    value, gradient and twists for hermite), one record per leaf and position. Children that still have
    a lit vertex on their boundary split again, coarsest level first. Then no lit vertex hangs, and
    every derived one agrees with each leaf whose face it lies on: on a face a hermite (trilinear) leaf
    is the bicubic Hermite (bilinear) interpolant of the face's corners' in-face data, which the jet of
    a leaf of that face reproduces.  Records are per leaf, not shared between leaves of different
    parents: two leaves' jets agree on their common face, not across it.

    Only the children that ``kept(level, ijk (n, 3)) -> bool (n,)`` keeps are made (those that meet a
    receiver or hold a shading point, as the builder keeps cells; default: all), and only the vertices
    they use: no other is ever looked up.
    The grid's leaves become the leaves not split (real ones first, in order; then the virtual ones in
    the order made), the derived vertices are appended (``grid.constrained``) and the limiter must have
    run on the lit ones before (:func:`subdivision` gives the leaves for its levels). Returns the
    number of derived vertices.  The C++ builder does the same, step for step (Builder::subdivision)."""
    leaves, derived = subdivision(grid, kept)
    return derive_vertices(grid, leaves, derived)


def subdivision(grid: Grid, kept: Optional[Callable] = None) -> tuple:
    """The virtual leaves and the derived vertices' recipes of :func:`subdivide_hanging`; sets the
    grid's leaf table to the leaves not split.  Leaves are dicts (level, ijk, corners, real, hanging,
    split); a recipe is (leaf id, half steps (3,))."""
    dom, depth = grid.domain, grid.domain.max_depth
    V = len(grid.positions)
    lattice = grid.lattice()
    leaves = [dict(level=int(grid.leaf_level[c]), ijk=grid.leaf_ijk[c].astype(np.int64),
                   corners=grid.leaf_corners[c].astype(np.int64), real=c, hanging=[], split=False)
              for c in range(len(grid.leaf_level))]
    for level in np.unique(grid.leaf_level):
        level = int(level)
        at_level = {int(k): c for c, k in enumerate(_key(grid.leaf_ijk)) if grid.leaf_level[c] == level}
        shift = depth - level
        mask = (1 << shift) - 1
        limit = np.array(dom.root, np.int64) << level
        off = np.any(lattice & mask, axis=1)
        for v in np.flatnonzero(off):
            for octant in CORNERS:
                ijk = np.floor_divide(2 * lattice[v] + 2 * octant - 1, 1 << (shift + 1))
                if np.any(ijk < 0) or np.any(ijk >= limit):
                    continue
                c = at_level.get(int(_key(ijk)))
                if c is None:
                    continue
                hanging = leaves[c]["hanging"]
                if not hanging or hanging[-1] != v:
                    hanging.append(int(v))
    lit = {int(k): v for v, k in enumerate(_key(lattice))}
    by_level = [[] for _ in range(depth + 2)]
    for c, leaf in enumerate(leaves):
        if leaf["hanging"]:
            by_level[leaf["level"]].append(c)
    derived = []
    for level in range(depth):
        at = 0
        while at < len(by_level[level]):
            x = leaves[by_level[level][at]]
            ident = by_level[level][at]
            at += 1
            shift = depth - level - 1
            kids = 2 * x["ijk"] + CORNERS
            keep = np.ones(8, bool) if kept is None else np.asarray(kept(level + 1, kids), bool)
            slots = [[(CORNERS[m][0] + CORNERS[k][0]) + 3 * (CORNERS[m][1] + CORNERS[k][1]) +
                      9 * (CORNERS[m][2] + CORNERS[k][2]) for k in range(8)] for m in range(8)]
            wanted = {p for m in range(8) if keep[m] for p in slots[m]}
            local = np.full(27, -1, np.int64)
            for p in range(27):
                abc = np.array([p % 3, (p // 3) % 3, p // 9])
                if np.all(abc % 2 == 0):
                    local[p] = x["corners"][abc[0] // 2 + 2 * (abc[1] // 2) + 4 * (abc[2] // 2)]
                    continue
                if p not in wanted:
                    continue
                q = (2 * x["ijk"] + abc) << shift
                found = lit.get(int(_key(q)))
                if found is not None:
                    local[p] = found
                else:
                    local[p] = V + len(derived)
                    derived.append((ident, abc))
            for m in range(8):
                if not keep[m]:
                    continue
                ijk = kids[m]
                hanging = [v for v in x["hanging"] if _on_box_not_corner(lattice[v], ijk << shift, 1 << shift)]
                leaves.append(dict(level=level + 1, ijk=ijk, corners=local[slots[m]], real=x["real"],
                                   hanging=hanging, split=False))
                if hanging:
                    by_level[level + 1].append(len(leaves) - 1)
            x["split"] = True
    kept = [leaf for leaf in leaves if not leaf["split"]]
    grid.leaf_level = np.array([leaf["level"] for leaf in kept], np.int64)
    grid.leaf_ijk = np.array([leaf["ijk"] for leaf in kept], np.int64).reshape(-1, 3)
    grid.leaf_corners = np.array([leaf["corners"] for leaf in kept], np.int64).reshape(-1, 8)
    if grid.leaf_estimate is not None:
        grid.leaf_estimate = grid.leaf_estimate[[leaf["real"] for leaf in kept]]
    return leaves, derived


def derive_vertices(grid: Grid, leaves: list, derived: list) -> int:
    """Appends the derived vertices of :func:`subdivision` to ``grid``, in the order they were made (each
    from a leaf whose corners are lit or derived before it); returns their number."""
    if not derived:
        grid.constrained = np.zeros(0, np.int64)
        return 0
    scheme = strategies.scheme(grid.scheme)
    V, n, dom = len(grid.positions), len(derived), grid.domain
    grow = lambda a: np.concatenate([a, np.zeros((n,) + a.shape[1:], a.dtype)])
    grid.positions, grid.values, grid.gradients = grow(grid.positions), grow(grid.values), grow(grid.gradients)
    if grid.twists is not None:
        grid.twists = grow(grid.twists)
    step = dom.cell_size(dom.max_depth)
    for k, (ident, half) in enumerate(derived):
        x = leaves[ident]
        v = V + k
        shift = dom.max_depth - x["level"] - 1
        grid.positions[v] = dom.lo + ((2 * x["ijk"] + half) << shift) * step
        t = (half / 2.0)[None, :]
        h = dom.cell_size(x["level"])[None, :]
        corners = x["corners"]
        if not scheme.uses_gradients:
            grid.values[v] = interpolation.trilinear(t, grid.values[corners][None])[0]
            continue
        # without stored twists the jet estimates the cell's from its corners' gradients
        twists = None if grid.twists is None else grid.twists[corners][None]
        jet = interpolation.hermite_jet(t, h, grid.values[corners][None], grid.gradients[corners][None],
                                        twists, derivatives=interpolation.JET[:7])[0]
        grid.values[v] = jet[..., 0]
        grid.gradients[v] = jet[..., 1:4]
        if grid.twists is not None:
            grid.twists[v] = jet[..., 4:7]
    grid.constrained = np.arange(V, V + n)
    return n


def vertex_twists(grid: Grid, level: Optional[np.ndarray] = None, corners: Optional[np.ndarray] = None) -> np.ndarray:
    """(V, 3, B, 3) twists [f_yz, f_xz, f_xy] of an adaptive grid's vertices estimated from their
    gradients (strategies.TWIST_SOURCES "estimated"): per vertex, the mean over the coarsest leaves
    (``level``, ``corners``: the real ones, by default the grid's) it is a corner of of each leaf's
    estimate there (interpolation.twists: differences of the gradients along the leaf's edges; central
    differences where such leaves lie on both sides). The coarsest, so that no leaf using the vertex
    sees a twist from a finer scale than its own. Stored per vertex, as lit twists are, so that a
    face's interpolant reads its corners' records alone and the grid stays continuous across depths
    under either hanging rule."""
    corners = grid.leaf_corners if corners is None else corners
    level = grid.leaf_level if level is None else level
    coarsest = np.full(len(grid.positions), np.iinfo(np.int64).max, np.int64)
    np.minimum.at(coarsest, corners.ravel(), np.repeat(level, 8))
    per_leaf = interpolation.twists(grid.domain.cell_size(level), grid.gradients[corners])   # (n, 8, 3, B, 3)
    mask = level[:, None] == coarsest[corners]                                              # (n, 8)
    sums = np.zeros(grid.gradients.shape)
    np.add.at(sums, corners[mask], per_leaf[mask])
    counts = np.bincount(corners[mask], minlength=len(grid.positions))
    return sums / counts[:, None, None, None]


class _Growable:
    """An array that grows along axis 0 by doubling its capacity (appends are amortised O(1))."""

    def __init__(self, tail_shape: tuple, dtype=float):
        self._data = np.zeros((16,) + tuple(tail_shape), dtype)
        self.n = 0

    def append(self, rows: np.ndarray) -> None:
        need = self.n + len(rows)
        if need > len(self._data):
            bigger = np.zeros((max(need, 2 * len(self._data)),) + self._data.shape[1:], self._data.dtype)
            bigger[:self.n] = self._data[:self.n]
            self._data = bigger
        self._data[self.n:need] = rows
        self.n = need

    @property
    def view(self) -> np.ndarray:
        return self._data[:self.n]


class GridBuilder:
    """Builds grids over ``domain`` for the lighting of ``lights`` at ``bands`` bands: the NumPy
    form of the C++ builder (generated/cpp/shh_grid.hpp, derive.scene.grid.native_grid), kept as its
    test oracle for small scenes (tests/test_grid_builder.py): the same steps in the same order.

    ``keep`` says which cells meet a receiver: an :class:`~derive.scene.geometry.occupancy.Occupancy` (the
    receivers' triangles and spheres over the domain, tested on the domain's lattice exactly as the C++
    builder tests them), or a function keep(lo, hi) -> bool of boxes (n, 3); ``points`` (n, 3), where
    given, keeps instead the cells that hold a shading point (:class:`~derive.scene.geometry.occupancy.ShadingPoints`,
    the paper's occupancy); ``hanging``, ``twist_limit`` and ``twists`` name the rules of
    :data:`~derive.scene.grid.strategies.HANGING_RULES`, ``TWIST_LIMITS`` and ``TWIST_SOURCES``; ``display`` = (exposure, gamma)
    of the tone map that display-referred metrics weigh by (exposure 0: radiance); ``cull`` = (light peaks,
    tolerance) and the vertex support decide which lights are skipped (:func:`lighting.skipped_lights`);
    None evaluates every light everywhere.  ``scheme`` and ``metric`` name strategies
    (:mod:`derive.scene.grid.strategies`).  Vertices sample the lights with guard shells where the lights
    carry clearances (``lights.clearance``: always, from a scene).
    """

    def __init__(self, domain: GridDomain, kernels: lighting.KernelCalls, lights: lighting.Lights,
                 bands: int, band_weights: np.ndarray, keep: Callable, cull: Optional[tuple],
                 progress=None, scheme: str = strategies.DEFAULT_SCHEME, metric: str = strategies.DEFAULT_METRIC,
                 threads: int = 1, slope_limiter: bool = True, shell_support: bool = True,
                 points: Optional[np.ndarray] = None, hanging: str = strategies.DEFAULT_HANGING,
                 twist_limit: str = strategies.DEFAULT_TWIST_LIMIT, display: tuple = (0.0, 2.2),
                 hessian_reach: float = strategies.HESSIAN_REACH, twists: str = strategies.DEFAULT_TWIST_SOURCE):
        domain.check()
        self.hessian_reach = float(hessian_reach)
        self.points = None if points is None else occupancy.ShadingPoints.bin(points, domain.lo, domain.hi,
                                                                                domain.root, domain.max_depth)
        self.hanging = strategies.hanging_rule(hanging)
        self.twist_limit = strategies.twist_limit(twist_limit)
        self.display = (float(display[0]), float(display[1]))
        self.scheme, self.metric = strategies.scheme(scheme), strategies.metric(metric)
        self.twist_source = strategies.twist_source(twists)
        self.stores_twists = strategies.stores_twists(self.scheme, self.twist_source)
        self.domain, self.kernels, self.lights, self.bands = domain, kernels, lights, bands
        self.band_weights, self.keep, self.cull = band_weights, keep, cull
        self.progress, self.threads = progress, threads
        self.shells = lights.clearance is not None
        self.slope_limiter = slope_limiter     # False only to measure what the limiter does (stability report)
        self.shell_support = shell_support     # False only to measure what the shells' support does (same)
        # what finishing a grid (limiter, hanging-vertex constraints, the grid's arrays) cost per vertex
        # in this builder's last build: an adaptive build with a time budget keeps that much back
        self.finish_seconds_per_vertex = 0.0
        self._reset()

    @property
    def hessian_form(self) -> str:
        """What an adaptive vertex accumulates of its Hessians (strategies.hessian_form)."""
        return strategies.hessian_form(self.metric, self.scheme, self.twist_source)

    def _reset(self):
        b = self.bands * self.bands
        self._keys = _Growable((), np.int64)
        self._sorted = None
        self._positions = _Growable((3,))
        self._values = _Growable((3, b))
        self._gradients = _Growable((3, b, 3))
        self._twists = _Growable((3, b, 3))
        self._diagonal = _Growable((3, b, 3))
        self._near_values = _Growable((3, b))
        self._near_gradients = _Growable((3, b, 3))
        self._factor = _Growable((3, self.metric.factor_width))
        self._value_size = _Growable((3,))
        self._value_floor = None
        self.evaluated = self.skipped = self.oracle_pairs = 0
        self.vertex_seconds = 0.0
        self.passes = 0

    keys = property(lambda self: self._keys.view)
    positions = property(lambda self: self._positions.view)
    values = property(lambda self: self._values.view)
    gradients = property(lambda self: self._gradients.view)
    twists = property(lambda self: self._twists.view)
    factor = property(lambda self: self._factor.view)

    # ---------------------------------------------------------- cells

    def _kept(self, level: int, ijk: np.ndarray) -> np.ndarray:
        if self.points is not None:
            return ijk[self.points.cells_holding(level, ijk)]
        h = self.domain.cell_size(level)
        lo = self.domain.lo + ijk * h
        if isinstance(self.keep, occupancy.Occupancy):
            return ijk[occupancy.cells_meeting(self.keep, lo, lo + h, lattice=(self.domain.lo, h))]
        return ijk[self.keep(lo, lo + h)]

    def _kept_mask(self, level: int, ijk: np.ndarray) -> np.ndarray:
        """bool (n,): which of the cells (level, ijk) the builder keeps."""
        if self.points is not None:
            return self.points.cells_holding(level, ijk)
        h = self.domain.cell_size(level)
        lo = self.domain.lo + ijk * h
        if isinstance(self.keep, occupancy.Occupancy):
            return occupancy.cells_meeting(self.keep, lo, lo + h, lattice=(self.domain.lo, h))
        return np.asarray(self.keep(lo, lo + h), bool)

    def root_cells(self) -> np.ndarray:
        r = self.domain.root
        ijk = np.stack(np.meshgrid(np.arange(r[0]), np.arange(r[1]), np.arange(r[2]), indexing="ij"), -1).reshape(-1, 3)
        return self._kept(0, ijk)

    def children(self, level: int, ijk: np.ndarray) -> np.ndarray:
        kids = (2 * ijk[:, None, :] + CORNERS[None, :, :]).reshape(-1, 3)
        return self._kept(level + 1, kids)

    # ---------------------------------------------------------- vertices

    def _lattice_corners(self, level: np.ndarray, ijk: np.ndarray) -> np.ndarray:
        shift = (self.domain.max_depth - level)[:, None, None]
        return (ijk[:, None, :] + CORNERS[None]) << shift            # (n, 8, 3) finest lattice

    def _sorted_keys(self):
        """(order, sorted keys) of the vertices, re-sorted only after vertices were added."""
        if self._sorted is None or len(self._sorted[0]) != len(self.keys):
            order = np.argsort(self.keys)
            self._sorted = (order, self.keys[order])
        return self._sorted

    def _lookup(self, keys: np.ndarray) -> np.ndarray:
        order, sorted_keys = self._sorted_keys()
        pos = np.minimum(np.searchsorted(sorted_keys, keys), max(len(sorted_keys) - 1, 0))
        idx = np.full(len(keys), -1, np.int64)
        if len(sorted_keys):
            hit = sorted_keys[pos] == keys
            idx[hit] = order[pos[hit]]
        return idx

    def ensure_vertices(self, level: np.ndarray, ijk: np.ndarray, lighting_level: Level) -> np.ndarray:
        """Light the corners of the cells that are new (in the order of their lattice keys); return
        the (n, 8) corner indices.  Of the Hessians a vertex keeps only what the metric and the
        scheme read: the metric's factor, the shaded value size and (hermite) the twists."""
        lattice = self._lattice_corners(level, ijk)
        keys = _key(lattice)
        unique, first, inverse = np.unique(keys.ravel(), return_index=True, return_inverse=True)
        missing = self._lookup(unique) < 0
        # a new vertex's support: the diagonal of the coarsest of these cells it is a corner of (no
        # leaf that ever uses it is coarser: cells only split)
        coarsest = np.full(len(unique), self.domain.max_depth, np.int64)
        np.minimum.at(coarsest, inverse.ravel(), np.repeat(np.asarray(level, np.int64), 8))
        if missing.any():
            new_lattice = lattice.reshape(-1, 3)[first[missing]]
            positions = self.domain.lo + new_lattice * self.domain.cell_size(self.domain.max_depth)
            start = time.perf_counter()
            form = self.hessian_form if lighting_level is Level.HESSIAN else "full"
            if form == "none":
                form, lighting_level = "full", Level.GRAD
            sample = lighting.evaluate(self.kernels, self.lights, positions, self.bands, lighting_level,
                                       support=np.linalg.norm(self.domain.cell_size(coarsest[missing]), axis=1),
                                       cull=self.cull, hessian_form=form,
                                       progress=self.progress, threads=self.threads, shells=self.shells,
                                       shell_support=self.shell_support,
                                       hessian_reach=self.hessian_reach
                                       if self.metric.factor_width == 0 and not self.metric.consistency else 0.0)
            self._keys.append(unique[missing])
            self._positions.append(positions)
            self._values.append(sample.values)
            self._gradients.append(sample.gradients if sample.gradients is not None else
                                   np.zeros(sample.values.shape + (3,)))
            self._value_size.append(strategies.shaded_size(self.band_weights, sample.values))
            if sample.hessians is not None:
                self._factor.append(strategies.metric_factor(self.metric, self.band_weights, sample.hessians))
                if self.stores_twists:
                    self._twists.append(sample.hessians[..., [4, 2, 1]])       # f_yz, f_xz, f_xy of the packed form
                if self.metric.consistency:
                    diagonal = sample.hessians if sample.hessians.shape[-1] == 3 else sample.hessians[..., [0, 3, 5]]
                    self._diagonal.append(diagonal)
                    if sample.near_values is not None:
                        self._near_values.append(sample.near_values)
                        self._near_gradients.append(sample.near_gradients)
            self.vertex_seconds += time.perf_counter() - start
            self.evaluated += sample.evaluated_pairs
            self.skipped += sample.skipped_pairs
        return self._lookup(keys.ravel()).reshape(keys.shape)

    def estimate(self, level: np.ndarray, corners: np.ndarray, ijk: Optional[np.ndarray] = None) -> np.ndarray:
        """The error estimate of each cell by the builder's metric (strategies.Metric): the corner
        metrics (diagonal, eigen_*), or per channel the sum of the Hermite consistency, the distance
        bound and the oracle's sampled error, in display units where the metric says, max over channels."""
        h = self.domain.cell_size(level)                             # (n, 3)
        h2 = h ** 2
        m = self.metric
        if m.factor_width:
            if m.relative and self._value_floor is None:             # the first (root) vertices set it
                self._value_floor = strategies.RELATIVE_FLOOR * max(float(self._value_size.view.max(initial=0.0)), 1e-300)
            sizes = self._value_size.view[corners] if m.relative else None
            return strategies.corner_estimate(m, h2, self.factor[corners], sizes, self._value_floor or 0.0)
        est = np.zeros((len(level), 3))
        if m.consistency:
            # the lights lit with their Hessians: all, or the near ones (hessian_reach)
            near = len(self._near_values.view) == len(self.positions) and len(self.positions)
            values = self._near_values.view if near else self.values
            gradients = self._near_gradients.view if near else self.gradients
            est += strategies.hermite_consistency(h, values[corners], gradients[corners],
                                                  self._diagonal.view[corners], self.band_weights)
        lo = self.domain.lo + ijk * h if ijk is not None else None
        if m.distance != "none":
            peaks = self.lights.radiance * lighting.kernel_bound(self.band_weights)[None, :]
            # no clearances (no receivers given): a shading point may be as close as the smallest shell
            clearance = self.lights.clearance if self.lights.clearance is not None else \
                lighting.GUARD_SHELL * self.lights.radii
            est += strategies.distance_bound(lo, lo + h, self.lights.centers, self.lights.radii, clearance,
                                             peaks, self.bands, m.distance == "unresolved")
        if m.oracle:
            est += self._oracle(lo, h, corners)
        if m.display and self.display[0] > 0:
            est *= strategies.display_slope(self._value_size.view[corners], *self.display)
        return est.max(axis=1)

    def _oracle(self, lo: np.ndarray, h: np.ndarray, corners: np.ndarray) -> np.ndarray:
        """(n, 3) the largest band-weighted error of each cell's interpolant at strategies.ORACLE_POINTS
        against the lighting there (shells of support 0, the builder's culling)."""
        t = np.tile(strategies.ORACLE_POINTS, (len(lo), 1))                       # (n * 27, 3)
        cells = np.repeat(np.arange(len(lo)), len(strategies.ORACLE_POINTS))
        points = lo[cells] + t * h[cells]
        start = time.perf_counter()
        exact = lighting.evaluate(self.kernels, self.lights, points, self.bands, Level.VALUE,
                                  support=np.zeros(len(points)), cull=self.cull, threads=self.threads,
                                  shells=self.shells, shell_support=self.shell_support)
        self.vertex_seconds += time.perf_counter() - start
        self.oracle_pairs += exact.evaluated_pairs
        c = corners[cells]
        twists = self.twists[c] if self.stores_twists else None
        value = self.scheme.interpolate(t, h[cells], self.values[c], self.gradients[c], twists)
        error = strategies.shaded_size(self.band_weights, value - exact.values)  # (n * 27, 3)
        return error.reshape(len(lo), -1, 3).max(axis=1)

    # ---------------------------------------------------------- grids

    def _grid(self, level, ijk, corners, estimate, start, stopped_by) -> Grid:
        """The grid of these leaves; ``start``: when its build began (perf_counter)."""
        # keep the vertices some leaf uses: a split coarse cell's corners may serve no kept child
        # (e.g. its upper corners above a floor); fancy indexing copies, so the grid owns its arrays
        used, corners = np.unique(corners, return_inverse=True)
        corners = corners.reshape(-1, 8)
        finish_start = time.perf_counter()
        # twists exist where every vertex was lit with its Hessian (an adaptive grid of a scheme keeping them)
        twists = self.twists[used] if self.stores_twists and len(self.twists) == len(self.positions) else None
        estimated = self.scheme.stores_twists and not self.stores_twists and estimate is not None
        # what the scheme reads: a values-only scheme keeps no gradients (zero), as the C++ builder
        gradients = self.gradients[used] if self.scheme.uses_gradients else np.zeros_like(self.gradients[used])
        grid = Grid(self.domain, self.bands, self.positions[used], self.values[used], gradients,
                    level, ijk, corners, estimate, scheme=self.scheme.name, twists=twists)
        # an adaptive hermite grid's twists from its limited lit gradients over its real leaves, as a
        # uniform grid's come from its limited gradients per cell
        real = (grid.leaf_level.copy(), grid.leaf_corners.copy())
        lit = len(grid.positions)
        real_leaves = len(grid.leaf_level)
        limiting = self.slope_limiter and self.scheme.slope_bound is not None
        if self.scheme.continuous and self.hanging == "subdivide":
            # the limiter's h: the coarsest leaf whose interpolant reads the vertex, real (its jet gives the
            # derived vertices) or virtual
            coarsest = coarsest_levels(grid, lit)
            leaves, derived = subdivision(grid, lambda level, ijk: self._kept_mask(level, ijk))
            coarsest = np.minimum(coarsest, coarsest_levels(grid, lit))
        else:
            coarsest = None                                     # limit_slopes: over the grid's leaves
        # the "gradients" limiter limits the gradients first, then estimates the twists from them
        after = self.twist_limit == "gradients"
        if estimated and not after:
            grid.twists = vertex_twists(grid, *real)
        limited = limit_slopes(grid, self.band_weights, coarsest, self.twist_limit) if limiting else 0
        if estimated and after:
            grid.twists = vertex_twists(grid, *real)
        if self.scheme.continuous and self.hanging == "subdivide":
            constrained = derive_vertices(grid, leaves, derived)
        else:
            constrained = constrain_hanging_vertices(grid)      # part of the build: timed with it
        level = grid.leaf_level
        seconds = time.perf_counter() - start
        self.finish_seconds_per_vertex = (time.perf_counter() - finish_start) / max(len(self.positions), 1)
        levels, counts = np.unique(level, return_counts=True)
        grid.stats = GridStats(
            vertices=len(grid.positions), evaluated_vertices=len(self.positions), leaves=len(level),
            depth_histogram={int(a): int(b) for a, b in zip(levels, counts)},
            bytes=grid.storage_bytes(), build_seconds=seconds,
            max_estimate=float(estimate.max()) if estimate is not None and len(estimate) else float("nan"),
            evaluated_pairs=self.evaluated, skipped_pairs=self.skipped, stopped_by=stopped_by,
            constrained_vertices=constrained, limited_vertices=limited, lighting_seconds=self.vertex_seconds,
            finish_seconds=time.perf_counter() - finish_start, lit_vertices=lit,
            derived_vertices=constrained if self.hanging == "subdivide" else 0, real_leaves=real_leaves,
            oracle_pairs=self.oracle_pairs, passes=self.passes, estimate_seconds=self.estimate_seconds)
        return grid

    def _split(self, level: np.ndarray, ijk: np.ndarray):
        """The kept children of the cells (level, ijk): their levels and coordinates."""
        levels = np.unique(level)
        kids = [self.children(int(lv), ijk[level == lv]) for lv in levels]
        kid_level = np.concatenate([np.full(len(k), lv + 1, np.int64) for k, lv in zip(kids, levels)])
        return kid_level, np.concatenate(kids)

    def uniform(self, depth: int) -> Grid:
        """Every kept cell split to ``depth``; vertices at the scheme's uniform level (no Hessian)."""
        if not 0 <= depth <= self.domain.max_depth:
            raise ValueError(f"uniform depth must be in 0..{self.domain.max_depth}, got {depth}")
        self._reset()
        self.estimate_seconds = 0.0
        start = time.perf_counter()
        ijk = self.root_cells()
        for level in range(depth):
            ijk = self.children(level, ijk)
        level = np.full(len(ijk), depth)
        corners = self.ensure_vertices(level, ijk, self.scheme.uniform_level)
        return self._grid(level, ijk, corners, None, start, f"depth {depth}")

    def _estimate(self, level, ijk, corners) -> np.ndarray:
        start = time.perf_counter()
        out = self.estimate(level, corners, ijk)
        self.estimate_seconds += time.perf_counter() - start
        return out

    def _used_after(self, corners: np.ndarray, chosen: np.ndarray, kid_level, kid_ijk) -> int:
        """The vertices some leaf would use with the ``chosen`` leaves replaced by these kids."""
        keep = np.ones(len(corners), bool)
        keep[chosen] = False
        kid_keys = np.unique(_key(self._lattice_corners(kid_level, kid_ijk)).ravel())
        known = self._lookup(kid_keys)
        return len(np.union1d(np.unique(corners[keep]), known[known >= 0])) + int((known < 0).sum())

    def adaptive(self, tolerance: float, max_vertices: int, time_budget: Optional[float] = None) -> Grid:
        """Split the leaves of largest estimate until all are below ``tolerance``, or a budget
        (vertices some leaf uses, seconds) is spent, or the maximum depth is reached.  Each pass splits
        every leaf above the tolerance, largest estimate first, cut to what the budgets allow: with a
        time budget, at most half of what the remaining time fits by the passes before (the C++
        builder's rule, Builder::adaptive)."""
        if max_vertices < 1:
            raise ValueError("a zero vertex budget: an adaptive grid needs max_vertices >= 1 (the root cells' "
                             "corners are lit first)")
        if time_budget is not None and not time_budget > 0:
            raise ValueError("a zero time budget: give an adaptive grid seconds > 0, or none")
        self._reset()
        self.estimate_seconds = 0.0
        start = time.perf_counter()
        ijk = self.root_cells()
        level = np.zeros(len(ijk), np.int64)
        corners = self.ensure_vertices(level, ijk, Level.HESSIAN)
        estimate = self._estimate(level, ijk, corners)
        stopped_by = "tolerance"
        splits_done, split_seconds = 0, 0.0
        while True:
            splittable = np.flatnonzero((estimate > tolerance) & (level < self.domain.max_depth))
            if not len(splittable):
                stopped_by = "tolerance" if not np.any(estimate > tolerance) else "max depth"
                break
            # the marking: within 2^order of the largest splittable estimate (strategies.Metric.order)
            marked = max(tolerance, estimate[splittable].max() / 2.0 ** self.metric.order)
            splittable = splittable[estimate[splittable] >= marked]
            ranked = splittable[np.argsort(-estimate[splittable], kind="stable")]
            take = len(ranked)
            if time_budget is not None:
                used = len(np.unique(corners))
                left = time_budget - (time.perf_counter() - start) - self.finish_seconds_per_vertex * used
                each = split_seconds
                if splits_done == 0:
                    per_vertex = self.vertex_seconds / max(len(self.positions), 1)
                    each = (per_vertex + self.finish_seconds_per_vertex) * 19 * 0.5
                fits = left / max(each, 1e-9)
                if fits < 1:
                    stopped_by = "time"
                    break
                take = min(take, int(fits if splits_done == 0 else max(1.0, fits / 2)))
            chosen = ranked[:take]
            pass_start = time.perf_counter()
            while True:
                kid_level, kid_ijk = self._split(level[chosen], ijk[chosen])
                if self._used_after(corners, chosen, kid_level, kid_ijk) <= max_vertices:
                    break
                if len(chosen) == 1:
                    chosen = chosen[:0]
                    break
                chosen = chosen[: len(chosen) // 2]
            if not len(chosen):
                stopped_by = "vertex budget"
                break
            kid_corners = self.ensure_vertices(kid_level, kid_ijk, Level.HESSIAN)
            keep = np.ones(len(level), bool)
            keep[chosen] = False
            level = np.concatenate([level[keep], kid_level])
            ijk = np.concatenate([ijk[keep], kid_ijk])
            corners = np.concatenate([corners[keep], kid_corners])
            estimate = np.concatenate([estimate[keep], self._estimate(kid_level, kid_ijk, kid_corners)])
            self.passes += 1
            seconds = time.perf_counter() - pass_start
            split_seconds = (split_seconds * splits_done + seconds) / (splits_done + len(chosen))
            splits_done += len(chosen)
        return self._grid(level, ijk, corners, estimate, start, stopped_by)
