"""The spherical-light lighting program: per (point, light) pair, the light's SH coefficients and
their gradients and Hessians in the receiver, derived from :mod:`derive.spherical_light` and
emitted through the same IR, printers and op counter as the SH kernels (:data:`LIGHTING`:
C++ ``lighting/shh_lNN.hpp`` driven by ``shh::light_sum``, GLSL and HLSL ``shh_light_lNN``, NumPy
``shh_kernels.lighting``).

Per pair, with u = y - x, d = |u|, w = u/d, rho = r^2/d^2 and the cap cosine alpha = sqrt(1 - rho)
(Eq. 2), the coefficient L_l^m = c_l Ltilde_l(alpha) Y_l^m(w) (Eq. 1 rotated to w) and its
x-derivatives come from four kinds of pieces, each solved for or collected from
:mod:`~derive.spherical_light`'s forms and checked there:

* **per-degree constants**: c_l Ltilde_l / (P_{l-1} - P_{l+1}) = 2 pi/(2l+1) (``zonal_constant``)
  and c_l dLtilde_l/dalpha / P_l = -2 pi (``slope_constant``), each the quotient of the
  spherical_light forms simplified to a number and checked to be one;
* **the Legendre recurrences** P_{n+1} = a alpha P_n - b P_{n-1}, P'_{n+1} = P'_{n-1} + c P_n, their
  coefficients solved for from ``spherical_light.legendre`` / ``legendre_prime``; the values use
  q_n = 1 - P_n, q_{n+1} = a (t + alpha q_n) - b q_{n-1} with t = 1 - alpha = rho/(1 + alpha) (no
  cancellation for small caps), for alpha >= 1/2 (``DIFFERENCE_SWITCH``, as
  ``spherical_light._zonal_numeric``);
* **the tangency coefficient** c3_l = c_l (alpha Ltilde_l'' - Ltilde_l')/alpha^3 of the Hessian
  (``spherical_light._cap_cosine_parts``): directly from P_l, P'_l, except for odd l below
  ``TANGENCY_SWITCH``, where it is the exact polynomial in beta = alpha^2 (Horner form), the
  polynomial c_l (alpha Ltilde_l'' - Ltilde_l') divided by alpha^3 term by term;
* **the product-rule factors** (``factors``): grad_x L = gw w Y + gy grad Y and
  H_x L = (hI I + hww w w^T) Y + hwg (w grad Y^T + grad Y w^T) + hh H Y, with Y and its
  unit-sphere derivatives from the SSH method's degree steps at w (shared with them by one CSE).

The program's inputs are w, 1/d, rho, alpha and ``slope`` (``INPUTS``): slope = 0 freezes the
zonal factor, which gives the field of a light seen from a fixed distance R
(``spherical_light.frozen_coefficient``), what a lighting grid's vertex inside a guard shell
takes.  :func:`prove` checks the recurrences, constants and factors exactly;
:func:`prove_program` runs the program itself (``ir.run_blocks``, the steps as printed) exactly at
rational geometries against ``sh_coefficient*`` and ``frozen_coefficient*``; ``tests/
test_lighting_kernel.py`` runs it at 40 digits against the mpmath evaluator for every L, and the
printed kernels of every backend against both.
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import spherical_light as S
from ..conventions import MAX_BANDS, Level, sh_index
from .files import FileRule
from .ir import X, Y, Z, Step, Store, grad_local, hess_local, run_blocks, value_local
from .methods import Method, build_program
from .methods import ssh as ssh_method

ALPHA = sp.Symbol("alpha", positive=True)       # cap cosine
BETA = sp.Symbol("beta", positive=True)         # alpha^2
RHO = sp.Symbol("rho", positive=True)           # r^2 / d^2
INV_D = sp.Symbol("inv_d", positive=True)       # 1 / d
INV_ALPHA = sp.Symbol("inv_alpha", positive=True)
SLOPE = sp.Symbol("slope", nonnegative=True)   # 1, or 0 where the zonal factor is frozen (a guard shell)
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


# ------------------------------------------------------------------- the program


def P_name(n):
    return sp.Symbol(f"P_{n}", real=True)


def q_name(n):
    return sp.Symbol(f"q_{n}", real=True)


def dP_name(n):
    return sp.Symbol(f"dP_{n}", real=True)


def degree_symbol(name: str, l: int) -> sp.Symbol:
    """A per-degree scalar of the zonal part: f_l, df_l, c3_l and the factors (FACTORS)."""
    return sp.Symbol(f"{name}_{l}", real=True)


#: The program's inputs besides the direction w = (x, y, z): 1/d, rho = r^2/d^2 and alpha at the
#: distance the zonal factor is taken at, and slope: 1, or 0 where the zonal factor is frozen.
INPUTS = (INV_D, RHO, ALPHA, SLOPE)
ONE_MINUS_ALPHA = sp.Symbol("one_minus_alpha", positive=True)


def _legendre_steps(l: int) -> list[Step]:
    """P_{l+1}, q_{l+1} = 1 - P_{l+1} (from t = 1 - alpha) and P'_l: what degree l adds to the
    recurrences, with the coefficients solved for from spherical_light (legendre_recurrence,
    derivative_recurrence).  P_0 = 1, P_1 = alpha, q_0 = 0, q_1 = t, P'_0 = 0, P'_1 = 1."""
    steps = []
    if l == 0:
        steps.append(Step(ONE_MINUS_ALPHA, one_minus_alpha(), "state"))
        steps.append(Step(INV_ALPHA, 1 / ALPHA, "state"))
        return steps
    if l == 5:   # the first degree whose c3 is a polynomial of degree >= 1 in beta (l = 1: 0, l = 3: a constant)
        steps.append(Step(BETA, ALPHA * ALPHA, "state"))
    a, b = legendre_recurrence(l)
    steps.append(Step(P_name(l + 1), sp.expand(a * ALPHA * P(l) - b * P(l - 1)), "state"))
    steps.append(Step(q_name(l + 1), sp.expand(a * (ONE_MINUS_ALPHA + ALPHA * q(l)) - b * q(l - 1)), "state"))
    if l >= 2:
        steps.append(Step(dP_name(l), dP(l - 2) + derivative_recurrence(l - 1) * P(l - 1), "state"))
    return steps


def P(n):
    """P_n(alpha) in the program: 1, alpha, or the recurrence's term."""
    return sp.Integer(1) if n == 0 else (ALPHA if n == 1 else P_name(n))


