"""SH coefficients of a uniform spherical light, with their gradients and Hessians.

Supplement of Iwasaki & Dobashi (2025), "Spherical Lighting with SH Hessian",
Eqs. (1)-(8); the Hessian is not in the supplement and is derived here.

A sphere of radius r centred at y, seen from a receiver x with d = |y - x| > r,
covers the cap of half-angle a = arcsin(r/d) (Eq. 3) around w = (y - x)/d.
With alpha = cos a = sqrt(1 - r^2/d^2) (Eq. 2) the cap's indicator (unit
radiance) has the zonal coefficients (Eq. 1)

    Ltilde_l = sqrt(pi/(2l+1)) (P_{l-1}(alpha) - P_{l+1}(alpha)),  P_{-1} := P_0,

and, rotated to w, the SH coefficients L_l^m = sqrt(4 pi/(2l+1)) Ltilde_l Y_l^m(w).

Ltilde_l depends on x only through alpha, so its derivatives are chain rules
through dLtilde_l/dalpha; Y_l^m(w) is evaluated at u = y - x through the
zero-homogeneous extension of :mod:`derive.harmonics` (so Y(u) = Y(w) with no
normalisation), whence d/dx = -d/du.  L_l^m is then a product and its
gradient and Hessian follow by the product rule.  Nothing here differentiates
the assembled coefficients: the tests do that, as the independent check.
"""
from __future__ import annotations

import itertools
from functools import lru_cache
from typing import NamedTuple, Sequence

import mpmath
import sympy as sp

from . import harmonics as H

X = sp.symbols("x0 x1 x2", real=True)           # receiver point x
Y_CENTRE = sp.symbols("y0 y1 y2", real=True)    # centre y of the light
RADIUS = sp.Symbol("r", positive=True)          # radius r of the light

# u = y - x points from the receiver to the centre of the light.
U = tuple(c - p for c, p in zip(Y_CENTRE, X))
DISTANCE_SQUARED = sum((c**2 for c in U), sp.Integer(0))
_AT_U = dict(zip(H.XYZ, U))

Vector = tuple[sp.Expr, sp.Expr, sp.Expr]
Matrix = tuple[Vector, Vector, Vector]


def _check_l(l: int) -> None:
    if not isinstance(l, int) or l < 0:
        raise ValueError(f"l must be an integer >= 0, got l={l!r}")


# ---------------------------------------------------------------- the cap


@lru_cache(maxsize=None)
def cap_cosine() -> sp.Expr:
    """Eq. (2): alpha = cos a = sqrt(1 - r^2/d^2)."""
    return sp.sqrt(1 - RADIUS**2 / DISTANCE_SQUARED)


@lru_cache(maxsize=None)
def cap_half_angle() -> sp.Expr:
    """Eq. (3): a = arcsin(r/d)."""
    return sp.asin(RADIUS / sp.sqrt(DISTANCE_SQUARED))


@lru_cache(maxsize=None)
def cap_cosine_gradient() -> Vector:
    """grad_x alpha (= -sin(a) grad_x a, the form of Eq. 8), by sympy.diff of
    alpha; it equals -r^2 (y - x) / (alpha d^4)."""
    return tuple(sp.diff(cap_cosine(), v) for v in X)


@lru_cache(maxsize=None)
def cap_cosine_hessian() -> Matrix:
    """Hessian of alpha in x, by sympy.diff."""
    g = cap_cosine_gradient()
    return tuple(tuple(sp.diff(g[i], v) for v in X) for i in range(3))


# ------------------------------------------------------- zonal coefficients


def legendre(n: int, alpha) -> sp.Expr:
    """P_n(alpha) from Rodrigues' formula, with P_{-1} := P_0.

    The convention is not ad hoc: P_{-n-1} = P_n is the symmetry of the
    Legendre equation under n -> -n-1, and it makes Eq. (1) and the identity
    (2l+1) P_l = P'_{l+1} - P'_{l-1} hold at l = 0 as well."""
    n = n if n >= 0 else -n - 1
    return H.legendre_rodrigues(n).as_expr().xreplace({H.t: sp.sympify(alpha)})


def legendre_prime(n: int, alpha) -> sp.Expr:
    """P'_n(alpha)."""
    return H.legendre_derivative(n, 1).as_expr().xreplace({H.t: sp.sympify(alpha)})


