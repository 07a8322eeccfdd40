"""The 1-D cubic Hermite bases of the lighting grid's ``hermite`` scheme, derived: each the cubic
that has one of p(0), p(1), p'(0), p'(1) equal to 1 and the other three 0, solved from those end
conditions with SymPy (:func:`hermite_bases`), and the factored form the lookups print
(:func:`printed_form`).  ``derive.codegen.lookup`` prints them for C++, GLSL and HLSL;
``derive.scene.grid.lookup.operations`` counts the lookup's operations from the same expressions;
``derive.scene.grid.interpolation`` evaluates the same cubics in NumPy (tests/test_grid_lookup.py
holds the three together).
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

T, S = sp.symbols("t s")
"""The 1-D local coordinate t in [0, 1] and s = 1 - t (computed once, shared by the bases)."""

BASES = ("h00", "h01", "h10", "h11", "d")
"""The 1-D bases in the emitted order b[0..4]: value at 0, value at 1, slope at 0, slope at 1, and
d = h10 + h11 (the weight of a derivative that is the same at both ends, as the per-cell
estimates are)."""


@lru_cache(maxsize=None)
def hermite_bases() -> dict:
    """{name: cubic in t} of :data:`BASES`: each the cubic with one of p(0), p(1), p'(0), p'(1)
    equal to 1 and the other three 0."""
    a = sp.symbols("a0:4")
    p = sum(a[k] * T ** k for k in range(4))
    dp = sp.diff(p, T)
    ends = (p.subs(T, 0), p.subs(T, 1), dp.subs(T, 0), dp.subs(T, 1))
    out = {}
    for name, target in zip(BASES[:4], ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))):
        solution = sp.solve([e - v for e, v in zip(ends, target)], a, dict=True)[0]
        out[name] = sp.expand(p.subs(solution))
    out["d"] = sp.expand(out["h10"] + out["h11"])
    return out


def printed_form(poly: sp.Expr) -> sp.Expr:
    """``poly`` as it is printed: factored, each factor t - 1 written -s (s = 1 - t), so that a
    basis is a few products, accurate near both ends."""
    coeff, factors = sp.factor_list(poly, T)
    out = coeff
    for factor, power in factors:
        out *= (-S if sp.expand(factor - (T - 1)) == 0 else factor) ** power
    return out
