"""Spherical-coordinate-derivative (SCD) method, extended to the Hessian.

Mézières et al. (2022) differentiate Y_l^m in (theta, phi) and map to Cartesian
coordinates by the chain rule; the supplement of Iwasaki & Dobashi (2025),
Eqs. (24)-(37), adds the second derivatives.  Everything below is built so it
can be *proved* against ``harmonics`` (the ground truth):

* the angular functions are polynomials in the symbols ``ct, st`` (cos, sin of
  theta) and ``cp, sp_`` (cos, sin of phi); d_theta and d_phi act on them as
  derivations, so no transcendental function ever appears and every identity is
  exact polynomial arithmetic modulo ``ct^2 + st^2 = 1`` and ``cp^2 + sp_^2 = 1``;
* ``q_l^m = P_l^m(cos theta) / sin^m theta`` (a polynomial in ct),
  ``t_l^m = d_theta q_l^m`` and ``s_l^m = d_theta t_l^m`` come both from their
  definitions and from the recurrences (Eqs. 32-33);
* the angular derivatives of Y (Eqs. 24-31) contain ``1/st``: that division is
  the method's known weakness at the poles and is kept visible on purpose;
* the chain rule (Eqs. 34-37) uses the derivatives of
  ``theta = atan2(sqrt(x^2+y^2), z)`` and ``phi = atan2(y, x)``.

``scd_evaluate`` runs the same recurrences in float64, as an implementation
would, so its behaviour at and near the poles can be documented.

Only the Condon-Shortley convention of ``harmonics`` is used (q carries (-1)^m).
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
import sympy as sp

from . import harmonics as H
from .conventions import sh_index
from .harmonics import x, y, z, XYZ
from .points import UnitPoint

# cos/sin of theta and phi as independent symbols; the circle relations are
# imposed only when comparing (``vanishes_on_sphere``).
ct, st, cp, sp_ = sp.symbols("ct st cp sp", real=True)
ANGLE_SYMBOLS = (ct, st, cp, sp_)

VARIANTS = ("corrected", "printed", "printed_general_only")


# --- derivations and the sphere --------------------------------------------------

def d_theta(f: sp.Expr) -> sp.Expr:
    """d/dtheta on functions of (ct, st): d ct = -st, d st = ct."""
    return sp.expand(-st * sp.diff(f, ct) + ct * sp.diff(f, st))


def d_phi(f: sp.Expr) -> sp.Expr:
    """d/dphi on functions of (cp, sp_): d cp = -sp_, d sp_ = cp."""
    return sp.expand(-sp_ * sp.diff(f, cp) + cp * sp.diff(f, sp_))


def reduce_on_sphere(f: sp.Expr) -> sp.Expr:
    """Normal form of a polynomial modulo ct^2+st^2-1 and cp^2+sp_^2-1 (degree <= 1 in st, sp_)."""
    f = sp.expand(f)
    f = sp.rem(f, st**2 + ct**2 - 1, st)  # monic in st, so exact in any coefficient ring
    f = sp.rem(sp.expand(f), sp_**2 + cp**2 - 1, sp_)
    return sp.expand(f)


def vanishes_on_sphere(f: sp.Expr) -> bool:
    """True iff the rational function f is identically zero wherever st != 0 (and the
    circle relations hold): its numerator reduces to zero."""
    numerator, _ = sp.fraction(sp.together(f))
    return reduce_on_sphere(numerator) == 0


def azimuthal(m: int) -> sp.Expr:
    """cos(m phi) for m >= 0, sin(|m| phi) for m < 0, from (cp + i sp_)^|m|."""
    w = sp.expand((cp + sp.I * sp_) ** abs(m))
    return sp.expand(sp.re(w) if m >= 0 else sp.im(w))


# --- q, t, s from their definitions ---------------------------------------------

@lru_cache(maxsize=None)
def q_definition(l: int, m: int) -> sp.Expr:
    """q_l^m = P_l^m(ct)/st^m = (-1)^m d^m P_l/dt^m (ct): the (1-t^2)^(m/2) cancels."""
    return sp.expand((-1) ** m * H.legendre_derivative(l, m).as_expr().subs(H.t, ct))


@lru_cache(maxsize=None)
def t_definition(l: int, m: int) -> sp.Expr:
    return d_theta(q_definition(l, m))


@lru_cache(maxsize=None)
def s_definition(l: int, m: int) -> sp.Expr:
    return d_theta(t_definition(l, m))


# --- q, t, s from the recurrences (Eqs. 32-33) ----------------------------------

def _check(l: int, m: int) -> None:
    if not (0 <= m <= l):
        raise ValueError(f"need 0 <= m <= l, got l={l}, m={m}")


@lru_cache(maxsize=None)
def q(l: int, m: int) -> sp.Expr:
    """q_m^m = (-1)^m (2m-1)!!, q_{m+1}^m = (2m+1) ct q_m^m, then the three-term recurrence."""
    _check(l, m)
    if l == m:
        return sp.Integer((-1) ** m * sp.factorial2(2 * m - 1))
    if l == m + 1:
        return sp.expand((2 * m + 1) * ct * q(m, m))
    return sp.expand(((2 * l - 1) * ct * q(l - 1, m) - (l + m - 1) * q(l - 2, m)) / (l - m))


@lru_cache(maxsize=None)
def t(l: int, m: int) -> sp.Expr:
    """d_theta of the q recurrence (d_theta(ct f) = -st f + ct d_theta f):
    t_m^m = 0, t_{m+1}^m = -(2m+1) st q_m^m,
    t_l^m = ((2l-1)(ct t_{l-1}^m - st q_{l-1}^m) - (l+m-1) t_{l-2}^m)/(l-m)."""
    _check(l, m)
    if l == m:
        return sp.Integer(0)
    if l == m + 1:
        return sp.expand(-(2 * m + 1) * st * q(m, m))
    return sp.expand(
        ((2 * l - 1) * (ct * t(l - 1, m) - st * q(l - 1, m)) - (l + m - 1) * t(l - 2, m)) / (l - m)
    )


@lru_cache(maxsize=None)
def s(l: int, m: int, variant: str = "corrected") -> sp.Expr:
    """d_theta of the t recurrence (Eq. 33):
    s_m^m = 0, s_{m+1}^m = -(2m+1) ct q_m^m,
    s_l^m = ((2l-1)(ct (s_{l-1}^m - q_{l-1}^m) - 2 st t_{l-1}^m) - (l+m-1) s_{l-2}^m)/(l-m).

    ``variant="printed"`` reproduces the supplement as printed, with q_l^m in place of
    q_m^m (line l = m+1) and of q_{l-1}^m (general line); ``"printed_general_only"``
    replaces it in the general line only.  Both are kept so an audit can show where
    they fail; t and q are always the correct ones."""
    _check(l, m)
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if l == m:
        return sp.Integer(0)
    if l == m + 1:
        qq = q(l, m) if variant == "printed" else q(m, m)
        return sp.expand(-(2 * m + 1) * ct * qq)
    qq = q(l - 1, m) if variant == "corrected" else q(l, m)
    return sp.expand(
        ((2 * l - 1) * (ct * (s(l - 1, m, variant) - qq) - 2 * st * t(l - 1, m))
         - (l + m - 1) * s(l - 2, m, variant)) / (l - m)
    )


# --- Y and its angular derivatives (Eqs. 24-31) ---------------------------------

class Angular(NamedTuple):
    """dY/dtheta, dY/dphi, d2Y/dtheta2, d2Y/dtheta dphi, d2Y/dphi2."""
    th: sp.Expr
    ph: sp.Expr
    thth: sp.Expr
    thph: sp.Expr
    phph: sp.Expr


def sh_value(l: int, m: int) -> sp.Expr:
    """Y_l^m = k_l^m st^|m| q_l^|m| A_m(cp, sp_)."""
    H.check_lm(l, m)
    am = abs(m)
    return H.k(l, m) * st**am * q(l, am) * azimuthal(m)


def _dtheta_legendre(l: int, am: int) -> sp.Expr:
    """Eq. (27): d_theta P_l^m = st^m (m ct/st q + t)."""
    return st**am * (am * ct / st * q(l, am) + t(l, am))


def _dtheta2_legendre(l: int, am: int) -> sp.Expr:
    """Eq. (31): d_theta^2 P_l^m = st^m (m(m-1) ct^2/st^2 q - m q + 2m ct/st t + s)."""
    return st**am * (
        am * (am - 1) * ct**2 / st**2 * q(l, am) - am * q(l, am)
        + 2 * am * ct / st * t(l, am) + s(l, am)
    )


def dtheta(l: int, m: int) -> sp.Expr:
    """dY_l^m/dtheta (Eq. 27 times k_l^m A_m)."""
    H.check_lm(l, m)
    return H.k(l, m) * _dtheta_legendre(l, abs(m)) * azimuthal(m)


def angular_derivatives(l: int, m: int) -> Angular:
    """SCD angular derivatives of Y_l^m as expressions in ct, st, cp, sp_ (with 1/st kept).

    d_phi Y_l^m = -m Y_l^-m (cos <-> sin swap), so the mixed and phi-phi terms
    need no new Legendre work: d_theta_phi Y_l^m = -m d_theta Y_l^-m, d_phi^2 Y = -m^2 Y."""
    H.check_lm(l, m)
    am = abs(m)
    thth = H.k(l, m) * _dtheta2_legendre(l, am) * azimuthal(m)
    return Angular(
        th=dtheta(l, m),
        ph=-m * sh_value(l, -m),
        thth=thth,
        thph=-m * dtheta(l, -m),
        phph=-(m**2) * sh_value(l, m),
    )


# --- derivatives of theta and phi (Eqs. 34-37) ----------------------------------

rho = sp.sqrt(x**2 + y**2)
r2 = x**2 + y**2 + z**2
theta_of_xyz = sp.atan2(rho, z)
phi_of_xyz = sp.atan2(y, x)


class AngleDerivatives(NamedTuple):
    theta: tuple[sp.Expr, ...]                 # d_a theta
    phi: tuple[sp.Expr, ...]                   # d_a phi
    theta2: tuple[tuple[sp.Expr, ...], ...]    # d_a d_b theta
    phi2: tuple[tuple[sp.Expr, ...], ...]      # d_a d_b phi


@lru_cache(maxsize=None)
def angle_derivatives_by_diff() -> AngleDerivatives:
    """First and second Cartesian derivatives of theta, phi by sympy.diff of the atan2 forms."""
    def grad(f):
        return tuple(sp.simplify(sp.diff(f, v)) for v in XYZ)

    def hess(f):
        return tuple(tuple(sp.simplify(sp.diff(f, a, b)) for b in XYZ) for a in XYZ)

    return AngleDerivatives(grad(theta_of_xyz), grad(phi_of_xyz), hess(theta_of_xyz), hess(phi_of_xyz))


def angle_derivatives() -> AngleDerivatives:
    """The same derivatives in closed form (valid for any r > 0, rho > 0), written out
    so each term's 1/rho singularity is explicit; tests prove them equal to the diffs."""
    rho2 = x**2 + y**2
    th = (x * z / (rho * r2), y * z / (rho * r2), -rho / r2)
    ph = (-y / rho2, x / rho2, sp.Integer(0))
    c = z / (rho**3 * r2**2)
    th_xx = c * (y**2 * r2 - 2 * x**2 * rho2)
    th_yy = c * (x**2 * r2 - 2 * y**2 * rho2)
    th_xy = -c * x * y * (r2 + 2 * rho2)
    th_xz = x * (rho2 - z**2) / (rho * r2**2)
    th_yz = y * (rho2 - z**2) / (rho * r2**2)
    th_zz = 2 * z * rho / r2**2
    ph_xx = 2 * x * y / rho2**2
    ph_xy = (y**2 - x**2) / rho2**2
    zero = sp.Integer(0)
    theta2 = ((th_xx, th_xy, th_xz), (th_xy, th_yy, th_yz), (th_xz, th_yz, th_zz))
    phi2 = ((ph_xx, ph_xy, zero), (ph_xy, -ph_xx, zero), (zero, zero, zero))
    return AngleDerivatives(th, ph, theta2, phi2)


