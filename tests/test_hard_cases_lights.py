"""Hard cases of derive.spherical_light.evaluate: far field, near tangency,
receiver inside or on the light.

Every expected value here is computed independently of the code under test:

* ``_reference``: a deliberately naive, high-precision (dps=150) evaluation
  written in this file.  Values by Funk-Hecke, int_cap Y_l^m = 2 pi
  int_alpha^1 P_l(t) dt Y_l^m(w), with the antiderivative of Rodrigues' P_l and
  alpha = sqrt(1 - r^2/d^2) formed the obvious, cancelling way (150 digits
  absorb the 24 digits it loses at r/d = 1e-12); gradient and Hessian by
  central differences of those values with step h = 1e-40 (truncation
  O(h^2) ~ 1e-80, rounding ~1e-150/h^2 ~ 1e-70);
* analytic small-angle expansions derived in the comments below;
* the geometry of a sphere (inside: the whole sphere; on the surface: the
  hemisphere).

"Float64 accurate" means: rounding the default-dps result to a Python float
gives an error within one rounding, |fl(v) - ref| <= 1.2e-16 |ref| (plus a
1e-28 floor relative to the largest entry of the same kind and degree, for
entries that vanish by the geometry).
"""
from __future__ import annotations

import math
from functools import lru_cache

import mpmath
import pytest
import sympy as sp

from derive import harmonics as H
from derive import spherical_light as S
from derive.conventions import Level

LMAX = 8
REF_DPS = 150
ROUND = 1.2e-16          # one float64 rounding (2^-53 = 1.11e-16), with slack for the 1e-30 of dps=30
FLOOR = 1e-28

# A generic geometry: w = (y - x)/d is on no axis; min over l <= 8 of |Y_l^m(w)| is 1.5e-4.
X0 = (0.1, -0.2, 0.3)
Y0 = (0.4, 0.2, -0.9)


def _lm(lmax):
    return [(l, m) for l in range(lmax + 1) for m in range(-l, l + 1)]


# ------------------------------------------------- independent reference


@lru_cache(maxsize=None)
def _y_functions(lmax):
    """Y_l^m(u/|u|) for all l <= lmax, straight from derive.harmonics."""
    return sp.lambdify(H.XYZ, [H.zero_homogeneous(l, m) for l, m in _lm(lmax)], "mpmath")


@lru_cache(maxsize=None)
def _antiderivatives(lmax):
    """A_l(t) = int_0^t P_l, P_l from Rodrigues' formula (derive.harmonics)."""
    return [sp.lambdify(H.t, sp.integrate(H.legendre_rodrigues(l).as_expr(), H.t), "mpmath")
            for l in range(lmax + 1)]


def _values_naive(lmax, x, y, r):
    """Funk-Hecke: L_l^m = 2 pi (A_l(1) - A_l(alpha)) Y_l^m(w), alpha = sqrt(1 - r^2/d^2)."""
    u = [b - a for a, b in zip(x, y)]
    d2 = sum(c * c for c in u)
    alpha = mpmath.sqrt(1 - r * r / d2)
    zonal = [2 * mpmath.pi * (A(1) - A(alpha)) for A in _antiderivatives(lmax)]
    ys = _y_functions(lmax)(*u)
    return [zonal[l] * yv for (l, m), yv in zip(_lm(lmax), ys)]