def q(n):
    """1 - P_n(alpha) in the program."""
    return sp.Integer(0) if n == 0 else (ONE_MINUS_ALPHA if n == 1 else q_name(n))


def dP(n):
    """P'_n(alpha) in the program."""
    return sp.Integer(0) if n == 0 else (sp.Integer(1) if n == 1 else dP_name(n))


def zonal_steps(l: int, level: Level) -> list[Step]:
    """Degree l's zonal factor f_l = c_l Ltilde_l, and by level the product-rule factors of
    ``factors()`` from df_l = slope c_l Ltilde_l' and c3_l = slope c_l (alpha Ltilde_l'' -
    Ltilde_l')/alpha^3.  The numerically stable branches: the values from q_n for alpha >=
    DIFFERENCE_SWITCH, c3 of odd l from its polynomial in alpha^2 below TANGENCY_SWITCH."""
    lo = max(l - 1, 0)   # P_{-1} := P_0
    difference = sp.Piecewise((q(l + 1) - q(lo), sp.GreaterThan(ALPHA, DIFFERENCE_SWITCH)),
                              (P(lo) - P(l + 1), True))
    steps = [Step(degree_symbol("f", l), zonal_constant(l) * difference, "state")]
    if level == Level.VALUE:
        return steps
    df = slope_constant(l) * P(l)
    steps.append(Step(degree_symbol("df", l), SLOPE * df, "state"))
    if level == Level.HESSIAN:
        d2f = slope_constant(l) * dP(l)
        c3 = direct_tangency().subs({DF: df, D2F: d2f})
        if tangency_numerator(l) == 0:   # l = 1: exactly 0 (the direct form would round to ~eps/alpha^2)
            c3 = sp.Integer(0)
        elif l % 2 == 1:
            coeffs = tangency_polynomial(l)
            near = coeffs[-1]
            for c in reversed(coeffs[:-1]):          # Horner in beta = alpha^2
                near = c + BETA * near
            c3 = sp.Piecewise((near, sp.StrictLessThan(ALPHA, TANGENCY_SWITCH)), (c3, True))
        steps.append(Step(degree_symbol("c3", l), SLOPE * c3, "state"))
    names = {F: degree_symbol("f", l), DF: degree_symbol("df", l), C3: degree_symbol("c3", l)}
    wanted = ("gw", "gy") if level == Level.GRAD else FACTORS
    for name in wanted:
        steps.append(Step(degree_symbol(name, l), factors()[name].xreplace(names), "state"))
    # the factors times the direction, once per degree: each output of the degree then costs
    # 2 products (gradient) or 4 (Hessian entry), as degree_steps writes them
    w = (X, Y, Z)
    for a in range(3):
        steps.append(Step(direction_factor("gw", l, a), degree_symbol("gw", l) * w[a], "state"))
    if level == Level.HESSIAN:
        for a in range(3):
            steps.append(Step(direction_factor("hwg", l, a), degree_symbol("hwg", l) * w[a], "state"))
        for a in range(3):
            for b in range(a, 3):
                diagonal = degree_symbol("hI", l) if a == b else 0
                steps.append(Step(direction_factor("hB", l, a, b), diagonal + degree_symbol("hww", l) * w[a] * w[b],
                                  "state"))
    return steps