def zh_coefficient(l: int, alpha) -> sp.Expr:
    """Eq. (1): Ltilde_l = sqrt(pi/(2l+1)) (P_{l-1}(alpha) - P_{l+1}(alpha)).

    It is the projection of the cap's indicator on Y_l^0 about the cap's axis,
    2 pi K_l^0 int_alpha^1 P_l(t) dt.  For l >= 1 the two agree through
    (2l+1) P_l = (P_{l+1} - P_{l-1})' and P_n(1) = 1.  For l = 0 the integral
    is 2 pi K_0^0 (1 - alpha) = sqrt(pi) (1 - alpha) (the solid angle
    2 pi (1 - alpha) times Y_0^0), and Eq. (1) with P_{-1} := P_0 = 1 gives
    sqrt(pi) (1 - P_1(alpha)) = sqrt(pi) (1 - alpha): the same, so Eq. (1)
    holds for every l >= 0 under that convention (tests check l = 0..8
    exactly)."""
    _check_l(l)
    return sp.sqrt(sp.pi / (2 * l + 1)) * (legendre(l - 1, alpha) - legendre(l + 1, alpha))


def zh_alpha_derivative(l: int, alpha) -> sp.Expr:
    """dLtilde_l/dalpha = -sqrt((2l+1) pi) P_l(alpha), from Eq. (1) and
    (2l+1) P_l = P'_{l+1} - P'_{l-1} (Eqs. 4-8)."""
    _check_l(l)
    return -sp.sqrt((2 * l + 1) * sp.pi) * legendre(l, alpha)


def zh_alpha_second_derivative(l: int, alpha) -> sp.Expr:
    """d^2 Ltilde_l/dalpha^2 = -sqrt((2l+1) pi) P'_l(alpha)."""
    _check_l(l)
    return -sp.sqrt((2 * l + 1) * sp.pi) * legendre_prime(l, alpha)


@lru_cache(maxsize=None)
def zh_coefficient_x(l: int) -> sp.Expr:
    """Ltilde_l as an expression in X, Y_CENTRE, RADIUS."""
    return zh_coefficient(l, cap_cosine())


@lru_cache(maxsize=None)
def zh_gradient(l: int) -> Vector:
    """grad Ltilde_l = -sqrt((2l+1) pi) P_l(alpha) grad alpha
    = sqrt((2l+1) pi) sin(a) P_l(alpha) grad a  (Eq. 8)."""
    d1 = zh_alpha_derivative(l, cap_cosine())
    return tuple(d1 * g for g in cap_cosine_gradient())


@lru_cache(maxsize=None)
def zh_hessian(l: int) -> Matrix:
    """H Ltilde_l = -sqrt((2l+1) pi) (P'_l(alpha) grad alpha grad alpha^T
    + P_l(alpha) H alpha): the chain rule once more on Eq. (8)."""
    alpha = cap_cosine()
    d1, d2 = zh_alpha_derivative(l, alpha), zh_alpha_second_derivative(l, alpha)
    g, h = cap_cosine_gradient(), cap_cosine_hessian()
    return tuple(tuple(d2 * g[i] * g[j] + d1 * h[i][j] for j in range(3)) for i in range(3))


# ------------------------------------------------- the direction factor Y(w)


@lru_cache(maxsize=None)
def direction_harmonic(l: int, m: int) -> sp.Expr:
    """Y_l^m(w(x)), written as the zero-homogeneous Y_l^m(u) with u = y - x."""
    return H.zero_homogeneous(l, m).xreplace(_AT_U)


@lru_cache(maxsize=None)
def direction_gradient(l: int, m: int) -> Vector:
    """grad_x Y_l^m(u) = -(grad_u Y_l^m)(u), since du/dx = -I."""
    return tuple(-g.xreplace(_AT_U) for g in H.zero_homogeneous_gradient(l, m))


@lru_cache(maxsize=None)
def direction_hessian(l: int, m: int) -> Matrix:
    """H_x Y_l^m(u) = +(H_u Y_l^m)(u): the two sign flips cancel."""
    return tuple(tuple(h.xreplace(_AT_U) for h in row) for row in H.zero_homogeneous_hessian(l, m))


# ------------------------------------------------------ the SH coefficients


def _rotation_factor(l: int) -> sp.Expr:
    # Rotating a zonal lobe to w: f_l^m = sqrt(4 pi/(2l+1)) f~_l Y_l^m(w).
    return sp.sqrt(4 * sp.pi / (2 * l + 1))


@lru_cache(maxsize=None)
def sh_coefficient(l: int, m: int) -> sp.Expr:
    """L_l^m(x) = sqrt(4 pi/(2l+1)) Ltilde_l(x) Y_l^m(w(x))."""
    H.check_lm(l, m)
    return _rotation_factor(l) * zh_coefficient_x(l) * direction_harmonic(l, m)