@lru_cache(maxsize=None)
def _reference(lmax, x, y, r):
    """Values, gradients and Hessians at dps=150: values by Funk-Hecke, the
    derivatives by central differences (h = 1e-40) of the values."""
    with mpmath.workdps(REF_DPS):
        x = [mpmath.mpf(c) for c in x]
        y = [mpmath.mpf(c) for c in y]
        r = mpmath.mpf(r)
        h = mpmath.mpf("1e-40")

        def f(*steps):
            p = list(x)
            for k, s in steps:
                p[k] += s * h
            return _values_naive(lmax, p, y, r)

        n = (lmax + 1) ** 2
        f0 = f()
        plus = [f((k, 1)) for k in range(3)]
        minus = [f((k, -1)) for k in range(3)]
        grads = [[(plus[k][i] - minus[k][i]) / (2 * h) for k in range(3)] for i in range(n)]
        hess = [[[None] * 3 for _ in range(3)] for _ in range(n)]
        for j in range(3):
            fp, fm = f((j, 2)), f((j, -2))
            for i in range(n):
                hess[i][j][j] = (fp[i] - 2 * f0[i] + fm[i]) / (4 * h * h)
            for k in range(j + 1, 3):
                pp, pm = f((j, 1), (k, 1)), f((j, 1), (k, -1))
                mp_, mm = f((j, -1), (k, 1)), f((j, -1), (k, -1))
                for i in range(n):
                    v = (pp[i] - pm[i] - mp_[i] + mm[i]) / (4 * h * h)
                    hess[i][j][k] = hess[i][k][j] = v
        return f0, grads, hess


# ------------------------------------------------------------- comparing


def _entries(values, gradients, hessians):
    """(kind, l, value) for every number of a result, in a fixed order."""
    out = []
    for i, (l, m) in enumerate(_lm(LMAX)):
        out.append((Level.VALUE, l, values[i]))
        out += [(Level.GRAD, l, g) for g in gradients[i]]
        out += [(Level.HESSIAN, l, hessians[i][a][b]) for a in range(3) for b in range(3)]
    return out


def _float64_errors(got, ref):
    """Worst relative error per kind of fl(got) against ref, and the failures
    of |fl(got) - ref| <= ROUND |ref| + FLOOR * (largest |ref| of that kind and l)."""
    with mpmath.workdps(40):
        scale = {}
        for kind, l, v in ref:
            scale[kind, l] = max(scale.get((kind, l), 0), abs(v))
        worst, bad = {}, []
        for (kind, l, g), (_, _, v) in zip(got, ref):
            assert math.isfinite(float(g)), (kind, l, g)
            err = abs(mpmath.mpf(float(g)) - v)
            if err > ROUND * abs(v) + FLOOR * scale[kind, l]:
                bad.append((kind, l, float(g), float(v)))
            if abs(v) > 1e-6 * scale[kind, l]:
                worst[kind] = max(worst.get(kind, 0.0), float(err / abs(v)))
    return worst, bad


def _mp_failures(got, ref, rel):
    """Entries with |got - ref| > rel |ref| + 1e-35 (largest |ref| of that kind and l)."""
    with mpmath.workdps(60):
        rel = mpmath.mpf(rel)
        scale = {}
        for kind, l, v in ref:
            scale[kind, l] = max(scale.get((kind, l), 0), abs(v))
        return [(kind, l, g, v) for (kind, l, g), (_, _, v) in zip(got, ref)
                if abs(g - v) > rel * abs(v) + mpmath.mpf("1e-35") * scale[kind, l]]


def _far(s):
    """x = X0, y = Y0 and r = s d rounded to a float (the float inputs are exact)."""
    with mpmath.workdps(60):
        d = mpmath.sqrt(sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(X0, Y0)))
        return X0, Y0, float(s * d)


def _tangent(gap):
    """x = X0, y = Y0 and r = d/(1 + gap) rounded to a float."""
    with mpmath.workdps(60):
        d = mpmath.sqrt(sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(X0, Y0)))
        return X0, Y0, float(d / (1 + mpmath.mpf(gap)))


def _realised_gap(x, y, r):
    with mpmath.workdps(REF_DPS):
        d = mpmath.sqrt(sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(x, y)))
        return d / mpmath.mpf(r) - 1


# ------------------------------------------------ 1. receiver far away


