"""The SCD method (Mezieres et al. 2022; supplement Sec. 6), for comparison, degree by degree.

Angles, not Cartesian polynomials: sin(theta) = sqrt(x^2 + y^2), cos(phi) = x / sin(theta),
sin(phi) = y / sin(theta); q_l^m = P_l^m / sin^m (the same z-recurrence as Q_l^m on the unit
sphere), t_l^m = d_theta q_l^m and s_l^m = d_theta t_l^m by the recurrences of ``derive.scd``
(Eq. 33 corrected); Y and its angular derivatives by Eqs. (24)-(31) (Eq. 29 corrected); the
Cartesian gradient and Hessian by the chain rule (Eqs. 34-35 corrected) with the derivatives
of theta and phi (Eqs. 36-37) on the unit sphere.  It divides by sin(theta), once, in the
block of degree 1: the method's weakness at the poles, kept as it is (the values there are NaN).
The state holds the angles, their derivatives, sin^m(theta), cos(m phi), sin(m phi) and
q, t, s (t only with derivatives, s only with Hessians).
"""
from __future__ import annotations

import sympy as sp

from ... import ssh
from ...conventions import Level
from ..ir import X, Y, Z, Step, outputs_of_degree

ct = Z
st, inv_st, cp, sp_ = sp.symbols("sin_theta inv_sin_theta cos_phi sin_phi", real=True)


def q_name(l, m):
    return sp.Symbol(f"q_{l}_{m}", real=True)


def t_name(l, m):
    return sp.Symbol(f"t_{l}_{m}", real=True)


def s_name(l, m):
    return sp.Symbol(f"s_{l}_{m}", real=True)


def st_pow(m):
    return sp.Integer(1) if m == 0 else (st if m == 1 else sp.Symbol(f"sin_theta_{m}", real=True))


def cos_m(m):
    return sp.Integer(1) if m == 0 else (cp if m == 1 else sp.Symbol(f"cos_phi_{m}", real=True))


def sin_m(m):
    return sp.Integer(0) if m == 0 else (sp_ if m == 1 else sp.Symbol(f"sin_phi_{m}", real=True))


def _q(l, m):
    return ssh.Q_recurrence(m, m) if l == m else q_name(l, m)


def _t(l, m):
    return sp.Integer(0) if l == m else t_name(l, m)


def _s(l, m):
    return sp.Integer(0) if l == m else s_name(l, m)


def _angle_symbols():
    th = tuple(sp.Symbol(f"dtheta_{a}", real=True) for a in "xyz")
    ph = tuple(sp.Symbol(f"dphi_{a}", real=True) for a in "xyz")
    th2 = {(a, b): sp.Symbol(f"dtheta_{'xyz'[a]}{'xyz'[b]}", real=True) for a in range(3) for b in range(a, 3)}
    ph2 = {(a, b): sp.Symbol(f"dphi_{'xyz'[a]}{'xyz'[b]}", real=True) for a in range(3) for b in range(a, 3)}
    return th, ph, th2, ph2


def angle_derivatives_on_sphere():
    """d_a theta, d_a phi, d_ab theta, d_ab phi (Eqs. 36, 37) at |x| = 1 in sin/cos of the angles:
    the closed forms of ``derive.scd.angle_derivatives`` with r = 1, rho = sin(theta), x = rho cos(phi),
    y = rho sin(phi), z = cos(theta) (tests/test_comparison_methods.py checks them at exact points)."""
    d_theta = (ct * cp, ct * sp_, -st)
    d_phi = (-sp_ * inv_st, cp * inv_st, sp.Integer(0))
    th_xz, th_yz = cp * (st**2 - ct**2), sp_ * (st**2 - ct**2)
    theta2 = ((ct * (sp_**2 * inv_st - 2 * cp**2 * st), -ct * cp * sp_ * (1 + 2 * st**2) * inv_st, th_xz),
              (-ct * cp * sp_ * (1 + 2 * st**2) * inv_st, ct * (cp**2 * inv_st - 2 * sp_**2 * st), th_yz),
              (th_xz, th_yz, 2 * ct * st))
    ph_xx, ph_xy = 2 * cp * sp_ * inv_st**2, (sp_**2 - cp**2) * inv_st**2
    zero = sp.Integer(0)
    phi2 = ((ph_xx, ph_xy, zero), (ph_xy, -ph_xx, zero), (zero, zero, zero))
    return d_theta, d_phi, theta2, phi2


