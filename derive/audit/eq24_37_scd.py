"""Supplement Sec. 6, Eqs. (24)-(37): the spherical-coordinate-derivative (SCD) method.

Printed (transcription, abridged):

    (24) d_ph Y_l^m = -m Y_l^-m (m < 0), 0 (m = 0), -m Y_l^-m (m > 0)
    (25) d_th Y_l^m = sqrt2 K_l^-m d_th P_l^-m sin(-m th) (m < 0), K_l^0 d_th P_l(cos th),
                      sqrt2 K_l^m d_th P_l^m cos(m th) (m > 0)
    (26) d_th P_l^m / sin^m = P_l^m/sin^m (m cos/sin) + d_th (P_l^m/sin^m)      (27) = q m cos/sin + t
    (28) d_th_ph Y_l^m = -m d_th Y_l^-m       (29) d_ph_ph Y_l^m = -m^2 d_th Y_l^m (m != 0), 0 (m = 0)
    (30) as (25) with second derivatives      (31) d_thth P/sin^m = m(m-1) cos^2/sin^2 q - m q + 2m cos/sin t + s
    (32) s = d_th t = d_thth (P/sin^m)
    (33) s_m^m = 0, s_(m+1)^m = -(2m+1)(cos th q_l^m),
         s_l^m = ((2l-1)(cos th (s_(l-1)^m - q_l^m) - 2 sin th t_(l-1)^m) - (l+m-1) s_(l-2)^m)/(l-m)
    (34) the Cartesian chain rule, lines xx, xy, xz, yy and a second "yy" (the transcription
         prints the tag (35) after these five lines and no tag (34); we read them as Eq. 34)
    (35) d_zz Y = d_zz d_th Y + d_z d_th d_th Y (symbols lost in transcription)
    (36) d_ab theta, six lines          (37) d_ab phi, five lines (d_zz phi = 0 not printed)

Angular identities are checked exactly at rational points of the sphere (cos and
sin of theta and phi all rational) against d_theta/d_phi of the definition; the
Cartesian lines against sympy.diff of Y(x/|x|); Eqs. (36)-(37) against
sympy.diff of theta = atan2(rho, z), phi = atan2(y, x) on and off the sphere.
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import scd
from ..points import UNIT_POINTS
from .common import m_nonnegative, m_positive, m_zero
from .framework import Formula, Item, PointSpace
from .terms import PointTerms

AX = "xyz"
I = {"x": 0, "y": 1, "z": 2}


# --- providers ---------------------------------------------------------------------

class NamedAngles:
    """Symbols named as the supplement names them."""

    ct, st = sp.Symbol(r"\cos\theta"), sp.Symbol(r"\sin\theta")
    theta, phi = sp.Symbol(r"\theta"), sp.Symbol(r"\phi")

    @staticmethod
    def _s(name, l, m):
        return sp.Symbol(f"{name}_{{{sp.latex(l)}}}^{{{sp.latex(m).replace(' ', '')}}}")

    def Y(self, l, m): return self._s("Y", l, m)
    def Yth(self, l, m): return self._s(r"\partial_{\theta}Y", l, m)
    def Yph(self, l, m): return self._s(r"\partial_{\phi}Y", l, m)
    def Ythth(self, l, m): return self._s(r"\partial_{\theta\theta}Y", l, m)
    def Ythph(self, l, m): return self._s(r"\partial_{\theta\phi}Y", l, m)
    def Yphph(self, l, m): return self._s(r"\partial_{\phi\phi}Y", l, m)
    def K(self, l, m): return self._s("K", l, m)
    def P(self, l, m): return self._s("P", l, m)
    def dP(self, l, m): return self._s(r"\partial_{\theta}P", l, m)
    def d2P(self, l, m): return self._s(r"\partial_{\theta\theta}P", l, m)
    def q(self, l, m): return self._s("q", l, m)
    def t(self, l, m): return self._s("t", l, m)
    def s(self, l, m): return self._s("s", l, m)
    def dt(self, l, m): return self._s(r"\partial_{\theta}t", l, m)
    def d_of_q(self, l, m): return sp.Symbol(rf"\partial_{{\theta}}\left(P_{{{sp.latex(l)}}}^{{{sp.latex(m)}}}/\sin^{{{sp.latex(m)}}}\theta\right)")
    def t_true(self, l, m): return self._s("t", l, m)
    def s_true(self, l, m): return self._s("s", l, m)
    def d2_of_q(self, l, m): return sp.Symbol(rf"\partial_{{\theta\theta}}\left(P_{{{sp.latex(l)}}}^{{{sp.latex(m)}}}/\sin^{{{sp.latex(m)}}}\theta\right)")
    def cos_m(self, m, angle): return sp.cos(m * angle)
    def sin_m(self, m, angle): return sp.sin(m * angle)
    def dth(self, a): return sp.Symbol(rf"\partial_{{{a}}}\theta")
    def dph(self, a): return sp.Symbol(rf"\partial_{{{a}}}\phi")
    def dth2(self, ab): return sp.Symbol(rf"\partial_{{{ab}}}\theta")
    def dph2(self, ab): return sp.Symbol(rf"\partial_{{{ab}}}\phi")
    def d2Y(self, l, m, ab): return self._s(rf"\partial_{{{ab}}}Y", l, m)


def _angle_values(point):
    return {scd.ct: point.cos_theta, scd.st: point.sin_theta, scd.cp: point.cos_phi, scd.sp_: point.sin_phi}


@lru_cache(maxsize=None)
def _definition_angular(l, m):
    """Y and its angular derivatives from the definition, by the derivations d_theta, d_phi."""
    am = abs(m)
    Y = H.k(l, m) * scd.st**am * scd.q_definition(l, am) * scd.azimuthal(m)
    Yth, Yph = scd.d_theta(Y), scd.d_phi(Y)
    return Y, Yth, Yph, scd.d_theta(Yth), scd.d_phi(Yth), scd.d_phi(Yph)


class AnglePoint:
    """Exact values at a rational point of the sphere (angles with rational cos and sin)."""

    def __init__(self, point):
        self.point = point
        self.at = _angle_values(point)
        self.ct, self.st = point.cos_theta, point.sin_theta
        self.theta, self.phi = "theta", "phi"
        self.cart = PointTerms(point.xyz)

    def _v(self, e):
        return sp.expand(sp.sympify(e).xreplace(self.at))

    def Y(self, l, m): return self._v(_definition_angular(l, m)[0])
    def Yth(self, l, m): return self._v(_definition_angular(l, m)[1])
    def Yph(self, l, m): return self._v(_definition_angular(l, m)[2])
    def Ythth(self, l, m): return self._v(_definition_angular(l, m)[3])
    def Ythph(self, l, m): return self._v(_definition_angular(l, m)[4])
    def Yphph(self, l, m): return self._v(_definition_angular(l, m)[5])
    def K(self, l, m): return H.K(l, m)
    def P(self, l, m): return self._v(scd.st**abs(m) * scd.q_definition(l, abs(m)))
    def dP(self, l, m): return self._v(scd.d_theta(scd.st**abs(m) * scd.q_definition(l, abs(m))))
    def d2P(self, l, m): return self._v(scd.d_theta(scd.d_theta(scd.st**abs(m) * scd.q_definition(l, abs(m)))))
    def q(self, l, m): return self._v(scd.q(l, m))
    def t(self, l, m): return self._v(scd.t(l, m))
    def s(self, l, m): return self._v(scd.s(l, m))
    def dt(self, l, m): return self._v(scd.d_theta(scd.t(l, m)))
    def d_of_q(self, l, m): return self._v(scd.t_definition(l, m))
    def d2_of_q(self, l, m): return self._v(scd.s_definition(l, m))
    t_true, s_true = d_of_q, d2_of_q  # t, s of lower order fed into a recurrence line: the true values

    def cos_m(self, m, angle):
        c, s = (self.ct, self.st) if angle == "theta" else (self.point.cos_phi, self.point.sin_phi)
        return sp.expand(sp.re(sp.expand((c + sp.I * s) ** abs(m))))

    def sin_m(self, m, angle):
        c, s = (self.ct, self.st) if angle == "theta" else (self.point.cos_phi, self.point.sin_phi)
        return sp.sign(m) * sp.expand(sp.im(sp.expand((c + sp.I * s) ** abs(m))))

    def dth(self, a): return _angle_diff("theta", a, self.point.xyz)
    def dph(self, a): return _angle_diff("phi", a, self.point.xyz)
    def dth2(self, ab): return _angle_diff("theta", ab, self.point.xyz)
    def dph2(self, ab): return _angle_diff("phi", ab, self.point.xyz)
    def d2Y(self, l, m, ab): return self.cart.d2Y(l, m, ab[0], ab[1])


@lru_cache(maxsize=None)
def _angle_expr(angle, axes):
    f = scd.theta_of_xyz if angle == "theta" else scd.phi_of_xyz
    return sp.diff(f, *(H.XYZ[I[a]] for a in axes))


@lru_cache(maxsize=None)
def _angle_diff(angle, axes, xyz):
    """sympy.diff of the atan2 form, evaluated exactly (the ground truth of Eqs. 36-37)."""
    return sp.radsimp(sp.expand(_angle_expr(angle, axes).xreplace(dict(zip(H.XYZ, xyz)))))


def _label(xyz):
    return "(" + ", ".join(str(c) for c in xyz) + ")"


NAMED = NamedAngles()
ANGLES = PointSpace(lambda: [(AnglePoint(p), _label(p.xyz)) for p in UNIT_POINTS],
                    f"exact rational arithmetic at {len(UNIT_POINTS)} rational points of the unit sphere "
                    "(rational cos and sin of theta and phi) against d_theta, d_phi of the definition")


def _it(equation, item, printed, domain, space=ANGLES, **kw):
    return Item(equation, item, printed, space, domain, namer=NAMED, **kw)


def m_negative(lmax):
    return [(l, -m) for l, m in m_positive(lmax)]


# --- Eqs. (24)-(30) ------------------------------------------------------------------

def _eq24_30():
    S2 = sp.sqrt(2)
    items = [
        _it("24", "m < 0", Formula(lambda E, l, m: E.Yph(l, m), lambda E, l, m: -m * E.Y(l, -m)), m_negative),
        _it("24", "m = 0", Formula(lambda E, l, m: E.Yph(l, 0), lambda E, l, m: sp.Integer(0)), m_zero),
        _it("24", "m > 0", Formula(lambda E, l, m: E.Yph(l, m), lambda E, l, m: -m * E.Y(l, -m)), m_positive),
    ]
    for eq, lhs, dP, what in (("25", "Yth", "dP", "first"), ("30", "Ythth", "d2P", "second")):
        L = lambda E, l, m, lhs=lhs: getattr(E, lhs)(l, m)
        D = lambda E, l, m, dP=dP: getattr(E, dP)(l, m)
        items += [
            _it(eq, "m < 0", Formula(L, lambda E, l, m, D=D: S2 * E.K(l, -m) * D(E, l, -m) * E.sin_m(-m, E.theta)),
                m_negative,
                corrected=Formula(L, lambda E, l, m, D=D: S2 * E.K(l, -m) * D(E, l, -m) * E.sin_m(-m, E.phi)),
                diagnosis="notation",
                note=f"The azimuthal factor is printed sin(-m theta); it is sin(-m phi) ({what} derivative in theta)."),
            _it(eq, "m = 0", Formula(L, lambda E, l, m, D=D: E.K(l, 0) * D(E, l, 0)), m_zero),
            _it(eq, "m > 0", Formula(L, lambda E, l, m, D=D: S2 * E.K(l, m) * D(E, l, m) * E.cos_m(m, E.theta)),
                m_positive,
                corrected=Formula(L, lambda E, l, m, D=D: S2 * E.K(l, m) * D(E, l, m) * E.cos_m(m, E.phi)),
                diagnosis="notation",
                note=f"The azimuthal factor is printed cos(m theta); it is cos(m phi) ({what} derivative in theta)."),
        ]
    items += [
        _it("26", "d_th P_l^m / sin^m", Formula(
            lambda E, l, m: E.dP(l, m) / E.st**m,
            lambda E, l, m: E.P(l, m) / E.st**m * m * E.ct / E.st + E.d_of_q(l, m)), m_nonnegative),
        _it("27", "d_th P_l^m / sin^m = q m cos/sin + t", Formula(
            lambda E, l, m: E.dP(l, m) / E.st**m,
            lambda E, l, m: E.q(l, m) * m * E.ct / E.st + E.t(l, m)), m_nonnegative),
        _it("28", "m < 0", Formula(lambda E, l, m: E.Ythph(l, m), lambda E, l, m: -m * E.Yth(l, -m)), m_negative),
        _it("28", "m = 0", Formula(lambda E, l, m: E.Ythph(l, 0), lambda E, l, m: sp.Integer(0)), m_zero),
        _it("28", "m > 0", Formula(lambda E, l, m: E.Ythph(l, m), lambda E, l, m: -m * E.Yth(l, -m)), m_positive),
        _it("29", "m != 0", Formula(lambda E, l, m: E.Yphph(l, m), lambda E, l, m: -m**2 * E.Yth(l, m)),
            lambda L: m_negative(L) + m_positive(L),
            corrected=Formula(lambda E, l, m: E.Yphph(l, m), lambda E, l, m: -m**2 * E.Y(l, m)),
            diagnosis="wrong", note="Printed -m^2 d_theta Y_l^m; d_phi^2 {cos, sin}(m phi) = -m^2 {cos, sin}(m phi), "
                                    "so it is -m^2 Y_l^m."),
        _it("29", "m = 0", Formula(lambda E, l, m: E.Yphph(l, 0), lambda E, l, m: sp.Integer(0)), m_zero),
    ]
    return items


# --- Eqs. (31)-(33) ------------------------------------------------------------------

def _s_line(E, l, m, q_index_l):
    """The general line of Eq. (33) with the true s_(l-1), s_(l-2), t_(l-1) fed in, so the
    line itself is what is checked; ``q_index_l``: use q_l^m (as printed) instead of q_(l-1)^m."""
    qq = E.q(l, m) if q_index_l else E.q(l - 1, m)
    return ((2 * l - 1) * (E.ct * (E.s_true(l - 1, m) - qq) - 2 * E.st * E.t_true(l - 1, m))
            - (l + m - 1) * E.s_true(l - 2, m)) / (l - m)


def _eq31_33():
    s_true = lambda E, l, m: E.s_true(l, m)
    return [
        _it("31", "d_thth P_l^m / sin^m", Formula(
            lambda E, l, m: E.d2P(l, m) / E.st**m,
            lambda E, l, m: (m * (m - 1) * E.ct**2 / E.st**2 * E.q(l, m) - m * E.q(l, m)
                             + 2 * m * E.ct / E.st * E.t(l, m) + E.s(l, m))), m_nonnegative),
        _it("32", "s = d_th t = d_thth (P/sin^m)", Formula(
            s_true, lambda E, l, m: (E.dt(l, m), E.s(l, m))), m_nonnegative,
            printed_text=r"s_{l}^{m} = \partial_{\theta}t_{l}^{m} = \partial_{\theta\theta}\left(P_{l}^{m}/\sin^{m}\theta\right)"),
        _it("33", "s_m^m = 0", Formula(s_true, lambda E, l, m: sp.Integer(0)),
            lambda L: [(m, m) for m in range(L + 1)]),
        _it("33", "s_(m+1)^m", Formula(s_true, lambda E, l, m: -(2 * m + 1) * (E.ct * E.q(l, m))),
            lambda L: [(m + 1, m) for m in range(L)],
            corrected=Formula(s_true, lambda E, l, m: -(2 * m + 1) * (E.ct * E.q(m, m))),
            diagnosis="wrong",
            note="Printed q_l^m (= q_(m+1)^m on this line); differentiating t_(m+1)^m = -(2m+1) sin(theta) q_m^m "
                 "gives -(2m+1) cos(theta) q_m^m."),
        _it("33", "s_l^m, l >= m+2", Formula(s_true, lambda E, l, m: _s_line(E, l, m, True)),
            lambda L: [(l, m) for l in range(L + 1) for m in range(l - 1)],
            corrected=Formula(s_true, lambda E, l, m: _s_line(E, l, m, False)),
            diagnosis="wrong",
            note="Printed q_l^m inside the bracket; d_theta of the t recurrence gives q_(l-1)^m. "
                 "The error shows only for l >= m + 2, where this line is used."),
    ]


# --- Eqs. (34)-(35): the Cartesian chain rule ---------------------------------------------

def _chain(E, l, m, ab):
    a, b = ab
    return (E.dth2(ab) * E.Yth(l, m) + E.dph2(ab) * E.Yph(l, m) + E.dth(a) * E.dth(b) * E.Ythth(l, m)
            + (E.dth(a) * E.dph(b) + E.dph(a) * E.dth(b)) * E.Ythph(l, m) + E.dph(a) * E.dph(b) * E.Yphph(l, m))


def _signed_all(L):
    return [(l, mm) for l in range(L + 1) for mm in range(-l, l + 1)]


CARTESIAN = PointSpace(ANGLES._make, "exact rational arithmetic at rational unit points: the chain rule with "
                                     "exact angular derivatives against sympy.diff of Y(x/|x|)")


def _eq34_35():
    printed = {
        "xx": lambda E, l, m: (E.dth2("xx") * E.Yth(l, m) + E.dth("x")**2 * E.Ythth(l, m)
                               + 2 * E.dth("x") * E.dph("x") * E.Ythph(l, m) + E.dph2("xx") * E.Yph(l, m)
                               + E.dph("x")**2 * E.Yphph(l, m)),
        "xy": lambda E, l, m: (E.dth2("xy") * E.Yth(l, m) + E.dth("x") * E.dth("y") * E.Ythph(l, m)
                               + E.dth("x") * E.dph("y") * E.Yphph(l, m)),
        "xz": lambda E, l, m: (E.dth2("xy") * E.Yth(l, m) + E.dth("x") * E.dth("z") * E.Ythph(l, m)
                               + E.dph("x") * E.Yphph(l, m)),
        "yy": lambda E, l, m: (E.dth2("yy") * E.Yth(l, m) + E.dth("y")**2 * E.Ythth(l, m)
                               + E.dph("y")**2 * E.Yphph(l, m)),
        "yz": lambda E, l, m: E.dth2("yy") * E.Yth(l, m),
        "zz": lambda E, l, m: E.dth2("zz") * E.Yth(l, m) + E.dth("z") * E.Ythth(l, m),
    }
    notes = {
        "xy": ("wrong", "Of the printed terms only d_xy th Y_th is right: d_x th d_y th multiplies Y_thth "
                        "(printed Y_thph), d_x th d_y ph multiplies Y_thph (printed Y_phph), and d_xy ph Y_ph, "
                        "d_x ph d_y th Y_thph and d_x ph d_y ph Y_phph are missing."),
        "xz": ("wrong", "Printed d_xy th (for d_xz th), d_x th d_z th Y_thph (for Y_thth) and d_x ph Y_phph; "
                        "with d_z ph = 0 the line is d_xz th Y_th + d_x th d_z th Y_thth + d_z th d_x ph Y_thph."),
        "yy": ("incomplete", "The terms 2 d_y th d_y ph Y_thph and d_yy ph Y_ph are missing (compare the xx line)."),
        "yz": ("wrong", "Printed as a second d_yy line, 'd_yy th d_th Y + d_th d_th d_th Y', whose second term is "
                        "garbled beyond reading (taken as absent here); the d_yz line is "
                        "d_yz th Y_th + d_y th d_z th Y_thth + d_z th d_y ph Y_thph."),
        "zz": ("wrong", "Transcribed 'd_zz d_th Y + d_z d_th d_th Y'; read with the lost theta restored, "
                        "d_zz th Y_th + d_z th Y_thth, the factor d_z th appears once where (d_z th)^2 belongs. "
                        "Symbols were lost in transcription, so the original may be right."),
    }
    texts = {
        "yz": r"\partial_{yy}Y = \partial_{yy}\theta\,\partial_{\theta}Y + \partial_{\theta}\partial_{\theta}\partial_{\theta}Y"
              r"\ \text{(printed as a second } \partial_{yy} \text{ line)}",
        "zz": r"\partial_{zz}Y = \partial_{zz}\partial_{\theta}Y + \partial_{z}\partial_{\theta}\partial_{\theta}Y"
              r"\ \text{(as transcribed)}",
    }
    items = []
    for ab in ("xx", "xy", "xz", "yy", "yz", "zz"):
        lhs = lambda E, l, m, ab=ab: E.d2Y(l, m, ab)
        kw = {}
        if ab in notes:
            diag, note = notes[ab]
            kw = dict(diagnosis=diag, note=note,
                      corrected=Formula(lhs, lambda E, l, m, ab=ab: _chain(E, l, m, ab)))
        if ab in texts:
            kw["printed_text"] = texts[ab]
        items.append(_it("35" if ab == "zz" else "34", f"d_{ab} Y_l^m", Formula(lhs, printed[ab]),
                         _signed_all, space=CARTESIAN, **kw))
    return items


# --- Eqs. (36)-(37): second derivatives of theta and phi ----------------------------------

class CartesianNamed:
    x, y, z = sp.symbols("x y z")

    def angle(self, name, ab):
        return sp.Symbol(rf"\partial_{{{ab}}}\{name}")


class CartesianPoint:
    def __init__(self, xyz):
        self.xyz = xyz
        self.x, self.y, self.z = xyz

    def angle(self, name, ab):
        return _angle_diff(name, ab, self.xyz)


def _angle_points():
    # rho = sqrt(x^2 + y^2) and r rational, on and off the sphere, z of both signs.
    pts = [p.xyz for p in UNIT_POINTS] + [(sp.Integer(3), sp.Integer(4), sp.Integer(12)),
                                          (sp.Integer(-6), sp.Integer(8), sp.Integer(-24))]
    return [(CartesianPoint(p), _label(p)) for p in pts]


ANGLE_XYZ = PointSpace(_angle_points, "exact arithmetic at rational points on and off the unit sphere "
                                      "(rho, r rational) against sympy.diff of atan2(rho, z) and atan2(y, x)")


def _eq36_37():
    def rho(E):
        return sp.sqrt(E.x**2 + E.y**2)

    def r2(E):
        return E.x**2 + E.y**2 + E.z**2

    theta = {
        "xx": lambda E: E.z * (-2 * E.x**4 - E.x**2 * E.y**2 + E.y**4 + E.y**2 * E.z**2) / (rho(E)**3 * r2(E)**2),
        "xy": lambda E: -E.x * E.y * E.z * (3 * E.x**2 + 3 * E.y**2 + E.z**2) / (rho(E)**3 * r2(E)**2),
        "xz": lambda E: E.x * (E.x**2 + E.y**2 - E.z**2) / (rho(E) * r2(E)**2),
        "yy": lambda E: E.z * (E.x**4 + E.x**2 * (E.z**2 - E.y**2) - 2 * E.y**4) / (rho(E)**3 * r2(E)**2),
        "yz": lambda E: E.y * (E.x**2 + E.y**2 - E.z**2) / (rho(E) * r2(E)**2),
        "zz": lambda E: 2 * E.z * (E.x**2 + E.y**2) / (rho(E) * r2(E)**2),
    }
    phi = {
        "xx": lambda E: 2 * E.x * E.y / (E.x**2 + E.y**2)**2,
        "xy": lambda E: (E.y**2 - E.x**2) / (E.x**2 + E.y**2)**2,
        "xz": lambda E: sp.Integer(0),
        "yy": lambda E: -2 * E.x * E.y / (E.x**2 + E.y**2)**2,
        "yz": lambda E: sp.Integer(0),
    }
    items = []
    for eq, name, table in (("36", "theta", theta), ("37", "phi", phi)):
        for ab, f in table.items():
            items.append(Item(eq, f"d_{ab} {name}", Formula(
                lambda E, l, m, ab=ab, name=name: E.angle(name, ab), lambda E, l, m, f=f: f(E)),
                ANGLE_XYZ, lambda L: [(None, None)], namer=CartesianNamed()))
    return items


def items():
    return _eq24_30() + _eq31_33() + _eq34_35() + _eq36_37()
