"""derive.scene.grid.grid's error metrics (grid.metric): the paper's eigenvalue metric, absolute and
relative, beside the diagonal estimate; the estimates of cubic Hermite's own error (the Hermite
consistency, the light-distance bound, their combination) and the oracle; and the planner's levels
for each interpolation.

Expectations come from hand-made Hessians with known eigenvalues, polynomial fields whose Hermite
error is known in closed form, the closed forms of the metrics' definitions (METRICS in
derive/scene/grid/strategies.py), direct lighting evaluations and kernel-call counts.
"""
import math

import numpy as np
import pytest

from derive import shading
from derive.conventions import Level
from derive.scene.grid import grid as G
from derive.scene.grid import lighting, strategies
from derive.scene.run import planner
from derive.scene.render import render
from derive.scene.model import schema
from derive.scene.model.schema import Material, Plane
from test_scene_planner import DIFFUSE, ONE_LIGHT, TINY

BANDS = 2
WEIGHTS = np.tile(shading.diffuse_factors(BANDS), (3, 1))
SCALE = WEIGHTS * np.sqrt((2 * np.arange(BANDS) + 1) / (4 * math.pi))[None, :]


def test_the_schema_and_the_grid_name_the_same_metrics():
    assert schema.METRICS == tuple(strategies.METRICS)


