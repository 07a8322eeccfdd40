"""derive.scene.grid.grid: gradient-based trilinear interpolation, point location, uniform and
adaptive grids over a receiver (the NumPy builder, the C++ builder's oracle), the shaded sizes
the estimates reduce Hessians by, the slope limiter and the lattice check.

Expectations come from hand-built grids with analytic fields (affine: reproduced exactly;
quadratic: the closed-form error of the module docstring, derived again below), brute-force
box containment, exact (Fraction) cell counting, direct lighting.evaluate calls and loops.
"""
import math
from fractions import Fraction
from itertools import product

import numpy as np
import pytest

from derive import shading
from derive.conventions import Level, sh_index
from derive.scene.grid import lighting
from derive.scene.render import render
from derive.scene.grid import strategies
from derive.scene.grid.grid import CORNERS, Grid, GridBuilder, GridDomain
from derive.scene.model.schema import Material, Plane

RNG_SEED = 7311
BANDS_HAND = 2                                   # B = 4 coefficients per channel in hand-built grids


# ------------------------------------------------------------------ hand-built grids


def _cell_box(domain, level, ijk):
    """lo, hi of a cell, from the domain alone: lo + (hi - lo) ijk / (root 2^level)."""
    n = np.array(domain.root, float) * 2.0**level
    span = domain.hi - domain.lo
    ijk = np.asarray(ijk, float)
    return domain.lo + span * ijk / n, domain.lo + span * (ijk + 1) / n


def _hand_grid(domain, leaves, field):
    """A Grid with the given (level, ijk) leaves; vertices on the finest lattice, deduplicated
    by their integer lattice coordinates, with values and gradients from ``field``."""
    depth = domain.max_depth
    lattice = {}
    corners = []
    for level, ijk in leaves:
        row = []
        for c in CORNERS:
            key = tuple(int(v) for v in (np.asarray(ijk) + c) * 2 ** (depth - level))
            row.append(lattice.setdefault(key, len(lattice)))
        corners.append(row)
    coords = np.array(sorted(lattice, key=lattice.get), float)
    positions = domain.lo + (domain.hi - domain.lo) * coords / (np.array(domain.root, float) * 2.0**depth)
    values, gradients = field(positions)
    return Grid(domain, BANDS_HAND, positions, values, gradients,
                np.array([lv for lv, _ in leaves], np.int64), np.array([ijk for _, ijk in leaves], np.int64),
                np.array(corners, np.int64), None)


def _affine(rng):
    a = rng.standard_normal((3, BANDS_HAND**2, 3))
    b = rng.standard_normal((3, BANDS_HAND**2))

    def field(p):
        return np.einsum("cba,pa->pcb", a, p) + b, np.broadcast_to(a, (len(p),) + a.shape).copy()
    return field


def _quadratic(rng):
    """f = 1/2 p^T H p + g.p + c per (channel, coefficient); (0, 0) has a positive diagonal."""
    h = rng.standard_normal((3, BANDS_HAND**2, 3, 3))
    h = h + np.swapaxes(h, -1, -2)
    h[0, 0] = np.diag([1.5, 0.7, 2.0]) + 0.1
    g = rng.standard_normal((3, BANDS_HAND**2, 3))
    c = rng.standard_normal((3, BANDS_HAND**2))

    def field(p):
        value = 0.5 * np.einsum("pa,cbaj,pj->pcb", p, h, p) + np.einsum("cba,pa->pcb", g, p) + c
        return value, np.einsum("cbaj,pj->pcba", h, p) + g
    return field, h


# anisotropic cells: h = (1, 0.5, 0.75)
FLAT_DOMAIN = GridDomain(np.array([-0.5, 0.25, 1.0]), np.array([1.5, 1.25, 1.75]), (2, 2, 1), 0)
FLAT_LEAVES = [(0, (i, j, 0)) for i in range(2) for j in range(2)]


