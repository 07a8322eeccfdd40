"""The closed-form path, for comparison: each Y_l^m and its derivatives by sympy.diff, no recurrences.

Y_l^m(x/|x|) is differentiated symbolically (``derive.harmonics``), evaluated on the unit sphere
(r^2 -> 1), expanded into a polynomial in x, y, z, and the whole set is handed to CSE.  Nothing
is shared by construction: what CSE finds is all the reuse this path gets.
"""
from __future__ import annotations

import sympy as sp

from .. import harmonics as H
from .spec import Step, Store, grad_local, hess_local, value_local

_R2 = H.r_squared


def _on_sphere(expr):
    return sp.expand(expr.xreplace({_R2: sp.Integer(1)}))


def closed_form_steps(options):
    """(no recurrence steps, output steps, stores) of the closed-form kernel."""
    outputs, stores = [], []
    cs = options.condon_shortley
    for l in range(options.bands):
        for m in range(-l, l + 1):
            i = H.sh_index(l, m)
            outputs.append(Step(value_local(i), sp.expand(H.sphere_polynomial(l, m, cs)), "output"))
            stores.append(Store("ylm", i, value_local(i)))
            if options.level == "value":
                continue
            grad = H.zero_homogeneous_gradient(l, m, cs)
            for a in range(3):
                outputs.append(Step(grad_local(i, a), _on_sphere(grad[a]), "output"))
                stores.append(Store("grad", 3 * i + a, grad_local(i, a)))
            if options.level == "grad":
                continue
            hess = H.zero_homogeneous_hessian(l, m, cs)
            for a in range(3):
                for b in range(a, 3):
                    outputs.append(Step(hess_local(i, a, b), _on_sphere(hess[a][b]), "output"))
            for a in range(3):
                for b in range(3):
                    stores.append(Store("hess", 9 * i + 3 * a + b, hess_local(i, a, b)))
    return [], outputs, stores