def test_the_eigen_metrics_factor_takes_the_largest_magnitude_eigenvalue_band_by_band():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    eig = {0: (1.0, -3.0, 2.0), 1: (0.5, 0.25, -0.125), 2: (-2.0, 1.0, 1.0), 3: (0.0, 4.0, -1.0)}
    h = np.zeros((1, 3, BANDS * BANDS, 3, 3))
    for i, lam in eig.items():
        h[0, :, i] = q @ np.diag(lam) @ q.T                      # a rotated diagonal: eigenvalues lam
    packed = h[..., [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]      # xx xy xz yy yz zz
    got = strategies.metric_factor(strategies.metric("eigen_absolute"), WEIGHTS, packed)
    largest = np.array([3.0, 0.5, 2.0, 4.0])
    want = SCALE[:, 0] * largest[0] + SCALE[:, 1] * np.sqrt((largest[1:] ** 2).sum())
    np.testing.assert_allclose(got[0, :, 0], want, rtol=1e-12)


def test_the_shaded_size_of_the_coefficients():
    v = np.arange(12.0).reshape(1, 3, 4)
    want = SCALE[:, 0] * np.abs(v[0, :, 0]) + SCALE[:, 1] * np.linalg.norm(v[0, :, 1:], axis=1)
    np.testing.assert_allclose(strategies.shaded_size(WEIGHTS, v)[0], want, rtol=1e-12)


DOMAIN = G.GridDomain(np.array([-1.0, -1.0, -0.1]), np.array([1.0, 1.0, 0.3]), (2, 2, 1), 4)
LIGHTS = lighting.Lights(centers=np.array([[0.5, 0.4, 1.0]]), radii=np.array([0.15]),
                         radiance=np.array([[4.0, 3.0, 2.0]]))
FLOOR = Plane("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), Material((0.8, 0.8, 0.8), (0.0, 0.0, 0.0), None))


def _builder(metric, kernels=None):
    return G.GridBuilder(DOMAIN, kernels or lighting.KernelCalls(), LIGHTS, BANDS, WEIGHTS,
                         render.cells_meeting_receivers([FLOOR]), None, metric=metric)


@pytest.mark.parametrize("metric", ["eigen_absolute", "eigen_relative"])
def test_eigen_metrics_follow_their_definition_on_the_root_cells(metric):
    builder = _builder(metric)
    ijk = builder.root_cells()
    level = np.zeros(len(ijk), np.int64)
    corners = builder.ensure_vertices(level, ijk, Level.HESSIAN)
    got = builder.estimate(level, corners)
    # from scratch: full Hessians and values at the corners, then the definition
    sample = lighting.evaluate(lighting.KernelCalls(), LIGHTS, builder.positions, BANDS, Level.HESSIAN)
    largest = np.abs(np.linalg.eigvalsh(sample.hessians)).max(axis=-1)   # (V, 3, B)
    lam = np.zeros((len(largest), 3))
    for l in range(BANDS):                                                 # band by band, by hand
        lam += SCALE[None, :, l] * np.sqrt((largest[:, :, l * l:(l + 1) ** 2] ** 2).sum(axis=2))
    if metric == "eigen_relative":
        size = strategies.shaded_size(WEIGHTS, sample.values)
        lam = lam / np.maximum(size, strategies.RELATIVE_FLOOR * size.max())
    h = DOMAIN.cell_size(0)
    want = (h ** 2).sum() / 2 * lam[corners].max(axis=(1, 2))
    np.testing.assert_allclose(got, want, rtol=1e-10)


# tolerances at which each metric stops by its tolerance on this scene (their scales differ:
# |dx|^2 / 2 against 1/8 per axis; the relative metric is a fraction)
TOLERANCE = {"diagonal": 1e-3, "eigen_absolute": 3e-2, "eigen_relative": 0.2, "hermite_consistency": 3e-5,
             "light_distance": 1e-4, "hermite_combined": 3e-5, "oracle": 3e-3}


@pytest.mark.parametrize("metric", list(strategies.METRICS))
def test_every_metric_stops_with_every_leaf_within_its_tolerance(metric):
    """Threshold refinement, as in the paper: split while an estimate exceeds the tolerance."""
    grid = _builder(metric).adaptive(TOLERANCE[metric], max_vertices=3000)
    assert grid.stats.stopped_by == "tolerance"
    assert grid.leaf_level.max() > grid.leaf_level.min()
    assert (grid.leaf_estimate <= TOLERANCE[metric]).all()
    # halving the tolerance refines: more vertices, every estimate below the new one
    finer = _builder(metric).adaptive(TOLERANCE[metric] / 2, max_vertices=6000)
    assert finer.stats.stopped_by == "tolerance" and finer.stats.lit_vertices > grid.stats.lit_vertices
    assert (finer.leaf_estimate <= TOLERANCE[metric] / 2).all()


@pytest.mark.parametrize("metric", ["diagonal", "eigen_absolute"])
def test_absolute_metrics_refine_toward_the_light(metric):
    """The deepest leaves lie nearer the light's foot than the average leaf."""
    grid = _builder(metric).adaptive(TOLERANCE[metric], max_vertices=3000)
    real = slice(0, grid.stats.real_leaves)       # the refinement's leaves (the virtual ones follow them)
    grid.leaf_ijk, grid.leaf_level = grid.leaf_ijk[real], grid.leaf_level[real]
    centers = DOMAIN.lo + (grid.leaf_ijk + 0.5) * DOMAIN.cell_size(grid.leaf_level)
    distance = np.linalg.norm(centers[:, :2] - LIGHTS.centers[0, :2], axis=1)
    deepest = grid.leaf_level == grid.leaf_level.max()
    assert distance[deepest].mean() < 0.75 * distance.mean(), (distance[deepest].mean(), distance.mean())


def test_a_bad_metric_is_named():
    with pytest.raises(ValueError, match=f"metric must be one of {', '.join(strategies.METRICS)}, got 'max'"):
        _builder("max")
    assert "hermite_combined" in strategies.METRICS and "oracle" in strategies.METRICS


def test_the_diagonal_metric_keeps_per_axis_factors_and_eigen_metrics_one_per_channel():
    for metric, width in (("diagonal", 3), ("eigen_absolute", 1), ("eigen_relative", 1)):
        builder = _builder(metric, lighting.KernelCalls(backend="numpy"))
        ijk = builder.root_cells()
        builder.ensure_vertices(np.zeros(len(ijk), np.int64), ijk, Level.HESSIAN)
        assert builder.factor.shape == (len(builder.positions), 3, width)


def _plan(grid_keys):
    """The plan of the planner tests' small scene with extra [grid] keys (after cull_tolerance)."""
    text = TINY.format(mode="adaptive", cull=f"0.001\n{grid_keys}", lights=ONE_LIGHT, material=DIFFUSE)
    return planner.make_plan(schema.parse_scene(text), compare=True)


def test_the_planner_gives_a_trilinear_uniform_grid_values_only():
    assert _plan('interpolation = "trilinear"').levels["uniform grid"] is Level.VALUE
    assert _plan('interpolation = "hermite"').levels["uniform grid"] is Level.GRAD
    assert _plan("").levels["uniform grid"] is Level.GRAD
    assert _plan('metric = "eigen_relative"').levels["adaptive grid"] is Level.HESSIAN


def test_a_trilinear_uniform_grid_evaluates_no_gradient():
    kernels = lighting.KernelCalls(backend="numpy")
    builder = G.GridBuilder(DOMAIN, kernels, LIGHTS, BANDS, WEIGHTS, render.cells_meeting_receivers([FLOOR]), None,
                            scheme="trilinear")
    grid = builder.uniform(2)
    assert {name for name, _ in kernels.calls} == {"sh"}
    assert grid.storage_bytes() < grid.values.nbytes + grid.gradients.nbytes


def _analytic_field():
    """f, grad f, H f of a smooth non-polynomial field, differentiated by SymPy (not by the code
    under test)."""
    import sympy as sp
    x, y, z = sp.symbols("x y z")
    f = sp.sin(1.3 * x - 0.4 * y) * sp.exp(0.5 * z) + 0.2 * x * y * z ** 2 + sp.cos(0.7 * y + 0.9 * z)
    variables = (x, y, z)
    grad = [sp.diff(f, v) for v in variables]
    hess = [[sp.diff(f, a, b) for b in variables] for a in variables]
    as_array = lambda e: (lambda p: np.asarray(sp.lambdify(variables, e, "numpy")(*p.T), float))
    return as_array(f), (lambda p: np.stack([as_array(g)(p) * np.ones(len(p)) for g in grad], -1)), \
        (lambda p: np.stack([np.stack([as_array(e)(p) * np.ones(len(p)) for e in row], -1) for row in hess], -2))


@pytest.mark.parametrize("h", [0.1, 0.02])
def test_the_eigenvalue_bound_holds_the_true_taylor_error_of_an_analytic_field(h):
    """|f(v + d) - f(v) - grad f(v) . d| <= |lambda|_max |d|^2 / 2 up to the third-order term,
    and it is attained along the top eigenvector: the paper's metric is the right bound."""
    f, grad, hess = _analytic_field()
    rng = np.random.default_rng(11)
    v = rng.uniform(-1.0, 1.0, (4000, 3))
    eigenvalues, eigenvectors = np.linalg.eigh(hess(v))
    top = np.abs(eigenvalues).argmax(axis=1)
    lam = np.abs(eigenvalues[np.arange(len(v)), top])
    keep = lam > 0.05
    v, lam, top_vector = v[keep], lam[keep], eigenvectors[keep, :, top[keep]]
    random = rng.standard_normal(v.shape)
    random *= (h * rng.uniform(0.2, 1.0, len(v)) / np.linalg.norm(random, axis=1))[:, None]
    for d, attained in ((random, False), (h * top_vector, True)):
        remainder = np.abs(f(v + d) - f(v) - np.einsum("pa,pa->p", grad(v), d))
        ratio = remainder / (lam * (d * d).sum(axis=1) / 2)
        assert ratio.max() <= 1 + 4 * h, ratio.max()              # the third-order term is O(|d|) relative
        if attained:
            assert np.abs(ratio - 1).max() <= 4 * h, np.abs(ratio - 1).max()


def test_the_eigen_metric_bounds_a_cells_interpolation_error_on_an_analytic_field():
    """The grid's eigen_absolute estimate of a cell (eigenvalue_reducer, |dx|^2 / 2 with |dx| the
    cell's diagonal) bounds the taylor_blend error inside it, up to the third-order term."""
    from derive.scene.grid import interpolation as I
    f, grad, hess = _analytic_field()
    rng = np.random.default_rng(12)
    n, size = 3000, 0.05
    lo = rng.uniform(-1.0, 1.0 - size, (n, 3))
    h = np.full((n, 3), size)
    corners = (lo[:, None, :] + I.CORNERS[None] * size).reshape(-1, 3)
    one_band = np.ones((3, 1))                                       # one coefficient, weight 1
    full = np.broadcast_to(hess(corners)[:, None, None], (len(corners), 3, 1, 3, 3))
    factor = strategies.metric_factor(strategies.metric("eigen_absolute"), one_band,
                                      full[..., [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]])
    estimate = (h ** 2).sum(axis=1) / 2 * factor[:, 0, 0].reshape(n, 8).max(axis=1)
    t = rng.uniform(0, 1, (n, 3))
    got = I.taylor_blend(t, h, f(corners).reshape(n, 8), grad(corners).reshape(n, 8, 3))
    error = np.abs(got - f(lo + t * h)) * math.sqrt(1 / (4 * math.pi))   # the reducer's band-0 weight
    assert np.all(error <= estimate * (1 + 0.2)), (error / estimate).max()
    assert (error / estimate).max() > 0.05, (error / estimate).max()   # a bound, not a loose constant


# --- the estimates of cubic Hermite's own error ------------------------------------------------------

def _polynomial_corners(f, grad, diag, lo, h):
    """Corner data (n, 8, 3 channels, 1 coefficient[, 3]) of a scalar field on cells [lo, lo + h]."""
    from derive.scene.grid import interpolation as I
    corners = lo[:, None, :] + I.CORNERS[None] * h[:, None, :]                    # (n, 8, 3)
    tile = lambda a: np.repeat(a[:, :, None, None], 3, axis=2) if a.ndim == 2 else np.repeat(a[:, :, None, None, :], 3, axis=2)
    return tile(f(corners)), tile(grad(corners)), tile(diag(corners))


ONE = np.ones((3, 1))                                          # one coefficient, band weight 1
ONE_SCALE = math.sqrt(1 / (4 * math.pi))                        # its shaded-size factor


def test_hermite_consistency_is_zero_on_a_cubic_field():
    rng = np.random.default_rng(21)
    c = rng.standard_normal(10)
    f = lambda p: (c[0] + c[1] * p[..., 0] ** 3 + c[2] * p[..., 0] ** 2 * p[..., 1] + c[3] * p[..., 1] * p[..., 2] ** 2
                   + c[4] * p[..., 0] * p[..., 1] * p[..., 2] + c[5] * p[..., 2] ** 3 + c[6] * p[..., 1] ** 2)
    grad = lambda p: np.stack([3 * c[1] * p[..., 0] ** 2 + 2 * c[2] * p[..., 0] * p[..., 1] + c[4] * p[..., 1] * p[..., 2],
                               c[2] * p[..., 0] ** 2 + c[3] * p[..., 2] ** 2 + c[4] * p[..., 0] * p[..., 2] + 2 * c[6] * p[..., 1],
                               2 * c[3] * p[..., 1] * p[..., 2] + c[4] * p[..., 0] * p[..., 1] + 3 * c[5] * p[..., 2] ** 2], -1)
    diag = lambda p: np.stack([6 * c[1] * p[..., 0] + 2 * c[2] * p[..., 1], 2 * c[6] + 0 * p[..., 0],
                               2 * c[3] * p[..., 1] + 6 * c[5] * p[..., 2]], -1)
    lo, h = rng.uniform(-1, 1, (50, 3)), rng.uniform(0.05, 0.5, (50, 3))
    est = strategies.hermite_consistency(h, *_polynomial_corners(f, grad, diag, lo, h), ONE)
    assert est.shape == (50, 3) and np.abs(est).max() < 1e-12 * (1 + np.abs(c).max())


def test_hermite_consistency_is_the_largest_error_of_a_quartic_along_an_axis():
    """For f = c x^4 (fourth derivative 24 c) the cubic Hermite segment errs by c t^2 (1 - t)^2 h^4,
    largest 24 c h^4 / 384; the estimate (h^2 / 32 times the mismatch of the second derivatives) is
    exactly that."""
    from derive.scene.grid import interpolation as I
    rng = np.random.default_rng(22)
    n, cq = 40, 1.7
    lo, h = rng.uniform(-1, 1, (n, 3)), rng.uniform(0.05, 0.5, (n, 3))
    f = lambda p: cq * p[..., 0] ** 4
    grad = lambda p: np.stack([4 * cq * p[..., 0] ** 3, 0 * p[..., 0], 0 * p[..., 0]], -1)
    diag = lambda p: np.stack([12 * cq * p[..., 0] ** 2, 0 * p[..., 0], 0 * p[..., 0]], -1)
    values, gradients, diagonals = _polynomial_corners(f, grad, diag, lo, h)
    est = strategies.hermite_consistency(h, values, gradients, diagonals, ONE)[:, 0] / ONE_SCALE
    # the true largest error along x, measured by the tricubic itself on a fine line through the cell
    t = np.linspace(0, 1, 401)
    worst = np.zeros(n)
    for k in range(len(t)):
        tt = np.tile([t[k], 0.3, 0.6], (n, 1))
        got = I.hermite(tt, h, values[:, :, 0, 0], gradients[:, :, 0, 0], np.zeros((n, 8, 3)))
        worst = np.maximum(worst, np.abs(got - f(lo + tt * h)))
    np.testing.assert_allclose(est, 24 * cq * h[:, 0] ** 4 / 384, rtol=1e-9)
    np.testing.assert_allclose(worst, est, rtol=2e-4)
    assert np.all(est > 0)


def test_the_distance_bound_holds_the_measured_error_of_cells_near_a_light():
    """On random cells whose nearest point lies 1.5-12 radii from a light (no closer than its
    clearance, where shading points lie), the bound is at least the tricubic's error from exact
    values, gradients and twists at the corners, measured at points inside; and it is not loose
    by orders of magnitude."""
    from derive.scene.grid import interpolation as I
    rng = np.random.default_rng(23)
    bands = 4
    weights = np.abs(rng.uniform(0.2, 2.0, (3, bands)))
    light = lighting.Lights(np.array([[0.1, -0.2, 0.3]]), np.array([0.05]), np.array([[1.0, 0.6, 0.3]]),
                            np.array([0.075]))
    n = 60
    h = rng.uniform(0.02, 0.4, (n, 3))
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    near = light.centers[0] + direction * (light.radii[0] * rng.uniform(1.5, 12.0, n))[:, None]
    lo = near - h * (direction < 0)            # the cell's corner nearest the light is ``near``
    corners = (lo[:, None, :] + I.CORNERS[None] * h[:, None, :]).reshape(-1, 3)
    exact = lighting.evaluate(lighting.KernelCalls(), light, corners, bands, Level.HESSIAN)
    B = bands * bands
    values = exact.values.reshape(n, 8, 3, B)
    gradients = exact.gradients.reshape(n, 8, 3, B, 3)
    twists = I.hessian_twists(exact.hessians).reshape(n, 8, 3, B, 3)
    peaks = light.radiance * lighting.kernel_bound(weights)[None, :]
    bound = strategies.distance_bound(lo, lo + h, light.centers, light.radii, light.clearance, peaks, bands, False)
    worst = np.zeros((n, 3))
    t = rng.uniform(0, 1, (64, 3))
    for k in range(len(t)):
        tt = np.tile(t[k], (n, 1))
        points = lo + tt * h
        keep = np.linalg.norm(points - light.centers[0], axis=1) >= light.clearance[0]
        got = I.hermite(tt, h, values, gradients, twists)
        truth = lighting.evaluate(lighting.KernelCalls(), light, points, bands, Level.VALUE).values
        err = strategies.shaded_size(weights, got - truth)
        worst = np.where(keep[:, None], np.maximum(worst, err), worst)
    assert np.all(worst <= bound), (worst / bound).max()
    assert (worst / bound).max() > 1e-3, (worst / bound).max()     # a bound of the right size, not a constant


def test_the_oracle_is_the_largest_sampled_error():
    """The oracle metric's estimate of a root cell is the largest band-weighted error of its
    interpolant at the 27 sample points against the lighting there."""
    builder = _builder("oracle")
    ijk = builder.root_cells()
    level = np.zeros(len(ijk), np.int64)
    corners = builder.ensure_vertices(level, ijk, Level.HESSIAN)
    got = builder.estimate(level, corners, ijk)
    h = DOMAIN.cell_size(0)
    for c in range(len(ijk)):
        points = DOMAIN.lo + (ijk[c] + strategies.ORACLE_POINTS) * h
        truth = lighting.evaluate(lighting.KernelCalls(), LIGHTS, points, BANDS, Level.VALUE).values
        t = strategies.ORACLE_POINTS
        value = G.interpolation.taylor_blend(t, np.tile(h, (27, 1)), builder.values[corners[c]][None].repeat(27, 0),
                                             builder.gradients[corners[c]][None].repeat(27, 0))
        want = strategies.shaded_size(WEIGHTS, value - truth).max()
        assert got[c] == pytest.approx(want, rel=1e-12)
