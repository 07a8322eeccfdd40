"""Continuity across cells of different depth (derive.scene.grid.grid.constrain_hanging_vertices)
and the tricubic Hermite jet it reads (derive.scene.grid.interpolation.hermite_jet).

The octrees here are written by hand, with random data at every vertex, so that nothing about
a smooth field hides a jump: after the constraint, the interpolant must agree from both sides
of every face and edge where leaves of different depth meet (to rounding); before it, the same
probe must see jumps (so it can fail). Then the same on a real adaptive grid of a packaged scene.
"""
import dataclasses

import numpy as np
import pytest

from derive.scene.grid import grid as G
from derive.scene.grid import interpolation as I
from derive.scene.grid import lighting
from derive.scene.model import schema
from derive.scene.run import simulate
from derive.scene.run.planner import make_plan
from derive.conventions import Level

RNG_SEED = 9151
BANDS = 2


def _split(level, ijk):
    return [(level + 1, tuple(2 * np.array(ijk) + c)) for c in I.CORNERS]


def _hand_grid(leaves, root, depth, scheme, seed=RNG_SEED):
    """A Grid over [0, root] with these (level, ijk) leaves and random data at its vertices."""
    rng = np.random.default_rng(seed)
    domain = G.GridDomain(np.zeros(3), np.array(root, float), tuple(root), depth)
    level = np.array([lv for lv, _ in leaves], np.int64)
    ijk = np.array([c for _, c in leaves], np.int64)
    lattice = (ijk[:, None, :] + I.CORNERS[None]) << (depth - level)[:, None, None]
    keys = G._key(lattice)
    unique, first, inverse = np.unique(keys.ravel(), return_index=True, return_inverse=True)
    positions = lattice.reshape(-1, 3)[first] * domain.cell_size(depth)
    v, b = len(unique), BANDS * BANDS
    return G.Grid(domain, BANDS, positions, rng.standard_normal((v, 3, b)), rng.standard_normal((v, 3, b, 3)),
                  level, ijk, inverse.reshape(-1, 8), None, scheme=scheme,
                  twists=rng.standard_normal((v, 3, b, 3)) if scheme == "hermite" else None)


