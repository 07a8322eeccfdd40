"""derive.scene.grid.lighting: the scene's one lighting source (shh_kernels.light_sum, the emitted
lighting program, compiled and NumPy), with its culling, its chunks and its kernel accounting.

Every expectation is independent of the code under test: the mpmath evaluator of
derive.spherical_light (a separate derivation at 30 digits), Monte Carlo integration of
the SH basis over the light's cap, finite differences, brute-force culling, and hand-counted
kernel calls.  tests/test_lighting_kernel.py proves the emitted kernels themselves.
"""
import math

import mpmath
import numpy as np
import pytest

from derive import shading
from derive import spherical_light as SL
from derive.conventions import Level
from derive.scene.grid import lighting

RNG_SEED = 20240611


@pytest.fixture(scope="module")
def kernels():
    return lighting.KernelCalls()


def _as_float(values):
    return np.array(values, dtype=object).astype(float)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _light_at(x, direction, distance):
    return np.asarray(x, float) + distance * _unit(direction)


# (receiver x, light centre y, radius r): a generic light, far ones (r/d = 1e-3, 1e-8), a
# near-tangent one (d = 1.01 r), and one straight above (w = +z, the kernels' pole).
CONFIGS = {
    "generic": ((0.1, -0.2, 0.3), (0.7, 0.4, 1.5), 0.4),
    "far": ((0.3, 0.1, -0.2), tuple(_light_at((0.3, 0.1, -0.2), (0.3, -0.8, 0.5), 3.0)), 3e-3),
    "very_far": ((0.3, 0.1, -0.2), tuple(_light_at((0.3, 0.1, -0.2), (-0.5, 0.4, 0.2), 2.0)), 2e-8),
    "near_tangent": ((-0.2, 0.4, 0.1), tuple(_light_at((-0.2, 0.4, 0.1), (-0.6, 0.2, 0.7), 0.505)), 0.5),
    "pole": ((0.25, -0.5, 0.0), (0.25, -0.5, 1.0), 0.3),
}


def _reference(bands, x, y, r):
    ref = SL.evaluate(bands - 1, list(x), list(y), r, "hessian", dps=30)
    return _as_float(ref.values), _as_float(ref.gradients), _as_float(ref.hessians)


# ------------------------------------------------------------------ 1, 2: against mpmath


def _backends():
    out = ["numpy"]
    if lighting.shh_kernels.native.available():
        out.append("native")
    return out


def _one(kernels, x, y, r, bands, level):
    """(values (B,), gradients (B, 3) or None, Hessians (B, 3, 3) or None) of one light of unit radiance."""
    lights = lighting.Lights(np.array([y], float), np.array([r], float), np.ones((1, 3)))
    got = lighting.evaluate(kernels, lights, np.array([x], float), bands, level)
    pick = lambda a: None if a is None else a[0, 0]
    return pick(got.values), pick(got.gradients), pick(got.hessians)


# far lights (r/d = 1e-3, 1e-8: 1 - alpha formed without cancellation), near tangency, the pole
@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("bands", [1, 4, 9])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_single_light_matches_mpmath_reference(backend, name, bands):
    kernels = lighting.KernelCalls(backend)
    x, y, r = CONFIGS[name]
    d = np.linalg.norm(np.subtract(y, x))
    if name == "near_tangent":
        assert d == pytest.approx(1.01 * r, rel=1e-12)
    if name in ("far", "very_far"):
        assert r / d == pytest.approx(1e-3 if name == "far" else 1e-8, rel=1e-12)
    rv, rg, rh = _reference(bands, x, y, r)
    v, g, h = _one(kernels, x, y, r, bands, "hessian")
    assert v.shape == (bands**2,) and g.shape == (bands**2, 3) and h.shape == (bands**2, 3, 3)
    for got, want in ((v, rv), (g, rg), (h, rh)):
        scale = np.abs(want).max()
        assert scale > 0
        assert np.abs(got - want).max() <= 1e-13 * scale
    # the lower levels give the same numbers
    v1, g1, _ = _one(kernels, x, y, r, bands, Level.GRAD)
    v0, g0, h0 = _one(kernels, x, y, r, bands, "value")
    assert g0 is None and h0 is None
    assert np.abs(v0 - rv).max() <= 1e-13 * np.abs(rv).max()
    assert np.abs(v1 - rv).max() <= 1e-13 * np.abs(rv).max()
    assert np.abs(g1 - rg).max() <= 1e-13 * np.abs(rg).max()


