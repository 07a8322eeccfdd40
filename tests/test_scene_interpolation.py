"""derive.scene.grid.interpolation: what each scheme reproduces exactly, its measured order of
accuracy (analytic field with analytic gradients, and the SH lighting field of
derive.scene.studies.order), continuity across a shared face, Hermite's corner data, and the grid's
choice of scheme.

Expectations come from the polynomial spaces each scheme is built to reproduce (trilinear:
1, x, y, z, xy, yz, xz, xyz; Taylor blend: affine plus the bilinear cross terms, whose error
terms cancel (derive.scene.grid.grid); tricubic Hermite with face-estimated twists:
cubics in each axis plus the bilinear cross terms), from closed-form fields, and from the
orders the analysis predicts (2, 2, 3; 4 for hermite with the Hessians' twists).
"""
import numpy as np
import pytest

from derive.scene.grid import interpolation as I
from derive.scene.studies import order
from derive.scene.grid import strategies
from derive.scene.grid.grid import CORNERS, Grid, GridDomain

RNG_SEED = 4127


def _cells(rng, n, h):
    lo = rng.uniform(-1.0, 1.0, (n, 3))
    sizes = np.broadcast_to(np.asarray(h, float), (n, 3)).copy()
    corners = lo[:, None, :] + CORNERS[None] * sizes[:, None, :]
    return lo, sizes, corners


def _run(scheme, field, lo, sizes, corners, t):
    n = len(lo)
    v, g = field(corners.reshape(-1, 3))
    return strategies.scheme(scheme).interpolate(t, sizes, v.reshape(n, 8), g.reshape(n, 8, 3), None), field(lo + t * sizes)[0]


def _polynomial(terms):
    """f = sum c_k prod x_a^e_a over ``terms`` (exponent triples), with its analytic gradient."""
    coeffs = np.random.default_rng(RNG_SEED).standard_normal(len(terms))

    def field(p):
        f = np.zeros(len(p))
        g = np.zeros((len(p), 3))
        for c, e in zip(coeffs, terms):
            f += c * np.prod(p ** e, axis=1)
            for a in range(3):
                if e[a]:
                    d = np.array(e)
                    d[a] -= 1
                    g[:, a] += c * e[a] * np.prod(p ** d, axis=1)
        return f, g
    return field


EXACT_FOR = {
    "trilinear": [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (0, 1, 1), (1, 0, 1), (1, 1, 1)],
    "taylor_blend": [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (0, 1, 1), (1, 0, 1)],
    "hermite": [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (2, 0, 0), (0, 2, 0), (0, 0, 2),
                (3, 0, 0), (0, 3, 0), (0, 0, 3), (1, 1, 0), (0, 1, 1), (1, 0, 1)],
}


@pytest.mark.parametrize("scheme", list(strategies.SCHEMES))
def test_each_scheme_reproduces_its_polynomials(scheme):
    rng = np.random.default_rng(RNG_SEED)
    lo, sizes, corners = _cells(rng, 400, rng.uniform(0.05, 0.7, (400, 3)))
    t = rng.uniform(0, 1, (400, 3))
    got, want = _run(scheme, _polynomial(EXACT_FOR[scheme]), lo, sizes, corners, t)
    np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("scheme, beyond", [("trilinear", (2, 0, 0)), ("taylor_blend", (2, 0, 0)),
                                            ("hermite", (2, 1, 0))])
def test_each_scheme_misses_the_next_term(scheme, beyond):
    """The spaces above are the whole story: one more monomial is not reproduced."""
    rng = np.random.default_rng(RNG_SEED)
    lo, sizes, corners = _cells(rng, 200, 0.5)
    t = rng.uniform(0.2, 0.8, (200, 3))
    got, want = _run(scheme, _polynomial([beyond]), lo, sizes, corners, t)
    assert np.abs(got - want).max() > 1e-4


def _smooth(p):
    x, y, z = p.T
    u = 1.1 * z + 0.4 * x * y
    e = np.exp(0.7 * x - 0.3 * y)
    f = e * np.cos(u)
    g = np.stack([0.7 * f - e * np.sin(u) * 0.4 * y, -0.3 * f - e * np.sin(u) * 0.4 * x,
                  -e * np.sin(u) * 1.1], axis=1)
    return f, g