def _points_in(domain, leaves, rng, per_leaf):
    """Random points inside each leaf: (points, leaf index, t)."""
    pts, idx, ts = [], [], []
    for n, (level, ijk) in enumerate(leaves):
        lo, hi = _cell_box(domain, level, ijk)
        t = rng.uniform(0, 1, (per_leaf, 3))
        pts.append(lo + t * (hi - lo))
        idx.append(np.full(per_leaf, n))
        ts.append(t)
    return np.concatenate(pts), np.concatenate(idx), np.concatenate(ts)


def test_interpolation_reproduces_affine_fields():
    rng = np.random.default_rng(RNG_SEED)
    field = _affine(rng)
    grid = _hand_grid(FLAT_DOMAIN, FLAT_LEAVES, field)
    assert len(grid.positions) == 3 * 3 * 2                     # shared corners are one vertex
    pts, leaves, _ = _points_in(FLAT_DOMAIN, FLAT_LEAVES, rng, 50)
    got = grid.interpolate(pts, leaves)
    want, _ = field(pts)
    assert got.shape == (len(pts), 3, BANDS_HAND**2)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    # at the vertices themselves, too
    corner_pts = grid.positions[grid.leaf_corners[2]]
    assert np.abs(grid.interpolate(corner_pts, np.full(8, 2)) - field(corner_pts)[0]).max() <= 1e-12


def test_interpolation_error_of_quadratic_fields_is_the_diagonal_term():
    """L(p) - f(p) = -1/2 sum_v w_v (p - v)^T H (p - v) (Taylor at each corner v is exact for
    a quadratic).  Per axis pair (a, b), sum_v w_v (p - v)_a (p - v)_b factorises over the
    axes; for a != b it holds the factor (1 - t) t h + t (-(1 - t) h) = 0, and for a = b
    (1 - t)(t h)^2 + t ((1 - t) h)^2 = t (1 - t) h^2.  Hence
    L - f = -1/2 sum_a H_aa h_a^2 t_a (1 - t_a), at most 1/8 sum_a |H_aa| h_a^2 (t = 1/2)."""
    rng = np.random.default_rng(RNG_SEED + 1)
    field, hess = _quadratic(rng)
    grid = _hand_grid(FLAT_DOMAIN, FLAT_LEAVES, field)
    h = np.array([1.0, 0.5, 0.75])
    diag = np.diagonal(hess, axis1=-2, axis2=-1)                            # (3, B, 3)
    pts, leaves, t = _points_in(FLAT_DOMAIN, FLAT_LEAVES, rng, 50)
    err = grid.interpolate(pts, leaves) - field(pts)[0]
    expected = -0.5 * np.einsum("cba,a,pa->pcb", diag, h**2, t * (1 - t))
    assert np.abs(expected).max() > 0.05                                     # the error is not small
    assert np.abs(err - expected).max() <= 1e-12 * np.abs(field(pts)[0]).max()
    # the maximum over a cell: 1/8 sum_a |H_aa| h_a^2, attained at the centre when the H_aa agree in sign
    ticks = np.linspace(0, 1, 5)
    ts = np.array(list(product(ticks, ticks, ticks)))
    bound = np.einsum("cba,a->cb", np.abs(diag), h**2) / 8
    for n, (level, ijk) in enumerate(FLAT_LEAVES):
        lo, hi = _cell_box(FLAT_DOMAIN, level, ijk)
        p = lo + ts * (hi - lo)
        e = np.abs(grid.interpolate(p, np.full(len(p), n)) - field(p)[0]).max(axis=0)     # (3, B)
        assert np.all(e <= bound * (1 + 1e-12) + 1e-13)
        assert e[0, 0] == pytest.approx(bound[0, 0], rel=1e-12)


# leaves at levels 0, 1 and 2 over [0, 2] x [0, 1] x [0, 1]; root cell (0, 0, 0) is split, its
# child (0, 0, 0) is not kept and its child (1, 1, 1) is split again.
MIXED_DOMAIN = GridDomain(np.array([0.0, 0.0, 0.0]), np.array([2.0, 1.0, 1.0]), (2, 1, 1), 2)
MIXED_LEAVES = ([(0, (1, 0, 0))]
                + [(1, tuple(c)) for c in CORNERS if tuple(c) not in {(0, 0, 0), (1, 1, 1)}]
                + [(2, tuple(2 + c)) for c in CORNERS])