@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("name", list(CONFIGS))
def test_packed_and_diagonal_hessians_are_the_full_ones_entries(backend, name):
    kernels = lighting.KernelCalls(backend)
    x, y, r = CONFIGS[name]
    rng = np.random.default_rng(RNG_SEED)
    # a few receivers around x, all outside the light
    pts = np.asarray(x, float) + 0.002 * r * rng.standard_normal((5, 3))
    assert np.all(np.linalg.norm(pts - np.asarray(y), axis=1) > r)
    lights = lighting.Lights(np.array([y], float), np.array([r]), np.ones((1, 3)))
    full = lighting.evaluate(kernels, lights, pts, 6, "hessian").hessians
    diag = lighting.evaluate(kernels, lights, pts, 6, "hessian", hessian_form="diagonal").hessians
    packed = lighting.evaluate(kernels, lights, pts, 6, "hessian", hessian_form="packed").hessians
    assert diag.shape == (5, 3, 36, 3) and packed.shape == (5, 3, 36, 6)
    want = np.diagonal(full, axis1=3, axis2=4)
    assert np.abs(diag - want).max() <= 1e-15 * np.abs(want).max()
    assert np.array_equal(packed, full[..., lighting.PACKED_ROWS, lighting.PACKED_COLS])


# ------------------------------------------------------------------ 3: Monte Carlo over the cap


def _cap_samples(rng, x, y, r, n):
    """n directions uniform on the cap of the light (y, r) seen from x, and the cap's solid
    angle.  Uniform on the sphere means d(cos theta) d(phi), so cos theta uniform on
    [alpha, 1] about the axis w is exactly uniform on the cap."""
    u = np.asarray(y, float) - np.asarray(x, float)
    d = np.linalg.norm(u)
    w = u / d
    rho = (r / d) ** 2
    alpha = math.sqrt(1 - rho)
    omega = 2 * math.pi * rho / (1 + alpha)                 # 2 pi (1 - alpha)
    helper = np.array([1.0, 0, 0]) if abs(w[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = _unit(np.cross(w, helper))
    e2 = np.cross(w, e1)
    cos_t = rng.uniform(alpha, 1.0, n)
    sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t**2))
    phi = rng.uniform(0, 2 * math.pi, n)
    dirs = (cos_t[:, None] * w + sin_t[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    return dirs, omega


def _mc_coefficients(kernels, rng, x, y, r, bands, n=200_000):
    """Omega mean(Y_lm) over the cap, and the sample std of Omega Y_lm."""
    dirs, omega = _cap_samples(rng, x, y, r, n)
    f = omega * kernels("sh", dirs, bands)[0]
    # fsum: a plain column sum of 2e5 terms would carry ~1e-11 of rounding, more than
    # the 1e-12 allowed for the constant Y_0^0 (whose sample std is 0)
    mean = np.array([math.fsum(col) for col in f.T]) / n
    return mean, f.std(axis=0, ddof=1)


MC_LIGHTS = [
    ((0.0, 0.0, 0.0), (0.6, -0.3, 0.8), 0.6),      # alpha ~ 0.69
    ((0.1, 0.2, -0.1), (0.1, 0.2, 1.1), 0.5),      # straight above
    ((0.0, 0.0, 0.0), (-0.7, 0.5, 0.2) / np.linalg.norm((-0.7, 0.5, 0.2)) * 0.505, 0.5),  # near tangent
]


@pytest.mark.parametrize("index", range(len(MC_LIGHTS)))
def test_single_light_matches_monte_carlo_over_the_cap(kernels, index):
    x, y, r = MC_LIGHTS[index]
    n = 200_000
    rng = np.random.default_rng(RNG_SEED + index)
    mc, std = _mc_coefficients(kernels, rng, x, y, r, 4, n)
    v, _, _ = _one(kernels, x, y, r, 4, "value")
    tol = 5 * std / math.sqrt(n) + 1e-12
    assert np.all(np.abs(mc - v) <= tol), np.abs(mc - v) / tol
    # not vacuous: the caps are large, so several coefficients are far from zero
    assert np.sum(np.abs(v) > 20 * tol) >= 4


def test_many_lights_match_monte_carlo_sum(kernels):
    x = np.array([0.2, -0.1, 0.05])
    lights = lighting.Lights(
        centers=np.array([[0.9, 0.3, 0.7], [-0.5, -0.6, 0.9], [0.1, 0.8, -0.4]]),
        radii=np.array([0.45, 0.3, 0.5]),
        radiance=np.array([[3.0, 1.0, 0.5], [0.2, 2.5, 1.0], [1.0, 0.4, 4.0]]))
    n = 200_000
    rng = np.random.default_rng(RNG_SEED + 100)
    mc = np.zeros((3, 16))
    var = np.zeros((3, 16))
    for y, r, rgb in zip(lights.centers, lights.radii, lights.radiance):
        mean, std = _mc_coefficients(kernels, rng, x, y, r, 4, n)
        mc += rgb[:, None] * mean[None, :]
        var += (rgb[:, None] * std[None, :]) ** 2 / n
    got = lighting.evaluate(kernels, lights, x[None, :], 4, "value")
    assert got.values.shape == (1, 3, 16)
    assert got.evaluated_pairs == 3 and got.skipped_pairs == 0
    tol = 5 * np.sqrt(var) + 1e-12
    assert np.all(np.abs(mc - got.values[0]) <= tol), np.abs(mc - got.values[0]) / tol
    assert np.sum(np.abs(got.values[0]) > 20 * tol) >= 10


# ------------------------------------------------------------------ 4: finite differences


FD_LIGHTS = lighting.Lights(
    centers=np.array([[0.8, 0.2, 1.0], [-0.6, 0.5, 0.7], [0.1, -0.9, 0.6]]),
    radii=np.array([0.3, 0.2, 0.4]),
    radiance=np.array([[2.0, 1.0, 0.5], [0.3, 1.5, 2.0], [1.0, 1.0, 1.0]]))
FD_POINTS = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [-0.4, 0.1, -0.2]])

