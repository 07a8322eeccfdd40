"""Supplement Sec. 5, Eqs. (20)-(23): explicit SH second derivatives on the unit sphere.

Printed (transcription, abridged; Y = Y_l^m, Y- = Y_l^-m):

    (20) d_xx Y = (k Q_(l-2)^(m+2) c_m - l(l-2) Y) x^2 + (2 k Q_(l-1)^(m+1) c'_m) x - 2l (d_x Y) x
                  + (k Q_(l-1)^(m+1) c_m - l Y) + k Q_l^m c''_m, ... d_yz Y = ((l+m) k Q_(l-2)^(m+1) c_m
                  - l(l-2) Y z) y - (l+m) k Q_(l-1)^m s'_m,
         d_zz Y = -l(l-2) Y z^2 - 2l (d_x Y) z + (l+m)(l+m-1) k Q_(l-2)^m - l Y
    (21) the same for Y-, with "d_xy Y- = ... - (k Q_(l-1)^(m+1) c'_m) x ..." and a fifth line
         labelled d_yz that has the shape of a d_zz line; no d_zz line
    (22) a = k Q_(l-2)^(m+2) c_m - l(l-2) Y, b = k Q_(l-1)^(m+1) c'_m, c = k Q_(l-1)^(m+1) s'_m,
         d = k Q_l^m c''_m, e = k Q_(l-1)^m c_m - l Y, f = k Q_(l-1)^(m+2) s_m - l(l-2) Y-,
         h = k Q_(l-1)^(m+1) s_m - l Y-
    (23) d_xx Y = a x^2 + 2(b - l d_x Y) x + d + f, ..., d_xy Y- = g xy + (b - l d_y Y-) x + (c - l d_x Y-) y + d

Every check is exact at rational points of the unit sphere against sympy.diff of
Y(x/|x|).  The corrected forms come from ``derive.ssh.sphere_hessian_from_solid``.
"""
from __future__ import annotations

import sympy as sp

from .. import ssh
from .common import NAMER, UNIT_SPHERE, m_positive
from .framework import Formula, Item, render
from .terms import NamedTerms, l_sym, m_sym

I = {"x": 0, "y": 1, "z": 2}


def _it(equation, item, printed, **kw):
    return Item(equation, item, printed, UNIT_SPHERE, m_positive, namer=NAMER, **kw)


def _core(sign):
    """The toolkit's Hessian of Y_l^(+-m) on the sphere, built from Q, c, s and Y, grad Y."""
    def hessian(E, l, m, ab):
        mm = -m if sign < 0 else m
        omega = (E.x, E.y, E.z)
        grad = tuple(E.dY(l, mm, a) for a in "xyz")
        H = ssh.sphere_hessian_from_solid(l, omega, E.Y(l, mm), grad, ssh.solid_hessian(E, l, mm))
        return H[I[ab[0]]][I[ab[1]]]
    return hessian


# --- Eq. (20), m > 0, as printed ---------------------------------------------------

def _p20(ab):
    def f(E, l, m):
        k, Y, X, Yc, Z = E.k(l, m), E.Y(l, m), E.x, E.y, E.z
        dx, dy, dz = (E.dY(l, m, a) for a in "xyz")
        Q2, Q1, Q0 = E.Q(l - 2, m + 2), E.Q(l - 1, m + 1), E.Q(l, m)
        a = k * Q2 * E.c(m) - l * (l - 2) * Y
        return {
            "xx": a * X**2 + 2 * k * Q1 * E.c1(m) * X - 2 * l * dx * X + (k * Q1 * E.c(m) - l * Y) + k * Q0 * E.c2(m),
            "yy": a * Yc**2 - 2 * k * Q1 * E.s1(m) * Yc - 2 * l * dy * Yc + (k * Q1 * E.c(m) - l * Y) - k * Q0 * E.c2(m),
            "xy": a * X * Yc - k * Q1 * E.s1(m) * X + k * Q1 * E.c1(m) * Yc - l * X * dy - l * Yc * dx - k * Q0 * E.s2(m),
            "xz": ((l + m) * k * E.Q(l - 2, m + 1) * E.c(m) - l * (l - 2) * Y * Z) * X
                  + (l + m) * k * E.Q(l - 1, m) * E.c1(m) - l * X * dz - l * Z * dx,
            "yz": ((l + m) * k * E.Q(l - 2, m + 1) * E.c(m) - l * (l - 2) * Y * Z) * Yc
                  - (l + m) * k * E.Q(l - 1, m) * E.s1(m),
            "zz": -l * (l - 2) * Y * Z**2 - 2 * l * dx * Z + (l + m) * (l + m - 1) * k * E.Q(l - 2, m) - l * Y,
        }[ab]
    return f