@pytest.mark.parametrize("s", [1e-4, 1e-8, 1e-12])
def test_far_field_default_dps_is_float64_accurate_vs_dps150(s):
    # The naive formula loses ~log10(d^2/r^2) digits (16 at s = 1e-8: all of
    # float64, most of dps=30).  The default dps must not hide that: its float
    # rounding must agree with a dps=150 evaluation to one rounding, for every
    # l <= 8, value, gradient and Hessian.
    x, y, r = _far(s)
    got = S.evaluate(LMAX, x, y, r)
    high = S.evaluate(LMAX, x, y, r, dps=REF_DPS)
    worst, bad = _float64_errors(_entries(*got), _entries(*high))
    assert not bad, (worst, bad[:5])
    assert set(worst) == set(Level)
    # and the dps=30 numbers themselves agree with dps=150 to ~29 digits (their
    # own rounding to 30 digits is ~1e-31): the 10 guard digits are not used up
    assert not _mp_failures(_entries(*got), _entries(*high), "1e-29")


@pytest.mark.parametrize("s", [1e-4, 1e-8, 1e-12])
def test_far_field_matches_independent_reference(s):
    x, y, r = _far(s)
    got = S.evaluate(LMAX, x, y, r)
    worst, bad = _float64_errors(_entries(*got), _entries(*_reference(LMAX, x, y, r)))
    assert not bad, (worst, bad[:5])


@pytest.mark.parametrize("s", [1e-8, 1e-12])
def test_far_field_accurate_even_at_low_dps(s):
    # With dps = 17 (27 working digits with the guard) a cancelling 1 - alpha
    # would leave ~11 (s = 1e-8) or ~3 (s = 1e-12) correct digits; the stable
    # formulas keep float64 accuracy.
    x, y, r = _far(s)
    got = S.evaluate(LMAX, x, y, r, dps=17)
    worst, bad = _float64_errors(_entries(*got), _entries(*_reference(LMAX, x, y, r)))
    assert not bad, (worst, bad[:5])
    # dps = 17 is ~60 bits: its own rounding is ~1e-18
    assert not _mp_failures(_entries(*got), _entries(*_reference(LMAX, x, y, r)), "1e-17")


@pytest.mark.parametrize("s", ["1e-8", "1e-12", "1e-100"])
def test_far_field_small_angle_expansion(s):
    # alpha = sqrt(1 - s^2), 1 - alpha = s^2/2 + s^4/8 + O(s^6); Funk-Hecke with
    # int_alpha^1 P_l = (1 - alpha) - l(l+1)/4 (1 - alpha)^2 + O((1-alpha)^3)
    # (P_l(1 - e) = 1 - l(l+1)/2 e + ...) gives
    #     L_l^m = pi s^2 Y_l^m(w) (1 + (1/4 - l(l+1)/8) s^2 + O(s^4)).
    # For l = 0, L_0^0 = sqrt(pi) (1 - alpha) = sqrt(pi) (r^2/(2 d^2)) (1 + O(s^2)), and
    # with d^2 = |y - x|^2: grad_x (1/d^2) = 2 u/d^4, H_x (1/d^2) = -2 I/d^4 + 8 u u^T/d^6, so
    #     grad_x L_0^0 = sqrt(pi) r^2 u/d^4 (1 + O(s^2)),
    #     H_x L_0^0 = sqrt(pi) r^2/d^4 (-I + 4 u u^T/d^2) + O(s^4/d^2).
    with mpmath.workdps(60):
        x = [mpmath.mpf(c) for c in X0]
        y = [mpmath.mpf(c) for c in Y0]
        u = [b - a for a, b in zip(x, y)]
        d = mpmath.sqrt(sum(c * c for c in u))
        r = mpmath.mpf(s) * d
        r = mpmath.mpf(float(r))          # a float radius, exact below
        ss = r / d
        ys = _y_functions(LMAX)(*u)
        expected = [mpmath.pi * ss**2 * yv * (1 + (mpmath.mpf(1) / 4 - mpmath.mpf(l * (l + 1)) / 8) * ss**2)
                    for (l, m), yv in zip(_lm(LMAX), ys)]
        grad0 = [mpmath.sqrt(mpmath.pi) * r**2 * c / d**4 for c in u]
        hess0 = [[mpmath.sqrt(mpmath.pi) * r**2 / d**4 * (-(1 if i == j else 0) + 4 * u[i] * u[j] / d**2)
                  for j in range(3)] for i in range(3)]
    got = S.evaluate(LMAX, X0, Y0, float(r))
    for (l, m), g, e in zip(_lm(LMAX), got.values, expected):
        assert abs(float(g) / float(e) - 1) <= 1e-15, (l, m, g, e)
    for g, e in zip(got.gradients[0], grad0):
        assert abs(float(g) / float(e) - 1) <= 1e-15
    for i in range(3):
        for j in range(3):
            assert abs(float(got.hessians[0][i][j]) / float(hess0[i][j]) - 1) <= 1e-15