# Central differences: error = truncation h^2/6 |f'''| + rounding ~ eps |f| / h.  The
# lights are 0.6 .. 1.4 away (length scale ~1, derivatives grow like (l+k)^k / d^k), so
# h = 1e-5 balances the two near eps^(1/3) ~ 6e-6: measured 5e-10 relative to the
# largest derivative (truncation: it is 5e-6 at h = 1e-3, 5e-8 at 1e-4, falling as h^2),
# with rounding ~1e-11.  1e-7 of the largest magnitude leaves
# three orders of margin and is still far below any real error (a wrong term of the
# product rule is an O(1) relative error).
FD_STEP = 1e-5
FD_TOL = 1e-7


def _central_differences(fn, points, h):
    """d fn / d x_a at each point, (M, ..., 3) from 6 evaluations per point."""
    offsets = np.concatenate([np.eye(3), -np.eye(3)]) * h                # (6, 3)
    shifted = (points[:, None, :] + offsets[None]).reshape(-1, 3)
    f = fn(shifted)
    f = f.reshape((len(points), 6) + f.shape[1:])
    return np.moveaxis((f[:, :3] - f[:, 3:]) / (2 * h), 1, -1)


def test_gradient_matches_finite_differences_of_values(kernels):
    fd = _central_differences(lambda p: lighting.evaluate(kernels, FD_LIGHTS, p, 5, "value").values,
                              FD_POINTS, FD_STEP)
    got = lighting.evaluate(kernels, FD_LIGHTS, FD_POINTS, 5, Level.GRAD).gradients
    assert got.shape == fd.shape == (3, 3, 25, 3)
    assert np.abs(got - fd).max() <= FD_TOL * np.abs(got).max()


def test_hessian_matches_finite_differences_of_gradients(kernels):
    fd = _central_differences(lambda p: lighting.evaluate(kernels, FD_LIGHTS, p, 5, Level.GRAD).gradients,
                              FD_POINTS, FD_STEP)
    got = lighting.evaluate(kernels, FD_LIGHTS, FD_POINTS, 5, "hessian")
    assert got.hessians.shape == fd.shape == (3, 3, 25, 3, 3)
    assert np.abs(got.hessians - fd).max() <= FD_TOL * np.abs(got.hessians).max()
    assert np.abs(got.hessians - np.swapaxes(got.hessians, -1, -2)).max() <= 1e-15 * np.abs(got.hessians).max()
    diag = lighting.evaluate(kernels, FD_LIGHTS, FD_POINTS, 5, "hessian", hessian_form="diagonal").hessians
    assert diag.shape == (3, 3, 25, 3)
    assert np.abs(diag - np.diagonal(got.hessians, axis1=-2, axis2=-1)).max() <= 1e-15 * np.abs(diag).max()


