"""Cartesian solid-harmonic machinery (Bigi et al. 2023), supplement Eqs. (9)-(23).

The solid harmonic factorises as ``r^l Y_l^m = k_l^m Q_l^|m|(z, r^2) A_m(x, y)``
with ``A_m = c_m`` for m >= 0 and ``A_m = s_|m|`` for m < 0, where
``c_m + i s_m = (x + i y)^m`` and ``Q_l^m = r^(l-m) (-1)^m P_l^(m)(z/r)``.

Every formula here is written once against a *term provider* ``T`` that
supplies the building blocks (``T.Q(l, m)``, ``T.c(m)``, ``T.s(m)``, their
derivatives ``T.c1``/``T.s1`` (c'_m, s'_m) and ``T.c2``/``T.s2`` (c''_m, s''_m),
``T.k(l, m)`` and the coordinates ``T.x, T.y, T.z``).  Three providers use the
same formulas:

* :class:`DefinitionTerms`: polynomials from the definitions, used to *prove*
  the recurrences and derivative rules against ``harmonics`` (ground truth);
* :class:`RecurrenceTerms`: the same polynomials built by the recurrences;
* ``derive.audit`` and the emitter pass providers that return symbols, so the
  printed formula and the emitted code are the ones proved here.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Protocol

import sympy as sp

from . import harmonics as H
from .harmonics import x, y, z, r_squared

AXES = ("x", "y", "z")


class TermProvider(Protocol):
    x: sp.Expr
    y: sp.Expr
    z: sp.Expr

    def Q(self, l, m): ...
    def c(self, m): ...
    def s(self, m): ...
    def c1(self, m): ...
    def s1(self, m): ...
    def c2(self, m): ...
    def s2(self, m): ...
    def k(self, l, m): ...


# --- Q_l^m and (c_m, s_m) from their definitions ---------------------------------

@lru_cache(maxsize=None)
def Q_definition(l: int, m: int) -> sp.Expr:
    """Q_l^m = r^(l-m) (-1)^m P_l^(m)(z/r) as a polynomial in x, y, z; 0 outside 0 <= m <= l.

    Q always carries the Condon-Shortley phase: Eq. (10) holds only with it.
    Dropping the phase flips the sign of k_l^m for odd m instead (``TermProvider.k``)."""
    if l < 0 or m < 0 or m > l:
        return sp.Integer(0)
    coeffs = H.legendre_derivative(l, m).all_coeffs()[::-1]
    radial = sum(
        (c * z**j * r_squared ** ((l - m - j) // 2) for j, c in enumerate(coeffs) if c != 0),
        sp.Integer(0),
    )
    return sp.expand(H.phase(m) * radial)


@lru_cache(maxsize=None)
def Q_recurrence(l: int, m: int) -> sp.Expr:
    """Q_l^m by the recurrences of Bigi et al. (sphericart), from Q_0^0 = 1:

    Q_m^m = -(2m-1) Q_(m-1)^(m-1),
    Q_(m+1)^m = (2m+1) z Q_m^m,
    Q_l^m = ((2l-1) z Q_(l-1)^m - (l+m-1) r^2 Q_(l-2)^m) / (l-m).
    """
    if l < 0 or m < 0 or m > l:
        return sp.Integer(0)
    if l == 0:
        return sp.Integer(1)
    if m == l:
        return -(2 * m - 1) * Q_recurrence(m - 1, m - 1)
    if l == m + 1:
        return sp.expand((2 * m + 1) * z * Q_recurrence(m, m))
    return sp.expand(
        ((2 * l - 1) * z * Q_recurrence(l - 1, m)
         - (l + m - 1) * r_squared * Q_recurrence(l - 2, m)) / (l - m)
    )


@lru_cache(maxsize=None)
def azimuthal_recurrence(m: int) -> tuple[sp.Expr, sp.Expr]:
    """(c_m, s_m) by complex multiplication: c_m = x c_(m-1) - y s_(m-1), s_m = y c_(m-1) + x s_(m-1)."""
    if m == 0:
        return sp.Integer(1), sp.Integer(0)
    c, s = azimuthal_recurrence(m - 1)
    return sp.expand(x * c - y * s), sp.expand(y * c + x * s)


class _PolynomialTerms:
    """Polynomial building blocks; subclasses choose definition or recurrence."""

    x, y, z = x, y, z

    def __init__(self, condon_shortley: bool = True):
        self.condon_shortley = condon_shortley

    def _cs(self, m):
        raise NotImplementedError

    def c(self, m):
        return self._cs(m)[0] if m >= 0 else sp.Integer(0)

    def s(self, m):
        return self._cs(m)[1] if m >= 0 else sp.Integer(0)

    # Eq. (11), (12): c'_m = m c_(m-1), s'_m = m s_(m-1), c''_m = m(m-1) c_(m-2), ...
    def c1(self, m):
        return m * self.c(m - 1)

    def s1(self, m):
        return m * self.s(m - 1)

    def c2(self, m):
        return m * (m - 1) * self.c(m - 2)

    def s2(self, m):
        return m * (m - 1) * self.s(m - 2)

    def k(self, l, m):
        """k_l^m of Eq. (13), times (-1)^m when the Condon-Shortley phase is dropped."""
        return H.k(l, m) * H.phase(m, True) * H.phase(m, self.condon_shortley)


class DefinitionTerms(_PolynomialTerms):
    def Q(self, l, m):
        return Q_definition(l, m)

    def _cs(self, m):
        return H.azimuthal(m)


class RecurrenceTerms(_PolynomialTerms):
    def Q(self, l, m):
        return Q_recurrence(l, m)

    def _cs(self, m):
        return azimuthal_recurrence(m)


# --- derivative rules, Eq. (10)-(12) -------------------------------------------

def Q_gradient(T: TermProvider, l, m):
    """Eq. (10): d_x Q_l^m = x Q_(l-1)^(m+1), d_y Q_l^m = y Q_(l-1)^(m+1), d_z Q_l^m = (l+m) Q_(l-1)^m."""
    return (T.x * T.Q(l - 1, m + 1), T.y * T.Q(l - 1, m + 1), (l + m) * T.Q(l - 1, m))


def Q_hessian(T: TermProvider, l, m):
    """Eq. (10) applied twice (the factors x, y differentiate too)."""
    X, Y = T.x, T.y
    Q2, Q1 = T.Q(l - 2, m + 2), T.Q(l - 1, m + 1)
    xx = Q1 + X**2 * Q2
    yy = Q1 + Y**2 * Q2
    xy = X * Y * Q2
    xz = (l + m) * X * T.Q(l - 2, m + 1)
    yz = (l + m) * Y * T.Q(l - 2, m + 1)
    zz = (l + m) * (l + m - 1) * T.Q(l - 2, m)
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


def azimuthal_factor(T: TermProvider, m):
    """A_m and its x, y derivatives, Eqs. (11), (12): (A, (A_x, A_y, 0), Hessian).

    m >= 0: A = c_m, A_x = c'_m, A_y = -s'_m, A_xx = c''_m, A_xy = -s''_m, A_yy = -c''_m.
    m < 0 (|m| = mu): A = s_mu, A_x = s'_mu, A_y = c'_mu, A_xx = s''_mu, A_xy = c''_mu, A_yy = -s''_mu.
    """
    zero = sp.Integer(0)
    if m >= 0:
        A, grad = T.c(m), (T.c1(m), -T.s1(m), zero)
        hxx, hxy, hyy = T.c2(m), -T.s2(m), -T.c2(m)
    else:
        mu = -m
        A, grad = T.s(mu), (T.s1(mu), T.c1(mu), zero)
        hxx, hxy, hyy = T.s2(mu), T.c2(mu), -T.s2(mu)
    hess = ((hxx, hxy, zero), (hxy, hyy, zero), (zero, zero, zero))
    return A, grad, hess


# --- solid harmonics and their derivatives, Eqs. (14)-(19) ------------------------

def solid_value(T: TermProvider, l, m):
    return T.k(l, abs(m)) * T.Q(l, abs(m)) * azimuthal_factor(T, m)[0]


def solid_gradient(T: TermProvider, l, m):
    """Eqs. (14)-(16): product rule on k Q_l^|m| A_m."""
    mu = abs(m)
    kk, Q = T.k(l, mu), T.Q(l, mu)
    dQ = Q_gradient(T, l, mu)
    A, dA, _ = azimuthal_factor(T, m)
    return tuple(kk * (dQ[a] * A + Q * dA[a]) for a in range(3))


def solid_hessian(T: TermProvider, l, m):
    """Eqs. (17)-(19), corrected: d_ab(Q A) = Q_ab A + Q_a A_b + Q_b A_a + Q A_ab."""
    mu = abs(m)
    kk, Q = T.k(l, mu), T.Q(l, mu)
    dQ, hQ = Q_gradient(T, l, mu), Q_hessian(T, l, mu)
    A, dA, hA = azimuthal_factor(T, m)
    return tuple(
        tuple(kk * (hQ[a][b] * A + dQ[a] * dA[b] + dQ[b] * dA[a] + Q * hA[a][b]) for b in range(3))
        for a in range(3)
    )


# --- SH on the unit sphere, Eqs. (9), (20)-(23) ------------------------------------

def sphere_gradient_from_solid(l, omega, value, solid_grad):
    """Eq. (9): grad Y(omega) = grad Ytilde(omega) - l Y(omega) omega, on |omega| = 1."""
    return tuple(solid_grad[a] - l * value * omega[a] for a in range(3))


def sphere_hessian_from_solid(l, omega, value, gradient, solid_hess):
    """Hessian of Y(x/|x|) at |omega| = 1 from the solid-harmonic Hessian (the general
    form of Eqs. (20), (21)): differentiate Y = r^-l Ytilde twice and use Eq. (9),

    H_ab = Ytilde_ab - l (omega_b G_a + omega_a G_b) - l delta_ab Y - l (l-2) omega_a omega_b Y,

    with G = grad Y on the sphere."""
    return tuple(
        tuple(
            solid_hess[a][b]
            - l * (omega[b] * gradient[a] + omega[a] * gradient[b])
            - (l * value if a == b else 0)
            - l * (l - 2) * omega[a] * omega[b] * value
            for b in range(3)
        )
        for a in range(3)
    )


def sh_value_gradient_hessian(T: TermProvider, l, m):
    """Value, gradient and Hessian of Y_l^m(x/|x|) on the unit sphere, built from Q_l^m."""
    omega = (T.x, T.y, T.z)
    value = solid_value(T, l, m)
    grad = sphere_gradient_from_solid(l, omega, value, solid_gradient(T, l, m))
    hess = sphere_hessian_from_solid(l, omega, value, grad, solid_hessian(T, l, m))
    return value, grad, hess


# --- proofs against the ground truth ---------------------------------------------

def _is_zero(expr) -> bool:
    return sp.expand(expr) == 0


def prove_Q_recurrence(lmax: int) -> list[str]:
    """Q by recurrence == Q by definition for all 0 <= m <= l <= lmax. Returns failures."""
    return [f"Q_{l}^{m}" for l in range(lmax + 1) for m in range(l + 1)
            if not _is_zero(Q_recurrence(l, m) - Q_definition(l, m))]


def prove_solid_factorisation(lmax: int, condon_shortley: bool = True) -> list[str]:
    """r^l Y_l^m == k_l^m Q_l^|m| A_m for all |m| <= l <= lmax."""
    T = DefinitionTerms(condon_shortley)
    return [f"Y_{l}^{m}" for l in range(lmax + 1) for m in range(-l, l + 1)
            if not _is_zero(solid_value(T, l, m) - H.solid_harmonic(l, m, condon_shortley))]


def prove_Q_derivatives(lmax: int) -> list[str]:
    """Eq. (10) for Q and the twice-applied rule of ``Q_hessian`` for all m <= l <= lmax."""
    T = DefinitionTerms()
    failures = []
    for l in range(lmax + 1):
        for m in range(l + 1):
            Q = T.Q(l, m)
            g, h = Q_gradient(T, l, m), Q_hessian(T, l, m)
            for a, va in enumerate(H.XYZ):
                if not _is_zero(sp.diff(Q, va) - g[a]):
                    failures.append(f"d_{AXES[a]} Q_{l}^{m}")
                for b, vb in enumerate(H.XYZ):
                    if not _is_zero(sp.diff(Q, va, vb) - h[a][b]):
                        failures.append(f"d_{AXES[a]}{AXES[b]} Q_{l}^{m}")
    return failures


def prove_azimuthal(mmax: int) -> list[str]:
    """Complex-multiplication recurrence and Eqs. (10)-(12) for c_m, s_m, m <= mmax."""
    T = DefinitionTerms()
    failures = []
    for m in range(mmax + 1):
        if not (_is_zero(azimuthal_recurrence(m)[0] - T.c(m)) and _is_zero(azimuthal_recurrence(m)[1] - T.s(m))):
            failures.append(f"c_{m}, s_{m} recurrence")
        for sign_m in {m, -m}:
            A, dA, hA = azimuthal_factor(T, sign_m)
            for a in range(3):
                if not _is_zero(sp.diff(A, H.XYZ[a]) - dA[a]):
                    failures.append(f"d_{AXES[a]} A_{sign_m}")
                for b in range(3):
                    if not _is_zero(sp.diff(A, H.XYZ[a], H.XYZ[b]) - hA[a][b]):
                        failures.append(f"d_{AXES[a]}{AXES[b]} A_{sign_m}")
    return failures


def prove_solid_derivatives(lmax: int, condon_shortley: bool = True) -> list[str]:
    """Eqs. (14)-(19) (corrected) == sympy.diff of the solid harmonic, all |m| <= l <= lmax."""
    T = DefinitionTerms(condon_shortley)
    failures = []
    for l in range(lmax + 1):
        for m in range(-l, l + 1):
            f = H.solid_harmonic(l, m, condon_shortley)
            g, h = solid_gradient(T, l, m), solid_hessian(T, l, m)
            for a in range(3):
                if not _is_zero(sp.diff(f, H.XYZ[a]) - g[a]):
                    failures.append(f"d_{AXES[a]} Ytilde_{l}^{m}")
                for b in range(a, 3):
                    if not _is_zero(sp.diff(f, H.XYZ[a], H.XYZ[b]) - h[a][b]):
                        failures.append(f"d_{AXES[a]}{AXES[b]} Ytilde_{l}^{m}")
    return failures


def prove_sphere_derivatives(lmax: int, points, condon_shortley: bool = True) -> list[str]:
    """Eq. (9) and the sphere Hessian == sympy.diff of Y(x/|x|) at exact unit points."""
    T = DefinitionTerms(condon_shortley)
    failures = []
    for l in range(lmax + 1):
        for m in range(-l, l + 1):
            value, grad, hess = sh_value_gradient_hessian(T, l, m)
            true_grad = H.zero_homogeneous_gradient(l, m, condon_shortley)
            true_hess = H.zero_homogeneous_hessian(l, m, condon_shortley)
            for p in points:
                at = dict(zip(H.XYZ, p.xyz))
                for a in range(3):
                    if not _is_zero((grad[a] - true_grad[a]).xreplace(at)):
                        failures.append(f"grad_{AXES[a]} Y_{l}^{m} at {p}")
                    for b in range(3):
                        if not _is_zero((hess[a][b] - true_hess[a][b]).xreplace(at)):
                            failures.append(f"H_{AXES[a]}{AXES[b]} Y_{l}^{m} at {p}")
    return failures
