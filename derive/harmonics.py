"""Ground truth: real spherical harmonics from their definition.

Conventions (the supplement's, stated once here and nowhere else; the flat index
``i = l*(l+1) + m``, the levels and the band limit are in ``derive.conventions``):

* orthonormal real SH;
* ``Y_l^m = sqrt(2) K_l^m P_l^m(cos theta) cos(m phi)`` for m > 0,
  ``Y_l^0 = K_l^0 P_l(cos theta)``,
  ``Y_l^-m = sqrt(2) K_l^m P_l^m(cos theta) sin(m phi)`` for m > 0;
* ``P_l^m`` carries the Condon-Shortley phase ``(-1)^m`` (as the supplement's
  Fig. 1 code, where ``Y_1^1 = -0.4886 x``); ``condon_shortley=False`` drops it
  (sphericart's convention);
* ``K_l^m = sqrt((2l+1)/(4 pi) (l-|m|)!/(l+|m|)!)`` and ``k_l^m`` of Eq. (13).

Everything is built from Rodrigues' formula for the Legendre polynomials, not
from any recurrence, so the recurrences of the supplement can be *proved*
against it.  Cartesian forms:

* ``sphere_polynomial(l, m)``: a polynomial in x, y, z equal to Y_l^m on the
  unit sphere;
* ``solid_harmonic(l, m)``: the homogeneous polynomial r^l Y_l^m(x/r);
* ``zero_homogeneous(l, m)``: Y_l^m(x/|x|), the extension whose Cartesian
  gradient and Hessian the toolkit computes.
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

x, y, z = sp.symbols("x y z", real=True)
XYZ = (x, y, z)
t = sp.Symbol("t", real=True)  # cos(theta)
r_squared = x**2 + y**2 + z**2


def check_lm(l: int, m: int) -> None:
    if not isinstance(l, int) or not isinstance(m, int):
        raise TypeError(f"l and m must be integers, got l={l!r}, m={m!r}")
    if l < 0 or abs(m) > l:
        raise ValueError(f"need 0 <= |m| <= l, got l={l}, m={m}")


def K(l: int, m: int) -> sp.Expr:
    """Normalisation K_l^m = sqrt((2l+1)/(4 pi) (l-|m|)!/(l+|m|)!)."""
    m = abs(m)
    return sp.sqrt(sp.Rational(2 * l + 1) / (4 * sp.pi) * sp.factorial(l - m) / sp.factorial(l + m))


def k(l: int, m: int) -> sp.Expr:
    """Eq. (13): k_l^m = sqrt(2) K_l^m for m != 0, K_l^0 for m = 0."""
    return sp.sqrt(2) * K(l, m) if m != 0 else K(l, 0)


@lru_cache(maxsize=None)
def legendre_rodrigues(l: int) -> sp.Poly:
    """P_l(t) = 1/(2^l l!) d^l/dt^l (t^2 - 1)^l, as a Poly in t."""
    return sp.Poly(sp.diff((t**2 - 1) ** l, t, l) / (2**l * sp.factorial(l)), t)


@lru_cache(maxsize=None)
def legendre_derivative(l: int, m: int) -> sp.Poly:
    """d^m P_l / dt^m as a Poly in t (zero for m > l)."""
    p = legendre_rodrigues(l)
    for _ in range(m):
        p = p.diff(t)
    return p


def phase(m: int, condon_shortley: bool = True) -> int:
    return (-1) ** abs(m) if condon_shortley else 1


@lru_cache(maxsize=None)
def azimuthal(m: int) -> tuple[sp.Expr, sp.Expr]:
    """(c_m, s_m) = (Re, Im) of (x + i y)^m, expanded: the definition of Bigi et al."""
    w = sp.expand((x + sp.I * y) ** m)
    return sp.expand(sp.re(w)), sp.expand(sp.im(w))


def _azimuthal_factor(m: int) -> sp.Expr:
    c, s = azimuthal(abs(m))
    return c if m >= 0 else s


def sphere_polynomial(l: int, m: int, condon_shortley: bool = True) -> sp.Expr:
    """A polynomial equal to Y_l^m on the unit sphere:
    k_l^|m| (-1)^m P_l^(|m|)(z) {Re, Im}(x + i y)^|m|,
    since sin^|m|(theta) {cos, sin}(|m| phi) = {Re, Im}(x + i y)^|m| there."""
    check_lm(l, m)
    dP = legendre_derivative(l, abs(m)).as_expr().subs(t, z)
    return sp.expand(k(l, m) * phase(m, condon_shortley) * dP * _azimuthal_factor(m))


@lru_cache(maxsize=None)
def _solid(l: int, m: int, condon_shortley: bool) -> sp.Expr:
    check_lm(l, m)
    am = abs(m)
    # r^(l-|m|) P^(|m|)(z/r): each monomial t^j has j = l-|m| (mod 2), so
    # r^(l-|m|) (z/r)^j = z^j (r^2)^((l-|m|-j)/2) is a polynomial.
    coeffs = legendre_derivative(l, am).all_coeffs()[::-1]
    radial = sum(
        (c * z**j * r_squared ** ((l - am - j) // 2) for j, c in enumerate(coeffs) if c != 0),
        sp.Integer(0),
    )
    return sp.expand(k(l, m) * phase(m, condon_shortley) * radial * _azimuthal_factor(m))


def solid_harmonic(l: int, m: int, condon_shortley: bool = True) -> sp.Expr:
    """The solid harmonic r^l Y_l^m(x/r), a homogeneous polynomial of degree l."""
    return _solid(l, m, condon_shortley)


def zero_homogeneous(l: int, m: int, condon_shortley: bool = True) -> sp.Expr:
    """Y_l^m(x/|x|): the solid harmonic divided by r^l."""
    return solid_harmonic(l, m, condon_shortley) / sp.sqrt(r_squared) ** l


@lru_cache(maxsize=None)
def zero_homogeneous_gradient(l: int, m: int, condon_shortley: bool = True) -> tuple[sp.Expr, ...]:
    """Cartesian gradient of Y_l^m(x/|x|), by sympy.diff (the ground truth)."""
    f = zero_homogeneous(l, m, condon_shortley)
    return tuple(sp.diff(f, v) for v in XYZ)


@lru_cache(maxsize=None)
def zero_homogeneous_hessian(l: int, m: int, condon_shortley: bool = True) -> tuple[tuple[sp.Expr, ...], ...]:
    """Cartesian Hessian of Y_l^m(x/|x|), by sympy.diff (the ground truth)."""
    g = zero_homogeneous_gradient(l, m, condon_shortley)
    return tuple(tuple(sp.diff(g[a], v) for v in XYZ) for a in range(3))


def spherical(l: int, m: int, theta: sp.Expr, phi: sp.Expr, condon_shortley: bool = True) -> sp.Expr:
    """Y_l^m(theta, phi) in spherical coordinates (same definition, angular form)."""
    check_lm(l, m)
    am = abs(m)
    legendre = sp.sin(theta) ** am * legendre_derivative(l, am).as_expr().subs(t, sp.cos(theta))
    trig = sp.cos(am * phi) if m >= 0 else sp.sin(am * phi)
    return k(l, m) * phase(m, condon_shortley) * legendre * trig


def sphere_integral(poly: sp.Expr) -> sp.Expr:
    """Exact integral of a polynomial in x, y, z over the unit sphere.

    Monomial rule: int x^a y^b z^c dOmega = 2 G((a+1)/2) G((b+1)/2) G((c+1)/2) / G((a+b+c+3)/2)
    for a, b, c all even, 0 otherwise (G = Gamma).  Independent of every SH formula,
    so it can check normalisations (Eq. 13) and orthogonality."""
    total = sp.Integer(0)
    for (a, b, c), coeff in sp.Poly(sp.expand(poly), *XYZ).terms():
        if a % 2 or b % 2 or c % 2:
            continue
        g = sp.gamma(sp.Rational(a + 1, 2)) * sp.gamma(sp.Rational(b + 1, 2)) * sp.gamma(sp.Rational(c + 1, 2))
        total += coeff * 2 * g / sp.gamma(sp.Rational(a + b + c + 3, 2))
    return sp.simplify(total)