def _prologue(level: Level) -> list[Step]:
    """The angles and (with derivatives) their Cartesian derivatives: computed once, at degree 1."""
    steps = [Step(st, sp.sqrt(X**2 + Y**2), "state"), Step(inv_st, 1 / st, "state"),
             Step(cp, X * inv_st, "state"), Step(sp_, Y * inv_st, "state")]
    th, ph, th2, ph2 = _angle_symbols()
    dth, dph, dth2, dph2 = angle_derivatives_on_sphere()
    if level.includes(Level.GRAD):
        steps += [Step(th[a], dth[a], "state") for a in range(3)]
        steps += [Step(ph[a], dph[a], "state") for a in range(2)]  # d_z phi = 0
    if level.includes(Level.HESSIAN):
        steps += [Step(th2[ab], dth2[ab[0]][ab[1]], "state") for ab in sorted(th2)]
        steps += [Step(ph2[ab], dph2[ab[0]][ab[1]], "state") for ab in sorted(ph2) if 2 not in ab]
    return steps


def state_steps(l: int, level: Level) -> list[Step]:
    """What degree l adds: the prologue (l = 1), sin^l(theta), cos(l phi), sin(l phi) (l >= 2),
    and q_l^m (with t_l^m, s_l^m as the level needs them) for m < l."""
    steps = _prologue(level) if l == 1 else []
    if l >= 2:
        steps += [Step(st_pow(l), st * st_pow(l - 1), "state"),
                  Step(cos_m(l), cp * cos_m(l - 1) - sp_ * sin_m(l - 1), "state"),
                  Step(sin_m(l), sp_ * cos_m(l - 1) + cp * sin_m(l - 1), "state")]
    for m in range(l):
        q_mm = ssh.Q_recurrence(m, m)  # (-1)^m (2m-1)!!
        if l == m + 1:
            q, t, s = (2 * m + 1) * ct * q_mm, -(2 * m + 1) * st * q_mm, -(2 * m + 1) * ct * q_mm
        else:
            a, b = sp.Rational(2 * l - 1, l - m), sp.Rational(l + m - 1, l - m)
            q = a * ct * _q(l - 1, m) - b * _q(l - 2, m)
            t = a * (ct * _t(l - 1, m) - st * _q(l - 1, m)) - b * _t(l - 2, m)
            s = a * (ct * (_s(l - 1, m) - _q(l - 1, m)) - 2 * st * _t(l - 1, m)) - b * _s(l - 2, m)
        steps.append(Step(q_name(l, m), sp.expand(q), "state"))
        if level.includes(Level.GRAD):
            steps.append(Step(t_name(l, m), sp.expand(t), "state"))
        if level.includes(Level.HESSIAN):
            steps.append(Step(s_name(l, m), sp.expand(s), "state"))
    return steps


def _k(l, m, condon_shortley):
    return ssh.DefinitionTerms(condon_shortley).k(l, abs(m))


def _azimuthal(m):
    return cos_m(m) if m >= 0 else sin_m(-m)


def angular(l, m, condon_shortley):
    """Y, dY/dth, dY/dph, d2Y/dth2, d2Y/dthdph, d2Y/dph2 (Eqs. 24-31, corrected)."""
    am = abs(m)
    k, A = _k(l, m, condon_shortley), _azimuthal(m)
    k_neg, A_neg = _k(l, -m, condon_shortley), _azimuthal(-m)
    q, t, s = _q(l, am), _t(l, am), _s(l, am)
    dP = st_pow(am) * (am * ct * inv_st * q + t)                                     # Eq. (27)
    d2P = st_pow(am) * (am * (am - 1) * ct**2 * inv_st**2 * q - am * q
                        + 2 * am * ct * inv_st * t + s)                              # Eq. (31)
    value = k * st_pow(am) * q * A
    return (value, k * dP * A, -m * k_neg * st_pow(am) * q * A_neg, k * d2P * A,
            -m * k_neg * dP * A_neg, -(m**2) * value)


def degree_steps(l: int, level: Level, condon_shortley: bool):
    """(state steps, output steps, stores) of degree l."""
    th, ph, th2, ph2 = _angle_symbols()
    dph = (ph[0], ph[1], sp.Integer(0))

    def dph2(a, b):
        return ph2[(min(a, b), max(a, b))] if 2 not in (a, b) else sp.Integer(0)

    def gradient(m, Yi):
        _, Yt, Yp, *_ = angular(l, m, condon_shortley)
        return tuple(th[a] * Yt + dph[a] * Yp for a in range(3))

    def hessian(m, Yi, Gi):
        _, Yt, Yp, Ytt, Ytp, Ypp = angular(l, m, condon_shortley)
        return tuple(tuple(th2[(min(a, b), max(a, b))] * Yt + dph2(a, b) * Yp + th[a] * th[b] * Ytt
                           + (th[a] * dph[b] + dph[a] * th[b]) * Ytp + dph[a] * dph[b] * Ypp
                           for b in range(3)) for a in range(3))

    outputs, stores = outputs_of_degree(level, l, value=lambda m: angular(l, m, condon_shortley)[0],
                                        gradient=gradient, hessian=hessian)
    return state_steps(l, level), outputs, stores
