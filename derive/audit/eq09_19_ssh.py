"""Supplement Sec. 2-4, Eqs. (9)-(19): SSH derivatives.

Printed (transcription, abridged):

    d_x Ytilde_l^m = l r^(l-1) (x/r) Y_l^m + r^l d_x Y_l^m = l x r^(l-2) Y_l^m + r^l d_x Y_l^m
    (9)  grad Ytilde_l^m(w) = l Y_l^m(w) w + grad Y_l^m(w)
    (10) d_x Q_l^m = x Q_(l-1)^(m+1), d_y Q_l^m = y Q_(l-1)^(m+1), d_z Q_l^m = (l+m) Q_(l-1)^m,
         d_x s_m = m s_(m-1), d_y s_m = m c_(m-1), d_x c_m = m c_(m-1), d_u c_m = -m s_(m-1)
    (11) d_x s_m = m s_(m-1) = s'_m, ... (12) d_xx s_m = m d_x s_(m-1) = m(m-1) s_(m-2) = s''_m, ...
    (13) k_l^m = sqrt(2) K_l^m (m != 0), K_l^0 (m = 0)
    (14)-(16) first derivatives of Ytilde_l^m, m > 0, m = 0, -m
    (17)-(19) second derivatives (the block for Ytilde_l^-m carries no tag in the
         transcription: it is Eq. (19) by position)

The corrected forms are the functions of ``derive.ssh`` that the emitter uses.
"""
from __future__ import annotations

import sympy as sp

from .. import harmonics as H
from .. import ssh
from .common import NAMER, OFF_SPHERE, POLYNOMIAL, UNIT_SPHERE, m_nonnegative, m_only, m_positive, m_zero, r_of
from .framework import Formula, Item, PointSpace
from .terms import PolynomialTerms

AX = "xyz"


def _it(equation, item, printed, space, domain, **kw):
    return Item(equation, item, printed, space, domain, namer=NAMER, **kw)


def _pre9():
    """The unnumbered line before Eq. (9), valid for any r."""
    return [_it("9", "d_x Ytilde (general r, unnumbered line before Eq. 9)", Formula(
        lambda E, l, m: E.dYtilde(l, m, "x"),
        lambda E, l, m: (l * r_of(E) ** (l - 1) * (E.x / r_of(E)) * E.Y(l, m) + r_of(E) ** l * E.dY(l, m, "x"),
                         l * E.x * r_of(E) ** (l - 2) * E.Y(l, m) + r_of(E) ** l * E.dY(l, m, "x"))),
        OFF_SPHERE, lambda L: [(l, m) for l, m in m_nonnegative(L)] + [(l, -m) for l, m in m_positive(L)])]


def _eq9():
    signed = lambda L: [(l, m) for l, m in m_nonnegative(L)] + [(l, -m) for l, m in m_positive(L)]
    return [_it("9", f"grad Ytilde, {a} component", Formula(
        lambda E, l, m, a=a: E.dYtilde(l, m, a),
        lambda E, l, m, a=a: l * E.Y(l, m) * getattr(E, a) + E.dY(l, m, a)),
        UNIT_SPHERE, signed) for a in AX]


def _eq10():
    items = [
        _it("10", "d_x Q_l^m", Formula(lambda E, l, m: E.dQ(l, m, "x"), lambda E, l, m: E.x * E.Q(l - 1, m + 1)),
            POLYNOMIAL, m_nonnegative),
        _it("10", "d_y Q_l^m", Formula(lambda E, l, m: E.dQ(l, m, "y"), lambda E, l, m: E.y * E.Q(l - 1, m + 1)),
            POLYNOMIAL, m_nonnegative),
        _it("10", "d_z Q_l^m", Formula(lambda E, l, m: E.dQ(l, m, "z"), lambda E, l, m: (l + m) * E.Q(l - 1, m)),
            POLYNOMIAL, m_nonnegative),
        _it("10", "d_x s_m", Formula(lambda E, l, m: E.dA("s", m, "x"), lambda E, l, m: m * E.s(m - 1)),
            POLYNOMIAL, m_only),
        _it("10", "d_y s_m", Formula(lambda E, l, m: E.dA("s", m, "y"), lambda E, l, m: m * E.c(m - 1)),
            POLYNOMIAL, m_only),
        _it("10", "d_x c_m", Formula(lambda E, l, m: E.dA("c", m, "x"), lambda E, l, m: m * E.c(m - 1)),
            POLYNOMIAL, m_only),
        _it("10", "d_y c_m (printed d_u c_m)",
            Formula(lambda E, l, m: E.dA("c", m, "u"), lambda E, l, m: -m * E.s(m - 1)),
            POLYNOMIAL, m_only,
            corrected=Formula(lambda E, l, m: E.dA("c", m, "y"), lambda E, l, m: -m * E.s(m - 1)),
            diagnosis="notation",
            note="The derivative variable is printed u; it is y (read literally, d_u c_m = 0)."),
    ]
    return items