def direction_factor(name: str, l: int, *axes: int) -> sp.Symbol:
    """gw_l w_a, hwg_l w_a and hB_l_ab = hI_l [a = b] + hww_l w_a w_b: degree l's factors times w."""
    return sp.Symbol(f"{name}_{l}_{''.join('xyz'[a] for a in axes)}", real=True)


def light_value_local(i):
    return sp.Symbol(f"L_{i}", real=True)


def light_grad_local(i, a):
    return sp.Symbol(f"L_{i}_{'xyz'[a]}", real=True)


def light_hess_local(i, a, b):
    a, b = min(a, b), max(a, b)
    return sp.Symbol(f"L_{i}_{'xyz'[a]}{'xyz'[b]}", real=True)


def degree_steps(l: int, level: Level, condon_shortley: bool):
    """(state steps, output steps, stores) of degree l of the lighting program: per (point,
    light) pair, L_l^m = f_l Y_l^m(w) and, by level, its gradient and Hessian in the receiver,

        grad_a = gw_l w_a Y + gy_l G_a,
        hess_ab = (hI_l [a = b] + hww_l w_a w_b) Y + hwg_l (w_a G_b + G_a w_b) + hh_l H_ab,

    (the factors times w formed once per degree, ``direction_factor``), with Y, G, H the SSH
    method's value, gradient and Hessian of Y(v/|v|) at w (its degree
    steps, kept as locals the outputs read and one CSE shares).  slope = 0 freezes the zonal
    factor: the outputs are then those of f_l(R) Y(w(x)) (spherical_light.frozen_coefficient)."""
    ssh_state, ssh_outputs, _ = ssh_method.degree_steps(l, level, condon_shortley)
    state = _legendre_steps(l) + ssh_state + zonal_steps(l, level)
    # the SSH outputs that are numbers (Y_0^0, its derivatives, ...) go into the lighting outputs as such
    numbers = {st.target: st.expr for st in ssh_outputs if st.expr.is_number}
    outputs, stores = [st for st in ssh_outputs if st.target not in numbers], []
    f, w = degree_symbol("f", l), (X, Y, Z)
    for m in range(-l, l + 1):
        i = sh_index(l, m)
        Yi = value_local(i)
        outputs.append(Step(light_value_local(i), f * Yi, "output"))
        stores.append(Store("ylm", i, light_value_local(i)))
        if level == Level.VALUE:
            continue
        gy = degree_symbol("gy", l)
        for a in range(3):
            outputs.append(Step(light_grad_local(i, a), direction_factor("gw", l, a) * Yi + gy * grad_local(i, a),
                                "output"))
            stores.append(Store("grad", 3 * i + a, light_grad_local(i, a)))
        if level == Level.GRAD:
            continue
        hh = degree_symbol("hh", l)
        for a in range(3):
            for b in range(a, 3):
                expr = (direction_factor("hB", l, a, b) * Yi + direction_factor("hwg", l, a) * grad_local(i, b)
                        + direction_factor("hwg", l, b) * grad_local(i, a) + hh * hess_local(i, a, b))
                outputs.append(Step(light_hess_local(i, a, b), expr, "output"))
        for a in range(3):
            for b in range(3):
                stores.append(Store("hess", 9 * i + 3 * a + b, light_hess_local(i, a, b)))
    return state, [Step(st.target, st.expr.xreplace(numbers), st.section) for st in outputs], stores