# ------------------------------------------------------ 2. near tangency


@pytest.mark.parametrize("gap", [1e-6, 1e-12])
def test_near_tangency_is_float64_accurate(gap):
    # d = r (1 + gap): alpha ~ sqrt(2 gap), grad ~ 1/sqrt(gap), H ~ gap^(-3/2).
    x, y, r = _tangent(gap)
    assert abs(_realised_gap(x, y, r) / gap - 1) < 1e-3    # the float geometry is what it claims
    got = S.evaluate(LMAX, x, y, r)
    high = S.evaluate(LMAX, x, y, r, dps=REF_DPS)
    worst, bad = _float64_errors(_entries(*got), _entries(*high))
    assert not bad, (worst, bad[:5])
    worst, bad = _float64_errors(_entries(*got), _entries(*_reference(LMAX, x, y, r)))
    assert not bad, (worst, bad[:5])
    assert not _mp_failures(_entries(*got), _entries(*high), "1e-29")


def test_near_tangency_accurate_even_at_low_dps():
    # 1 - r^2/d^2 formed by subtraction would cancel 12 digits at gap = 1e-12,
    # leaving ~15 of dps = 17 (+ guard): not float64.  The exact d^2 - r^2 keeps it.
    x, y, r = _tangent(1e-12)
    got = S.evaluate(LMAX, x, y, r, dps=17)
    worst, bad = _float64_errors(_entries(*got), _entries(*_reference(LMAX, x, y, r)))
    assert not bad, (worst, bad[:5])
    # dps = 17 is ~60 bits: its own rounding is ~1e-18
    assert not _mp_failures(_entries(*got), _entries(*_reference(LMAX, x, y, r)), "1e-17")


def test_near_tangency_derivatives_grow_like_the_cap():
    # |grad L_0^0| = sqrt(pi) |grad alpha| = sqrt(pi) r^2/(alpha d^3), alpha = sqrt(1 - r^2/d^2):
    # it grows like gap^(-1/2); the Hessian like gap^(-3/2).  Checked, finite, at
    # gaps down to 1e-15 (the float geometry's realised gap, computed at dps=150).
    norms = []
    for gap in (1e-3, 1e-6, 1e-9, 1e-12, 1e-15):
        x, y, r = _tangent(gap)
        g_real = _realised_gap(x, y, r)
        assert g_real > 0
        got = S.evaluate(2, x, y, r)
        for kind, l, v in _entries_small(got):
            assert mpmath.isfinite(v) and math.isfinite(float(v)), (gap, kind, l)
        with mpmath.workdps(REF_DPS):
            d = mpmath.mpf(r) * (1 + g_real)
            alpha = mpmath.sqrt(1 - (mpmath.mpf(r) / d) ** 2)
            expected = mpmath.sqrt(mpmath.pi) * mpmath.mpf(r) ** 2 / (alpha * d**3)
            gnorm = mpmath.sqrt(sum(c**2 for c in got.gradients[0]))
            assert abs(gnorm / expected - 1) < 1e-25, gap
            hnorm = max(abs(c) for row in got.hessians[0] for c in row)
            norms.append((g_real, gnorm, hnorm))
    for (g1, n1, h1), (g2, n2, h2) in zip(norms, norms[1:]):
        assert abs(mpmath.log(n2 / n1) / mpmath.log(g2 / g1) + 0.5) < 0.01
        if g2 < 1e-5:
            assert abs(mpmath.log(h2 / h1) / mpmath.log(g2 / g1) + 1.5) < 0.01