# ------------------------------------------------------------------ 5: skipping lights


def _kernel_bound(weights):
    """K_c = sum_l W_cl (2l+1)/(4 pi), written out."""
    return np.array([sum(w[l] * (2 * l + 1) / (4 * math.pi) for l in range(len(w))) for w in weights])


def _mp_solid_angle(r, d):
    with mpmath.workdps(40):
        r, d = mpmath.mpf(r), mpmath.mpf(d)
        return 2 * mpmath.pi * (1 - mpmath.sqrt(1 - r * r / (d * d)))


def _band_weights(bands, albedo):
    """W_cl = albedo_c |D_l| (the planner's form: weights are magnitudes)."""
    return np.outer(albedo, np.abs(shading.diffuse_factors(bands)))


SKIP_LIGHTS = lighting.Lights(
    centers=np.array([[1.5, 0.2, 0.3], [-1.2, -1.0, 0.8], [0.3, 1.4, -1.1], [-0.2, -0.3, 1.6]]),
    radii=np.array([0.05, 0.3, 0.02, 0.1]),
    radiance=np.array([[5.0, 3.0, 1.0], [0.5, 0.8, 2.0], [10.0, 10.0, 10.0], [1.0, 4.0, 0.2]]))


def test_kernel_bound_is_the_weighted_band_sum():
    w = _band_weights(5, [0.8, 0.5, 0.3])
    assert np.allclose(lighting.kernel_bound(w), _kernel_bound(w), rtol=1e-15, atol=0)


def _bounds(pts, support, lights, peaks):
    """Each light's bound peaks_j Omega(d - support) at each point, by mpmath (inf inside reach)."""
    out = np.full((len(pts), len(lights)), np.inf)
    for p in range(len(pts)):
        for j in range(len(lights)):
            reach = float(np.linalg.norm(pts[p] - lights.centers[j])) - support[p]
            if reach > lights.radii[j]:
                out[p, j] = peaks[j] * _mp_solid_angle(lights.radii[j], reach)
    return out


@pytest.mark.parametrize("tolerance", [1e-4, 3e-3, 0.5])
def test_skipped_lights_are_the_faintest_within_the_tolerance(tolerance):
    """Brute force per point: the skipped set is the longest prefix of lights sorted by bound
    whose bounds sum to at most the tolerance."""
    w = _band_weights(5, [0.8, 0.5, 0.3])
    peaks = lighting.light_peaks(SKIP_LIGHTS, lighting.kernel_bound(w))
    assert np.allclose(peaks, (SKIP_LIGHTS.radiance * _kernel_bound(w)[None, :]).max(axis=1), rtol=1e-15)
    rng = np.random.default_rng(RNG_SEED + 4)
    pts = rng.uniform(-3, 3, (60, 3))
    support = rng.uniform(0, 0.4, len(pts))
    dist = np.linalg.norm(pts[:, None, :] - SKIP_LIGHTS.centers[None], axis=2)
    skip = lighting.skipped_lights(dist, support, SKIP_LIGHTS.radii, peaks, tolerance)
    bounds = _bounds(pts, support, SKIP_LIGHTS, peaks)
    for p in range(len(pts)):
        total, expected = 0.0, set()
        for j in sorted(range(len(SKIP_LIGHTS)), key=lambda j: bounds[p, j]):
            if total + bounds[p, j] > tolerance * (1 + 1e-12):
                break
            total += bounds[p, j]
            expected.add(j)
        assert set(np.flatnonzero(skip[p])) == expected, p
        assert bounds[p, skip[p]].sum() <= tolerance * (1 + 1e-12)
    if tolerance == 3e-3:                 # between the extremes: some lights skipped, not all
        assert skip.any() and not skip.all()