# ------------------------------------------------------------------------------- proof


# --- the program and its files -------------------------------------------------------------

FILES = {
    "cpp": ((FileRule("cpp/{sub}shh_{tag}.hpp", "cpp/band.hpp.jinja"),),
            (FileRule("cpp/{sub}shh_entries.hpp", "cpp/light_entries.hpp.jinja"),
             FileRule("cpp/{method.cpp_header}", "cpp/umbrella.hpp.jinja"),
             FileRule("cpp/shh_lighting.hpp", "cpp/runtime/shh_lighting.hpp", copy=True))),
    "glsl": ((FileRule("glsl/shh_light_{tag}{suffix}.glsl", "glsl/light.glsl.jinja"),), ()),
    "hlsl": ((FileRule("hlsl/shh_light_{tag}{suffix}.hlsl", "hlsl/light.hlsl.jinja"),), ()),
    "python": ((FileRule("python/shh_kernels/{sub}{tag}.py", "python/light.py.jinja"),),
               (FileRule("python/shh_kernels/{sub}__init__.py", "python/lighting_runtime.py", copy=True),)),
}
"""The lighting program's files per backend, (per band count, once): in C++ one file per degree
(cpp/lighting/), its entry points and the runtime shh_lighting.hpp (shh::light_sum); in the
shading languages and NumPy one file per band count, and the NumPy runtime."""

LIGHTING = Method("lighting", "SH coefficients of spherical lights with their gradients and Hessians (SSH)",
                  degree_steps, cpp_namespace="shh::lighting", cpp_header="shh_light_kernels.hpp",
                  subfolder="lighting", max_bands=MAX_BANDS, backends=("cpp", "glsl", "hlsl", "python"), simd=True,
                  kernel_prefix="light", inputs=INPUTS, files=FILES)
