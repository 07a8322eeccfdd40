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

Hard cases (numeric :func:`evaluate`; tests/test_hard_cases_lights.py):

* far field, r/d -> 0: 1 - alpha ~ r^2/(2 d^2) would cancel ~2 log10(d/r)
  digits (16 at r/d = 1e-8, more than float64 and half of dps=30); it is
  computed as (r^2/d^2)/(1 + alpha), and P_{l-1} - P_{l+1} from the
  recurrence for 1 - P_n.  No precision is raised: the formulas are stable,
  and a fixed GUARD_DIGITS = 10 covers the mild losses left;
* near tangency, d -> r+: 1 - r^2/d^2 = (d^2 - r^2)/d^2 with d^2 - r^2 formed
  exactly from the inputs; grad alpha ~ (d - r)^(-1/2) and the Hessian up to
  (d - r)^(-3/2) stay finite and accurate for every d > r (the odd-l Hessian,
  bounded there, without cancellation);
* inside, d < r: the whole sphere, L_0^0 = sqrt(4 pi), all other L_l^m = 0,
  gradient and Hessian 0 (constant in x);
* on the surface, d = r exactly (decided exactly): level "value" gives the
  hemisphere (the limit from outside, alpha = 0, L_0^0 = sqrt(pi)); levels
  "grad" / "hessian" raise ValueError (unbounded, ~1/sqrt(d - r));
* hence a jump at d = r (L_0^0: sqrt(pi) -> 2 sqrt(pi));
* r <= 0, non-finite or non-real inputs: ValueError naming the argument.
Nothing returns NaN.
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple, Sequence

import mpmath
import sympy as sp

from . import harmonics as H
from .conventions import Level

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


# ------------------------------------------ the light frozen at a distance (guard shells)

FROZEN_DISTANCE = sp.Symbol("R", positive=True)  # the distance the zonal factor is frozen at


@lru_cache(maxsize=None)
def frozen_zonal(l: int) -> sp.Expr:
    """c_l Ltilde_l(alpha(R)): the zonal factor of a light of radius r seen from distance R."""
    alpha = sp.sqrt(1 - RADIUS**2 / FROZEN_DISTANCE**2)
    return _rotation_factor(l) * zh_coefficient(l, alpha)


@lru_cache(maxsize=None)
def frozen_coefficient(l: int, m: int) -> sp.Expr:
    """F_l^m(x) = c_l Ltilde_l(alpha(R)) Y_l^m(w(x)): the light seen from distance R in the actual
    direction w = (y - x)/|y - x|.  A lighting grid's vertex inside a guard shell of radius R takes
    this field (shh_lighting.hpp, "Guard shells"): bounded for every x != y, equal to L_l^m on the
    shell |y - x| = R, and a smooth function of x there, whose derivatives are those of Y(w(x))."""
    H.check_lm(l, m)
    return frozen_zonal(l) * direction_harmonic(l, m)


@lru_cache(maxsize=None)
def frozen_coefficient_gradient(l: int, m: int) -> Vector:
    """grad_x F_l^m = c_l Ltilde_l(alpha(R)) grad_x Y_l^m(w(x)): the zonal factor is constant in x."""
    H.check_lm(l, m)
    return tuple(frozen_zonal(l) * g for g in direction_gradient(l, m))


@lru_cache(maxsize=None)
def frozen_coefficient_hessian(l: int, m: int) -> Matrix:
    """H_x F_l^m = c_l Ltilde_l(alpha(R)) H_x Y_l^m(w(x))."""
    H.check_lm(l, m)
    return tuple(tuple(frozen_zonal(l) * h for h in row) for row in direction_hessian(l, m))


# ------------------------------------------------------ numeric evaluation

#: Decimal digits that :func:`evaluate` carries beyond ``dps``.  Its formulas
#: have no catastrophic cancellation (see "Hard cases" in the module
#: docstring); the guard only absorbs the mild, l-dependent losses of the
#: Legendre recurrences and of the polynomial direction factors, so that the
#: returned numbers are good to about ``dps`` digits.
GUARD_DIGITS = 10


class LightCoefficients(NamedTuple):
    """Lists indexed by i = l*(l+1) + m; gradients / hessians are None when
    the requested level does not include them."""

    values: list
    gradients: list | None
    hessians: list | None