def test_skipped_lights_edge_cases():
    w = _band_weights(3, [1.0, 1.0, 1.0])
    peaks = lighting.light_peaks(SKIP_LIGHTS, lighting.kernel_bound(w))
    dist = np.full((2, len(SKIP_LIGHTS)), 50.0)
    none = np.zeros(2)
    assert not lighting.skipped_lights(dist, none, SKIP_LIGHTS.radii, peaks, 0.0).any()
    # the largest possible bound of each light is the hemisphere limit Omega -> 2 pi
    assert lighting.skipped_lights(dist, none, SKIP_LIGHTS.radii, peaks, 2 * np.pi * peaks.sum() * 1.01).all()
    # a region that reaches into a light never skips it, whatever the tolerance
    near = dist.copy()
    near[:, 0] = SKIP_LIGHTS.radii[0] + 0.05
    assert not lighting.skipped_lights(near, np.full(2, 0.1), SKIP_LIGHTS.radii, peaks, 1e9)[:, 0].any()
    # a dark light costs nothing and is always skipped
    dark = np.r_[peaks[:3], 0.0]
    assert lighting.skipped_lights(near, none, SKIP_LIGHTS.radii, dark, 1e-12)[:, 3].all()


def test_skipped_lights_stay_below_the_cull_tolerance(kernels):
    bands = 5
    weights = _band_weights(bands, [0.8, 0.6, 0.9])
    n_lights = len(SKIP_LIGHTS)
    tol = 1e-2
    peaks = lighting.light_peaks(SKIP_LIGHTS, lighting.kernel_bound(weights))
    rng = np.random.default_rng(RNG_SEED + 5)
    pts = rng.uniform(-2.5, 2.5, (400, 3))
    dist = np.linalg.norm(pts[:, None, :] - SKIP_LIGHTS.centers[None], axis=2)
    pts = pts[np.all(dist > SKIP_LIGHTS.radii[None] * 1.05, axis=1)]
    dist = np.linalg.norm(pts[:, None, :] - SKIP_LIGHTS.centers[None], axis=2)
    full = lighting.evaluate(kernels, SKIP_LIGHTS, pts, bands, "value")
    culled = lighting.evaluate(kernels, SKIP_LIGHTS, pts, bands, "value", cull=(peaks, tol), chunk=64)
    skip = lighting.skipped_lights(dist, np.zeros(len(pts)), SKIP_LIGHTS.radii, peaks, tol)
    assert culled.skipped_pairs == int(skip.sum()) > 0           # not vacuous
    assert np.sum(skip.any(axis=0)) >= 3                          # several lights are skipped somewhere
    assert culled.evaluated_pairs + culled.skipped_pairs == len(pts) * n_lights
    assert full.skipped_pairs == 0
    # shaded difference for random normals: sum_l W_cl |sum_m dL_lm,c Y_lm(n)| <= tol (rigorous)
    normals = rng.standard_normal((len(pts), 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    y = lighting.KernelCalls()("sh", normals, bands)[0]                   # (P, B)
    l_of_i = np.concatenate([[l] * (2 * l + 1) for l in range(bands)])
    delta = full.values - culled.values                                    # (P, 3, B)
    per_band = np.zeros((len(pts), 3, bands))
    np.add.at(per_band, (slice(None), slice(None), l_of_i), delta * y[:, None, :])
    shaded = np.einsum("cl,pcl->pc", weights, np.abs(per_band))
    assert 0 < shaded.max() <= tol
    # the culled sum is exactly the sum over the lights that were not skipped
    kept = np.zeros_like(full.values)
    for j in range(n_lights):
        rows = np.flatnonzero(~skip[:, j])
        kept[rows] += lighting.evaluate(kernels, SKIP_LIGHTS.subset([j]), pts[rows], bands, "value").values
    assert np.abs(kept - culled.values).max() <= 1e-14 * np.abs(full.values).max()


# ------------------------------------------------------------------ 6: errors and kernel calls


def test_point_inside_or_on_a_light_raises(kernels):
    lights = lighting.Lights(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 0.0]]), np.array([0.5, 1.0]),
                             np.ones((2, 3)))
    inside = [0.125, 0.25, 1.0]
    with pytest.raises(ValueError, match=r"inside") as info:
        lighting.evaluate(kernels, lights, np.array([[0.0, 0.0, 0.0], inside]), 3, "value")
    assert str(inside) in str(info.value)
    on_surface = [1.0, 0.0, 0.0]                               # d = r = 1 exactly
    with pytest.raises(ValueError) as info:
        lighting.evaluate(kernels, lights, np.array([on_surface]), 3, "grad")
    assert str(on_surface) in str(info.value)
    with pytest.raises(ValueError, match="level must be one of value, grad, hessian, got 'curvature'"):
        lighting.evaluate(kernels, lights, np.zeros((1, 3)), 3, "curvature")
    with pytest.raises(ValueError, match="got 'gradient'"):             # one spelling: grad
        lighting.evaluate(kernels, lights, np.zeros((1, 3)), 3, "gradient")


