"""The ground truth against independent references: SymPy's Ynm, scipy, orthonormality."""
import numpy as np
import pytest
import scipy.special
import sympy as sp

from derive import harmonics as H
from derive.conventions import sh_index

th, ph = sp.symbols("theta phi", real=True)
ANGLES = [(0.3, 1.1), (1.2, -2.5), (2.7, 0.4), (1.5707963, 3.0)]


def reference_real_sh(l, m, theta, phi):
    """Real SH from SymPy's complex Ynm (Condon-Shortley phase included there):
    Y_l^m = sqrt2 Re Ynm(l, m) (m > 0), Ynm(l, 0) (m = 0), sqrt2 Im Ynm(l, |m|) (m < 0)."""
    c = sp.Ynm(l, abs(m), theta, phi).expand(func=True)
    if m > 0:
        return sp.sqrt(2) * sp.re(c)
    if m < 0:
        return sp.sqrt(2) * sp.im(c)
    return sp.re(c)


@pytest.mark.parametrize("l", range(7))
def test_cartesian_ground_truth_matches_sympy_ynm(l):
    for m in range(-l, l + 1):
        for theta, phi in ANGLES:
            t_, p_ = sp.Float(theta, 40), sp.Float(phi, 40)
            ref = sp.N(reference_real_sh(l, m, t_, p_), 30)
            xyz = (sp.sin(t_) * sp.cos(p_), sp.sin(t_) * sp.sin(p_), sp.cos(t_))
            ours = sp.N(H.sphere_polynomial(l, m).subs(dict(zip(H.XYZ, xyz))), 30)
            assert abs(ours - ref) < 1e-25, (l, m, theta, phi)


@pytest.mark.parametrize("l", range(9))
def test_ground_truth_matches_scipy(l):
    rng = np.random.default_rng(l)
    theta, phi = rng.uniform(0, np.pi, 20), rng.uniform(-np.pi, np.pi, 20)
    pts = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    for m in range(-l, l + 1):
        f = sp.lambdify(H.XYZ, H.sphere_polynomial(l, m), "numpy")
        ours = f(pts[:, 0], pts[:, 1], pts[:, 2]) * np.ones(len(pts))
        c = scipy.special.sph_harm_y(l, abs(m), theta, phi)  # CS phase included
        ref = np.sqrt(2) * (c.real if m > 0 else c.imag) if m != 0 else c.real
        np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-13)


def test_orthonormal_by_exact_integration():
    basis = [(l, m) for l in range(4) for m in range(-l, l + 1)]
    for i, (l1, m1) in enumerate(basis):
        for l2, m2 in basis[i:]:
            got = H.sphere_integral(H.sphere_polynomial(l1, m1) * H.sphere_polynomial(l2, m2))
            assert got == (1 if (l1, m1) == (l2, m2) else 0), (l1, m1, l2, m2)


def test_solid_harmonic_is_homogeneous_and_harmonic():
    for l in range(7):
        for m in range(-l, l + 1):
            p = H.solid_harmonic(l, m)
            assert sp.Poly(p, *H.XYZ).is_homogeneous and sp.Poly(p, *H.XYZ).total_degree() == l
            assert sp.expand(sum(sp.diff(p, v, 2) for v in H.XYZ)) == 0


def test_zero_homogeneous_equals_sphere_polynomial_on_sphere():
    pt = dict(zip(H.XYZ, (sp.Rational(2, 7), sp.Rational(3, 7), sp.Rational(-6, 7))))
    for l in range(6):
        for m in range(-l, l + 1):
            assert sp.simplify(H.zero_homogeneous(l, m).xreplace(pt) - H.sphere_polynomial(l, m).xreplace(pt)) == 0


def test_condon_shortley_convention():
    # The supplement's Fig. 1: Y_1^1 = -0.4886 x; sphericart's: +0.4886 x.
    assert H.sphere_polynomial(1, 1) == -sp.sqrt(3) / (2 * sp.sqrt(sp.pi)) * H.x
    assert H.sphere_polynomial(1, 1, condon_shortley=False) == sp.sqrt(3) / (2 * sp.sqrt(sp.pi)) * H.x
    assert H.sphere_polynomial(2, -2, condon_shortley=False) == H.sphere_polynomial(2, -2)


def test_index_and_bad_arguments():
    assert [sh_index(l, m) for l in range(3) for m in range(-l, l + 1)] == list(range(9))
    with pytest.raises(ValueError, match="0 <= |m| <= l"):
        H.sphere_polynomial(2, 3)
    with pytest.raises(ValueError):
        H.solid_harmonic(-1, 0)