def _p21(ab):
    def f(E, l, m):
        k, Y, X, Yc, Z = E.k(l, m), E.Y(l, -m), E.x, E.y, E.z
        dx, dy, dz = (E.dY(l, -m, a) for a in "xyz")
        Q2, Q1, Q0 = E.Q(l - 2, m + 2), E.Q(l - 1, m + 1), E.Q(l, m)
        g = k * Q2 * E.s(m) - l * (l - 2) * Y
        return {
            "xx": g * X**2 + 2 * k * Q1 * E.s1(m) * X - 2 * l * dx * X + (k * Q1 * E.s(m) - l * Y) + k * Q0 * E.s2(m),
            "yy": g * Yc**2 + 2 * k * Q1 * E.c1(m) * Yc - 2 * l * dy * Yc + (k * Q1 * E.s(m) - l * Y) - k * Q0 * E.s2(m),
            "xy": g * X * Yc - k * Q1 * E.c1(m) * X + k * Q1 * E.s1(m) * Yc - l * X * dy - l * Yc * dx + k * Q0 * E.c2(m),
            "xz": ((l + m) * k * E.Q(l - 2, m + 1) * E.s(m) - l * (l - 2) * Y * Z) * X
                  + (l + m) * k * E.Q(l - 1, m) * E.s1(m) - l * X * dz - l * Z * dx,
            # The fifth printed line, labelled d_yz:
            "yz": -l * (l - 2) * Y * Z**2 - 2 * l * dx * Z + (l + m) * (l + m - 1) * k * E.Q(l - 2, m) * Z - l * Y,
            "zz": sp.Integer(0),  # no line printed
        }[ab]
    return f


def _items_20_21():
    fixes20 = {
        "yz": dict(diagnosis="incomplete",
                   note="The terms - l y d_z Y_l^m - l z d_y Y_l^m are missing (compare the d_xz line)."),
        "zz": dict(diagnosis="wrong",
                   note="Printed d_x Y_l^m where d_z Y_l^m belongs, and the factor c_m after Q_(l-2)^m is missing."),
    }
    fixes21 = {
        "xy": dict(diagnosis="wrong",
                   note="Sign error: the x term is + k Q_(l-1)^(m+1) c'_m x (d_y s_m = + c'_m), as Eq. (23) also has it."),
        "yz": dict(diagnosis="wrong",
                   note="The line labelled d_yz Y_l^-m has the shape of a d_zz line; the d_yz line itself is missing. "
                        "Correct: ((l+m) k Q_(l-2)^(m+1) s_m - l(l-2) Y z) y + (l+m) k Q_(l-1)^m c'_m "
                        "- l y d_z Y - l z d_y Y."),
        "zz": dict(diagnosis="incomplete",
                   note="No d_zz Y_l^-m line is printed.",
                   printed_text=r"\partial_{zz}Y_{l}^{-m}:\ \text{(no line printed)}"),
    }
    items = []
    for eq, printed, sign, fixes in (("20", _p20, 1, fixes20), ("21", _p21, -1, fixes21)):
        label = "m" if sign > 0 else "-m"
        for ab in ("xx", "yy", "xy", "xz", "yz", "zz"):
            lhs = lambda E, l, m, ab=ab, sign=sign: E.d2Y(l, sign * m, ab[0], ab[1])
            kw = dict(fixes.get(ab, {}))
            if kw:
                kw["corrected"] = Formula(lhs, lambda E, l, m, ab=ab, sign=sign: _core(sign)(E, l, m, ab))
            items.append(_it(eq, f"d_{ab} Y_l^{label}", Formula(lhs, printed(ab)), **kw))
    # The fifth line of Eq. (21) read as the d_zz line it resembles: still wrong.
    lhs_zz = lambda E, l, m: E.d2Y(l, -m, "z", "z")
    items.append(_it("21", "line 5 read as d_zz Y_l^-m", Formula(lhs_zz, _p21("yz")),
                     corrected=Formula(lhs_zz, lambda E, l, m: _core(-1)(E, l, m, "zz")), diagnosis="wrong",
                     note="Even read as d_zz it has d_x Y for d_z Y and a factor z where s_m belongs."))
    return items


# --- Eqs. (22), (23): the shared terms ----------------------------------------------

LETTERS = "abcdefgh"


def letters_printed(E, l, m):
    k = E.k(l, m)
    return {
        "a": k * E.Q(l - 2, m + 2) * E.c(m) - l * (l - 2) * E.Y(l, m),
        "b": k * E.Q(l - 1, m + 1) * E.c1(m),
        "c": k * E.Q(l - 1, m + 1) * E.s1(m),
        "d": k * E.Q(l, m) * E.c2(m),
        "e": k * E.Q(l - 1, m) * E.c(m) - l * E.Y(l, m),
        "f": k * E.Q(l - 1, m + 2) * E.s(m) - l * (l - 2) * E.Y(l, -m),
        "g": sp.Integer(0),  # used by Eq. (23), never defined
        "h": k * E.Q(l - 1, m + 1) * E.s(m) - l * E.Y(l, -m),
    }