def test_kernel_calls_count_calls_and_points():
    k = lighting.KernelCalls()
    rng = np.random.default_rng(RNG_SEED + 6)
    dirs = rng.standard_normal((12, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    out = k("sh", dirs[:5], 3)
    assert isinstance(out, tuple) and len(out) == 1 and out[0].shape == (5, 9)
    k("sh", dirs[:7], 3)
    g = k("sh_grad", dirs[:4], 2)
    assert len(g) == 2 and g[1].shape == (4, 4, 3)
    h = k("sh", dirs, 4)
    assert h[0].shape == (12, 16)
    assert k.calls[("sh", 3)] == 2 and k.points[("sh", 3)] == 12
    assert k.calls[("sh_grad", 2)] == 1 and k.points[("sh_grad", 2)] == 4
    assert k.calls[("sh", 4)] == 1 and k.points[("sh", 4)] == 12
    assert k.count("sh") == 3 and k.count("sh_grad") == 1 and k.count("sh_hessian") == 0
    assert k.summary() == {"sh/L3": {"calls": 2, "points": 12}, "sh/L4": {"calls": 1, "points": 12},
                           "sh_grad/L2": {"calls": 1, "points": 4}}
    with pytest.raises(ValueError, match="unknown kernel"):
        k("sh_laplacian", dirs, 3)
    assert sum(k.calls.values()) == 4


@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("level, kernel", [(Level.VALUE, "sh"), ("grad", "sh_grad"), (Level.HESSIAN, "sh_hessian")])
def test_each_level_calls_only_its_kernel(backend, level, kernel):
    """Points go in chunks, each chunk one call of the lighting kernel, counted as a call of the
    level's SH kernel over the chunk's light-point pairs: 10 points in chunks of 4 (4, 4, 2) with
    3 lights make 3 calls and 30 pairs; the numbers do not depend on the chunks."""
    k = lighting.KernelCalls(backend)
    m = 10
    pts = np.random.default_rng(RNG_SEED + 7).uniform(-0.3, 0.3, (m, 3))
    sample = lighting.evaluate(k, FD_LIGHTS, pts, 4, level, chunk=4)
    n_lights = len(FD_LIGHTS)
    assert dict(k.calls) == {(kernel, 4): 3}
    assert dict(k.points) == {(kernel, 4): m * n_lights}
    assert sample.evaluated_pairs == m * n_lights and sample.skipped_pairs == 0
    for other in {"sh", "sh_grad", "sh_hessian"} - {kernel}:
        assert k.count(other) == 0
    k2 = lighting.KernelCalls(backend)
    whole = lighting.evaluate(k2, FD_LIGHTS, pts, 4, level)
    assert dict(k2.calls) == {(kernel, 4): 1}
    for got, want in ((sample.values, whole.values), (sample.gradients, whole.gradients),
                      (sample.hessians, whole.hessians)):
        assert (got is None) == (want is None)
        if want is not None:
            assert np.array_equal(got, want)          # a point's sum does not depend on the chunk
    # the other backend: the same numbers, to the kernels' rounding
    other = lighting.evaluate(lighting.KernelCalls("numpy"), FD_LIGHTS, pts, 4, level)
    for got, want in ((whole.values, other.values), (whole.gradients, other.gradients),
                      (whole.hessians, other.hessians)):
        if want is not None:
            assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()
    # skipping: only the pairs not skipped reach the kernel
    k3 = lighting.KernelCalls(backend)
    peaks = np.array([1.0, 0.0, 1.0])                          # light 1 is dark: skipped everywhere
    part = lighting.evaluate(k3, FD_LIGHTS, pts, 4, level, cull=(peaks, 1e-12))
    assert dict(k3.points) == {(kernel, 4): 2 * m}
    assert part.evaluated_pairs == 2 * m and part.skipped_pairs == m
