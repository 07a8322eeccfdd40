"""Checks of derive.spherical_light against independent ground truth:
direct integration (Eq. 1), quadrature over the cap (the rotated lobe),
sympy.diff of the assembled expressions, finite differences of the numeric
evaluator, and the point-light limit."""
from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive import harmonics as H
from derive import spherical_light as S
from derive.conventions import Level
from derive.points import UNIT_POINTS

R = sp.Rational
ARGS = (*S.X, *S.Y_CENTRE, S.RADIUS)


def _exact_config(x, unit, d, r):
    """x, y = x + d * unit, r with d^2 - r^2 a perfect square: alpha, d and
    |u| are rational, so every check at this point is exact arithmetic."""
    y = tuple(xi + d * ui for xi, ui in zip(x, unit.xyz))
    return {**dict(zip(S.X, x)), **dict(zip(S.Y_CENTRE, y)), S.RADIUS: sp.Integer(r)}


# (d, r) = (5, 3), (13, 5), (17, 8): alpha = 4/5, 12/13, 15/17.
EXACT_CONFIGS = [
    _exact_config((R(1, 2), R(-1, 3), R(2)), UNIT_POINTS[0], 5, 3),
    _exact_config((R(-3, 2), R(1, 4), R(0)), UNIT_POINTS[1], 13, 5),
    _exact_config((R(0), R(2, 7), R(-1)), UNIT_POINTS[2], 17, 8),
]


def _equal(a, b) -> bool:
    return sp.expand(a - b) == 0


def _lm(lmax):
    return [(l, m) for l in range(lmax + 1) for m in range(-l, l + 1)]


# ----------------------------------------------------------- 1. Eq. (1)


@pytest.mark.parametrize("l", range(9))
def test_eq1_matches_direct_integration(l):
    alpha = sp.Symbol("alpha", real=True)
    p = H.legendre_rodrigues(l).as_expr()
    direct = 2 * sp.pi * H.K(l, 0) * sp.integrate(p, (H.t, alpha, 1))
    assert _equal(S.zh_coefficient(l, alpha), direct)
    # and at a rational alpha, with the l = 0 case spelled out
    assert _equal(S.zh_coefficient(l, R(3, 7)), direct.subs(alpha, R(3, 7)))
    if l == 0:
        assert _equal(S.zh_coefficient(0, alpha), sp.sqrt(sp.pi) * (1 - alpha))


@pytest.mark.parametrize("l", range(9))
def test_legendre_derivative_identity(l):
    # (2l+1) P_l = P'_{l+1} - P'_{l-1} with P_{-1} := P_0: the step from Eq. 1 to Eq. 8.
    t = H.t
    lhs = (2 * l + 1) * S.legendre(l, t)
    rhs = sp.diff(S.legendre(l + 1, t), t) - sp.diff(S.legendre(l - 1, t), t)
    assert _equal(lhs, rhs)
    assert _equal(sp.diff(S.zh_coefficient(l, t), t), S.zh_alpha_derivative(l, t))


# --------------------------------------------- 2. rotated lobe, quadrature