def _entries_small(res):
    out = []
    for i in range(len(res.values)):
        out.append((Level.VALUE, i, res.values[i]))
        out += [(Level.GRAD, i, g) for g in res.gradients[i]]
        out += [(Level.HESSIAN, i, v) for row in res.hessians[i] for v in row]
    return out


# ------------------------------------------- 3. on the surface and inside


def _hemisphere(lmax, u):
    """Funk-Hecke at alpha = 0: L_l^m = 2 pi int_0^1 P_l Y_l^m(w), the integral by quadrature."""
    with mpmath.workdps(40):
        ys = _y_functions(lmax)(*[mpmath.mpf(c) for c in u])
        zonal = [2 * mpmath.pi * mpmath.quad(lambda t, l=l: mpmath.legendre(l, t), [0, 1]) for l in range(lmax + 1)]
        return [zonal[l] * yv for (l, m), yv in zip(_lm(lmax), ys)]


# (x, y, r) with |y - x| = r exactly in binary: 3-4-5, 1-2-2 | 3, 2-3-6 | 7, and a scaled one.
SURFACE = [
    ((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), 5.0),
    ((0.5, -1.0, 0.25), (1.5, 1.0, 2.25), 3.0),
    ((1.0, 1.0, 1.0), (3.0, -2.0, 7.0), 7.0),
    ((0.0, 0.0, 0.0), (0.375, -0.25, 0.75), 0.875),
]


@pytest.mark.parametrize("x, y, r", SURFACE)
def test_on_the_surface_value_is_the_hemisphere(x, y, r):
    assert sum((b - a) ** 2 for a, b in zip(x, y)) == r * r   # exact in binary
    got = S.evaluate(LMAX, x, y, r, level="value")
    assert got.gradients is None and got.hessians is None
    expected = _hemisphere(LMAX, [b - a for a, b in zip(x, y)])
    with mpmath.workdps(40):
        # L_0^0 = solid angle 2 pi times Y_0^0 = 1/(2 sqrt(pi)): sqrt(pi)
        assert abs(got.values[0] - mpmath.sqrt(mpmath.pi)) < 1e-28
        for (l, m), g, e in zip(_lm(LMAX), got.values, expected):
            assert mpmath.isfinite(g)
            assert abs(g - e) < 1e-25, (l, m, g, e)


@pytest.mark.parametrize("level", [Level.GRAD, Level.HESSIAN])
@pytest.mark.parametrize("x, y, r", SURFACE[:2])
def test_on_the_surface_derivatives_raise(x, y, r, level):
    with pytest.raises(ValueError, match=r"on the surface of the light.*unbounded.*1/sqrt\(d - r\)"):
        S.evaluate(3, x, y, r, level=level)


def _inside_points():
    with mpmath.workdps(60):
        d = mpmath.sqrt(sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(X0, Y0)))
        just_inside = float(d / (1 - mpmath.mpf("1e-12")))
    return [
        (X0, X0, 0.5),                        # at the centre (d = 0, no direction)
        (X0, Y0, 2.0),                        # d ~ 1.04: well inside
        (X0, Y0, just_inside),                # d = r (1 - 1e-12)
        ((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), 5.000000000000001),   # r one ulp above d = 5
    ]