@lru_cache(maxsize=None)
def _compiled_direction(l: int, level: Level):
    """One mpmath function per (l, level), returning for m = -l..l the solid
    harmonic S_l^m = r^l Y_l^m (a homogeneous polynomial of degree l, from
    :func:`derive.harmonics.solid_harmonic`), then by level its gradient, then
    its Hessian row by row, at a point (the unit w in :func:`evaluate`).

    Polynomial derivatives (sympy Poly) are far cheaper to build than
    sympy.diff of the zero-homogeneous Y(u) = S(u)/|u|^l; :func:`_direction`
    applies the quotient rule numerically."""
    exprs: list[sp.Expr] = []
    for m in range(-l, l + 1):
        p = sp.Poly(H.solid_harmonic(l, m), *H.XYZ)
        exprs.append(p.as_expr())
        if level.includes(Level.GRAD):
            grad = [p.diff(v) for v in H.XYZ]
            exprs.extend(g.as_expr() for g in grad)
            if level is Level.HESSIAN:
                exprs.extend(g.diff(v).as_expr() for g in grad for v in H.XYZ)
    return sp.lambdify(H.XYZ, exprs, modules="mpmath", cse=True)


def _direction(l: int, level: Level, w, d):
    """Y_l^m(u), grad_x Y_l^m(u), H_x Y_l^m(u) for m = -l..l at u = d w, |w| = 1.

    With Y(u) = S(u) |u|^-l and S homogeneous of degree l:
    grad_u Y = (grad S(w) - l S(w) w)/d and
    H_u Y = (H S(w) - l (w grad S^T + grad S w^T) - l S I + l (l+2) S w w^T)/d^2;
    grad_x = -grad_u and H_x = H_u since du/dx = -I (:func:`direction_gradient`,
    :func:`direction_hessian`)."""
    size = level.per_coefficient
    flat = _compiled_direction(l, level)(*w)
    out = []
    for b in range(0, len(flat), size):
        # mpf(): an entry that cse folded to a constant comes back as an int.
        block = [mpmath.mpf(v) for v in flat[b : b + size]]
        s = block[0]
        gy = hy = None
        if size >= 4:
            gs = block[1:4]
            gy = [-(gs[i] - l * s * w[i]) / d for i in range(3)]
        if size == 13:
            hs = [block[4 + 3 * i : 7 + 3 * i] for i in range(3)]
            hy = [
                [
                    (hs[i][j] - l * (w[i] * gs[j] + gs[i] * w[j])
                     - (l * s if i == j else 0) + l * (l + 2) * s * w[i] * w[j]) / d**2
                    for j in range(3)
                ]
                for i in range(3)
            ]
        out.append((s, gy, hy))
    return out


@lru_cache(maxsize=None)
def _legendre_coefficients(l: int) -> tuple:
    """(a_0, ..., a_l) with P_l(t) = sum_k a_k t^k, exact rationals (p, q)."""
    poly = H.legendre_rodrigues(l)
    coeffs = [poly.coeff_monomial(H.t**k) for k in range(l + 1)]
    return tuple((int(c.p), int(c.q)) for c in coeffs)


def _tangency_coefficient(l: int, alpha, p, dp):
    """(P_l(alpha) - alpha P'_l(alpha)) / alpha^3, given p = P_l(alpha) and
    dp = P'_l(alpha).

    For odd l, P_l - alpha P'_l = sum_k (1 - k) a_k alpha^k starts at alpha^3
    (the k = 1 term vanishes for every l, a_0 = 0 for odd l), so forming it
    from p and dp would cancel a factor ~alpha^-2 near tangency; below
    alpha = 1/2 it is therefore summed from the monomial coefficients with the
    powers alpha^-3 divided out exactly.  Above, 1/alpha^3 <= 8: no cancellation."""
    if alpha >= mpmath.mpf(1) / 2:
        return (p - alpha * dp) / alpha**3
    total = mpmath.mpf(0)
    for k, (num, den) in enumerate(_legendre_coefficients(l)):
        if num == 0 or k == 1:
            continue
        c = mpmath.mpf((1 - k) * num) / den
        total += c * alpha ** (k - 3) if k >= 3 else c / alpha ** (3 - k)
    return total


