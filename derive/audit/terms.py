"""Term providers for the audit: the same formula evaluated three ways.

A printed or corrected formula is written once as ``f(E, l, m)`` against a
provider ``E``:

* :class:`NamedTerms` returns LaTeX-named symbols, so the formula prints as a
  readable equation (this is where the report's "printed"/"corrected" text
  comes from: the text cannot drift from what is checked);
* :class:`PolynomialTerms` returns the exact polynomials in x, y, z of the
  definitions (identities that must hold in all of R^3);
* :class:`PointTerms` returns exact numbers at a rational point on the unit
  sphere (identities that hold only there), with the ground-truth value,
  gradient and Hessian of Y(x/|x|) for the symbols ``Y``, ``dY``, ``d2Y``.
"""
from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import ssh

AXIS = {"x": 0, "y": 1, "z": 2}
l_sym = sp.Symbol("l", integer=True, positive=True)
m_sym = sp.Symbol("m", integer=True, positive=True)


def _idx(e) -> str:
    return sp.latex(e).replace(" ", "")


class NamedTerms(ssh.DefinitionTerms):
    """Symbols named as the supplement names them, for printing formulas."""

    x, y, z = sp.symbols("x y z")

    def __init__(self):
        super().__init__(True)

    def Q(self, l, m):
        return sp.Symbol(f"Q_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def c(self, m):
        return sp.Symbol(f"c_{{{_idx(m)}}}")

    def s(self, m):
        return sp.Symbol(f"s_{{{_idx(m)}}}")

    def c1(self, m):
        return sp.Symbol(f"c'_{{{_idx(m)}}}")

    def s1(self, m):
        return sp.Symbol(f"s'_{{{_idx(m)}}}")

    def c2(self, m):
        return sp.Symbol(f"c''_{{{_idx(m)}}}")

    def s2(self, m):
        return sp.Symbol(f"s''_{{{_idx(m)}}}")

    def k(self, l, m):
        return sp.Symbol(f"k_{{{_idx(l)}}}^{{{_idx(abs(m))}}}")

    def K(self, l, m):
        return sp.Symbol(f"K_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def Y(self, l, m):
        return sp.Symbol(f"Y_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def Ytilde(self, l, m):
        return sp.Symbol(f"\\tilde{{Y}}_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def dY(self, l, m, a):
        return sp.Symbol(f"\\partial_{{{a}}}Y_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def d2Y(self, l, m, a, b):
        return sp.Symbol(f"\\partial_{{{a}{b}}}Y_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def dYtilde(self, l, m, a):
        return sp.Symbol(f"\\partial_{{{a}}}\\tilde{{Y}}_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def d2Ytilde(self, l, m, a, b):
        return sp.Symbol(f"\\partial_{{{a}{b}}}\\tilde{{Y}}_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def dQ(self, l, m, a):
        return sp.Symbol(f"\\partial_{{{a}}}Q_{{{_idx(l)}}}^{{{_idx(m)}}}")

    def dA(self, name, m, *axes):
        return sp.Symbol(f"\\partial_{{{''.join(axes)}}}{name}_{{{_idx(m)}}}")


class PolynomialTerms(ssh.DefinitionTerms):
    """Exact polynomials of the definitions; derivatives by sympy.diff (the ground truth)."""

    def __init__(self):
        super().__init__(True)

    def K(self, l, m):
        return H.K(l, m)

    def Ytilde(self, l, m):
        return H.solid_harmonic(l, m)

    def dYtilde(self, l, m, a):
        return sp.diff(H.solid_harmonic(l, m), H.XYZ[AXIS[a]])

    def d2Ytilde(self, l, m, a, b):
        return sp.diff(H.solid_harmonic(l, m), H.XYZ[AXIS[a]], H.XYZ[AXIS[b]])

    def dQ(self, l, m, a):
        return sp.diff(self.Q(l, m), _var(a))

    def dA(self, name, m, *axes):
        f = ssh.DefinitionTerms.c(self, m) if name == "c" else ssh.DefinitionTerms.s(self, m)
        return sp.diff(f, *(_var(a) for a in axes)) if axes else f


class PointTerms(PolynomialTerms):
    """Exact values at a rational point with rational |x| (on the unit sphere or off it).

    ``Y``, ``dY``, ``d2Y`` are the ground-truth value, gradient and Hessian of
    the zero-homogeneous extension Y(x/|x|) there (sympy.diff of the definition)."""

    def __init__(self, xyz):
        super().__init__()
        self.xyz = tuple(sp.Rational(v) for v in xyz)
        self.at = dict(zip(H.XYZ, self.xyz))
        self.x, self.y, self.z = self.xyz

    def Q(self, l, m):
        return _at(("Q", l, m), self.xyz)

    def c(self, m):
        return _at(("c", m), self.xyz) if m >= 0 else sp.Integer(0)

    def s(self, m):
        return _at(("s", m), self.xyz) if m >= 0 else sp.Integer(0)

    def Y(self, l, m):
        return _at(("Y", l, m), self.xyz)

    def dY(self, l, m, a):
        return _at(("dY", l, m, a), self.xyz)

    def d2Y(self, l, m, a, b):
        return _at(("d2Y", l, m, a, b), self.xyz)

    def Ytilde(self, l, m):
        return _at(("Yt", l, m), self.xyz)

    def dYtilde(self, l, m, a):
        return _at(("dYt", l, m, a), self.xyz)

    def d2Ytilde(self, l, m, a, b):
        return _at(("d2Yt", l, m, a, b), self.xyz)

    def dQ(self, l, m, a):
        return sp.diff(ssh.Q_definition(l, m), _var(a)).xreplace(self.at)

    def dA(self, name, m, *axes):
        return super().dA(name, m, *axes).xreplace(self.at)


def _var(a):
    return H.XYZ[AXIS[a]] if a in AXIS else sp.Symbol(a)


@lru_cache(maxsize=None)
def _at(key, xyz):
    """Ground-truth quantity ``key`` evaluated exactly at the point ``xyz``."""
    kind, *args = key
    if kind == "Q":
        expr = ssh.Q_definition(*args)
    elif kind in ("c", "s"):
        expr = H.azimuthal(args[0])[0 if kind == "c" else 1]
    elif kind == "Y":
        expr = H.zero_homogeneous(*args)
    elif kind == "dY":
        l, m, a = args
        expr = H.zero_homogeneous_gradient(l, m)[AXIS[a]]
    elif kind == "d2Y":
        l, m, a, b = args
        expr = H.zero_homogeneous_hessian(l, m)[AXIS[a]][AXIS[b]]
    elif kind == "Yt":
        expr = H.solid_harmonic(*args)
    elif kind == "dYt":
        l, m, a = args
        expr = sp.diff(H.solid_harmonic(l, m), H.XYZ[AXIS[a]])
    elif kind == "d2Yt":
        l, m, a, b = args
        expr = sp.diff(H.solid_harmonic(l, m), H.XYZ[AXIS[a]], H.XYZ[AXIS[b]])
    else:
        raise KeyError(kind)
    return sp.expand(sp.sympify(expr).xreplace(dict(zip(H.XYZ, xyz))))
