"""The spherical-light lighting kernel (C++ ``shh::light_sum``): its template context, derived
from :mod:`derive.spherical_light`, and the proof that what is printed is what was derived.

Per (point x, light y, r) pair, with u = y - x, d = |u|, w = u/d, rho = r^2/d^2 and the cap
cosine alpha = sqrt(1 - rho) (Eq. 2), the coefficient L_l^m = c_l Ltilde_l(alpha) Y_l^m(w)
(Eq. 1 rotated to w) and its x-derivatives are assembled from four kinds of pieces:

* **per-degree constants** (tables, one per precision, ``Degrees<T>`` in the header):
  ``zonal[l]`` = c_l Ltilde_l / (P_{l-1} - P_{l+1}) and ``slope[l]`` = c_l dLtilde_l/dalpha / P_l,
  each the quotient of the :mod:`~derive.spherical_light` forms (``_rotation_factor``,
  ``zh_coefficient``, ``zh_alpha_derivative``), simplified to a number and checked to be one;
* **the Legendre recurrences** ``rec_a[n] alpha P_n - rec_b[n] P_{n-1}`` (and ``rec_c`` for P'),
  their coefficients solved for from ``spherical_light.legendre`` / ``legendre_prime``; the
  values use the stable form q_n = 1 - P_n, q_{n+1} = rec_a (t + alpha q_n) - rec_b q_{n-1}
  with t = 1 - alpha = rho/(1 + alpha) (no cancellation for small caps), for alpha >= 1/2
  (``DIFFERENCE_SWITCH``, as ``spherical_light._zonal_numeric``);
* **the tangency coefficient** c3_l = c_l (alpha Ltilde_l'' - Ltilde_l')/alpha^3 of the Hessian
  (``spherical_light._cap_cosine_parts``): directly from P_l, P'_l, except for odd l below
  ``TANGENCY_SWITCH``, where it is the exact polynomial in beta = alpha^2 (Horner form): the
  polynomial c_l (alpha Ltilde_l'' - Ltilde_l') of ``zh_alpha_*derivative`` divided by alpha^3
  term by term (no cancellation as alpha -> 0);
* **the product-rule factors** (``factors``): grad_x L = gw w Y + gy grad Y and
  H_x L = (hI I + hww w w^T) Y + hwg (w grad Y^T + grad Y w^T) + hh H Y, with Y and its
  unit-sphere derivatives from the generated SSH kernels at w.  The six factors are the
  coefficients sympy collects from ``_cap_cosine_parts`` (grad alpha = G/alpha,
  H alpha = M/alpha - G G^T/alpha^3) and the product rule of ``sh_coefficient_hessian``.

Numbers are printed by :class:`~derive.codegen.printers.CppPrinter` (17 digits for double, the
nearest float32 for float), expressions by the same printer.  :func:`prove` re-runs every
printed recurrence and expression symbolically and checks it against
:mod:`~derive.spherical_light` exactly, and the assembled coefficient, gradient and Hessian
against ``sh_coefficient*`` at rational geometries (:func:`prove_assembly`);
``tests/test_lighting_kernel.py`` calls it.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import spherical_light as S
from ..conventions import MAX_BANDS, Level
from .printers import CppPrinter

ALPHA = sp.Symbol("alpha", positive=True)       # cap cosine
BETA = sp.Symbol("beta", positive=True)         # alpha^2
RHO = sp.Symbol("rho", positive=True)           # r^2 / d^2
INV_D = sp.Symbol("inv_d", positive=True)       # 1 / d
INV_ALPHA = sp.Symbol("inv_alpha", positive=True)
W = sp.symbols("w_x w_y w_z", real=True)        # unit direction to the light's centre
# per degree: c_l Ltilde_l, c_l dLtilde_l/dalpha, c_l d2Ltilde_l/dalpha2, the tangency coefficient
F, DF, D2F, C3 = sp.symbols("f df d2f c3", real=True)
# the kernels' outputs at w for one harmonic: Y, its gradient, its Hessian (of Y(v/|v|))
YV = sp.Symbol("Y", real=True)
GY = sp.symbols("G_x G_y G_z", real=True)
HY = tuple(tuple(sp.Symbol(f"H_{'xyz'[min(a, b)]}{'xyz'[max(a, b)]}", real=True) for b in range(3)) for a in range(3))

#: Below this alpha the values use P_{l-1} - P_{l+1} from the Legendre recurrence, above it the
#: differences q_{l+1} - q_{l-1} of q_n = 1 - P_n (as ``spherical_light._zonal_numeric``).
DIFFERENCE_SWITCH = sp.Rational(1, 2)
#: Below this alpha, c3_l of odd l is the polynomial in alpha^2; above it, (P_l - alpha P'_l)/alpha^3.
#: Measured with mpmath for l <= 15 (tests/test_lighting_kernel.py), as the sum of |terms| over
#: the largest |c3_l| on [0, 1]: the direct form amplifies rounding by at most 13 above 1/5 (l = 3;
#: it grows as alpha^-3 below), the polynomial by at most 2.2 below it (l = 15; its alternating
#: terms grow with alpha: at 1/2, the mpmath evaluator's switch, l = 15 would lose 3 digits).
TANGENCY_SWITCH = sp.Rational(1, 5)

#: The product-rule factors, in the order the header computes them.
FACTORS = ("gw", "gy", "hI", "hww", "hwg", "hh")


def _check(holds, what=None) -> None:
    """An assert that ``python -O`` keeps: the derivation's checks and the proof raise AssertionError."""
    if not holds:
        raise AssertionError(what)