@pytest.mark.parametrize("level", list(Level))
def test_inside_the_light_is_the_whole_sphere(level):
    # Inside, the light is seen in every direction: int_S2 Y_l^m = 4 pi Y_0^0 delta_l0
    # = sqrt(4 pi) delta_l0 (orthogonality to Y_0^0 = 1/(2 sqrt(pi))), constant in x.
    full = [H.sphere_integral(H.sphere_polynomial(l, m)) for l, m in _lm(3)]
    assert full[0] == 2 * sp.sqrt(sp.pi) and all(v == 0 for v in full[1:])
    for x, y, r in _inside_points():
        assert _realised_gap(x, y, r) < 0
        got = S.evaluate(LMAX, x, y, r, level=level)
        assert len(got.values) == (LMAX + 1) ** 2
        with mpmath.workdps(40):
            assert abs(got.values[0] - 2 * mpmath.sqrt(mpmath.pi)) < 1e-28
        assert all(v == 0 for v in got.values[1:])
        if level is Level.VALUE:
            assert got.gradients is None and got.hessians is None
        else:
            assert all(c == 0 for g in got.gradients for c in g)
            assert len(got.gradients) == len(got.values)
        if level is Level.HESSIAN:
            assert all(c == 0 for h in got.hessians for row in h for c in row)
            assert len(got.hessians) == len(got.values)
        elif level is Level.GRAD:
            assert got.hessians is None


def test_jump_at_the_surface():
    # d -> r+: the hemisphere (L_0^0 -> sqrt(pi)), at rate sqrt(2 gap) (alpha);
    # d = r: the hemisphere; d < r: the whole sphere (L_0^0 = 2 sqrt(pi)).
    # So L_0^0 jumps by sqrt(pi) at d = r, the other L_l^m by minus their hemisphere values.
    x, y, r = SURFACE[1]
    u = [b - a for a, b in zip(x, y)]
    hemi = _hemisphere(LMAX, u)
    on = S.evaluate(LMAX, x, y, r, level="value").values
    with mpmath.workdps(40):
        for e, v in zip(hemi, on):
            assert abs(v - e) < 1e-25
    for gap in (1e-6, 1e-12):
        with mpmath.workdps(60):
            # scale y - x by (1 + gap) about x: d = r (1 + gap) up to float rounding of y
            yo = tuple(float(a + (1 + mpmath.mpf(gap)) * c) for a, c in zip(x, u))
            yi = tuple(float(a + (1 - mpmath.mpf(gap)) * c) for a, c in zip(x, u))
        g_out, g_in = _realised_gap(x, yo, r), _realised_gap(x, yi, r)
        assert 0 < g_out < 2 * gap and -2 * gap < g_in < 0
        outside = S.evaluate(LMAX, x, yo, r, level="value").values
        inside = S.evaluate(LMAX, x, yi, r, level="value").values
        with mpmath.workdps(40):
            alpha = mpmath.sqrt(1 - 1 / (1 + g_out) ** 2)
            # |L - hemisphere| = 2 pi |int_0^alpha P_l| |Y(w)| <= 2 pi alpha |Y(w)| (|P_l| <= 1;
            # equality at l = 0): continuous from outside, at rate alpha ~ sqrt(2 gap)
            ys = _y_functions(LMAX)(*[mpmath.mpf(c) for c in u])
            for (l, m), v, e, yw in zip(_lm(LMAX), outside, hemi, ys):
                assert abs(v - e) <= (1 + mpmath.mpf("1e-9")) * 2 * mpmath.pi * alpha * abs(yw), (l, m)
            assert abs(outside[0] - mpmath.sqrt(mpmath.pi) * (1 - alpha)) < 1e-25
            assert abs(inside[0] - outside[0] - mpmath.sqrt(mpmath.pi)) <= 2 * alpha
            assert abs(inside[0] - on[0] - mpmath.sqrt(mpmath.pi)) < 1e-28
            assert all(v == 0 for v in inside[1:])


