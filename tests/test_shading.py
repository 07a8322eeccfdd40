"""Band factors for SH shading against literature values, quadrature and the convolution theorem."""
import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import scipy.integrate
import scipy.special
import sympy as sp

from derive import harmonics as H
from derive import shading as S
from derive.conventions import sh_index

pi = sp.pi

# Ramamoorthi & Hanrahan (2001), "An efficient representation for irradiance
# environment maps": the clamped-cosine factors A^_l.
LITERATURE_DIFFUSE = {0: pi, 1: 2 * pi / 3, 2: pi / 4, 3: 0, 4: -pi / 24, 5: 0, 6: pi / 64}


def literature_diffuse_even(l: int) -> sp.Expr:
    """R&H 2001's closed form for even l >= 2: 2 pi (-1)^(l/2-1) / ((l+2)(l-1)) * l! / (2^l ((l/2)!)^2)."""
    half = l // 2
    return (
        2 * pi * (-1) ** (half - 1) / ((l + 2) * (l - 1))
        * sp.factorial(l) / (2**l * sp.factorial(half) ** 2)
    )


def half_range_moment(l: int, n) -> mpmath.mpf:
    """int_0^1 t^n P_l(t) dt by the classical Gamma-function closed form (tables of
    integrals, e.g. Gradshteyn & Ryzhik sec. 7.12):
    sqrt(pi) G(n+1) / (2^(n+1) G(1 + (n-l)/2) G((n+l+3)/2)).
    It needs no Legendre polynomial, so it reaches l = 40 at no cost (Rodrigues'
    formula by sympy.diff takes ~11 s to get there); rgamma is 0 at the poles, which
    are exactly the vanishing factors."""
    n = mpmath.mpf(n)
    return (
        mpmath.sqrt(mpmath.pi) * mpmath.gamma(n + 1) / 2 ** (n + 1)
        * mpmath.rgamma(1 + (n - l) / 2) * mpmath.rgamma((n + l + 3) / 2)
    )


def phong_by_quad(l: int, n: float) -> float:
    """The definition: 2 pi int_{-1}^1 (n+1)/(2 pi) max(t,0)^n P_l(t) dt, numerically."""
    value, _ = scipy.integrate.quad(
        lambda t: t**n * scipy.special.eval_legendre(l, t), 0.0, 1.0, epsabs=1e-14, epsrel=1e-13, limit=200
    )
    return (n + 1) * value


# ---------------------------------------------------------------- exact values


@pytest.mark.parametrize("l", sorted(LITERATURE_DIFFUSE))
def test_diffuse_factors_match_ramamoorthi_hanrahan(l):
    assert S.clamped_cosine_factor(l) == LITERATURE_DIFFUSE[l]


def test_diffuse_factors_match_the_closed_form_for_even_l():
    for l in range(2, 17, 2):
        assert sp.simplify(S.clamped_cosine_factor(l) - literature_diffuse_even(l)) == 0, l
    for l in range(3, 17, 2):
        assert S.clamped_cosine_factor(l) == 0, l


@pytest.mark.parametrize("n", [0, 1, 2, 7, 64, sp.Rational(1, 3), 7.5, 0.1])
def test_phong_preserves_energy(n):
    assert S.phong_factor(0, n) == 1


def test_phong_with_exponent_one_is_diffuse_over_pi():
    for l in range(8):
        assert S.phong_factor(l, 1) == S.clamped_cosine_factor(l) / pi


def test_float_exponent_is_taken_exactly():
    assert S.cosine_power_moment(3, 7.5) == S.cosine_power_moment(3, sp.Rational(15, 2))
    assert S.cosine_power_moment(3, 7.5) == S.cosine_power_moment(3, Fraction(15, 2))
    # 0.1 is not 1/10 in binary: the exact conversion must keep the difference
    assert S.phong_factor(1, 0.1) == S.phong_factor(1, sp.Rational(0.1))
    assert S.phong_factor(1, 0.1) != S.phong_factor(1, sp.Rational(1, 10))


@pytest.mark.parametrize("n", [7.5, 40.0])
def test_phong_factors_match_quadrature(n):
    for l in range(11):
        assert float(S.phong_factor(l, n)) == pytest.approx(phong_by_quad(l, n), abs=1e-11), l


def test_moment_matches_the_gamma_closed_form():
    for n in (1, 2, 8, sp.Rational(15, 2)):
        for l in range(13):
            exact = S.cosine_power_moment(l, n)
            closed = 2 * mpmath.pi * half_range_moment(l, float(n))  # 15/2 is exact in binary
            assert abs(float(exact) - float(closed)) < 1e-13, (n, l)


def test_closed_form_matches_quadrature():
    # the closed form backs the l <= 40 check below; confirm it independently
    for n in (1.0, 8.0, 64.0):
        for l in (0, 3, 10, 17):
            assert float(half_range_moment(l, n)) * (n + 1) == pytest.approx(phong_by_quad(l, n), abs=1e-11)