# --- Cartesian chain rule -------------------------------------------------------

def chain_rule(ang, dth, dph, dth2, dph2):
    """d_a Y = d_a th Y_th + d_a ph Y_ph;
    d_ab Y = d_ab th Y_th + d_ab ph Y_ph + d_a th d_b th Y_thth
             + (d_a th d_b ph + d_a ph d_b th) Y_thph + d_a ph d_b ph Y_phph.
    Works on sympy values and on numpy arrays alike (indexable by axis)."""
    grad = [dth[a] * ang.th + dph[a] * ang.ph for a in range(3)]
    hess = [[dth2[a][b] * ang.th + dph2[a][b] * ang.ph
             + dth[a] * dth[b] * ang.thth
             + (dth[a] * dph[b] + dph[a] * dth[b]) * ang.thph
             + dph[a] * dph[b] * ang.phph
             for b in range(3)] for a in range(3)]
    return grad, hess


def cartesian_at(l: int, m: int, point: UnitPoint):
    """Exact Cartesian gradient (3-tuple) and Hessian (3x3 tuple) of Y_l^m(v/|v|) at a unit
    point, by the SCD chain rule."""
    angles = {ct: point.cos_theta, st: point.sin_theta, cp: point.cos_phi, sp_: point.sin_phi}
    cart = dict(zip(XYZ, point.xyz))
    ang = Angular(*(sp.expand(e.subs(angles)) for e in angular_derivatives(l, m)))
    d = angle_derivatives()
    # rho = sin(theta) is rational at these points, so every entry is an exact rational.
    dth = [e.subs(cart) for e in d.theta]
    dph = [e.subs(cart) for e in d.phi]
    dth2 = [[e.subs(cart) for e in row] for row in d.theta2]
    dph2 = [[e.subs(cart) for e in row] for row in d.phi2]
    grad, hess = chain_rule(ang, dth, dph, dth2, dph2)
    return tuple(sp.expand(g) for g in grad), tuple(tuple(sp.expand(h) for h in row) for row in hess)