def _chain(name, axes, *members):
    return Formula(lambda E, l, m: E.dA(name, m, *axes), lambda E, l, m: tuple(f(E, m) for f in members))


def _eq11():
    return [
        _it("11", "d_x s_m", _chain("s", "x", lambda E, m: m * E.s(m - 1), lambda E, m: E.s1(m)), POLYNOMIAL, m_only),
        _it("11", "d_y s_m", _chain("s", "y", lambda E, m: m * E.c(m - 1), lambda E, m: E.c1(m)), POLYNOMIAL, m_only),
        _it("11", "d_x c_m", _chain("c", "x", lambda E, m: m * E.c(m - 1), lambda E, m: E.c1(m)), POLYNOMIAL, m_only),
        _it("11", "d_y c_m", _chain("c", "y", lambda E, m: -m * E.s(m - 1), lambda E, m: -E.s1(m)), POLYNOMIAL, m_only),
    ]


def _eq12():
    return [
        _it("12", "d_xx s_m", _chain("s", "xx", lambda E, m: m * E.dA("s", m - 1, "x"),
                                     lambda E, m: m * (m - 1) * E.s(m - 2), lambda E, m: E.s2(m)), POLYNOMIAL, m_only),
        _it("12", "d_xy s_m", _chain("s", "xy", lambda E, m: m * E.dA("c", m - 1, "x"),
                                     lambda E, m: m * (m - 1) * E.c(m - 2), lambda E, m: E.c2(m)), POLYNOMIAL, m_only),
        _it("12", "d_yy s_m", _chain("s", "yy", lambda E, m: m * E.dA("c", m - 1, "y"),
                                     lambda E, m: -m * (m - 1) * E.s(m - 2), lambda E, m: -E.s2(m)), POLYNOMIAL, m_only),
        _it("12", "d_xx c_m", _chain("c", "xx", lambda E, m: m * E.dA("c", m - 1, "x"),
                                     lambda E, m: m * (m - 1) * E.c(m - 2), lambda E, m: -E.s2(m)), POLYNOMIAL, m_only,
            corrected=_chain("c", "xx", lambda E, m: m * E.dA("c", m - 1, "x"),
                             lambda E, m: m * (m - 1) * E.c(m - 2), lambda E, m: E.c2(m)),
            diagnosis="wrong",
            note="The last member is printed -s''_m; m(m-1) c_(m-2) is c''_m."),
        _it("12", "d_xy c_m", _chain("c", "xy", lambda E, m: -m * E.dA("s", m - 1, "x"),
                                     lambda E, m: -m * (m - 1) * E.s(m - 2), lambda E, m: -E.s2(m)), POLYNOMIAL, m_only),
        _it("12", "d_yy c_m", _chain("c", "yy", lambda E, m: -m * E.dA("s", m - 1, "y"),
                                     lambda E, m: -m * (m - 1) * E.c(m - 2), lambda E, m: -E.c2(m)), POLYNOMIAL, m_only),
    ]