def _zonal_numeric(lmax: int, alpha, t, hessian: bool = True):
    """For l = 0..lmax: (Ltilde_l, dLtilde_l/dalpha, d^2 Ltilde_l/dalpha^2,
    (alpha d^2 Ltilde_l/dalpha^2 - dLtilde_l/dalpha)/alpha^3), at alpha in
    [0, 1) with t = 1 - alpha supplied accurately by the caller.

    P_n(alpha) and P'_n(alpha) come from the three-term recurrences
    (n+1) P_{n+1} = (2n+1) alpha P_n - n P_{n-1} and
    P'_{n+1} = P'_{n-1} + (2n+1) P_n, both stable on [0, 1].  The difference
    P_{l-1} - P_{l+1} of Eq. (1) cancels as alpha -> 1 (it is (2l+1) t + O(t^2)
    while each term is ~1), so for alpha >= 1/2 it is formed from
    e_n = 1 - P_n(alpha) instead, whose recurrence (from the one above)

        (n+1) e_{n+1} = (2n+1) (t + alpha e_n) - n e_{n-1},  e_0 = 0, e_1 = t,

    keeps every term O(t): P_{l-1} - P_{l+1} = e_{l+1} - e_{l-1} (with
    e_{-1} := e_0, i.e. P_{-1} := P_0) loses at most a factor ~l/4.  The last
    entry is sqrt((2l+1) pi) (P_l - alpha P'_l)/alpha^3
    (:func:`_tangency_coefficient`), the factor of the Hessian of Ltilde_l
    that is singular near tangency (see :func:`_cap_cosine_parts`); it is
    None unless ``hessian`` (alpha = 0, on the surface, has no Hessian)."""
    one = mpmath.mpf(1)
    P, dP = [one, alpha], [mpmath.mpf(0), one]
    for n in range(1, lmax + 1):
        P.append(((2 * n + 1) * alpha * P[n] - n * P[n - 1]) / (n + 1))
        dP.append(dP[n - 1] + (2 * n + 1) * P[n])
    if alpha >= mpmath.mpf(1) / 2:
        e = [mpmath.mpf(0), t]
        for n in range(1, lmax + 1):
            e.append(((2 * n + 1) * (t + alpha * e[n]) - n * e[n - 1]) / (n + 1))
        diffs = [e[l + 1] - e[max(l - 1, 0)] for l in range(lmax + 1)]
    else:
        diffs = [P[max(l - 1, 0)] - P[l + 1] for l in range(lmax + 1)]
    out = []
    for l in range(lmax + 1):
        s = mpmath.sqrt((2 * l + 1) * mpmath.pi)
        out.append((mpmath.sqrt(mpmath.pi / (2 * l + 1)) * diffs[l], -s * P[l], -s * dP[l],
                    s * _tangency_coefficient(l, alpha, P[l], dP[l]) if hessian else None))
    return out


def _cap_cosine_parts(u, d2, r2):
    """G and M with grad_x alpha = G/alpha and H_x alpha = M/alpha - G G^T/alpha^3,
    u = y - x, d2 = d^2, r2 = r^2 (the closed forms of
    :func:`cap_cosine_gradient` and :func:`cap_cosine_hessian`, with
    alpha^2 d^2 = d^2 - r^2 used to collect the singular part):

        G = -r^2 u / d^4,    M = r^2 / d^4 (I - 4 u u^T / d^2),

    both smooth through d = r.  The Hessian of Ltilde_l(alpha) is then

        H Ltilde = Ltilde'' G G^T/alpha^2 + Ltilde' (M/alpha - G G^T/alpha^3)
                 = (Ltilde'/alpha) M + ((alpha Ltilde'' - Ltilde')/alpha^3) G G^T,

    whose second coefficient :func:`_zonal_numeric` forms without the
    cancellation of the two alpha^-2 terms (odd l, where Ltilde_l is smooth
    in alpha^2 and its Hessian stays bounded as d -> r)."""
    f = r2 / d2**2
    G = [-f * c for c in u]
    M = [[f * ((1 if i == j else 0) - 4 * u[i] * u[j] / d2) for j in range(3)] for i in range(3)]
    return G, M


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


def _exact_sum_of_squares(values) -> mpmath.mpf:
    total = mpmath.mpf(0)
    for v in values:
        total = mpmath.fadd(total, mpmath.fmul(v, v, exact=True), exact=True)
    return total


def _inside(lmax: int, level: Level) -> LightCoefficients:
    """The receiver inside the light: the whole sphere is covered, L_0^0 =
    int_S2 Y_0^0 = sqrt(4 pi), every other L_l^m = 0 (Eq. 1 at alpha = -1),
    and nothing depends on x."""
    n = (lmax + 1) ** 2
    values = [mpmath.sqrt(4 * mpmath.pi)] + [mpmath.mpf(0)] * (n - 1)
    gradients = [[mpmath.mpf(0)] * 3 for _ in range(n)] if level.includes(Level.GRAD) else None
    hessians = [[[mpmath.mpf(0)] * 3 for _ in range(3)] for _ in range(n)] if level is Level.HESSIAN else None
    return LightCoefficients(values, gradients, hessians)


