"""Band factors for shading with SH lighting: diffuse (clamped cosine) and glossy (Phong).

Convolution theorem (Funk-Hecke).  For a zonal kernel K(t) of t = w . r and
lighting L(w) = sum_lm L_lm Y_lm(w) in the orthonormal real SH of
:mod:`derive.harmonics`,

    int_S2 L(w) K(w . r) dw = sum_lm Lambda_l L_lm Y_lm(r),
    Lambda_l = 2 pi int_{-1}^{1} K(t) P_l(t) dt,

so shading a surface lit by SH lighting is a per-band scaling of the lighting
coefficients followed by an SH evaluation at the normal (diffuse) or at the
reflected direction (glossy).  Lambda_l depends on l only, not on m.

Kernels here (both clamped to the upper hemisphere t > 0):

* diffuse: K(t) = max(t, 0), the cosine-weighted irradiance
  E(n) = sum Lambda_l L_lm Y_lm(n) (Ramamoorthi & Hanrahan 2001: Lambda_0 = pi,
  Lambda_1 = 2 pi/3, Lambda_2 = pi/4, odd l > 1 vanish); a Lambertian surface
  of albedo rho then reflects rho E(n) / pi, which is why the numeric table
  :func:`diffuse_factors` folds the 1/pi in;
* glossy: the energy-normalised Phong lobe K(t) = (n+1)/(2 pi) max(t, 0)^n
  (its integral over the sphere is 1, so Lambda_0 = 1), used for prefiltered
  glossy environment maps, evaluated at the reflected view direction.

Exact values come from the monomial coefficients a_k of P_l, built by
Rodrigues' formula in :func:`derive.harmonics.legendre_rodrigues` (no typed-in
table, no recurrence):  2 pi int_0^1 t^n P_l(t) dt = 2 pi sum_k a_k / (n+k+1),
exact for every rational n >= 0 (a float exponent is converted exactly, as the
binary fraction it is).

:func:`bands_needed` picks the band count at which a kernel's factors fall
below a relative tolerance; it scans l up to ``lmax_scan`` and relies on the
tail beyond being smaller (see there).
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from functools import lru_cache

import numpy as np
import sympy as sp

from derive.harmonics import legendre_rodrigues

Exponent = int | float | sp.Rational


# ---------------------------------------------------------------- argument checks


def _check_l(l: int) -> int:
    # bool is an Integral, but l=True is surely a mistake
    if isinstance(l, bool) or not isinstance(l, numbers.Integral) or l < 0:
        raise ValueError(f"l must be an integer >= 0, got l={l!r}")
    return int(l)


def _check_bands(bands: int) -> int:
    if isinstance(bands, bool) or not isinstance(bands, numbers.Integral) or bands < 1:
        raise ValueError(f"bands must be an integer >= 1, got bands={bands!r}")
    return int(bands)


def _exact_exponent(exponent: Exponent) -> sp.Rational:
    """The exponent as an exact sympy Rational (a float taken as its exact binary value)."""
    if isinstance(exponent, bool):
        raise ValueError(f"exponent must be a real number >= 0, got exponent={exponent!r}")
    if isinstance(exponent, sp.Rational):
        exact = exponent
    elif isinstance(exponent, numbers.Rational):  # int, numpy ints, fractions.Fraction
        exact = sp.Rational(int(exponent.numerator), int(exponent.denominator))
    elif isinstance(exponent, (float, np.floating, sp.Float)):
        if not math.isfinite(float(exponent)):
            raise ValueError(f"exponent must be finite, got exponent={exponent!r}")
        # a sympy Float may carry more than 53 bits: convert it as it is
        exact = sp.Rational(exponent) if isinstance(exponent, sp.Float) else sp.Rational(float(exponent))
    else:
        raise ValueError(
            f"exponent must be an int, a sympy Rational or a float, got exponent={exponent!r}"
        )
    if exact < 0:
        raise ValueError(f"exponent must be >= 0, got exponent={exponent!r}")
    return exact


# ---------------------------------------------------------------- exact factors


@lru_cache(maxsize=None)
def _cosine_power_moment(l: int, n: sp.Rational) -> sp.Expr:
    # all_coeffs() is highest degree first; reversed, index k is the t^k coefficient
    coefficients = legendre_rodrigues(l).all_coeffs()[::-1]
    half_range_integral = sum(
        (a / (n + k + 1) for k, a in enumerate(coefficients) if a != 0), sp.Integer(0)
    )
    return 2 * sp.pi * half_range_integral


def cosine_power_moment(l: int, exponent: Exponent) -> sp.Expr:
    """Exact 2 pi int_0^1 t^n P_l(t) dt: Lambda_l of the kernel max(t, 0)^n.

    ``exponent`` n >= 0 may be an int, a sympy Rational or a float (taken exactly).
    """
    return _cosine_power_moment(_check_l(l), _exact_exponent(exponent))


def clamped_cosine_factor(l: int) -> sp.Expr:
    """Lambda_l of K(t) = max(t, 0): irradiance E(n) = sum Lambda_l L_lm Y_lm(n)."""
    return cosine_power_moment(l, 1)


def phong_factor(l: int, exponent: Exponent) -> sp.Expr:
    """Lambda_l of the normalised Phong lobe (n+1)/(2 pi) max(t, 0)^n; Lambda_0 = 1."""
    n = _exact_exponent(exponent)
    # the 2 pi of the moment cancels exactly: the result is a Rational
    return (n + 1) / (2 * sp.pi) * cosine_power_moment(l, n)


# ---------------------------------------------------------------- numeric tables


def diffuse_factors(bands: int) -> np.ndarray:
    """float64 Lambda_l / pi for l < bands: outgoing radiance of a Lambertian surface is
    albedo * sum_l diffuse_factors[l] sum_m L_lm Y_lm(n)."""
    count = _check_bands(bands)
    return np.array([float(clamped_cosine_factor(l) / sp.pi) for l in range(count)], dtype=np.float64)


def glossy_factors(bands: int, exponent: Exponent) -> np.ndarray:
    """float64 phong_factor(l, exponent) for l < bands."""
    count = _check_bands(bands)
    n = _exact_exponent(exponent)
    return np.array([float(phong_factor(l, n)) for l in range(count)], dtype=np.float64)


def per_coefficient(factors) -> np.ndarray:
    """Expand a per-band table (length L) to one factor per SH coefficient (length L*L),
    index i = l*(l+1) + m, so it multiplies a coefficient vector elementwise."""
    table = np.asarray(factors, dtype=np.float64)
    if table.ndim != 1:
        raise ValueError(f"factors must be one-dimensional, got shape {table.shape}")
    band_sizes = 2 * np.arange(table.shape[0]) + 1  # band l holds 2l+1 coefficients
    return np.repeat(table, band_sizes)


# ---------------------------------------------------------------- band count


def _finite_magnitude(factors_fn: Callable[[int], object], l: int) -> float:
    try:
        magnitude = abs(float(factors_fn(l)))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"factors_fn({l}) must return a real number") from exc
    if not math.isfinite(magnitude):
        raise ValueError(f"factors_fn({l}) must be finite, got {magnitude}")
    return magnitude


def bands_needed(
    factors_fn: Callable[[int], object], tolerance: float, lmax_scan: int = 24
) -> tuple[int, float, int]:
    """Smallest band count L >= 1 with |Lambda_l| / |Lambda_0| <= tolerance for every
    l in [L, lmax_scan].

    Returns (L, worst, l_worst): ``worst`` the largest ratio over [L, lmax_scan] and
    ``l_worst`` the (first) l attaining it.  If no L <= lmax_scan works, returns
    (lmax_scan + 1, ratio at lmax_scan, lmax_scan); then worst > tolerance, which
    says the scan was too short.

    Assumption: bands beyond lmax_scan are no larger than those scanned.  It holds for
    both kernels here, since within each parity |Lambda_l| does not increase with l
    (and the odd diffuse terms beyond l = 1 vanish; tests/test_shading.py checks this
    to l = 40), so any l > lmax_scan is bounded by l = lmax_scan - 1 or lmax_scan.
    A result L = lmax_scan covers only that one parity: scan further then.
    """
    if isinstance(lmax_scan, bool) or not isinstance(lmax_scan, numbers.Integral) or lmax_scan < 1:
        raise ValueError(f"lmax_scan must be an integer >= 1, got lmax_scan={lmax_scan!r}")
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real) or not (
        math.isfinite(tolerance) and tolerance >= 0
    ):
        raise ValueError(f"tolerance must be a finite number >= 0, got tolerance={tolerance!r}")
    magnitudes = [_finite_magnitude(factors_fn, l) for l in range(int(lmax_scan) + 1)]
    if magnitudes[0] == 0:
        raise ValueError("factors_fn(0) is 0: the ratios |Lambda_l| / |Lambda_0| are undefined")
    ratios = [m / magnitudes[0] for m in magnitudes]
    return _smallest_band_count(ratios, float(tolerance))


def _smallest_band_count(ratios: list[float], tolerance: float) -> tuple[int, float, int]:
    lmax = len(ratios) - 1
    # walk down from lmax while every ratio so far is within tolerance
    bands = lmax + 1
    while bands > 1 and ratios[bands - 1] <= tolerance:
        bands -= 1
    if bands == lmax + 1:
        return bands, ratios[lmax], lmax
    tail = ratios[bands:]
    worst = max(tail)
    return bands, worst, bands + tail.index(worst)
