"""The supplement's method (SSH): Cartesian solid-harmonic recurrences, Eqs. (9)-(23).

Degree l's block follows the supplement (and sphericart): c_l + i s_l = (x + i y)(c_(l-1) +
i s_(l-1)) by complex multiplication, Q_l^m for m < l by the z-recurrence of
``derive.ssh.Q_recurrence`` on the unit sphere (r^2 = 1), then every output from
``derive.ssh``'s formulas evaluated on a *symbol* provider, so the code is the proved formula
with each Q_l^m, c_m, s_m computed once (in the block of its degree) and reused by later
degrees through the kernel's state.  Q_m^m is a constant, (-1)^m (2m-1)!!, folded in.
"""
from __future__ import annotations

import sympy as sp

from ... import ssh
from ...conventions import Level
from ..ir import X, Y, Z, Step, outputs_of_degree


def Q_name(l, m):
    return sp.Symbol(f"Q_{l}_{m}", real=True)


def c_name(m):
    return sp.Symbol(f"c_{m}", real=True)


def s_name(m):
    return sp.Symbol(f"s_{m}", real=True)


class CodeTerms(ssh.RecurrenceTerms):
    """Q_l^m, c_m, s_m as the variables of the emitted code (Q_m^m folded to its integer)."""

    x, y, z = X, Y, Z

    def Q(self, l, m):
        if l < 0 or m < 0 or m > l:
            return sp.Integer(0)
        if l == m:
            return ssh.Q_recurrence(m, m)  # (-1)^m (2m-1)!!: a constant
        return Q_name(l, m)

    def c(self, m):
        if m < 0:
            return sp.Integer(0)
        return sp.Integer(1) if m == 0 else (X if m == 1 else c_name(m))

    def s(self, m):
        if m <= 0:
            return sp.Integer(0)
        return Y if m == 1 else s_name(m)


def state_steps(l: int) -> list[Step]:
    """c_l, s_l (l >= 2) and Q_l^m for m < l: what degree l adds to the recurrences."""
    T = CodeTerms()
    steps = []
    if l >= 2:
        steps.append(Step(c_name(l), X * T.c(l - 1) - Y * T.s(l - 1), "state"))
        steps.append(Step(s_name(l), Y * T.c(l - 1) + X * T.s(l - 1), "state"))
    for m in range(l):
        if l == m + 1:
            expr = (2 * m + 1) * Z * T.Q(m, m)
        else:
            # Bigi et al.'s z-recurrence with r^2 = 1 on the unit sphere
            expr = (sp.Rational(2 * l - 1, l - m) * Z * T.Q(l - 1, m)
                    - sp.Rational(l + m - 1, l - m) * T.Q(l - 2, m))
        steps.append(Step(Q_name(l, m), sp.expand(expr), "state"))
    return steps


def degree_steps(l: int, level: Level, condon_shortley: bool):
    """(state steps, output steps, stores) of degree l.

    The gradient reuses Y_i and the Hessian reuses Y_i and G_i (Eq. 9 and the sphere-Hessian
    form of Eqs. 20, 21), as the supplement's Fig. 1 does."""
    T = CodeTerms(condon_shortley)
    omega = (X, Y, Z)
    outputs, stores = outputs_of_degree(
        level, l,
        value=lambda m: ssh.solid_value(T, l, m),
        gradient=lambda m, Yi: ssh.sphere_gradient_from_solid(l, omega, Yi, ssh.solid_gradient(T, l, m)),
        hessian=lambda m, Yi, Gi: ssh.sphere_hessian_from_solid(l, omega, Yi, Gi, ssh.solid_hessian(T, l, m)))
    return state_steps(l), outputs, stores