def _largest_jump(grid, samples=400, seed=RNG_SEED):
    """(largest |difference| between the two sides, number of probes) over random points on the
    faces and edges of every leaf where the neighbour beyond is a leaf of another depth."""
    rng = np.random.default_rng(seed)
    h = grid.domain.cell_size(grid.leaf_level)
    lo = grid.domain.lo + grid.leaf_ijk * h
    worst, probes = 0.0, 0
    for _ in range(samples // 8):
        for fixed in ([0], [1], [2], [0, 1], [1, 2], [0, 2]):          # faces, then edges
            t = rng.uniform(0, 1, (len(lo), 3))
            step = np.zeros((len(lo), 3))
            for axis in fixed:
                side = rng.integers(0, 2, len(lo))
                t[:, axis] = side
                step[:, axis] = np.where(side == 1, 1.0, -1.0)
            points = lo + t * h
            beyond = grid.locate(points + 1e-9 * step * h)
            mine = np.flatnonzero((beyond >= 0) & (grid.leaf_level[np.maximum(beyond, 0)] != grid.leaf_level))
            if not len(mine):
                continue
            a = grid.interpolate(points[mine], mine)
            b = grid.interpolate(points[mine], beyond[mine])
            worst = max(worst, float(np.abs(a - b).max()))
            probes += len(mine)
    return worst, probes


ONE_SPLIT = [(0, (0, 0, 0))] + _split(0, (1, 0, 0))
TWO_LEVELS = [(0, (0, 0, 0))] + [leaf for leaf in _split(0, (1, 0, 0)) if leaf[1] != (2, 0, 0)] + _split(1, (2, 0, 0))
CORNER_OF_THREE = [(0, (0, 0, 0)), (0, (1, 0, 0)), (0, (0, 1, 0))] + _split(0, (1, 1, 0))
OCTREES = {"one split": (ONE_SPLIT, (2, 1, 1)), "two levels": (TWO_LEVELS, (2, 1, 1)),
           "edge of three coarse cells": (CORNER_OF_THREE, (2, 2, 1))}


def test_hanging_vertices_of_one_split_cell_are_the_five_on_the_shared_face():
    grid = _hand_grid(ONE_SPLIT, (2, 1, 1), 3, "hermite")
    vertices, leaves = G.hanging_vertices(grid)
    on_face = grid.positions[vertices]
    assert len(vertices) == 5
    assert np.all(leaves == 0)                                        # the unsplit cell
    np.testing.assert_array_equal(on_face[:, 0], 1.0)
    corners = {(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)}
    assert not any((y, z) in corners for y, z in on_face[:, 1:].tolist())


def test_a_vertex_hangs_on_its_coarsest_leaf():
    grid = _hand_grid(TWO_LEVELS, (2, 1, 1), 3, "hermite")
    vertices, leaves = G.hanging_vertices(grid)
    # every hanging vertex lies on the coarse cell's face x = 1 or on a level-1 cell's boundary
    # inside the split cell; those on x = 1 hang on leaf 0 (level 0), whatever finer leaf they touch
    on_face = grid.positions[vertices][:, 0] == 1.0
    assert on_face.any() and (~on_face).any()
    assert np.all(leaves[on_face] == 0)
    assert np.all(grid.leaf_level[leaves[~on_face]] == 1)


@pytest.mark.parametrize("scheme", ["hermite", "trilinear"])
@pytest.mark.parametrize("octree", sorted(OCTREES))
def test_constrained_grids_are_continuous_across_depths(scheme, octree):
    leaves, root = OCTREES[octree]
    grid = _hand_grid(leaves, root, 3, scheme)
    jump_before, probes = _largest_jump(grid)
    assert probes > 100
    assert jump_before > 1e-2                                          # the probe sees jumps
    assert G.constrain_hanging_vertices(grid) > 0
    jump_after, _ = _largest_jump(grid)
    assert jump_after < 1e-12 * max(1.0, float(np.abs(grid.values).max())), (jump_before, jump_after)


def test_taylor_blend_is_left_as_it_is():
    grid = _hand_grid(ONE_SPLIT, (2, 1, 1), 3, "taylor_blend")
    before = grid.values.copy()
    assert G.constrain_hanging_vertices(grid) == 0
    np.testing.assert_array_equal(grid.values, before)


def test_a_hermite_grid_with_hanging_vertices_needs_twists():
    grid = _hand_grid(ONE_SPLIT, (2, 1, 1), 3, "hermite")
    grid.twists = None
    with pytest.raises(ValueError, match="needs twists at its vertices"):
        G.constrain_hanging_vertices(grid)


# Tricubic monomials whose f_xyz is constant (x y z itself, and every term missing an axis):
# Hermite with exact corner data reproduces them, the per-cell f_xyz estimate included.
REPRODUCED = [e for e in np.ndindex(4, 4, 4) if min(e) == 0 or e == (1, 1, 1)]


def _monomials(points, coefficients, derivative):
    """sum_k c_k d^derivative (x^a y^b z^c) at ``points`` (P, 3): (P,) per coefficient column."""
    out = np.zeros((len(points),) + coefficients.shape[1:])
    for c, e in zip(coefficients, REPRODUCED):
        factor, powers = 1.0, []
        for a in range(3):
            factor *= 1.0 if not derivative[a] else e[a]
            powers.append(e[a] - derivative[a])
        if factor == 0.0:
            continue
        out += factor * np.prod(points ** np.array(powers), axis=1)[:, None] * c
    return out


def test_the_hermite_jet_is_exact_for_the_polynomials_it_reproduces():
    rng = np.random.default_rng(RNG_SEED)
    n = 200
    coefficients = rng.standard_normal((len(REPRODUCED), 2))
    lo = rng.uniform(-1, 1, (n, 3))
    h = rng.uniform(0.2, 0.5, (n, 3))
    corners = (lo[:, None, :] + I.CORNERS[None] * h[:, None, :]).reshape(-1, 3)
    data = {d: _monomials(corners, coefficients, d).reshape(n, 8, 2) for d in I.JET}
    values = data[(0, 0, 0)]
    gradients = np.stack([data[d] for d in I.JET[1:4]], axis=-1)
    twists = np.stack([data[d] for d in I.JET[4:7]], axis=-1)
    t = rng.uniform(0, 1, (n, 3))
    jet = I.hermite_jet(t, h, values, gradients, twists)
    for k, wanted in enumerate(I.JET):
        exact = _monomials(lo + t * h, coefficients, wanted)
        np.testing.assert_allclose(jet[..., k], exact, rtol=1e-9, atol=1e-9 * np.abs(exact).max(), err_msg=str(wanted))
    np.testing.assert_allclose(jet[..., 0], I.hermite(t, h, values, gradients, twists), rtol=1e-14, atol=1e-14)
    # the stored twists are read: without them the interpolant is another one
    assert not np.allclose(I.hermite(t, h, values, gradients, twists * 0.0), jet[..., 0])


def test_the_hermite_jet_at_a_corner_is_the_corner_data():
    rng = np.random.default_rng(RNG_SEED + 1)
    n = 50
    h = rng.uniform(0.2, 0.5, (n, 3))
    values, gradients, twists = (rng.standard_normal((n, 8) + s) for s in ((), (3,), (3,)))
    for k, bits in enumerate(I.CORNERS):
        jet = I.hermite_jet(np.tile(bits.astype(float), (n, 1)), h, values, gradients, twists, derivatives=I.JET[:7])
        np.testing.assert_allclose(jet[:, 0], values[:, k], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(jet[:, 1:4], gradients[:, k], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jet[:, 4:7], twists[:, k], rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def hermite_builds():
    """twists ("estimated", the default, or "lit") -> (builder, adaptive grid) of the default scene."""
    scene = schema.load_scene("default")
    scene = dataclasses.replace(scene, grid=dataclasses.replace(scene.grid, interpolation="hermite"))
    plan = make_plan(scene, compare=True)
    built = {}

    def build(twists):
        if twists not in built:
            builder = simulate._builder(scene, plan, lighting.KernelCalls(), None, twists=twists)
            built[twists] = builder, builder.adaptive(scene.grid.tolerance, 2500, None)
        return built[twists]
    return build


@pytest.mark.parametrize("twists", ["estimated", "lit"])
def test_an_adaptive_hermite_grid_is_continuous_across_depths(hermite_builds, twists):
    _, grid = hermite_builds(twists)
    assert grid.twists is not None                   # stored per vertex, lit or estimated
    assert len(grid.stats.depth_histogram) > 1 and grid.stats.constrained_vertices > 0
    jump, probes = _largest_jump(grid, samples=80)
    assert probes > 100
    assert jump < 1e-12 * float(np.abs(grid.values).max())


def test_an_adaptive_hermite_grid_stores_the_hessians_twists(hermite_builds):
    """Every lit vertex keeps its own lighting (the subdivide rule overwrites none): with the slope
    limiter off, its twists (lit) are its Hessian's (the guard shells and culling as the grid's)."""
    builder, _ = hermite_builds("lit")
    builder.slope_limiter = False
    try:
        grid = builder.adaptive(1e-3, 2500, None)
    finally:
        builder.slope_limiter = True
    assert grid.stats.derived_vertices > 0 and grid.stats.vertices == grid.stats.lit_vertices + grid.stats.derived_vertices
    lit = np.arange(grid.stats.lit_vertices)
    free = lit[:: max(1, len(lit) // 64)]
    lattice = grid.lattice()[free]
    depth = grid.domain.max_depth
    zeros = np.full(lattice.shape, depth)
    for k in range(depth):
        zeros = np.where((lattice >> k) & 1, np.minimum(zeros, k), zeros)
    # the support the builder gave each vertex (the diagonal of the coarsest cell it was first a corner
    # of) sets its culling: no finer than its lattice allows
    support = np.linalg.norm(grid.domain.cell_size(depth - zeros.min(axis=1)), axis=1)
    exact = lighting.evaluate(builder.kernels, builder.lights, grid.positions[free], builder.bands, Level.HESSIAN,
                              support=support, shells=True, cull=builder.cull)
    # shells (R <= clearance) cannot touch a vertex no closer to any light than its clearance
    far = ~np.any(np.linalg.norm(grid.positions[free][:, None] - builder.lights.centers[None], axis=2)
                  < builder.lights.clearance[None], axis=1)
    assert far.sum() >= 16
    want = np.stack([exact.hessians[..., 1, 2], exact.hessians[..., 0, 2], exact.hessians[..., 0, 1]], axis=-1)
    scale = float(np.abs(want).max())
    np.testing.assert_allclose(grid.values[free][far], exact.values[far], rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose(grid.twists[free][far], want[far], rtol=1e-9, atol=1e-9 * scale)


def test_estimated_vertex_twists_are_exact_for_a_quadratic_field():
    """grid.vertex_twists (twists = "estimated"): differences of the gradients along the finest leaves'
    edges are exact where the gradients are linear, at every vertex of an octree of two depths."""
    grid = _hand_grid(TWO_LEVELS, (2, 1, 1), 3, "hermite")
    rng = np.random.default_rng(RNG_SEED + 2)
    a, b, c = rng.standard_normal((3, 3, BANDS * BANDS))        # f = a xy + b xz + c yz + x^2
    x, y, z = (grid.positions[:, k, None, None] for k in range(3))
    grid.gradients = np.stack([a * y + b * z + 2 * x, a * x + c * z, b * x + c * y], axis=-1)
    twists = G.vertex_twists(grid)
    want = np.broadcast_to(np.stack([c, b, a], axis=-1), twists.shape)
    np.testing.assert_allclose(twists, want, rtol=1e-12, atol=1e-12)