@lru_cache(maxsize=None)
def sh_coefficient_gradient(l: int, m: int) -> Vector:
    """grad L = c (Y grad Ltilde + Ltilde grad Y), c = sqrt(4 pi/(2l+1))."""
    H.check_lm(l, m)
    c, f, y = _rotation_factor(l), zh_coefficient_x(l), direction_harmonic(l, m)
    gf, gy = zh_gradient(l), direction_gradient(l, m)
    return tuple(c * (y * gf[i] + f * gy[i]) for i in range(3))


@lru_cache(maxsize=None)
def sh_coefficient_hessian(l: int, m: int) -> Matrix:
    """H L = c (Y H Ltilde + grad Ltilde grad Y^T + grad Y grad Ltilde^T + Ltilde H Y)."""
    H.check_lm(l, m)
    c, f, y = _rotation_factor(l), zh_coefficient_x(l), direction_harmonic(l, m)
    gf, gy = zh_gradient(l), direction_gradient(l, m)
    hf, hy = zh_hessian(l), direction_hessian(l, m)
    return tuple(
        tuple(c * (y * hf[i][j] + gf[i] * gy[j] + gy[i] * gf[j] + f * hy[i][j]) for j in range(3))
        for i in range(3)
    )


# ------------------------------------------------------ numeric evaluation

LEVELS = ("value", "gradient", "hessian")


class LightCoefficients(NamedTuple):
    """Lists indexed by i = l*(l+1) + m; gradients / hessians are None when
    the requested level does not include them."""

    values: list
    gradients: list | None
    hessians: list | None


def _block_size(level: str) -> int:
    return {"value": 1, "gradient": 4, "hessian": 13}[level]


@lru_cache(maxsize=None)
def _compiled(l: int, level: str):
    """One mpmath function per (l, level), returning for m = -l..l the value,
    then the gradient, then the Hessian row by row; cse shares alpha, d and
    the Legendre values between all of them."""
    exprs: list[sp.Expr] = []
    for m in range(-l, l + 1):
        exprs.append(sh_coefficient(l, m))
        if level != "value":
            exprs.extend(sh_coefficient_gradient(l, m))
        if level == "hessian":
            exprs.extend(itertools.chain.from_iterable(sh_coefficient_hessian(l, m)))
    return sp.lambdify((*X, *Y_CENTRE, RADIUS), exprs, modules="mpmath", cse=True)


def _real(name: str, value) -> mpmath.mpf:
    try:
        v = mpmath.mpf(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number, got {value!r}") from exc
    if not mpmath.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _point(name: str, p: Sequence) -> list:
    if len(p) != 3:
        raise ValueError(f"{name} must have 3 coordinates, got {len(p)}")
    return [_real(f"{name}[{i}]", c) for i, c in enumerate(p)]


def evaluate(lmax: int, x: Sequence, y: Sequence, r, level: str = "hessian", dps: int = 30) -> LightCoefficients:
    """L_l^m, and by level its gradient and Hessian in x, for all l <= lmax.

    Inputs are converted with mpmath.mpf at dps digits (pass strings or mpf
    to keep more precision than a float holds).  Raises ValueError when an
    input is not finite, when r <= 0, or when d = |y - x| <= r (the receiver is
    inside or on the light, where the cap and its derivatives do not exist)."""
    _check_l(lmax)
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    size = _block_size(level)
    values, gradients, hessians = [], [], []
    with mpmath.workdps(dps):
        xs, ys, rr = _point("x", x), _point("y", y), _real("r", r)
        if rr <= 0:
            raise ValueError(f"light radius r must be positive, got r = {rr}")
        d = mpmath.sqrt(sum((b - a) ** 2 for a, b in zip(xs, ys)))
        if d <= rr:
            raise ValueError(
                f"receiver x is inside or on the light: d = |y - x| = {d} <= r = {rr}"
            )
        for l in range(lmax + 1):
            flat = _compiled(l, level)(*xs, *ys, rr)
            for b in range(0, len(flat), size):
                # mpf(): an entry that cse folded to a constant comes back as an int.
                block = [mpmath.mpf(v) for v in flat[b : b + size]]
                values.append(block[0])
                if size >= 4:
                    gradients.append(block[1:4])
                if size == 13:
                    hessians.append([block[4 + 3 * i : 7 + 3 * i] for i in range(3)])
    return LightCoefficients(values, gradients if size >= 4 else None, hessians if size == 13 else None)