def test_never_nan_across_the_hard_range():
    # Far field down to r/d = 1e-100, tangency gaps down to one float rounding,
    # inside: every number finite (mpmath and float64), at every level.
    cases = [_far(s) for s in (1e-2, 1e-6, 1e-10, 1e-15, 1e-30, 1e-100)]
    cases += [_tangent(g) for g in (1e-2, 1e-5, 1e-8, 1e-11, 1e-14)]
    cases += _inside_points()
    for x, y, r in cases:
        res = S.evaluate(4, x, y, r)
        for kind, i, v in _entries_small(res):
            assert mpmath.isfinite(v) and math.isfinite(float(v)), (x, y, r, kind, i, v)
    for x, y, r in SURFACE:
        for v in S.evaluate(4, x, y, r, level="value").values:
            assert mpmath.isfinite(v)


# ---------------------------------------- 4. the building blocks, exactly


def test_cap_cosine_closed_forms_equal_sympy_diff():
    # The rewritten grad alpha = G/alpha and H alpha = M/alpha - G G^T/alpha^3
    # (no 1 - r^2/d^2 in G, M) against sympy.diff of alpha = sqrt(1 - r^2/d^2),
    # exactly, at rational points (alpha = 12/13 for u = (3, 4, 12), r = 5;
    # irrational for u = (2, -3, 6), r = 3).
    G, M = S._cap_cosine_parts(list(S.U), S.DISTANCE_SQUARED, S.RADIUS**2)
    a = S.cap_cosine()
    R = sp.Rational
    configs = []
    for x, u, r in (((R(1, 2), R(-1, 3), R(2)), (3, 4, 12), 5), ((R(-3, 2), R(1, 4), R(0)), (2, -3, 6), 3)):
        configs.append({**dict(zip(S.X, x)), **dict(zip(S.Y_CENTRE, (c + b for c, b in zip(x, u)))),
                        S.RADIUS: sp.Integer(r)})
    for cfg in configs:
        for i in range(3):
            ref = S.cap_cosine_gradient()[i].xreplace(cfg)
            assert ref != 0 and sp.simplify((G[i] / a).xreplace(cfg) - ref) == 0
            for j in range(3):
                ref = S.cap_cosine_hessian()[i][j].xreplace(cfg)
                got = (M[i][j] / a - G[i] * G[j] / a**3).xreplace(cfg)
                assert ref != 0 and sp.simplify(got - ref) == 0


@pytest.mark.parametrize("alpha", ["0", "1/10**7", "1/3", "1/2", "7/10", "1 - 1/10**20"])
def test_zonal_recurrences_match_eq1_exactly(alpha):
    # Both branches (alpha < 1/2: Legendre recurrence and monomial sums;
    # alpha >= 1/2: the recurrence for 1 - P_n) against Eq. (1), its
    # alpha-derivatives from Rodrigues' polynomials, and the Hessian
    # coefficient (alpha Ltilde'' - Ltilde')/alpha^3, exactly at a rational alpha.
    a = sp.Rational(sp.sympify(alpha))
    with mpmath.workdps(40):
        am = mpmath.mpf(a.p) / a.q
        tm = mpmath.mpf((1 - a).p) / (1 - a).q
        got = S._zonal_numeric(LMAX, am, tm, hessian=a != 0)
        for l, (f, df, d2f, c3) in enumerate(got):
            exprs = [S.zh_coefficient(l, a), S.zh_alpha_derivative(l, a), S.zh_alpha_second_derivative(l, a)]
            nums = [f, df, d2f]
            if a != 0:
                al = sp.Symbol("al")
                c3_expr = (al * S.zh_alpha_second_derivative(l, al) - S.zh_alpha_derivative(l, al)) / al**3
                exprs.append(c3_expr.subs(al, a))
                nums.append(c3)
            else:
                assert c3 is None
            for num, expr in zip(nums, exprs):
                exact = sp.N(expr, 60)
                assert abs(sp.Float(num, 40) - exact) <= sp.Float("1e-36") * abs(exact) + sp.Float("1e-60"), (l, num, exact)
