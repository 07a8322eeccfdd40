"""Supplement Sec. 1, Eqs. (1)-(8): ZH coefficients of a spherical light and their gradient.

Printed (transcription):

    (1) Ltilde_l(x) = sqrt(pi/(2l+1)) (P_(l-1)(alpha) - P_(l+1)(alpha))
    (2) a = cos(a(x))                 (3) a(x) = arcsin(r/||y - x||)
        [an unnumbered duplicate "u(x) = arcsin(r/||y - x||)" follows]
    (4) grad Ltilde_l(x) = sqrt(pi/(2l+1)) (grad P_(l-1)(alpha) - grad P_(l+1)(alpha))
    (5) grad P_l(alpha) = P'_l(alpha) grad alpha = P'_l(alpha) (-sin(a(x)) grad a(x))
    (6) grad P_l(alpha) = sqrt(pi/(2l+1)) sin(a(x)) grad a(x) (P'_(l+1)(alpha) - P'_(l-1)(alpha))
        identity: (2l+1) P_l(x) = P'_(l+1)(x) - P'_(l-1)(x)
    (7) grad P_l(alpha) = sqrt(pi/(2l+1)) sin(a(x)) grad a(x) (2l+1) P_l(alpha)
    (8)             = sqrt((2l+1) pi sin(a(x)) grad a(x) P_l(alpha))

Checked exactly at light configurations where d = |y - x|, r and sqrt(d^2 - r^2) are
rational (so alpha and sin a are), against sympy.diff of the definitions in
``derive.spherical_light``; the Legendre identities as polynomial identities in alpha.
The toolkit's Hessian of Ltilde_l and of L_l^m (beyond the supplement) is tested in
tests/test_spherical_light.py.
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import spherical_light as SL
from .framework import Formula, Item, PointSpace

R = sp.Rational
# (receiver x, light centre y, radius r) with rational d and sqrt(d^2 - r^2).
CONFIGS = (
    ((R(1), R(2), R(-1)), (R(3), R(5), R(5)), R(21, 5)),        # d = 7, alpha = 4/5
    ((R(0), R(-1), R(2)), (R(-4), R(3), R(9)), R(45, 13)),     # d = 9, alpha = 12/13
    ((R(1, 2), R(0), R(0)), (R(3, 2), R(-4), R(8)), R(72, 17)),  # d = 9, alpha = 15/17
)


def ls(lmax):
    return [(l, 0) for l in range(lmax + 1)]


class NamedLight:
    alpha, a = sp.Symbol(r"\alpha"), sp.Symbol(r"a(\mathbf{x})")

    def P(self, n): return sp.Symbol(f"P_{{{sp.latex(n)}}}(\\alpha)")
    def dP(self, n): return sp.Symbol(f"P'_{{{sp.latex(n)}}}(\\alpha)")
    def grad_P(self, n): return sp.Symbol(f"\\nabla P_{{{sp.latex(n)}}}(\\alpha)")
    def grad_a(self): return sp.Symbol(r"\nabla a(\mathbf{x})")
    def grad_alpha(self): return sp.Symbol(r"\nabla\alpha")
    def Lt(self, l): return sp.Symbol(f"\\tilde{{L}}_{{{sp.latex(l)}}}(\\mathbf{{x}})")
    def grad_Lt(self, l): return sp.Symbol(f"\\nabla\\tilde{{L}}_{{{sp.latex(l)}}}(\\mathbf{{x}})")
    def cap_integral(self, l): return sp.Symbol(f"2\\pi K_{{{sp.latex(l)}}}^0\\int_\\alpha^1 P_{{{sp.latex(l)}}}(t)dt")
    def tangent(self): return sp.Symbol(r"r/\sqrt{d^2-r^2}")
    def sin(self, e): return sp.sin(e)
    def cos(self, e): return sp.cos(e)
    def tan(self, e): return sp.tan(e)
    def hess_Lt(self, l): return sp.Symbol(f"\\mathcal{{H}}\\tilde{{L}}_{{{sp.latex(l)}}}")
    def hess_L(self, l, m): return sp.Symbol(f"\\mathcal{{H}}L_{{{sp.latex(l)}}}^{{{sp.latex(m)}}}")
    def toolkit_hess_Lt(self, l):
        return sp.Symbol(r"-\sqrt{(2l+1)\pi}\,(P'_l(\alpha)\nabla\alpha\nabla\alpha^T + P_l(\alpha)\mathcal{H}\alpha)")
    def toolkit_hess_L(self, l, m):
        return sp.Symbol(r"\sqrt{\tfrac{4\pi}{2l+1}}(Y\mathcal{H}\tilde{L}_l + \nabla\tilde{L}_l\nabla Y^T "
                         r"+ \nabla Y\nabla\tilde{L}_l^T + \tilde{L}_l\mathcal{H}Y)")
    def vec(self, factor, v): return factor * v
    def vsqrt(self, v): return sp.sqrt(v)


class LightPoint:
    """Exact values at one light configuration."""

    def __init__(self, config):
        x, y, r = config
        self.at = dict(zip(SL.X, x)) | dict(zip(SL.Y_CENTRE, y)) | {SL.RADIUS: r}
        self.key = config
        self.alpha = self._v(SL.cap_cosine())
        self.a = self._v(SL.cap_half_angle())
        d2 = sum((yi - xi) ** 2 for xi, yi in zip(x, y))
        self.d, self.r = sp.sqrt(d2), r

    def _v(self, e):
        return sp.radsimp(sp.sympify(e).xreplace(self.at))

    def P(self, n): return SL.legendre(n, self.alpha)
    def dP(self, n): return SL.legendre_prime(n, self.alpha) if n >= 0 else sp.Integer(0)
    def grad_P(self, n): return _grad(("P", n), self.key)
    def grad_a(self): return _grad(("a",), self.key)
    def grad_alpha(self): return _grad(("alpha",), self.key)
    def Lt(self, l): return self._v(SL.zh_coefficient_x(l))
    def grad_Lt(self, l): return _grad(("Lt", l), self.key)
    def tangent(self): return self.r / sp.sqrt(self.d**2 - self.r**2)
    def hess_Lt(self, l): return _hess(("Lt", l), self.key)
    def hess_L(self, l, m): return _hess(("L", l, m), self.key)
    def toolkit_hess_Lt(self, l): return tuple(self._v(e) for row in SL.zh_hessian(l) for e in row)
    def toolkit_hess_L(self, l, m): return tuple(self._v(e) for row in SL.sh_coefficient_hessian(l, m) for e in row)
    def sin(self, e): return sp.sin(e)
    def cos(self, e): return sp.cos(e)
    def tan(self, e): return sp.tan(e)
    def vec(self, factor, v): return tuple(factor * c for c in v)
    def vsqrt(self, v): return tuple(sp.sqrt(c) for c in v)


def _quantity(key):
    kind, *args = key
    return {"P": lambda n: SL.legendre(n, SL.cap_cosine()), "a": SL.cap_half_angle, "alpha": SL.cap_cosine,
            "Lt": SL.zh_coefficient_x, "L": SL.sh_coefficient}[kind](*args)


def _at(config):
    x, y, r = config
    return dict(zip(SL.X, x)) | dict(zip(SL.Y_CENTRE, y)) | {SL.RADIUS: r}


# The derivatives are taken once per quantity, symbolically, and evaluated at each configuration
# (differentiating again per configuration gave the same expressions at three times the cost).
@lru_cache(maxsize=None)
def _symbolic_grad(key):
    return tuple(sp.diff(_quantity(key), v) for v in SL.X)


@lru_cache(maxsize=None)
def _symbolic_hess(key):
    return tuple(sp.diff(first, b) for first in _symbolic_grad(key) for b in SL.X)


@lru_cache(maxsize=None)
def _grad(key, config):
    """sympy.diff in x of the quantity ``key``, evaluated exactly at ``config``."""
    at = _at(config)
    return tuple(sp.radsimp(d.xreplace(at)) for d in _symbolic_grad(key))


@lru_cache(maxsize=None)
def _hess(key, config):
    """Second sympy.diff in x of Ltilde_l or L_l^m (by diff of the whole expression), exactly at ``config``."""
    at = _at(config)
    return tuple(sp.radsimp(d.xreplace(at)) for d in _symbolic_hess(key))


class AlphaSymbolic:
    """Polynomial identities in alpha (Eq. 1 against the cap integral; the Legendre identity)."""

    alpha = sp.Symbol("alpha")

    def P(self, n): return SL.legendre(n, self.alpha)
    def dP(self, n): return SL.legendre_prime(n, self.alpha) if n >= 0 else sp.Integer(0)

    def cap_integral(self, l):
        t = sp.Symbol("t")
        return 2 * sp.pi * H.K(l, 0) * sp.integrate(H.legendre_rodrigues(l).as_expr().subs(H.t, t), (t, self.alpha, 1))


NAMED = NamedLight()
CONFIG_SPACE = PointSpace(lambda: [(LightPoint(c), f"x = {c[0]}, y = {c[1]}, r = {c[2]}") for c in CONFIGS],
                          f"exact arithmetic at {len(CONFIGS)} light configurations with rational d, r and "
                          "sqrt(d^2 - r^2), against sympy.diff of the definitions")
ALPHA_SPACE = PointSpace(lambda: [(AlphaSymbolic(), "alpha symbolic")],
                         "polynomial identity in alpha, proved by exact integration and expansion")


def _it(equation, item, printed, space=CONFIG_SPACE, **kw):
    return Item(equation, item, printed, space, ls, namer=NAMED, **kw)


def _c(l):
    return sp.sqrt(sp.pi / (2 * l + 1))


def items():
    grad_Lt_eq6 = lambda E, l, m: E.vec(_c(l) * E.sin(E.a) * (E.dP(l + 1) - E.dP(l - 1)), E.grad_a())
    grad_Lt_eq7 = lambda E, l, m: E.vec(_c(l) * E.sin(E.a) * (2 * l + 1) * E.P(l), E.grad_a())
    grad_Lt_eq8 = lambda E, l, m: E.vec(sp.sqrt((2 * l + 1) * sp.pi) * E.sin(E.a) * E.P(l), E.grad_a())
    label_note = ("The left-hand side is printed grad P_l(alpha); the right-hand side is grad Ltilde_l(x) "
                  "(the text says so: 'substituting Eq. (5) into Eq. (4)').")
    return [
        _it("1", "Ltilde_l = 2 pi K_l^0 int_alpha^1 P_l", Formula(
            lambda E, l, m: E.cap_integral(l), lambda E, l, m: _c(l) * (E.P(l - 1) - E.P(l + 1))),
            space=ALPHA_SPACE,
            note="Holds for every l >= 0; l = 0 needs P_(-1) := P_0 = 1 (the Legendre symmetry P_(-n-1) = P_n)."),
        _it("2", "alpha = cos a(x) (printed a = cos a(x))", Formula(
            lambda E, l, m: E.a, lambda E, l, m: E.cos(E.a)),
            corrected=Formula(lambda E, l, m: E.alpha, lambda E, l, m: E.cos(E.a)),
            diagnosis="notation", note="The left-hand side is printed a; it is alpha (Eq. 1 uses alpha)."),
        _it("3", "a(x) = arcsin(r/||y - x||)", Formula(
            lambda E, l, m: E.tangent(), lambda E, l, m: E.tan(E.a)),
            printed_text=r"a(\mathbf{x}) = \arcsin(r/\|\mathbf{y}-\mathbf{x}\|)",
            corrected_text=r"\tan a(\mathbf{x}) = r/\sqrt{d^2-r^2}",
            note="Checked against the tangent-cone geometry, tan a = r / sqrt(d^2 - r^2). The unnumbered line "
                 "'u(x) = arcsin(r/||y - x||)' after it repeats Eq. (3) under another name (a transcription duplicate)."),
        _it("4", "grad Ltilde_l", Formula(
            lambda E, l, m: E.grad_Lt(l), lambda E, l, m: E.vec(_c(l), tuple_sub(E.grad_P(l - 1), E.grad_P(l + 1))),
            vector=True)),
        _it("5", "grad P_l(alpha) = P'_l(alpha)(-sin a grad a)", Formula(
            lambda E, l, m: E.grad_P(l), lambda E, l, m: E.vec(E.dP(l) * (-E.sin(E.a)), E.grad_a()), vector=True)),
        _it("5", "grad P_l(alpha) = P'_l(alpha) grad alpha", Formula(
            lambda E, l, m: E.grad_P(l), lambda E, l, m: E.vec(E.dP(l), E.grad_alpha()), vector=True)),
        _it("6", "grad Ltilde_l (printed grad P_l(alpha))",
            Formula(lambda E, l, m: E.grad_P(l), grad_Lt_eq6, vector=True),
            corrected=Formula(lambda E, l, m: E.grad_Lt(l), grad_Lt_eq6, vector=True),
            diagnosis="notation", note=label_note,
            printed_text=r"\nabla P_l(\alpha) = \sqrt{\frac{\pi}{2l+1}} \sin(a(\mathbf{x})) \nabla a(\mathbf{x}) "
                         r"(P'_{l+1}(\alpha) - P'_{l-1}(\alpha))"),
        _it("7", "(2l+1) P_l = P'_(l+1) - P'_(l-1)", Formula(
            lambda E, l, m: (2 * l + 1) * E.P(l), lambda E, l, m: E.dP(l + 1) - E.dP(l - 1)), space=ALPHA_SPACE,
            note="The identity quoted before Eq. (7); with P_(-1) := P_0 it holds at l = 0 too."),
        _it("7", "grad Ltilde_l (printed grad P_l(alpha))",
            Formula(lambda E, l, m: E.grad_P(l), grad_Lt_eq7, vector=True),
            corrected=Formula(lambda E, l, m: E.grad_Lt(l), grad_Lt_eq7, vector=True),
            diagnosis="notation", note=label_note,
            printed_text=r"\nabla P_l(\alpha) = \sqrt{\frac{\pi}{2l+1}} \sin(a(\mathbf{x})) \nabla a(\mathbf{x}) "
                         r"(2l+1) P_l(\alpha)"),
        _it("8", "grad Ltilde_l = sqrt((2l+1) pi) sin a grad a P_l(alpha)",
            Formula(lambda E, l, m: E.grad_Lt(l),
                    lambda E, l, m: E.vsqrt(E.vec((2 * l + 1) * sp.pi * E.sin(E.a) * E.P(l), E.grad_a())),
                    vector=True),
            corrected=Formula(lambda E, l, m: E.grad_Lt(l), grad_Lt_eq8, vector=True),
            diagnosis="notation",
            printed_text=r"\nabla P_l(\alpha) = \sqrt{(2l+1)\pi \sin(a(\mathbf{x}))\nabla a(\mathbf{x}) P_l(\alpha)}",
            corrected_text=r"\nabla\tilde{L}_l(\mathbf{x}) = \sqrt{(2l+1)\pi}\, \sin(a(\mathbf{x}))\nabla a(\mathbf{x}) P_l(\alpha)",
            note="The radical covers the whole product; only (2l+1) pi belongs under it (then Eq. 8 follows from "
                 "Eq. 7). The left-hand side continues Eq. (7)'s grad P_l(alpha) label."),
    ] + beyond_the_supplement()


def beyond_the_supplement():
    """The Hessians the main paper needs and the supplement does not derive (toolkit formulas)."""
    small = lambda L: [(l, m) for l in range(min(L, 2) + 1) for m in range(-l, l + 1)]
    return [
        _it("8", "Hessian of Ltilde_l (beyond the supplement)", Formula(
            lambda E, l, m: E.hess_Lt(l), lambda E, l, m: E.toolkit_hess_Lt(l), vector=True),
            note="Not in the supplement: the toolkit's derive.spherical_light.zh_hessian, with "
                 "grad alpha = -r^2 (y - x)/(alpha d^4), checked against the second sympy.diff of Eq. (1)."),
        Item("8", "Hessian of L_l^m (beyond the supplement)", Formula(
            lambda E, l, m: E.hess_L(l, m), lambda E, l, m: E.toolkit_hess_L(l, m), vector=True),
            CONFIG_SPACE, small, namer=NAMED,
            note="Not in the supplement: L_l^m = sqrt(4 pi/(2l+1)) Ltilde_l Y_l^m(w) differentiated by the product "
                 "rule (derive.spherical_light.sh_coefficient_hessian), checked against the second sympy.diff of "
                 "L_l^m for l <= 2 (the cost of differentiating the whole expression grows fast)."),
    ]


def tuple_sub(u, v):
    if isinstance(u, tuple):
        return tuple(a - b for a, b in zip(u, v))
    return u - v