def _frame(w):
    helper = np.eye(3)[np.argmin(np.abs(w))]  # the axis least aligned with w
    e1 = np.cross(w, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(w, e1)


def _cap_integrals(lmax, x, y, r, nodes=64):
    """int_cap Y_l^m for all l <= lmax, Gauss-Legendre in the cap's own polar
    angles theta in [0, a], phi in [0, 2 pi] about w."""
    u = np.subtract(y, x)
    d = np.linalg.norm(u)
    w = u / d
    e1, e2 = _frame(w)
    a = math.asin(r / d)
    gt, wt = np.polynomial.legendre.leggauss(nodes)
    theta, wtheta = a / 2 * (gt + 1), a / 2 * wt
    phi, wphi = np.pi * (gt + 1), np.pi * wt
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    weight = np.outer(wtheta * np.sin(theta), wphi)  # d omega = sin(theta) d theta d phi
    dirs = (np.cos(th)[..., None] * w
            + (np.sin(th) * np.cos(ph))[..., None] * e1
            + (np.sin(th) * np.sin(ph))[..., None] * e2)
    out = []
    for l, m in _lm(lmax):
        f = sp.lambdify(H.XYZ, H.sphere_polynomial(l, m), "numpy")
        vals = np.broadcast_to(f(dirs[..., 0], dirs[..., 1], dirs[..., 2]), th.shape)
        out.append(float(np.sum(weight * vals)))
    return out


@pytest.mark.parametrize(
    "x, y, r",
    [
        ((0.1, -0.2, 0.3), (1.0, 2.0, -0.5), 0.7),    # moderate cap
        ((0.0, 0.0, 0.0), (0.3, -0.4, 1.2), 1.25),    # d = 1.3: a ~ 74 degrees
        ((-1.0, 0.5, 2.0), (4.0, -3.0, 1.0), 0.05),   # small cap
        ((0.2, 0.1, -0.4), (0.2, 0.1, 2.6), 1.0),     # w on the z axis
    ],
)
def test_rotated_lobe_matches_quadrature(x, y, r):
    lmax = 4
    quad = _cap_integrals(lmax, x, y, r)
    values = S.evaluate(lmax, x, y, r, level="value").values
    for i, (q, v) in enumerate(zip(quad, values)):
        assert abs(q - float(v)) < 1e-10, (i, q, v)


# ------------------------------------------------ 3. zonal derivatives


@pytest.mark.parametrize("l", range(7))
def test_zh_gradient_and_hessian_equal_diff(l):
    f = S.zh_coefficient_x(l)
    grad = [sp.diff(f, v) for v in S.X]
    hess = [[sp.diff(g, v) for v in S.X] for g in grad]
    a = S.cap_half_angle()
    # Eq. (8) exactly as printed: sqrt((2l+1) pi) sin(a) grad(a) P_l(alpha)
    eq8 = [sp.sqrt((2 * l + 1) * sp.pi) * sp.sin(a) * sp.diff(a, v) * S.legendre(l, S.cap_cosine())
           for v in S.X]
    for cfg in EXACT_CONFIGS:
        for i in range(3):
            ref = grad[i].xreplace(cfg)
            assert ref.is_number and ref != 0
            assert _equal(S.zh_gradient(l)[i].xreplace(cfg), ref)
            assert _equal(eq8[i].xreplace(cfg), ref)
            for j in range(3):
                assert _equal(S.zh_hessian(l)[i][j].xreplace(cfg), hess[i][j].xreplace(cfg))


def test_cap_cosine_gradient_closed_form():
    # grad alpha = -r^2 (y - x) / (alpha d^4): the cap widens as x nears y.
    alpha, d2 = S.cap_cosine(), S.DISTANCE_SQUARED
    for cfg in EXACT_CONFIGS:
        assert S.cap_cosine().xreplace(cfg).is_Rational
        for g, u in zip(S.cap_cosine_gradient(), S.U):
            closed = -S.RADIUS**2 * u / (alpha * d2**2)
            assert _equal(g.xreplace(cfg), closed.xreplace(cfg))


# ------------------------------------------- 4. SH gradient and Hessian


@pytest.mark.parametrize("l, m", _lm(3))
def test_sh_derivatives_equal_diff(l, m):
    f = S.sh_coefficient(l, m)
    grad = [sp.diff(f, v) for v in S.X]
    for cfg in EXACT_CONFIGS[:2]:
        for i in range(3):
            ref = grad[i].xreplace(cfg)
            assert _equal(S.sh_coefficient_gradient(l, m)[i].xreplace(cfg), ref)
            for j in range(i, 3):
                ref2 = sp.diff(grad[i], S.X[j]).xreplace(cfg)
                got = S.sh_coefficient_hessian(l, m)[i][j].xreplace(cfg)
                assert _equal(got, ref2)
                assert _equal(S.sh_coefficient_hessian(l, m)[j][i].xreplace(cfg), ref2)


def test_evaluate_matches_exact_values():
    lmax, dps = 3, 30
    cfg = EXACT_CONFIGS[0]
    with mpmath.workdps(dps):
        x = [mpmath.mpf(cfg[v].p) / cfg[v].q for v in S.X]
        y = [mpmath.mpf(cfg[v].p) / cfg[v].q for v in S.Y_CENTRE]
    got = S.evaluate(lmax, x, y, cfg[S.RADIUS], dps=dps)
    for i, (l, m) in enumerate(_lm(lmax)):
        pairs = [(got.values[i], S.sh_coefficient(l, m))]
        pairs += list(zip(got.gradients[i], S.sh_coefficient_gradient(l, m)))
        pairs += [(got.hessians[i][a][b], S.sh_coefficient_hessian(l, m)[a][b])
                  for a in range(3) for b in range(3)]
        for num, expr in pairs:
            exact = sp.N(expr.xreplace(cfg), 40)
            assert abs(sp.Float(num, 40) - exact) <= sp.Float("1e-27") * (1 + abs(exact))


@pytest.mark.parametrize(
    "x, y, r",
    [
        (("0.1", "-0.2", "0.3"), ("1.0", "2.0", "-0.5"), "0.7"),
        (("-0.4", "0.25", "1.1"), ("0.6", "-0.5", "2.0"), "0.9"),
    ],
)
def test_sh_derivatives_match_finite_differences(x, y, r):
    lmax, dps = 4, 30
    with mpmath.workdps(dps):
        h = mpmath.mpf("1e-8")
        x0 = [mpmath.mpf(c) for c in x]
        centre = S.evaluate(lmax, x0, y, r, dps=dps)
        plus, minus = [], []
        for k in range(3):
            step = [h if i == k else 0 for i in range(3)]
            plus.append(S.evaluate(lmax, [a + s for a, s in zip(x0, step)], y, r, level=Level.GRAD, dps=dps))
            minus.append(S.evaluate(lmax, [a - s for a, s in zip(x0, step)], y, r, level=Level.GRAD, dps=dps))

        def close(fd, exact):
            return abs(fd - exact) <= mpmath.mpf("1e-12") * abs(exact) + mpmath.mpf("1e-14")

        for i in range(len(centre.values)):
            for k in range(3):
                fd = (plus[k].values[i] - minus[k].values[i]) / (2 * h)
                assert close(fd, centre.gradients[i][k]), (i, k, fd, centre.gradients[i][k])
                for j in range(3):
                    # column k of the Hessian is d(grad)/dx_k
                    fd2 = (plus[k].gradients[i][j] - minus[k].gradients[i][j]) / (2 * h)
                    assert close(fd2, centre.hessians[i][j][k]), (i, j, k, fd2, centre.hessians[i][j][k])


def test_evaluate_levels_and_indexing():
    full = S.evaluate(2, (0, 0, 0), (1, 2, 2), 1)
    assert len(full.values) == len(full.gradients) == len(full.hessians) == 9
    assert all(len(row) == 3 for hm in full.hessians for row in hm)
    value_only = S.evaluate(2, (0, 0, 0), (1, 2, 2), 1, level="value")
    assert value_only.gradients is None and value_only.hessians is None
    # same values; cse may order the arithmetic differently, so not bit-equal
    assert all(abs(a - b) < 1e-28 for a, b in zip(value_only.values, full.values))
    # d = 3, r = 1: L_0^0 = sqrt(pi) (1 - alpha), alpha = sqrt(8)/3
    with mpmath.workdps(30):
        assert abs(full.values[0] - mpmath.sqrt(mpmath.pi) * (1 - mpmath.sqrt(8) / 3)) < 1e-28
    for bad in ("jerk", "gradient"):                    # one spelling of the levels: grad
        with pytest.raises(ValueError, match=f"level must be one of value, grad, hessian, got '{bad}'"):
            S.evaluate(2, (0, 0, 0), (1, 2, 2), 1, level=bad)


# -------------------------------------------------------- 5. bad input


@pytest.mark.parametrize(
    "x, y, r, match",
    [
        # on the surface only the value is defined (the derivatives ~ 1/sqrt(d - r));
        # inside (d < r) is no longer an error: see tests/test_hard_cases_lights.py
        ((0, 0, 0), (3, 4, 0), 5, r"on the surface of the light: d = \|y - x\| = r = 5\.0.*unbounded"),
        ((0, 0, 0), (3, 4, 0), 0, r"radius r must be positive, got r = 0\.0"),
        ((0, 0, 0), (3, 4, 0), -1, r"radius r must be positive, got r = -1\.0"),
        ((0, float("nan"), 0), (3, 4, 0), 1, r"x\[1\] must be finite"),
        ((0, 0, 0), (3, float("inf"), 0), 1, r"y\[1\] must be finite"),
        ((0, 0, 0), (3, 4, 0), float("inf"), r"r must be finite"),
        ((0, 0, 0), (3, 4, 0), float("nan"), r"r must be finite"),
        ((0, 0), (3, 4, 0), 1, r"x must have 3 coordinates"),
    ],
)
def test_evaluate_rejects_bad_input(x, y, r, match):
    with pytest.raises(ValueError, match=match):
        S.evaluate(2, x, y, r)


@pytest.mark.parametrize("x, y, r", [((0, 0, 0), (1, 1, 1), 2), ((1, 2, 3), (1, 2, 3), 0.5)])
def test_evaluate_inside_the_light_is_the_whole_sphere(x, y, r):
    # d < r used to raise; now the documented constant result: L_0^0 = sqrt(4 pi), the rest 0.
    got = S.evaluate(2, x, y, r)
    with mpmath.workdps(30):
        assert abs(got.values[0] - 2 * mpmath.sqrt(mpmath.pi)) < 1e-28
    assert all(v == 0 for v in got.values[1:])
    assert all(c == 0 for g in got.gradients for c in g)
    assert all(c == 0 for h in got.hessians for row in h for c in row)


# ------------------------------------------------------- 6. far field


def test_far_field_series():
    # 1 - alpha = 1 - sqrt(1 - s^2) = s^2/2 + s^4/8 + ..., s = r/d, and
    # Ltilde_l = sqrt((2l+1) pi) [(1-alpha) - l(l+1)/4 (1-alpha)^2 + ...], so
    # L_l^m = pi s^2 Y_l^m(w) (1 + (1/4 - l(l+1)/8) s^2 + O(s^4)):
    # the point light of solid angle pi s^2; for l = 0, L_0^0 ~ sqrt(pi) s^2 / 2.
    s = sp.Symbol("s", positive=True)
    alpha = sp.sqrt(1 - s**2)
    assert _equal(sp.series(S.zh_coefficient(0, alpha), s, 0, 6).removeO(),
                  sp.sqrt(sp.pi) * (s**2 / 2 + s**4 / 8))
    for l in range(6):
        lobe = sp.sqrt(4 * sp.pi / (2 * l + 1)) * S.zh_coefficient(l, alpha)
        assert _equal(sp.series(lobe, s, 0, 5).removeO(),
                      sp.pi * s**2 * (1 + (R(1, 4) - R(l * (l + 1), 8)) * s**2))


def test_far_field_numeric():
    x, y = ("0.3", "-0.1", "0.2"), ("1.3", "1.9", "-0.8")
    lmax, dps = 4, 30
    with mpmath.workdps(dps):
        u = [mpmath.mpf(b) - mpmath.mpf(a) for a, b in zip(x, y)]
        d = mpmath.sqrt(sum(c**2 for c in u))
        harmonics = [sp.lambdify(H.XYZ, H.zero_homogeneous(l, m), "mpmath")(*u) for l, m in _lm(lmax)]
        for s in (mpmath.mpf("1e-2"), mpmath.mpf("1e-3"), mpmath.mpf("1e-4")):
            got = S.evaluate(lmax, x, y, s * d, level="value", dps=dps).values
            # l = 0: leading term sqrt(pi) s^2 / 2, with its s^2/4 correction
            ratio = got[0] / (mpmath.sqrt(mpmath.pi) * s**2 / 2)
            assert abs(ratio - 1 - s**2 / 4) <= s**4
            # all l: the point light pi s^2 Y(w), with its s^2 correction
            for (l, m), v, yw in zip(_lm(lmax), got, harmonics):
                assert abs(yw) > 1e-3  # w is generic: no Y_l^m vanishes there
                rel = v / (mpmath.pi * s**2 * yw) - 1
                assert abs(rel - (mpmath.mpf(1) / 4 - mpmath.mpf(l * (l + 1)) / 8) * s**2) <= 10 * s**4
