"""The Cartesian SSH machinery (Eqs. 9-23, corrected) proved against the ground truth."""
import mpmath
import pytest
import sympy as sp

from derive import harmonics as H
from derive import ssh
from derive.points import UNIT_POINTS


@pytest.mark.exhaustive
def test_Q_recurrence_equals_definition(exhaustive_lmax):
    assert ssh.prove_Q_recurrence(exhaustive_lmax + 2) == []


@pytest.mark.exhaustive
def test_Q_derivative_rules_eq10(exhaustive_lmax):
    assert ssh.prove_Q_derivatives(exhaustive_lmax) == []


def test_azimuthal_recurrence_and_derivatives_eq10_12():
    assert ssh.prove_azimuthal(10) == []


@pytest.mark.parametrize("cs", [True, False])
def test_solid_factorisation_eq13(cs):
    assert ssh.prove_solid_factorisation(8, condon_shortley=cs) == []


@pytest.mark.exhaustive
@pytest.mark.parametrize("cs", [True, False])
def test_solid_derivatives_eq14_19(exhaustive_lmax, cs):
    assert ssh.prove_solid_derivatives(exhaustive_lmax, condon_shortley=cs) == []


@pytest.mark.exhaustive
def test_sphere_gradient_and_hessian_eq9_20_21(exhaustive_lmax):
    assert ssh.prove_sphere_derivatives(min(exhaustive_lmax, 6), UNIT_POINTS) == []


def test_recurrence_terms_agree_with_definition_terms():
    D, R = ssh.DefinitionTerms(), ssh.RecurrenceTerms()
    for l in range(6):
        for m in range(-l, l + 1):
            vd, gd, hd = ssh.sh_value_gradient_hessian(D, l, m)
            vr, gr, hr = ssh.sh_value_gradient_hessian(R, l, m)
            assert sp.expand(vd - vr) == 0
            assert all(sp.expand(a - b) == 0 for a, b in zip(gd, gr))
            assert all(sp.expand(a - b) == 0 for ra, rb in zip(hd, hr) for a, b in zip(ra, rb))


def _fd_gradient_hessian(f, p, h=mpmath.mpf("1e-12")):
    """Central finite differences at 40 digits: O(h^2) truncation, far below the 1e-15 tolerance."""
    n = 3
    e = [[mpmath.mpf(int(i == j)) for j in range(n)] for i in range(n)]
    at = lambda q: f(*q)
    shift = lambda q, d, s: [q[i] + s * d[i] for i in range(n)]
    grad = [(at(shift(p, e[a], h)) - at(shift(p, e[a], -h))) / (2 * h) for a in range(n)]
    hess = [[(at(shift(shift(p, e[a], h), e[b], h)) - at(shift(shift(p, e[a], h), e[b], -h))
              - at(shift(shift(p, e[a], -h), e[b], h)) + at(shift(shift(p, e[a], -h), e[b], -h))) / (4 * h * h)
             for b in range(n)] for a in range(n)]
    return grad, hess


def test_gradient_and_hessian_against_finite_differences():
    mpmath.mp.dps = 40
    p = [mpmath.mpf(v) for v in ("0.31", "-0.52", "0.79")]
    norm = mpmath.sqrt(sum(v * v for v in p))
    p = [v / norm for v in p]
    T = ssh.RecurrenceTerms()
    for l in range(6):
        for m in range(-l, l + 1):
            f = sp.lambdify(H.XYZ, H.zero_homogeneous(l, m), "mpmath")
            fd_g, fd_h = _fd_gradient_hessian(f, p)
            value, grad, hess = ssh.sh_value_gradient_hessian(T, l, m)
            ev = lambda e: sp.lambdify(H.XYZ, e, "mpmath")(*p)
            for a in range(3):
                assert abs(ev(grad[a]) - fd_g[a]) < 1e-15
                for b in range(3):
                    assert abs(ev(hess[a][b]) - fd_h[a][b]) < 1e-10
    mpmath.mp.dps = 15