@pytest.mark.parametrize("scheme", list(strategies.SCHEMES))
def test_measured_order_on_an_analytic_field(scheme):
    rng = np.random.default_rng(RNG_SEED)
    errors, sizes_h = [], [0.1, 0.05, 0.025, 0.0125]
    for h in sizes_h:
        lo, sizes, corners = _cells(rng, 3000, h)
        t = rng.uniform(0, 1, (3000, 3))
        got, want = _run(scheme, _smooth, lo, sizes, corners, t)
        errors.append(np.sqrt(np.mean((got - want) ** 2)))
    slope = np.polyfit(np.log(sizes_h), np.log(errors), 1)[0]
    assert abs(slope - order.expected_order(scheme)) < 0.25, (scheme, slope, errors)


def test_measured_order_on_the_lighting_field():
    rows = order.measure(bands=3, sizes=(0.1, 0.05, 0.025), cells=300)
    slopes = order.slopes(rows)
    for scheme in order.VARIANTS:
        assert abs(slopes[scheme] - order.expected_order(scheme)) < 0.3, slopes
    finest = {r.scheme: r.rms_error for r in rows if r.size == 0.025}
    assert finest["hermite"] * 50 < min(finest["trilinear"], finest["taylor_blend"]), finest
    assert finest[order.HERMITE_HESSIAN] * 5 < finest["hermite"], finest


@pytest.mark.parametrize("scheme", list(strategies.SCHEMES))
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_cells_of_one_size_agree_on_their_shared_face(scheme, axis):
    rng = np.random.default_rng(RNG_SEED + axis)
    n, h = 300, np.array([0.3, 0.2, 0.25])
    lo_a = rng.uniform(-1, 1, (n, 3))
    lo_b = lo_a.copy()
    lo_b[:, axis] += h[axis]                               # b is a's neighbour across its high face
    t_a = rng.uniform(0, 1, (n, 3))
    t_a[:, axis] = 1.0
    t_b = t_a.copy()
    t_b[:, axis] = 0.0
    sizes = np.tile(h, (n, 1))
    out = []
    for lo, t in ((lo_a, t_a), (lo_b, t_b)):
        corners = lo[:, None, :] + CORNERS[None] * h
        out.append(_run(scheme, _smooth, lo, sizes, corners, t)[0])
    np.testing.assert_allclose(out[0], out[1], rtol=1e-13, atol=1e-14)


def test_hermite_takes_the_corner_values_and_gradients():
    """At a corner the Hermite interpolant is the stored value and its slope the stored gradient
    (central differences of the interpolant, inside the cell)."""
    rng = np.random.default_rng(RNG_SEED)
    n, h, eps = 50, np.array([0.4, 0.3, 0.5]), 1e-6
    lo, sizes, corners = _cells(rng, n, h)
    v, g = _smooth(corners.reshape(-1, 3))
    v, g = v.reshape(n, 8), g.reshape(n, 8, 3)
    for k, bits in enumerate(CORNERS):
        t = np.tile(bits.astype(float), (n, 1))
        np.testing.assert_allclose(I.hermite(t, sizes, v, g), v[:, k], rtol=1e-13, atol=1e-13)
        for a in range(3):
            step = np.zeros(3)
            step[a] = eps / h[a] * (1 if bits[a] == 0 else -1)    # step into the cell
            one_sided = (I.hermite(t + step, sizes, v, g) - v[:, k]) / (eps * (1 if bits[a] == 0 else -1))
            np.testing.assert_allclose(one_sided, g[:, k, a], rtol=1e-4, atol=1e-4)


def test_the_grid_interpolates_by_its_scheme_and_names_a_bad_one():
    domain = GridDomain(np.zeros(3), np.ones(3), (1, 1, 1), 0)
    positions = CORNERS.astype(float)
    f, g = _smooth(positions)
    values = np.repeat(f[:, None, None], 3, axis=1)              # (8, 3 channels, 1 coefficient)
    gradients = np.repeat(g[:, None, None, :], 3, axis=1)
    leaves = (np.zeros(1, np.int64), np.zeros((1, 3), np.int64), np.arange(8)[None])
    p = np.array([[0.3, 0.6, 0.2]])
    for scheme in strategies.SCHEMES:
        grid = Grid(domain, 1, positions, values, gradients, *leaves, None, scheme=scheme)
        want = strategies.scheme(scheme).interpolate(p, np.ones((1, 3)), f[None], g[None], None)
        np.testing.assert_allclose(grid.interpolate(p, np.zeros(1, np.int64))[:, :, 0], np.repeat(want[:, None], 3, 1))
    with pytest.raises(ValueError, match="interpolation must be one of taylor_blend, trilinear, hermite, got 'cubic'"):
        grid.interpolate(p, np.zeros(1, np.int64), scheme="cubic")
    results = {s: grid.interpolate(p, np.zeros(1, np.int64), scheme=s)[0, 0, 0] for s in strategies.SCHEMES}
    assert len(set(results.values())) == 3                        # the schemes differ there