def evaluate(lmax: int, x: Sequence, y: Sequence, r, level: Level | str = Level.HESSIAN,
             dps: int = 30, frozen_at=None) -> LightCoefficients:
    """L_l^m, and by level its gradient and Hessian in x, for all l <= lmax.

    ``frozen_at`` = R (> r, x != y): the frozen field F_l^m of :func:`frozen_coefficient` instead,
    the zonal factor taken at distance R and the direction factor at the actual x.

    ``level`` is a :class:`~derive.conventions.Level` or its name ("value",
    "grad", "hessian"); any other raises ValueError naming the choices.

    Inputs are converted with mpmath.mpf at dps digits (pass strings or mpf
    to keep more precision than a float holds; a float is converted exactly).
    The arithmetic runs at dps + GUARD_DIGITS digits and the results are
    rounded to dps digits.  Raises ValueError naming the argument when an
    input is not finite or not real, when a point has not 3 coordinates, or
    when r <= 0.

    Numerical approach (no catastrophic cancellation at any distance, so the
    default dps is accurate without raising the precision):

    * u = y - x, d^2 = |u|^2 and q = d^2 - r^2 are formed *exactly* from the
      (binary) inputs (mpmath's exact=True arithmetic), so the sign of q is
      exact and 1 - r^2/d^2 = q/d^2 has no cancellation near tangency;
    * alpha = sqrt(q/d^2) and t = 1 - alpha = (r^2/d^2)/(1 + alpha), so the
      far field (r/d -> 0, t ~ r^2/(2 d^2)) keeps full relative accuracy;
    * P_{l-1}(alpha) - P_{l+1}(alpha) is formed from the recurrence for
      1 - P_n(alpha) when alpha >= 1/2 (see :func:`_zonal_numeric`);
    * grad alpha = G/alpha and H alpha = M/alpha - G G^T/alpha^3 with G, M
      smooth (:func:`_cap_cosine_parts`): the only singular factors are
      powers of the accurately known alpha (grad ~ 1/sqrt(d - r), Hessian up
      to (d - r)^(-3/2) near tangency), and the Hessian of Ltilde_l collects
      the two alpha^-2 terms that cancel for odd l into one coefficient formed
      without cancellation (:func:`_tangency_coefficient`);
    * Y_l^m(w) and its x-derivatives come from the solid-harmonic polynomials
      at the unit w (:func:`_direction`); they do not depend on r.

    Measured (tests/test_hard_cases_lights.py, l <= 8, value, gradient and
    Hessian): at r/d = 1e-4, 1e-8, 1e-12 and at d = r (1 + 1e-6),
    r (1 + 1e-12), the default dps rounded to float64 is within one rounding
    (<= 1.2e-16 relative) of a dps=150 evaluation and of an independent
    high-precision reference; so is dps=17.

    Receiver inside or on the light (the sign of q = d^2 - r^2 is exact):

    * d < r (inside, including x = y): the light is seen in every direction,
      so the cap is the whole sphere: L_0^0 = sqrt(4 pi) (unit radiance, the
      same normalisation as outside, = Eq. 1 at alpha = -1), every other
      L_l^m = 0, and the gradient and Hessian are exactly zero (the
      coefficients are constant inside).
    * d = r (on the surface): level "value" returns the limit from outside,
      the hemisphere alpha = 0 (L_0^0 = sqrt(pi)); levels "grad" and
      "hessian" raise ValueError, since grad alpha ~ 1/sqrt(d - r) is
      unbounded there (and zero inside: no one-sided value is the derivative).
    * Hence L is discontinuous at d = r: it jumps from the hemisphere
      (d -> r+) to the full sphere (d < r); L_0^0 jumps by sqrt(pi).  Near
      tangency from outside, L = hemisphere + O(sqrt(d - r))."""
    _check_l(lmax)
    level = Level.parse(level)
    if not isinstance(dps, int) or dps < 1:
        raise ValueError(f"dps must be a positive integer, got dps={dps!r}")
    with mpmath.workdps(dps):
        xs, ys, rr = _point("x", x), _point("y", y), _real("r", r)
    if rr <= 0:
        raise ValueError(f"light radius r must be positive, got r = {rr}")
    if frozen_at is not None:   # the zonal factor at R: x may be anywhere but at the centre
        return _evaluate_frozen(lmax, level, xs, ys, rr, frozen_at, dps)
    # Exact: the sign of q decides inside / on / outside without rounding.
    u = [mpmath.fsub(b, a, exact=True) for a, b in zip(xs, ys)]
    d2 = _exact_sum_of_squares(u)
    r2 = mpmath.fmul(rr, rr, exact=True)
    q = mpmath.fsub(d2, r2, exact=True)
    if q < 0:
        with mpmath.workdps(dps):
            return _inside(lmax, level)
    if q == 0 and level is not Level.VALUE:
        raise ValueError(
            f"receiver x is on the surface of the light: d = |y - x| = r = {rr}; the gradient and "
            f"Hessian of L_l^m are unbounded there (grad alpha grows like 1/sqrt(d - r)), so only "
            f"level='value' is defined on the surface (the hemisphere, alpha = 0)"
        )
    size = level.per_coefficient
    values, gradients, hessians = [], [], []
    with mpmath.workdps(dps + GUARD_DIGITS):
        u, d2, r2, q = [+c for c in u], +d2, +r2, +q  # round the exact values
        d = mpmath.sqrt(d2)
        w = [c / d for c in u]
        alpha = mpmath.sqrt(q / d2)
        t = (r2 / d2) / (1 + alpha)
        zonal = _zonal_numeric(lmax, alpha, t, hessian=size == 13)
        if size > 1:
            G, M = _cap_cosine_parts(u, d2, r2)
        for l in range(lmax + 1):
            c = mpmath.sqrt(4 * mpmath.pi / (2 * l + 1))
            f, df, _, c3 = zonal[l]
            if size > 1:
                gf = [df / alpha * g for g in G]           # Ltilde' grad alpha
            if size == 13:
                hf = [[df / alpha * M[i][j] + c3 * G[i] * G[j] for j in range(3)] for i in range(3)]
            for yv, gy, hy in _direction(l, level, w, d):
                values.append(c * f * yv)
                if size >= 4:
                    gradients.append([c * (yv * gf[i] + f * gy[i]) for i in range(3)])
                if size == 13:
                    hessians.append([
                        [c * (yv * hf[i][j] + gf[i] * gy[j] + gy[i] * gf[j] + f * hy[i][j]) for j in range(3)]
                        for i in range(3)
                    ])
    with mpmath.workdps(dps):  # round the guarded results to dps digits
        values = [+v for v in values]
        gradients = [[+v for v in g] for g in gradients]
        hessians = [[[+v for v in row] for row in h] for h in hessians]
    return LightCoefficients(values, gradients if size >= 4 else None, hessians if size == 13 else None)


