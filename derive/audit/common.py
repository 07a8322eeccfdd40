"""Domains, spaces and the renderer shared by the audit's equation modules."""
from __future__ import annotations

import sympy as sp

from .. import harmonics as H
from ..points import OFF_SPHERE_POINTS, UNIT_POINTS
from .framework import PointSpace, PolynomialSpace
from .terms import NamedTerms, PointTerms, PolynomialTerms

NAMER = NamedTerms()


# --- domains: (l, m) pairs in the order a counterexample is searched ----------------
# m stands for |m| >= 0 throughout, as in the supplement (Y_l^-m with m > 0).

def m_positive(lmax):
    return [(l, m) for l in range(lmax + 1) for m in range(1, l + 1)]


def m_zero(lmax):
    return [(l, 0) for l in range(lmax + 1)]


def m_nonnegative(lmax):
    return [(l, m) for l in range(lmax + 1) for m in range(l + 1)]


def m_only(lmax):
    """Identities in m alone (c_m, s_m): l is not involved."""
    return [(None, m) for m in range(lmax + 1)]


# --- spaces ------------------------------------------------------------------

def _label(xyz) -> str:
    return "(" + ", ".join(str(c) for c in xyz) + ")"


WITNESSES = [(dict(zip(H.XYZ, p.xyz)), _label(p.xyz)) for p in UNIT_POINTS] + [
    (dict(zip(H.XYZ, p)), _label(p)) for p in OFF_SPHERE_POINTS
]

POLYNOMIAL = PolynomialSpace(
    PolynomialTerms, WITNESSES,
    "polynomial identity in x, y, z, proved by exact expansion (sympy)")

UNIT_SPHERE = PointSpace(
    lambda: [(PointTerms(p.xyz), _label(p.xyz)) for p in UNIT_POINTS],
    f"exact rational arithmetic at {len(UNIT_POINTS)} rational points on the unit sphere "
    "against sympy.diff of Y(x/|x|)")

OFF_SPHERE = PointSpace(
    lambda: [(PointTerms(p), _label(p)) for p in OFF_SPHERE_POINTS],
    f"exact rational arithmetic at {len(OFF_SPHERE_POINTS)} rational points off the sphere "
    "(|x| != 1) against sympy.diff of the definitions")


def r_of(E):
    """|x| at the provider's point (symbolic r for the namer)."""
    if isinstance(E, NamedTerms):
        return sp.Symbol("r")
    return sp.sqrt(E.x**2 + E.y**2 + E.z**2)