def letters_corrected(E, l, m):
    """The terms of Eqs. (20), (21) that Eq. (23) abbreviates; with them its lines hold as printed."""
    k = E.k(l, m)
    fixed = dict(letters_printed(E, l, m))
    fixed.update({
        "e": k * E.Q(l, m) * E.s2(m),
        "f": k * E.Q(l - 1, m + 1) * E.c(m) - l * E.Y(l, m),
        "g": k * E.Q(l - 2, m + 2) * E.s(m) - l * (l - 2) * E.Y(l, -m),
    })
    return fixed


def _letter_symbols(E, l, m):
    return {ch: sp.Symbol(f"{ch}_{{l}}^{{m}}") for ch in LETTERS}


def _eq23(ab, sign):
    """A line of Eq. (23) as printed, in terms of the letters L."""
    def f(E, l, m, L):
        X, Yc = E.x, E.y
        dx, dy = E.dY(l, sign * m, "x"), E.dY(l, sign * m, "y")
        a, b, c, d, e, ff, g, h = (L[ch] for ch in LETTERS)
        if sign > 0:
            return {"xx": a * X**2 + 2 * (b - l * dx) * X + d + ff,
                    "yy": a * Yc**2 - 2 * (c + l * dy) * Yc - d + ff,
                    "xy": a * X * Yc - (c + l * dy) * X + (b - l * dx) * Yc - e}[ab]
        return {"xx": g * X**2 + 2 * (c - l * dx) * X + e + h,
                "yy": g * Yc**2 + 2 * (b - l * dy) * Yc - e + h,
                "xy": g * X * Yc + (b - l * dy) * X + (c - l * dx) * Yc + d}[ab]
    return f


def _items_22_23():
    items = []
    notes = {
        "e": ("wrong", "Printed k Q_(l-1)^m c_m - l Y_l^m matches no term of Eq. (20); Eq. (23) uses e for k Q_l^m s''_m."),
        "f": ("wrong", "Printed k Q_(l-1)^(m+2) s_m - l(l-2) Y_l^-m (a garbled g); Eq. (23) uses f for the "
                       "constant term k Q_(l-1)^(m+1) c_m - l Y_l^m of Eq. (20)."),
        "g": ("incomplete", "g is used by Eq. (23) but never defined; it is k Q_(l-2)^(m+2) s_m - l(l-2) Y_l^-m."),
    }
    for ch in LETTERS:
        lhs = lambda E, l, m, ch=ch: (sp.Symbol(f"{ch}_{{l}}^{{m}}") if isinstance(E, NamedTerms)
                                      else letters_corrected(E, l, m)[ch])
        printed = Formula(lhs, lambda E, l, m, ch=ch: letters_printed(E, l, m)[ch])
        kw = {}
        if ch in notes:
            diag, note = notes[ch]
            kw = dict(diagnosis=diag, note=note,
                      corrected=Formula(lhs, lambda E, l, m, ch=ch: letters_corrected(E, l, m)[ch]))
            if ch == "g":
                kw["printed_text"] = r"g_{l}^{m}:\ \text{(not defined)}"
        items.append(_it("22", f"{ch}_l^m", printed, **kw))
    for sign in (1, -1):
        label = "m" if sign > 0 else "-m"
        for ab in ("xx", "yy", "xy"):
            line = _eq23(ab, sign)
            lhs = lambda E, l, m, ab=ab, sign=sign: E.d2Y(l, sign * m, ab[0], ab[1])
            shown = Formula(lhs, lambda E, l, m, line=line: line(E, l, m, _letter_symbols(E, l, m)))
            text = render(shown, NAMER, l_sym, m_sym)
            items.append(_it(
                "23", f"d_{ab} Y_l^{label}",
                Formula(lhs, lambda E, l, m, line=line: line(E, l, m, letters_printed(E, l, m))),
                corrected=Formula(lhs, lambda E, l, m, line=line: line(E, l, m, letters_corrected(E, l, m))),
                diagnosis="notation",
                note="The line is right with the letters e, f, g that it uses (see Eq. 22); "
                     "with Eq. (22) as printed it fails.",
                printed_text=text + r"\quad \text{(letters of Eq. 22 as printed)}",
                corrected_text=text + r"\quad \text{(e, f, g as corrected in Eq. 22)}"))
    return items


def items():
    return _items_20_21() + _items_22_23()