# --- float64 evaluator ----------------------------------------------------------

@lru_cache(maxsize=None)
def _angle_derivative_functions():
    d = angle_derivatives()
    flat = list(d.theta) + list(d.phi) + [e for row in d.theta2 for e in row] + [e for row in d.phi2 for e in row]
    return [sp.lambdify(XYZ, e, "numpy") for e in flat]


def scd_evaluate(lmax: int, xyz, level: int = 2):
    """Real SH (and, for level >= 1, 2, Cartesian gradient and Hessian of Y(v/|v|)) at the
    rows of ``xyz`` (N, 3), by SCD in float64.  Returns a tuple of level+1 arrays:
    (N, L*L), (N, L*L, 3), (N, L*L, 3, 3) with L = lmax+1, index l*(l+1)+m.

    The angles come from atan2, as an implementation would compute them.  The
    angular derivatives divide by sin(theta) and the chain rule by rho, so at a pole
    derivatives are inf/nan (with numpy's warnings), for m = 0 too since Eq. 27's
    ``m ct/st`` is 0 * inf there; near a pole the Hessian loses digits like 1/theta.
    That is the method, not hidden."""
    if level not in (0, 1, 2):
        raise ValueError(f"level must be 0, 1 or 2, got {level!r}")
    v = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
    X, Y_, Z = v[:, 0], v[:, 1], v[:, 2]
    n, L = len(v), lmax + 1
    theta = np.arctan2(np.hypot(X, Y_), Z)
    phi = np.arctan2(Y_, X)
    c_t, s_t, c_p, s_p = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)

    # q, t, s by the recurrences, indexed [l, m].
    Q = np.zeros((L, L, n)); T = np.zeros((L, L, n)); S = np.zeros((L, L, n))
    qmm = 1.0
    for m in range(L):
        if m > 0:
            qmm *= -(2 * m - 1)
        Q[m, m] = qmm
        if m + 1 < L:
            Q[m + 1, m] = (2 * m + 1) * c_t * qmm
            T[m + 1, m] = -(2 * m + 1) * s_t * qmm
            S[m + 1, m] = -(2 * m + 1) * c_t * qmm
        for l in range(m + 2, L):
            a, b = 2 * l - 1, l + m - 1
            Q[l, m] = (a * c_t * Q[l - 1, m] - b * Q[l - 2, m]) / (l - m)
            T[l, m] = (a * (c_t * T[l - 1, m] - s_t * Q[l - 1, m]) - b * T[l - 2, m]) / (l - m)
            S[l, m] = (a * (c_t * (S[l - 1, m] - Q[l - 1, m]) - 2 * s_t * T[l - 1, m]) - b * S[l - 2, m]) / (l - m)

    # cos(m phi), sin(m phi) from powers of e^{i phi}.
    e = (c_p + 1j * s_p)[None, :] ** np.arange(L)[:, None]
    cos_m, sin_m = e.real, e.imag

    val = np.zeros((n, L * L))
    ang = np.zeros((5, n, L * L))  # th, ph, thth, thph, phph
    for l in range(L):
        for m in range(-l, l + 1):
            am, i = abs(m), sh_index(l, m)
            kk = float(H.k(l, m))
            trig = cos_m[am] if m >= 0 else sin_m[am]
            trig_swap = sin_m[am] if m >= 0 else cos_m[am]  # azimuthal factor of Y_l^-m
            stm = s_t**am
            p = stm * Q[l, am]
            dp = stm * (am * c_t / s_t * Q[l, am] + T[l, am])  # Eq. 27
            ddp = stm * (am * (am - 1) * c_t**2 / s_t**2 * Q[l, am] - am * Q[l, am]
                         + 2 * am * c_t / s_t * T[l, am] + S[l, am])  # Eq. 31
            val[:, i] = kk * p * trig
            ang[0, :, i] = kk * dp * trig
            ang[1, :, i] = -m * kk * p * trig_swap
            ang[2, :, i] = kk * ddp * trig
            ang[3, :, i] = -m * kk * dp * trig_swap
            ang[4, :, i] = -(m**2) * val[:, i]
    if level == 0:
        return (val,)

    f = [np.broadcast_to(g(X, Y_, Z), (n,)).astype(np.float64) for g in _angle_derivative_functions()]
    dth = [a[:, None] for a in f[0:3]]
    dph = [a[:, None] for a in f[3:6]]
    dth2 = [[f[6 + 3 * a + b][:, None] for b in range(3)] for a in range(3)]
    dph2 = [[f[15 + 3 * a + b][:, None] for b in range(3)] for a in range(3)]
    grad, hess = chain_rule(Angular(*ang), dth, dph, dth2, dph2)
    grad = np.stack(grad, axis=-1)
    if level == 1:
        return val, grad
    hess = np.stack([np.stack(row, axis=-1) for row in hess], axis=-2)
    return val, grad, hess