def _eq13():
    """Eq. (13) is a normalisation: check that k_l^m Q_l^m A_m has unit norm on the sphere."""
    space = PointSpace(lambda: [(PolynomialTerms(), "integral over S^2")],
                       "exact integral over the unit sphere of (k_l^m Q_l^m A_m)^2 (monomial Gamma-function rule)")

    def norm(E, l, m, kval):
        A = E.c(m) if m >= 0 else E.s(-m)
        return H.sphere_integral((kval * E.Q(l, abs(m)) * A) ** 2)

    return [
        _it("13", "m != 0: k_l^m = sqrt(2) K_l^m", Formula(
            lambda E, l, m: sp.Integer(1),
            lambda E, l, m: norm(E, l, m, sp.sqrt(2) * H.K(l, m))), space,
            lambda L: [(l, m) for l, mm in m_positive(L) for m in (mm, -mm)],
            printed_text=r"k_{l}^{m} = \sqrt{2} K_{l}^{m} \quad (m \neq 0)",
            corrected_text=r"k_{l}^{m} = \sqrt{2} K_{l}^{m},\ \int_{S^2} (k_{l}^{m} Q_{l}^{m} c_{m})^2 d\omega = 1"),
        _it("13", "m = 0: k_l^0 = K_l^0", Formula(
            lambda E, l, m: sp.Integer(1),
            lambda E, l, m: norm(E, l, 0, H.K(l, 0))), space, m_zero,
            printed_text=r"k_{l}^{0} = K_{l}^{0}",
            corrected_text=r"k_{l}^{0} = K_{l}^{0},\ \int_{S^2} (k_{l}^{0} Q_{l}^{0})^2 d\omega = 1"),
    ]


# --- Eqs. (14)-(19): printed right-hand sides, as transcribed -----------------------

def _d1_printed_pos(a):
    return {
        "x": lambda E, l, m: E.k(l, m) * (E.x * E.Q(l - 1, m + 1) * E.c(m) + E.Q(l, m) * E.c1(m)),
        "y": lambda E, l, m: E.k(l, m) * (E.y * E.Q(l - 1, m + 1) * E.c(m) - E.Q(l, m) * E.s1(m)),
        "z": lambda E, l, m: E.k(l, m) * (l + m) * E.Q(l - 1, m) * E.c(m),
    }[a]


def _d1_printed_zero(a):
    return {
        "x": lambda E, l, m: E.k(l, 0) * E.x * E.Q(l - 1, 1),
        "y": lambda E, l, m: E.k(l, 0) * E.y * E.Q(l - 1, 1),
        "z": lambda E, l, m: E.k(l, 0) * l * E.Q(l - 1, 0),
    }[a]


def _d1_printed_neg(a):
    return {
        "x": lambda E, l, m: E.k(l, m) * (E.x * E.Q(l - 1, m + 1) * E.s(m) + E.Q(l, m) * E.s1(m)),
        "y": lambda E, l, m: E.k(l, m) * (E.y * E.Q(l - 1, m + 1) * E.s(m) + E.Q(l, m) * E.c1(m)),
        "z": lambda E, l, m: E.k(l, m) * (l + m) * E.Q(l - 1, m) * E.s(m),
    }[a]


def _d2_printed_pos(ab):
    k = lambda E, l, m: E.k(l, m)
    return {
        "xx": lambda E, l, m: k(E, l, m) * (E.x**2 * E.Q(l - 2, m + 2) * E.c(m)
                                            + E.Q(l - 1, m + 1) * (2 * E.x * E.c1(m) + E.c(m)) + E.Q(l, m) * E.c2(m)),
        "xy": lambda E, l, m: k(E, l, m) * (E.x * E.y * E.Q(l - 2, m + 2) * E.c(m)
                                            + E.Q(l - 1, m + 1) * (E.y * E.c1(m) - E.x * E.s1(m)) - E.Q(l, m) * E.s2(m)),
        "xz": lambda E, l, m: k(E, l, m) * (l + m) * (E.x * E.Q(l - 2, m + 1) * E.c(m) + E.Q(l - 1, m) * E.c1(m)),
        "yy": lambda E, l, m: k(E, l, m) * (E.y**2 * E.Q(l - 2, m + 2) * E.c(m)
                                            - E.Q(l - 1, m + 1) * (2 * E.y * E.s1(m) - E.c(m)) - E.Q(l, m) * E.c2(m)),
        "yz": lambda E, l, m: k(E, l, m) * (l + m) * (E.y * E.Q(l - 2, m + 1) * E.c(m) - E.Q(l - 1, m) * E.s1(m)),
        "zz": lambda E, l, m: k(E, l, m) * (l + m) * (l + m - 1) * E.Q(l - 2, m) * E.c(m),
    }[ab]