MISSING = (np.zeros(3), np.full(3, 0.5))                   # the box of the dropped child


def _brute_force_leaf(domain, leaves, p):
    for n, (level, ijk) in enumerate(leaves):
        lo, hi = _cell_box(domain, level, ijk)
        if np.all(lo <= p) and np.all(p < hi):
            return n
    return -1


def test_locate_finds_the_leaf_that_contains_each_point():
    rng = np.random.default_rng(RNG_SEED + 2)
    field = _affine(rng)
    grid = _hand_grid(MIXED_DOMAIN, MIXED_LEAVES, field)
    assert sorted(set(grid.leaf_level.tolist())) == [0, 1, 2] and len(MIXED_LEAVES) == 15
    pts = rng.uniform(MIXED_DOMAIN.lo, MIXED_DOMAIN.hi, (600, 3))
    want = np.array([_brute_force_leaf(MIXED_DOMAIN, MIXED_LEAVES, p) for p in pts])
    got = grid.locate(pts)
    assert np.array_equal(got, want)
    in_missing = np.all((pts >= MISSING[0]) & (pts < MISSING[1]), axis=1)
    assert in_missing.sum() > 20 and np.all(got[in_missing] == -1) and np.all(got[~in_missing] >= 0)
    for n in range(len(MIXED_LEAVES)):                       # every leaf is hit
        assert np.any(got == n)
    # the far faces of the domain belong to the last cells
    assert grid.locate(np.array([[2.0, 1.0, 1.0], [0.9, 1.0, 1.0]])).tolist() == [0, len(MIXED_LEAVES) - 1]
    # interpolation across levels (cell sizes 1, 1/2, 1/4) reproduces the affine field
    found = got >= 0
    value = grid.interpolate(pts[found], got[found])
    assert np.abs(value - field(pts[found])[0]).max() <= 1e-12 * np.abs(value).max()
    # a point in no kept leaf cannot be interpolated
    with pytest.raises(ValueError, match="no cell"):
        grid.interpolate(pts[in_missing][:3], got[in_missing][:3])


def test_locate_gives_minus_one_outside_the_domain():
    """The docstring: "-1 where no kept leaf contains it".  simulate's irradiance output relies
    on it (``inside = leaves >= 0``; None for a point in no kept cell), and irradiance points
    are not required to lie in the grid box.  (Regression: the clip of the cell index, there
    for points on the upper faces, once gave outside points a boundary leaf, and interpolate
    then extrapolated: L_00 = -0.035 instead of 0.012 at (3, 0.2, 0) in the builder scene.)"""
    grid = _hand_grid(MIXED_DOMAIN, MIXED_LEAVES, _affine(np.random.default_rng(RNG_SEED + 3)))
    outside = np.array([[2.5, 0.5, 0.5], [1.5, 0.5, -3.0], [1.5, 7.0, 0.5], [2.0 + 1e-9, 0.5, 0.5],
                        [-0.1, 0.75, 0.75]])
    assert grid.locate(outside).tolist() == [-1] * len(outside)
    # mixed with points inside, which are still found
    mixed = np.array([[2.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.9, 0.9, 0.9], [1.5, 0.5, -3.0]])
    assert grid.locate(mixed).tolist() == [-1, 0, len(MIXED_LEAVES) - 1, -1]


# ------------------------------------------------------------------ a builder over a receiver plane


DOMAIN = GridDomain(np.array([-1.0, -1.0, -0.1]), np.array([1.0, 1.0, 0.3]), (2, 2, 1), 4)
LIGHTS = lighting.Lights(centers=np.array([[0.5, 0.4, 1.0], [-0.45, -0.5, 0.9]]), radii=np.array([0.15, 0.1]),
                         radiance=np.array([[4.0, 3.0, 2.0], [1.0, 2.0, 5.0]]))