# ---------------------------------------------------------------- the tail assumption of bands_needed


def test_diffuse_factors_decrease_to_l_40():
    even = [abs(half_range_moment(l, 1)) for l in range(0, 41, 2)]
    assert all(b < a for a, b in zip(even, even[1:]))
    assert all(half_range_moment(l, 1) == 0 for l in range(3, 41, 2))


@pytest.mark.parametrize("n", [1, 8, 64])
def test_phong_factors_do_not_increase_within_each_parity_to_l_40(n):
    # max(t,0)^n = (t^n + |t|^n)/2: one half is a polynomial of degree n, so one
    # parity vanishes beyond l = n; compare within each parity.
    magnitudes = [abs(half_range_moment(l, n)) for l in range(41)]
    assert all(magnitudes[l + 2] <= magnitudes[l] for l in range(39))
    assert magnitudes[40] < magnitudes[0]


# ---------------------------------------------------------------- the convolution theorem on the sphere


def frame_around(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(r[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(r, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(r, e1)


def convolve_on_sphere(l: int, m: int, kernel, r: np.ndarray) -> float:
    """int_S2 Y_lm(w) K(w . r) dw by a product rule in coordinates whose pole is r.

    The clamped kernels have a kink on the great circle w . r = 0, which in these
    coordinates is u = cos(theta) = 0: Gauss-Legendre on [-1, 0] and [0, 1]
    separately integrates two smooth pieces and converges spectrally (a grid around
    the z axis would cut the kink across cells and converge only algebraically).
    In phi the integrand is a trigonometric polynomial of degree <= l, which the
    uniform rule integrates exactly.  Y_lm itself is evaluated in the global frame.
    """
    nodes, weights = np.polynomial.legendre.leggauss(48)
    u = np.concatenate([(nodes - 1) / 2, (nodes + 1) / 2])
    wu = np.concatenate([weights, weights]) / 2
    phi = 2 * np.pi * np.arange(32) / 32
    U, PHI = np.meshgrid(u, phi, indexing="ij")
    sin_theta = np.sqrt(1 - U**2)
    e1, e2 = frame_around(r)
    w = (sin_theta * np.cos(PHI))[..., None] * e1 + (sin_theta * np.sin(PHI))[..., None] * e2 + U[..., None] * r
    Y = sp.lambdify(H.XYZ, H.sphere_polynomial(l, m), "numpy")
    values = Y(w[..., 0], w[..., 1], w[..., 2]) * np.ones_like(U) * kernel(U)
    return float(np.sum(values * wu[:, None]) * (2 * np.pi / 32))


def Y_at(l: int, m: int, r: np.ndarray) -> float:
    return float(H.sphere_polynomial(l, m).subs(dict(zip(H.XYZ, map(sp.Float, r)))))


KERNELS = {
    "diffuse": (lambda u: np.maximum(u, 0.0), S.clamped_cosine_factor),
    "phong 5": (lambda u: 6 / (2 * np.pi) * np.maximum(u, 0.0) ** 5, lambda l: S.phong_factor(l, 5)),
    "phong 7.5": (lambda u: 8.5 / (2 * np.pi) * np.maximum(u, 0.0) ** 7.5, lambda l: S.phong_factor(l, 7.5)),
}


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_convolution_theorem_by_quadrature(name):
    kernel, factor = KERNELS[name]
    rng = np.random.default_rng(2001)
    r = rng.normal(size=3)
    r /= np.linalg.norm(r)
    for l, m in [(0, 0), (1, -1), (2, 1), (3, -2), (4, 0), (4, 3)]:
        expected = float(factor(l)) * Y_at(l, m, r)
        assert convolve_on_sphere(l, m, kernel, r) == pytest.approx(expected, abs=1e-10), (l, m)


# ---------------------------------------------------------------- numeric tables


def test_diffuse_table_folds_in_the_lambertian_brdf():
    expected = [float(LITERATURE_DIFFUSE[l] / pi) for l in range(7)]
    np.testing.assert_allclose(S.diffuse_factors(7), expected, rtol=0, atol=1e-16)
    assert S.diffuse_factors(7).dtype == np.float64 and S.diffuse_factors(7).shape == (7,)


def test_white_furnace():
    # uniform unit radiance: L_00 = sqrt(4 pi), Y_00 = 1/sqrt(4 pi); a Lambertian surface
    # reflects its albedo, a normalised Phong lobe returns 1
    L00, Y00 = math.sqrt(4 * math.pi), 1 / math.sqrt(4 * math.pi)
    assert 0.8 * S.diffuse_factors(1)[0] * L00 * Y00 == pytest.approx(0.8, abs=1e-15)
    assert S.glossy_factors(1, 30)[0] * L00 * Y00 == pytest.approx(1.0, abs=1e-15)


def test_glossy_table():
    table = S.glossy_factors(6, 7.5)
    assert table.dtype == np.float64 and table.shape == (6,)
    np.testing.assert_allclose(table, [phong_by_quad(l, 7.5) for l in range(6)], rtol=0, atol=1e-11)


def test_per_coefficient_layout():
    factors = np.array([10.0, 20.0, 30.0, 40.0])
    expanded = S.per_coefficient(factors)
    assert expanded.shape == (16,)
    for l in range(4):
        for m in range(-l, l + 1):
            assert expanded[sh_index(l, m)] == factors[l]


# ---------------------------------------------------------------- bands_needed


def literature_ratio(l: int) -> float:
    value = LITERATURE_DIFFUSE[l] if l in LITERATURE_DIFFUSE else (0 if l % 2 else literature_diffuse_even(l))
    return abs(float(value / pi))


def test_bands_needed_diffuse():
    # |Lambda_l / Lambda_0| = 2/3, 1/4, 0, 1/24, 0, 1/64 for l = 1..6: at 0.05 the first
    # band to drop is l = 2 (1/4 > 0.05), and the worst one left is l = 4 (1/24)
    assert literature_ratio(2) > 0.05 >= max(literature_ratio(l) for l in range(3, 25))
    assert S.bands_needed(S.clamped_cosine_factor, 0.05) == (3, pytest.approx(1 / 24, abs=1e-15), 4)
    # at 0.3 only l = 1 (2/3) exceeds
    assert S.bands_needed(S.clamped_cosine_factor, 0.3) == (2, pytest.approx(1 / 4, abs=1e-15), 2)


def test_bands_needed_reports_a_scan_that_is_too_short():
    # 1/64 at l = 6 exceeds 1e-3: no L <= 6 works
    got = S.bands_needed(S.clamped_cosine_factor, 1e-3, lmax_scan=6)
    assert got == (7, pytest.approx(1 / 64, abs=1e-15), 6)


def test_bands_needed_grows_with_phong_exponent():
    needed = [S.bands_needed(lambda l, n=n: S.phong_factor(l, n), 0.05)[0] for n in (1, 4, 16, 64)]
    assert needed == sorted(needed) and len(set(needed)) == len(needed), needed
    assert needed[-1] <= 24  # all within the scan, so the answers are not the fallback


def test_bands_needed_accepts_float_factors():
    table = [1.0, -0.5, 0.2, 0.01, 0.0]
    assert S.bands_needed(lambda l: table[l] if l < len(table) else 0.0, 0.1, lmax_scan=6) == (3, 0.01, 3)


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize("bad_l", [-1, 1.5, True, "2", None])
def test_bad_l(bad_l):
    with pytest.raises(ValueError, match="l="):
        S.cosine_power_moment(bad_l, 1)
    with pytest.raises(ValueError, match="l="):
        S.clamped_cosine_factor(bad_l)


@pytest.mark.parametrize("bad_exponent", [-1, -0.5, sp.Rational(-1, 2), float("nan"), float("inf"), "2", 1j, True, sp.Symbol("n")])
def test_bad_exponent(bad_exponent):
    with pytest.raises(ValueError, match="exponent"):
        S.cosine_power_moment(2, bad_exponent)
    with pytest.raises(ValueError, match="exponent"):
        S.phong_factor(2, bad_exponent)


@pytest.mark.parametrize("bad_bands", [0, -3, 2.0, True])
def test_bad_bands(bad_bands):
    with pytest.raises(ValueError, match="bands"):
        S.diffuse_factors(bad_bands)
    with pytest.raises(ValueError, match="bands"):
        S.glossy_factors(bad_bands, 4)


def test_per_coefficient_needs_one_dimension():
    with pytest.raises(ValueError, match="one-dimensional"):
        S.per_coefficient(np.ones((2, 2)))


@pytest.mark.parametrize("bad_tolerance", [-0.1, float("nan"), float("inf"), "0.1"])
def test_bands_needed_bad_tolerance(bad_tolerance):
    with pytest.raises(ValueError, match="tolerance"):
        S.bands_needed(S.clamped_cosine_factor, bad_tolerance)


def test_bands_needed_bad_scan_and_factors():
    with pytest.raises(ValueError, match="lmax_scan"):
        S.bands_needed(S.clamped_cosine_factor, 0.1, lmax_scan=0)
    with pytest.raises(ValueError, match="factors_fn\\(0\\)"):
        S.bands_needed(lambda l: 0.0, 0.1)
    with pytest.raises(ValueError, match="factors_fn\\(2\\)"):
        S.bands_needed(lambda l: float("nan") if l == 2 else 1.0, 0.1)
    with pytest.raises(ValueError, match="factors_fn\\(1\\)"):
        S.bands_needed(lambda l: 1.0 if l == 0 else sp.Symbol("a"), 0.1)