def _d2_printed_zero(ab):
    return {
        "xx": lambda E, l, m: E.k(l, 0) * (E.x**2 * E.Q(l - 2, 2) + E.Q(l - 1, 1)),
        "xy": lambda E, l, m: E.k(l, 0) * E.x * E.y * E.Q(l - 2, 2),
        "xz": lambda E, l, m: E.k(l, 0) * l * E.x * E.Q(l - 2, 1),
        "yy": lambda E, l, m: E.k(l, 0) * (E.y**2 * E.Q(l - 2, 2) + E.Q(l - 1, 1)),
        "yz": lambda E, l, m: E.k(l, 0) * l * E.y * E.Q(l - 2, 1),
        "zz": lambda E, l, m: E.k(l, 0) * l * (l - 1) * E.Q(l - 2, 0),
    }[ab]


def _d2_printed_neg(ab):
    return {
        "xx": lambda E, l, m: E.k(l, m) * (E.x**2 * E.Q(l - 2, m + 2) * E.s(m)
                                           + E.Q(l - 1, m + 1) * (2 * E.x * E.s1(m) + E.s(m)) + E.Q(l, m) * E.s2(m)),
        "xy": lambda E, l, m: E.k(l, m) * (E.x * E.y * E.Q(l - 2, m + 2) * E.s(m)
                                           + E.Q(l - 1, m + 1) * (E.x * E.c1(m) + E.y * E.s1(m)) + E.Q(l, m) * E.c2(m)),
        "xz": lambda E, l, m: E.k(l, m) * (l + m) * (E.x * E.Q(l - 2, m + 1) * E.s(m) + E.Q(l - 1, m) * E.s1(m)),
        "yy": lambda E, l, m: E.k(l, m) * (E.y**2 * E.Q(l - 2, m + 2) * E.s(m)
                                           + E.Q(l - 1, m + 1) * (2 * E.y * E.c1(m) + E.s(m)) - E.Q(l, m) * E.s2(m)),
        "yz": lambda E, l, m: E.k(l, m) * (l + m) * (E.y * E.Q(l - 2, m + 1) * E.s(m) + E.Q(l - 1, m) * E.c1(m)),
        # Printed: a copy of the d_yz line.
        "zz": lambda E, l, m: E.k(l, m) * (l + m) * (E.y * E.Q(l - 2, m + 1) * E.s(m) + E.Q(l - 1, m) * E.c1(m)),
    }[ab]


def _first(equation, printed, sign, domain):
    return [_it(equation, f"d_{a} Ytilde_l^{sign}", Formula(
        lambda E, l, m, a=a: E.dYtilde(l, _signed(m, sign), a), printed(a)), POLYNOMIAL, domain) for a in AX]


def _signed(m, sign):
    return -m if sign == "-m" else m


def _core_second(sign):
    """The toolkit's own second derivative (derive.ssh.solid_hessian) as a corrected form."""
    i = {"x": 0, "y": 1, "z": 2}
    return lambda ab: (lambda E, l, m: ssh.solid_hessian(E, l, _signed(m, sign))[i[ab[0]]][i[ab[1]]])


def _second(equation, printed, sign, domain, wrong=()):
    items = []
    for ab in ("xx", "xy", "xz", "yy", "yz", "zz"):
        lhs = lambda E, l, m, ab=ab: E.d2Ytilde(l, _signed(m, sign), ab[0], ab[1])
        kw = {}
        if ab in wrong:
            kw = dict(corrected=Formula(lhs, _core_second(sign)(ab)), **wrong[ab])
        items.append(_it(equation, f"d_{ab} Ytilde_l^{sign}", Formula(lhs, printed(ab)), POLYNOMIAL, domain, **kw))
    return items


def items():
    return (
        _pre9() + _eq9() + _eq10() + _eq11() + _eq12() + _eq13()
        + _first("14", _d1_printed_pos, "m", m_positive)
        + _first("15", _d1_printed_zero, "0", m_zero)
        + _first("16", _d1_printed_neg, "-m", m_positive)
        + _second("17", _d2_printed_pos, "m", m_positive)
        + _second("18", _d2_printed_zero, "0", m_zero)
        + _second("19", _d2_printed_neg, "-m", m_positive, wrong={
            "zz": dict(diagnosis="wrong",
                       note="The d_zz line repeats the d_yz line; differentiating Eq. (16) in z gives "
                            "k_l^m (l+m)(l+m-1) Q_(l-2)^m s_m. The block also lost its tag (19)."),
        })
    )