FEET = np.array([[0.5, 0.4, 0.0], [-0.45, -0.5, 0.0]])         # below the lights, on the plane
FAR = np.array([[0.95, -0.95, 0.0], [-0.95, 0.95, 0.0]])        # the corners away from both
BANDS = 3
WEIGHTS = np.tile(shading.diffuse_factors(BANDS), (3, 1))         # all >= 0 for 3 bands
FLOOR = Plane("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), Material((0.8, 0.8, 0.8), (0.0, 0.0, 0.0), None))


def _builder():
    return GridBuilder(DOMAIN, lighting.KernelCalls(), LIGHTS, BANDS, WEIGHTS,
                       render.cells_meeting_receivers([FLOOR]), None)


def _z_layers(depth):
    """z indices of the cells at ``depth`` whose closed z-range meets z = 0, in exact arithmetic."""
    lo, hi = Fraction(-1, 10), Fraction(3, 10)
    n = 2**depth
    return [k for k in range(n) if lo + (hi - lo) * k / n <= 0 <= lo + (hi - lo) * (k + 1) / n]


def _leaf_boxes(grid):
    h = grid.domain.cell_size(grid.leaf_level)
    lo = grid.domain.lo + grid.leaf_ijk * h
    return lo, lo + h


def _reference_sample(points, level):
    return lighting.evaluate(lighting.KernelCalls(), LIGHTS, points, BANDS, level)


@pytest.mark.parametrize("depth", [0, 2, 3])
def test_uniform_grid_keeps_the_cells_on_the_plane(depth):
    builder = _builder()
    grid = builder.uniform(depth)
    layers = _z_layers(depth)
    assert layers == ([0] if depth < 2 else [2 ** depth // 4 - 1, 2 ** depth // 4])   # z = 0 is a face from depth 2
    side = 2 * 2**depth
    want = {(i, j, k) for i in range(side) for j in range(side) for k in layers}
    assert grid.stats.leaves == len(grid.leaf_ijk) == side * side * len(layers)
    assert {tuple(c) for c in grid.leaf_ijk.tolist()} == want and np.all(grid.leaf_level == depth)
    lo, hi = _leaf_boxes(grid)
    assert np.all(lo[:, 2] <= 1e-12) and np.all(hi[:, 2] >= -1e-12)          # every box meets z = 0
    # vertices: unique, the corners of the leaves, (side + 1)^2 (layers + 1) of them
    assert len(grid.positions) == grid.stats.vertices == (side + 1) ** 2 * (len(layers) + 1)
    assert len(np.unique(np.round(grid.positions, 12), axis=0)) == len(grid.positions)
    assert np.abs(grid.positions[grid.leaf_corners] - (lo[:, None] + CORNERS[None] * (hi - lo)[:, None])).max() <= 1e-12
    assert np.array_equal(np.unique(grid.leaf_corners), np.arange(len(grid.positions)))
    # vertex lighting is the lighting there; gradients too, but where the slope limiter scaled them
    ref = _reference_sample(grid.positions, Level.GRAD)
    assert np.abs(grid.values - ref.values).max() <= 1e-13 * np.abs(ref.values).max()
    _check_limited_gradients(grid, ref.gradients)
    # no Hessian anywhere, gradients at exactly these bands
    assert builder.kernels.count("sh_hessian") == 0 and builder.kernels.count("sh") == 0
    assert set(builder.kernels.calls) == {("sh_grad", BANDS)}
    assert builder.kernels.points[("sh_grad", BANDS)] == len(grid.positions) * len(LIGHTS)
    assert grid.leaf_estimate is None and grid.stats.stopped_by == f"depth {depth}"


def _check_limited_gradients(grid, exact):
    """The grid's gradients are the exact ones times theta in (0, 1] per vertex and channel
    (grid.limit_slopes), theta = 1 but at the grid's limited vertices."""
    scale = np.abs(exact).max()
    flat, want = grid.gradients.reshape(len(grid.positions), 3, -1), exact.reshape(len(grid.positions), 3, -1)
    theta = np.einsum("vck,vck->vc", flat, want) / np.maximum(np.einsum("vck,vck->vc", want, want), 1e-300)
    assert np.all(theta > 0) and np.all(theta <= 1 + 1e-12)
    assert np.abs(flat - theta[..., None] * want).max() <= 1e-13 * scale
    assert int((theta < 1 - 1e-12).any(axis=1).sum()) == grid.stats.limited_vertices


def _independent_estimates(grid):
    """Per leaf: max_c 1/8 sum_a h_a^2 max_v sum_l W_cl sqrt((2l+1)/(4 pi)) |H_aa,l.,c|_2, from
    full Hessians evaluated afresh and reduced here by explicit loops over the bands."""
    full = _reference_sample(grid.positions, Level.HESSIAN).hessians                 # (V, 3, B, 3, 3)
    diag = np.diagonal(full, axis1=-2, axis2=-1)                                # (V, 3, B, 3)
    factor = np.zeros((len(grid.positions), 3, 3))
    for l in range(BANDS):
        norm = np.sqrt((diag[:, :, l * l:(l + 1) ** 2, :] ** 2).sum(axis=2))      # (V, 3, 3)
        factor += WEIGHTS[None, :, l, None] * math.sqrt((2 * l + 1) / (4 * math.pi)) * norm
    h2 = grid.domain.cell_size(grid.leaf_level) ** 2 / 8
    worst = factor[grid.leaf_corners].max(axis=1)                               # (n, 3, 3)
    return np.einsum("na,nca->nc", h2, worst).max(axis=1)


def _check_partition(grid):
    """Leaves do not overlap (no leaf has a leaf as an ancestor) and tile the plane."""
    leaves = {(int(lv), tuple(c)) for lv, c in zip(grid.leaf_level, grid.leaf_ijk.tolist())}
    assert len(leaves) == len(grid.leaf_level)
    for lv, c in leaves:
        for up in range(1, lv + 1):
            assert (lv - up, tuple(v >> up for v in c)) not in leaves
    rng = np.random.default_rng(RNG_SEED + 4)
    on_plane = np.column_stack([rng.uniform(-1, 1, (500, 2)), np.zeros(500)])
    found = grid.locate(on_plane)
    assert np.all(found >= 0)
    lo, hi = _leaf_boxes(grid)
    assert np.all((lo[found] <= on_plane + 1e-12) & (on_plane <= hi[found] + 1e-12))


def test_adaptive_grid_with_a_loose_tolerance_stops_by_tolerance():
    builder = _builder()
    tol = 3e-3
    grid = builder.adaptive(tol, max_vertices=100_000)
    assert grid.stats.stopped_by == "tolerance"
    assert np.all(grid.leaf_estimate <= tol) and grid.stats.max_estimate == grid.leaf_estimate.max()
    assert grid.leaf_level.max() > grid.leaf_level.min()                # refined unevenly
    assert np.abs(grid.leaf_estimate - _independent_estimates(grid)).max() <= 1e-12 * grid.leaf_estimate.max()
    _check_partition(grid)
    lo, hi = _leaf_boxes(grid)
    assert np.all(lo[:, 2] <= 1e-12) and np.all(hi[:, 2] >= -1e-12)
    ref = _reference_sample(grid.positions, Level.GRAD)
    assert np.abs(grid.values - ref.values).max() <= 1e-13 * np.abs(ref.values).max()
    _check_limited_gradients(grid, ref.gradients)
    assert set(builder.kernels.calls) == {("sh_hessian", BANDS)}
    # refinement concentrates under the lights
    levels_feet = grid.leaf_level[grid.locate(FEET)]
    levels_far = grid.leaf_level[grid.locate(FAR)]
    assert levels_feet.min() > levels_far.max()
    near = np.min(np.linalg.norm(((lo + hi) / 2)[:, None, :2] - FEET[None, :, :2], axis=2), axis=1) < 0.3
    far = np.min(np.linalg.norm(((lo + hi) / 2)[:, None, :2] - FEET[None, :, :2], axis=2), axis=1) > 1.0
    assert near.any() and far.any() and grid.leaf_level[near].mean() > grid.leaf_level[far].mean() + 0.5


def test_adaptive_grid_with_a_tight_tolerance_stops_at_the_vertex_budget():
    builder = _builder()
    budget = 400
    grid = builder.adaptive(1e-9, max_vertices=budget)
    assert grid.stats.stopped_by == "vertex budget"
    assert len(grid.positions) == grid.stats.vertices <= budget
    assert len(grid.positions) > budget // 2                          # it did use the budget
    assert np.any(grid.leaf_estimate > 1e-9)
    _check_partition(grid)


def test_estimate_bounds_the_interpolation_error_of_the_finest_cells():
    """In the finest cells (h = 1/16, 1/16, 1/40 against lights ~1 away) the quadratic term
    dominates; the estimate takes the largest corner |H_aa| and the triangle inequality over
    axes and m, so it bounds the leading error.  The next term, O(h^3 |grad^3 L|), and the
    variation of H inside the cell are O(h/d) ~ 10 % of it; a factor 1.5 covers them with room.
    The measure is the one the estimate bounds: max_c sum_l W_cl sqrt((2l+1)/(4 pi)) |dL_l.,c|_2."""
    grid = _builder().adaptive(1e-3, max_vertices=100_000)
    finest = np.flatnonzero(grid.leaf_level == DOMAIN.max_depth)
    assert len(finest) > 100
    cells = finest[np.argsort(-grid.leaf_estimate[finest], kind="stable")][:40]
    ticks = np.array([0.25, 0.5, 0.75])
    ts = np.array(list(product(ticks, ticks, ticks)))
    lo, hi = _leaf_boxes(grid)
    pts = (lo[cells, None, :] + ts[None] * (hi - lo)[cells, None, :]).reshape(-1, 3)
    delta = grid.interpolate(pts, np.repeat(cells, len(ts))) - _reference_sample(pts, "value").values
    measure = np.zeros(len(pts))
    per_channel = np.zeros((len(pts), 3))
    for l in range(BANDS):
        norm = np.sqrt((delta[:, :, l * l:(l + 1) ** 2] ** 2).sum(axis=2))      # (P, 3)
        per_channel += WEIGHTS[None, :, l] * math.sqrt((2 * l + 1) / (4 * math.pi)) * norm
    measure = per_channel.max(axis=1).reshape(len(cells), len(ts)).max(axis=1)
    estimate = grid.leaf_estimate[cells]
    assert np.all(measure <= 1.5 * estimate)
    assert measure.max() >= 0.3 * estimate.max()                    # and it is not a loose bound


# ------------------------------------------------------------------ reducer and lattice check


def test_shaded_sizes_match_a_direct_computation():
    """strategies.shaded_size, what the estimates and the limiter reduce coefficients by:
    sum_l W_cl sqrt((2l+1)/(4 pi)) |c_l.,c|_2, here by explicit loops."""
    rng = np.random.default_rng(RNG_SEED + 5)
    bands = 4
    weights = rng.uniform(0, 2, (3, bands))
    h = rng.standard_normal((6, 3, bands * bands, 3))
    got = strategies.shaded_size(weights, h)
    want = np.zeros((6, 3, 3))
    for m, c, a in product(range(6), range(3), range(3)):
        for l in range(bands):
            entries = [h[m, c, sh_index(l, k), a] for k in range(-l, l + 1)]
            want[m, c, a] += weights[c, l] * math.sqrt((2 * l + 1) / (4 * math.pi)) * math.sqrt(sum(e * e for e in entries))
    assert got.shape == (6, 3, 3)
    assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()


def test_domain_check_rejects_a_lattice_overflow():
    lo, hi = np.zeros(3), np.ones(3)
    GridDomain(lo, hi, (1, 1, 1), 20).check()                    # 2^20 < 2^21
    GridDomain(lo, hi, (2047, 1, 1), 10).check()                 # 2047 * 1024 < 2^21
    for root, depth in [((1, 1, 1), 21), ((2048, 1, 1), 10), ((1, 3, 1), 20)]:
        with pytest.raises(ValueError, match="lattice"):
            GridDomain(lo, hi, root, depth).check()
    with pytest.raises(ValueError, match="lattice"):
        GridBuilder(GridDomain(lo, hi, (1, 1, 4), 20), lighting.KernelCalls(), LIGHTS, BANDS, WEIGHTS,
                    render.cells_meeting_receivers([FLOOR]), None)