def _is_number(expr) -> bool:
    return not sp.sympify(expr).free_symbols


# ---------------------------------------------------------------- per-degree constants


def _constant_ratio(num: sp.Expr, den: sp.Expr) -> sp.Expr:
    """k with num = k den for polynomials in alpha, checked to be a number (no rational-function
    simplification: the quotient of the leading coefficients, then num - k den expands to 0)."""
    num, den = sp.expand(num), sp.expand(den)
    k = sp.simplify(sp.Poly(num, ALPHA).LC() / sp.Poly(den, ALPHA).LC())
    _check(_is_number(k) and sp.expand(num - k * den) == 0, (num, den))
    return k


@lru_cache(maxsize=None)
def zonal_constant(l: int) -> sp.Expr:
    """c_l Ltilde_l(alpha) / (P_{l-1}(alpha) - P_{l+1}(alpha)): a number (2 pi/(2l+1))."""
    return _constant_ratio(S._rotation_factor(l) * S.zh_coefficient(l, ALPHA),
                           S.legendre(l - 1, ALPHA) - S.legendre(l + 1, ALPHA))


@lru_cache(maxsize=None)
def slope_constant(l: int) -> sp.Expr:
    """c_l dLtilde_l/dalpha / P_l(alpha) (= c_l d2Ltilde_l/dalpha2 / P'_l): a number (-2 pi)."""
    return _constant_ratio(S._rotation_factor(l) * S.zh_alpha_derivative(l, ALPHA), S.legendre(l, ALPHA))


@lru_cache(maxsize=None)
def legendre_recurrence(n: int) -> tuple[sp.Rational, sp.Rational]:
    """(a, b) with P_{n+1} = a alpha P_n - b P_{n-1}, solved from spherical_light.legendre."""
    a, b = sp.symbols("a b")
    residual = sp.Poly(S.legendre(n + 1, ALPHA) - a * ALPHA * S.legendre(n, ALPHA) + b * S.legendre(n - 1, ALPHA),
                       ALPHA)
    solution = sp.solve(residual.coeffs(), [a, b], dict=True)
    _check(len(solution) == 1, (n, solution))
    return solution[0][a], solution[0][b]


@lru_cache(maxsize=None)
def derivative_recurrence(n: int) -> sp.Rational:
    """c with P'_{n+1} = P'_{n-1} + c P_n, solved from spherical_light.legendre_prime."""
    c = sp.Symbol("c")
    residual = sp.Poly(S.legendre_prime(n + 1, ALPHA) - S.legendre_prime(n - 1, ALPHA) - c * S.legendre(n, ALPHA),
                       ALPHA)
    solution = sp.solve(residual.coeffs(), [c], dict=True)
    _check(len(solution) == 1, (n, solution))
    return solution[0][c]