def _evaluate_frozen(lmax: int, level: Level, xs, ys, r, frozen_at, dps: int) -> LightCoefficients:
    """:func:`evaluate` of the frozen field: c_l Ltilde_l(alpha(R)) Y_l^m(w), and its derivatives
    c_l Ltilde_l(alpha(R)) grad_x Y, H_x Y (the zonal factor is constant in x)."""
    with mpmath.workdps(dps):
        R = _real("frozen_at", frozen_at)
    if not R > r:
        raise ValueError(f"frozen_at must exceed the light's radius r = {r}, got {R}")
    size = level.per_coefficient
    values, gradients, hessians = [], [], []
    with mpmath.workdps(dps + GUARD_DIGITS):
        u = [b - a for a, b in zip(xs, ys)]
        d = mpmath.sqrt(sum(c * c for c in u))
        if d == 0:
            raise ValueError("the frozen field has no direction at the light's centre (x == y)")
        w = [c / d for c in u]
        rho = (r / R) ** 2
        alpha = mpmath.sqrt(1 - rho)
        zonal = _zonal_numeric(lmax, alpha, rho / (1 + alpha), hessian=False)
        for l in range(lmax + 1):
            f = mpmath.sqrt(4 * mpmath.pi / (2 * l + 1)) * zonal[l][0]
            for yv, gy, hy in _direction(l, level, w, d):
                values.append(f * yv)
                if size >= 4:
                    gradients.append([f * g for g in gy])
                if size == 13:
                    hessians.append([[f * h for h in row] for row in hy])
    with mpmath.workdps(dps):
        values = [+v for v in values]
        gradients = [[+v for v in g] for g in gradients]
        hessians = [[[+v for v in row] for row in h] for h in hessians]
    return LightCoefficients(values, gradients if size >= 4 else None, hessians if size == 13 else None)
