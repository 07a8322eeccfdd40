"""The closed-form path, for comparison: each Y_l^m and its derivatives by sympy.diff, no recurrences.

Y_l^m(x/|x|) is differentiated symbolically (``derive.harmonics``), evaluated on the unit sphere
(r^2 -> 1), expanded into a polynomial in x, y, z, and degree l's set is handed to CSE.  Nothing
is shared by construction and no state passes between degrees: what CSE finds within a degree
is all the reuse this path gets.
"""
from __future__ import annotations

import sympy as sp

from ... import harmonics as H
from ...conventions import Level
from ..ir import outputs_of_degree

_R2 = H.r_squared


def _on_sphere(expr):
    return sp.expand(expr.xreplace({_R2: sp.Integer(1)}))


def degree_steps(l: int, level: Level, condon_shortley: bool):
    """(no state steps, output steps, stores) of degree l."""
    def gradient(m, Yi):
        return tuple(_on_sphere(g) for g in H.zero_homogeneous_gradient(l, m, condon_shortley))

    def hessian(m, Yi, Gi):
        return tuple(tuple(_on_sphere(h) for h in row) for row in H.zero_homogeneous_hessian(l, m, condon_shortley))

    outputs, stores = outputs_of_degree(level, l, value=lambda m: H.sphere_polynomial(l, m, condon_shortley),
                                        gradient=gradient, hessian=hessian)
    return [], outputs, stores