"""The lighting program: emitted wherever the SSH method is (it runs SSH's degree steps)."""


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
      sh_coefficient_hessian in :func:`prove_program`)."""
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
    return checked + 1


# (unit w, d, r) with alpha rational: 12/13 (above DIFFERENCE_SWITCH), 7/25 (between the switches),
# 20/101 (below TANGENCY_SWITCH); w = (2/7, 3/7, 6/7), (-2/3, 1/3, 2/3), (0, 3/5, 4/5)
_GEOMETRIES = (((sp.Rational(2, 7), sp.Rational(3, 7), sp.Rational(6, 7)), sp.Integer(13), sp.Integer(5)),
               ((sp.Rational(-2, 3), sp.Rational(1, 3), sp.Rational(2, 3)), sp.Integer(25), sp.Integer(24)),
               ((sp.Integer(0), sp.Rational(3, 5), sp.Rational(4, 5)), sp.Integer(101), sp.Integer(99)))


def program_inputs(w, d, r, slope=1) -> dict:
    """The program's inputs for a pair at distance d in direction w (exact or not)."""
    rho = (r / d) ** 2
    return {X: w[0], Y: w[1], Z: w[2], INV_D: 1 / d, RHO: rho, ALPHA: sp.sqrt(1 - rho) if isinstance(rho, sp.Expr)
            else (1 - rho) ** 0.5, SLOPE: slope}


def _program(bands: int, level: Level):
    return build_program(LIGHTING, Level.parse(level), True, bands)


def mp_number(dps: int):
    """``number`` for :func:`program_outputs` in mpmath at ``dps`` digits: SymPy constants evaluated
    to dps + 10 digits first (the working precision is the caller's mpmath.workdps)."""
    import mpmath

    def number(value):
        if isinstance(value, sp.Basic):
            return mpmath.mpf(str(sp.N(value, dps + 10)))
        return mpmath.mpf(value)
    return number


def program_outputs(bands: int, level, inputs: dict, number=None) -> dict:
    """{(kind, i[, a[, b]]): value} of the lighting program of ``bands`` at ``level`` run on
    ``inputs`` (``ir.run_blocks``: exactly, or in the arithmetic of ``number``)."""
    blocks = _program(bands, level)
    env = run_blocks(blocks, inputs, number)
    out = {}
    for block in blocks:
        for store in block.stores:
            value = env[store.local.name]
            if store.array == "ylm":
                out[("y", store.index)] = value
            elif store.array == "grad":
                out[("g",) + divmod(store.index, 3)] = value
            else:
                i, ab = divmod(store.index, 9)
                out[("h", i) + divmod(ab, 3)] = value
    return out


def prove_program(lmax: int = 3) -> int:
    """The lighting program as printed, run exactly at the rational geometries ``_GEOMETRIES``
    (every branch of its switches), equals spherical_light's sh_coefficient, its gradient and
    Hessian (slope = 1) and frozen_coefficient's (slope = 0, R = d) for every (l, m) with
    l <= lmax.  Returns the number of identities checked; raises AssertionError."""
    checked = 0
    for w, d, r in _GEOMETRIES:
        x = (sp.Integer(0),) * 3
        y = tuple(d * c for c in w)
        at = {**dict(zip(S.X, x)), **dict(zip(S.Y_CENTRE, y)), S.RADIUS: r, S.FROZEN_DISTANCE: d}
        for slope in (1, 0):
            got = program_outputs(lmax + 1, Level.HESSIAN, program_inputs(w, d, r, slope))
            for l in range(lmax + 1):
                for m in range(-l, l + 1):
                    i = sh_index(l, m)
                    if slope:
                        want = (S.sh_coefficient(l, m), S.sh_coefficient_gradient(l, m), S.sh_coefficient_hessian(l, m))
                    else:
                        want = (S.frozen_coefficient(l, m), S.frozen_coefficient_gradient(l, m),
                                S.frozen_coefficient_hessian(l, m))
                    _check(sp.simplify(got["y", i] - want[0].xreplace(at)) == 0, ("value", w, slope, l, m))
                    for a in range(3):
                        _check(sp.simplify(got["g", i, a] - want[1][a].xreplace(at)) == 0, ("grad", w, slope, l, m, a))
                        for b in range(3):
                            _check(sp.simplify(got["h", i, a, b] - want[2][a][b].xreplace(at)) == 0,
                                   ("hess", w, slope, l, m, a, b))
                    checked += 13
    return checked