@lru_cache(maxsize=None)
def tangency_numerator(l: int) -> sp.Expr:
    """alpha^3 c3_l = c_l (alpha Ltilde_l'' - Ltilde_l'), a polynomial in alpha, from
    spherical_light's zh_alpha_derivative and zh_alpha_second_derivative."""
    rot = S._rotation_factor(l)
    return sp.expand(rot * (ALPHA * S.zh_alpha_second_derivative(l, ALPHA) - S.zh_alpha_derivative(l, ALPHA)))


def tangency_expression(l: int) -> sp.Expr:
    """c3_l = c_l (alpha Ltilde_l'' - Ltilde_l')/alpha^3."""
    return tangency_numerator(l) / ALPHA**3


@lru_cache(maxsize=None)
def tangency_polynomial(l: int) -> tuple:
    """For odd l: the coefficients (e_0, e_1, ...) with c3_l = sum_j e_j beta^j, beta = alpha^2.
    For odd l, P_l - alpha P'_l = sum_k (1 - k) a_k alpha^k has only odd k >= 3 (k = 1 drops
    out, a_k = 0 for even k), so alpha^-3 divides out exactly: the form without the
    cancellation of the direct (P_l - alpha P'_l)/alpha^3 near tangency (alpha -> 0)."""
    _check(l % 2 == 1, l)
    if tangency_numerator(l) == 0:   # l = 1: Ltilde_1 is quadratic in alpha, alpha Ltilde'' = Ltilde'
        return (sp.Integer(0),)
    terms = {k: v for (k,), v in sp.Poly(tangency_numerator(l), ALPHA).terms()}
    _check(all(k >= 3 and (k - 3) % 2 == 0 for k in terms), (l, terms))
    return tuple(sp.simplify(terms.get(3 + 2 * j, 0)) for j in range((max(terms) - 3) // 2 + 1))


def horner(coeffs, x: sp.Symbol) -> tuple[sp.Expr, dict]:
    """sum_j coeffs[j] x^j in Horner form over placeholder symbols K_j; returns (expression, {K_j: value}),
    so that the printer writes each coefficient as one correctly rounded literal."""
    names = [sp.Symbol(f"K{j}") for j in range(len(coeffs))]
    expr = names[-1]
    for name in reversed(names[:-1]):
        expr = sp.Add(name, sp.Mul(x, expr, evaluate=False), evaluate=False)
    return expr, dict(zip(names, coeffs))


# ------------------------------------------------------------- geometry and product rule


def one_minus_alpha() -> sp.Expr:
    """t = 1 - alpha in the form without cancellation, rho/(1 + alpha) (1 - alpha^2 = rho)."""
    return RHO / (1 + ALPHA)


def direct_tangency() -> sp.Expr:
    """c3 = (alpha d2f - df)/alpha^3 in the printed variables (1/alpha = inv_alpha)."""
    return sp.expand((ALPHA * D2F - DF) / ALPHA**3).subs(ALPHA, 1 / INV_ALPHA)


@lru_cache(maxsize=None)
def _assembled():
    """grad_x L and H_x L of one harmonic, from spherical_light's forms at u = d w:

        grad alpha = G/alpha, H alpha = M/alpha - G G^T/alpha^3   (_cap_cosine_parts),
        grad Ltilde = (Ltilde'/alpha) G,  H Ltilde = (Ltilde'/alpha) M + c3 G G^T,
        grad_x Y(u) = -(grad Y)(w)/d,  H_x Y(u) = (H Y)(w)/d^2   (direction_gradient / _hessian),
        grad L = c (Y grad Ltilde + Ltilde grad Y),
        H L = c (Y H Ltilde + grad Ltilde grad Y^T + grad Y grad Ltilde^T + Ltilde H Y)
                                                                    (sh_coefficient_hessian),

    with c folded into f, df, c3.  Returns (grad (3,), hess (3, 3)) in F, DF, C3, RHO, W, the
    kernel outputs and d = 1/inv_d, alpha = 1/inv_alpha."""
    d = 1 / INV_D
    u = [d * c for c in W]
    G, M = S._cap_cosine_parts(u, d**2, RHO * d**2)
    alpha = 1 / INV_ALPHA
    gf = [DF / alpha * g for g in G]
    hf = [[DF / alpha * M[a][b] + C3 * G[a] * G[b] for b in range(3)] for a in range(3)]
    gy = [-g / d for g in GY]
    hy = [[HY[a][b] / d**2 for b in range(3)] for a in range(3)]
    grad = [sp.expand(YV * gf[a] + F * gy[a]) for a in range(3)]
    hess = [[sp.expand(YV * hf[a][b] + gf[a] * gy[b] + gy[a] * gf[b] + F * hy[a][b]) for b in range(3)]
            for a in range(3)]
    return grad, hess


@lru_cache(maxsize=None)
def factors() -> dict:
    """The product-rule factors (``FACTORS``), collected by sympy from :func:`_assembled`:

        grad_a = gw w_a Y + gy G_a,
        hess_ab = (hI [a = b] + hww w_a w_b) Y + hwg (w_a G_b + G_a w_b) + hh H_ab.

    Each is checked to be free of w and of the kernel outputs, and the forms above to
    reproduce every component exactly."""
    grad, hess = _assembled()
    out = {
        "gw": sp.cancel(grad[0].coeff(YV) / W[0]),
        "gy": grad[0].coeff(GY[0]),
        "hww": sp.cancel(hess[0][1].coeff(YV) / (W[0] * W[1])),
        "hwg": sp.cancel(hess[0][1].coeff(GY[1]) / W[0]),
        "hh": hess[0][1].coeff(HY[0][1]),
    }
    out["hI"] = sp.expand(hess[0][0].coeff(YV) - out["hww"] * W[0] ** 2)
    kernel_outputs = {YV, *GY, *(h for row in HY for h in row), *W}
    for name, expr in out.items():
        _check(not expr.free_symbols & kernel_outputs, (name, expr))
    for a in range(3):
        _check(sp.expand(grad[a] - (out["gw"] * W[a] * YV + out["gy"] * GY[a])) == 0, a)
        for b in range(3):
            form = ((out["hI"] * (1 if a == b else 0) + out["hww"] * W[a] * W[b]) * YV
                    + out["hwg"] * (W[a] * GY[b] + GY[a] * W[b]) + out["hh"] * HY[a][b])
            _check(sp.expand(hess[a][b] - form) == 0, (a, b))
    return {name: out[name] for name in FACTORS}


# ------------------------------------------------------------------- template context


@dataclass(frozen=True)
class Printed:
    """One precision's constants and expressions, as C++ text."""
    scalar: str          # the C++ type: float or double
    zonal: list          # per degree l
    slope: list
    rec_a: list          # per n = 0 .. bands (index n; n = 0 unused by the recurrences)
    rec_b: list
    rec_c: list
    tangency_switch: str
    difference_switch: str
    one_minus_alpha: str
    c3_direct: str
    c3_near: list        # (l, expression in beta) for odd l
    factors: dict        # name -> expression


def printed(precision: str, bands: int) -> Printed:
    p = CppPrinter(precision)
    lit = p.literal
    zero = sp.Integer(0)
    rec = [(zero, zero, zero)] + [(*legendre_recurrence(n), derivative_recurrence(n)) for n in range(1, bands + 1)]
    near = []
    for l in range(1, bands, 2):
        expr, constants = horner(tangency_polynomial(l), BETA)
        near.append((l, CppPrinter(precision, constants).doprint(expr)))
    return Printed(
        precision,
        [lit(zonal_constant(l)) for l in range(bands)], [lit(slope_constant(l)) for l in range(bands)],
        [lit(a) for a, _, _ in rec], [lit(b) for _, b, _ in rec], [lit(c) for _, _, c in rec],
        lit(TANGENCY_SWITCH), lit(DIFFERENCE_SWITCH), p.doprint(one_minus_alpha()), p.doprint(direct_tangency()),
        near, {name: p.doprint(expr) for name, expr in factors().items()})


def lighting_bands(options) -> int:
    """The most bands light_sum supports: those of the SSH kernels emitted for C++."""
    return max(options.bands_for("ssh", "cpp"), default=0)


def wanted(options, method=None) -> bool:
    """shh_lighting.hpp is written with the SSH C++ kernels of every level (it runs each)."""
    return ("ssh" in options.methods and "cpp" in options.backends and lighting_bands(options) > 0
            and set(options.levels) == set(Level))


def template_context(options) -> dict:
    bands = lighting_bands(options)
    return dict(lighting_bands=bands, lighting=[printed(p, bands) for p in options.precisions],
                lighting_factors=FACTORS,
                lighting_switches={"tangency": str(TANGENCY_SWITCH), "difference": str(DIFFERENCE_SWITCH)})


# ------------------------------------------------------------------------------- proof


def _run_recurrences(bands: int):
    """P_n, q_n (with t = 1 - alpha) for n <= bands and P'_n for n < bands, by the recurrences
    with exactly the coefficients the header prints."""
    P, q, dP = [sp.Integer(1), ALPHA], [sp.Integer(0), 1 - ALPHA], [sp.Integer(0), sp.Integer(1)]
    for n in range(1, bands):
        a, b = legendre_recurrence(n)
        c = derivative_recurrence(n)
        P.append(sp.expand(a * ALPHA * P[n] - b * P[n - 1]))
        q.append(sp.expand(a * ((1 - ALPHA) + ALPHA * q[n]) - b * q[n - 1]))
        dP.append(sp.expand(dP[n - 1] + c * P[n]))
    return P, q, dP


def prove(bands: int = MAX_BANDS) -> int:
    """Check, exactly, that what the header prints for degrees l < ``bands`` equals the forms of
    :mod:`derive.spherical_light`; returns the number of identities checked.  Raises AssertionError.

    * the recurrences give P_n = legendre(n), q_n = 1 - P_n, P'_n = legendre_prime(n);
    * zonal[l] (q_{l+1} - q_{l-1}) = zonal[l] (P_{l-1} - P_{l+1}) = c_l zh_coefficient(l);
      slope[l] P_l = c_l zh_alpha_derivative(l); slope[l] P'_l = c_l zh_alpha_second_derivative(l);
    * the direct c3 (with df, d2f as above) and, for odd l, the polynomial in beta equal
      c_l (alpha Ltilde'' - Ltilde')/alpha^3;
    * t = rho/(1 + alpha) is 1 - cap_cosine(); the product-rule factors reassemble grad L and
      H L (in :func:`factors`), and those equal spherical_light's sh_coefficient_gradient /
      sh_coefficient_hessian at rational geometries for l <= 2 (:func:`prove_assembly`)."""
    checked = 0
    P, q, dP = _run_recurrences(bands + 1)
    for n in range(bands + 1):
        _check(sp.expand(P[n] - S.legendre(n, ALPHA)) == 0, ("P", n))
        _check(sp.expand(q[n] - (1 - S.legendre(n, ALPHA))) == 0, ("q", n))
        checked += 2
        if n < bands:
            _check(sp.expand(dP[n] - S.legendre_prime(n, ALPHA)) == 0, ("P'", n))
            checked += 1
    direct = sp.expand(direct_tangency().subs(INV_ALPHA, 1 / ALPHA) * ALPHA**3)   # alpha^3 c3, direct form
    for l in range(bands):
        rot = S._rotation_factor(l)
        lo = max(l - 1, 0)  # P_{-1} := P_0 (spherical_light.legendre)
        want = sp.expand(rot * S.zh_coefficient(l, ALPHA))
        _check(sp.expand(zonal_constant(l) * (q[l + 1] - q[lo]) - want) == 0, ("zonal q", l))
        _check(sp.expand(zonal_constant(l) * (P[lo] - P[l + 1]) - want) == 0, ("zonal P", l))
        df, d2f = slope_constant(l) * P[l], slope_constant(l) * dP[l]
        _check(sp.expand(df - rot * S.zh_alpha_derivative(l, ALPHA)) == 0, ("df", l))
        _check(sp.expand(d2f - rot * S.zh_alpha_second_derivative(l, ALPHA)) == 0, ("d2f", l))
        c3 = tangency_numerator(l)   # alpha^3 c3: every comparison below is multiplied by alpha^3
        _check(sp.expand(direct.subs({DF: df, D2F: d2f}) - c3) == 0, ("c3", l))
        checked += 5
        if l % 2 == 1:
            expr, constants = horner(tangency_polynomial(l), BETA)
            _check(sp.expand(expr.xreplace(constants).subs(BETA, ALPHA**2) * ALPHA**3 - c3) == 0, ("c3 near", l))
            checked += 1
    # t (1 + alpha) = rho = 1 - alpha^2 = (1 - alpha)(1 + alpha) with alpha = cap_cosine(), 1 + alpha > 0
    rho, alpha = S.RADIUS**2 / S.DISTANCE_SQUARED, S.cap_cosine()
    _check(sp.cancel(one_minus_alpha().subs({ALPHA: alpha, RHO: rho}) * (1 + alpha) - rho) == 0)
    _check(sp.expand(rho - (1 - alpha) * (1 + alpha)) == 0)
    factors()
    return checked + 1 + prove_assembly()


# (x, u = y - x, r): alpha = 12/13 rational, and alpha = sqrt(40)/7 irrational
_GEOMETRIES = (((sp.Rational(1, 2), sp.Rational(-1, 3), sp.Integer(2)), (3, 4, 12), 5),
               ((sp.Rational(-3, 2), sp.Rational(1, 4), sp.Integer(0)), (2, -3, 6), 3))


def prove_assembly(lmax: int = 2) -> int:
    """The printed assembly (constants, factors) against spherical_light's sh_coefficient,
    sh_coefficient_gradient and sh_coefficient_hessian, exactly, for every (l, m) with l <= lmax
    at the rational geometries ``_GEOMETRIES``; Y and its unit-sphere derivatives from
    derive.harmonics at w.  Returns the number of identities checked."""
    checked = 0
    fs = factors()
    for x, u, r in _GEOMETRIES:
        y = [a + b for a, b in zip(x, u)]
        at = {**dict(zip(S.X, x)), **dict(zip(S.Y_CENTRE, y)), S.RADIUS: sp.Integer(r)}
        d = sp.sqrt(sum(sp.Integer(c) ** 2 for c in u))
        w = [sp.Integer(c) / d for c in u]
        alpha = S.cap_cosine().xreplace(at)
        rho = sp.Integer(r) ** 2 / d**2
        geometry = {INV_D: 1 / d, INV_ALPHA: 1 / alpha, RHO: rho, **dict(zip(W, w))}
        on_w = dict(zip(H.XYZ, w))
        for l in range(lmax + 1):
            rot = S._rotation_factor(l)
            zonal = {F: rot * S.zh_coefficient(l, alpha),
                     DF: rot * S.zh_alpha_derivative(l, alpha),
                     C3: tangency_expression(l).subs(ALPHA, alpha)}
            values = {name: expr.xreplace(zonal).xreplace(geometry) for name, expr in fs.items()}
            for m in range(-l, l + 1):
                Y = H.zero_homogeneous(l, m).xreplace(on_w)
                G = [g.xreplace(on_w) for g in H.zero_homogeneous_gradient(l, m)]
                Hm = [[h.xreplace(on_w) for h in row] for row in H.zero_homogeneous_hessian(l, m)]
                got = zonal[F] * Y
                _check(sp.simplify(got - S.sh_coefficient(l, m).xreplace(at)) == 0, ("value", l, m))
                want_g = S.sh_coefficient_gradient(l, m)
                want_h = S.sh_coefficient_hessian(l, m)
                for a in range(3):
                    got = values["gw"] * w[a] * Y + values["gy"] * G[a]
                    _check(sp.simplify(got - want_g[a].xreplace(at)) == 0, ("grad", l, m, a))
                    for b in range(3):
                        got = ((values["hI"] * (1 if a == b else 0) + values["hww"] * w[a] * w[b]) * Y
                               + values["hwg"] * (w[a] * G[b] + G[a] * w[b]) + values["hh"] * Hm[a][b])
                        _check(sp.simplify(got - want_h[a][b].xreplace(at)) == 0, ("hess", l, m, a, b))
                checked += 13
    return checked
