"""Proofs for the SCD method (derive/scd.py) against the ground truth in derive/harmonics.py."""
from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive import harmonics as H
from derive.conventions import sh_index
from derive import scd as S
from derive.points import OFF_SPHERE_POINTS, UNIT_POINTS
from derive.scd import cp, ct, sp_, st

LMAX_EXACT = 8


def _pairs(lmax):
    return [(l, m) for l in range(lmax + 1) for m in range(l + 1)]


# --- 1. recurrences vs definitions -----------------------------------------------

def test_q_t_s_recurrences_equal_definitions():
    for l, m in _pairs(LMAX_EXACT):
        assert sp.expand(S.q(l, m) - S.q_definition(l, m)) == 0, (l, m)
        assert S.vanishes_on_sphere(S.t(l, m) - S.t_definition(l, m)), (l, m)
        assert S.vanishes_on_sphere(S.s(l, m) - S.s_definition(l, m)), (l, m)


@pytest.mark.parametrize("variant, first_bad_l", [("printed", 1), ("printed_general_only", 2)])
def test_printed_eq33_fails(variant, first_bad_l):
    # q_l^m in place of q_{l-1}^m is wrong at every (l, m) the altered line reaches:
    # with it in both lines from l = m+1 on, in the general line only from l = m+2 on.
    bad = {(l, m) for l, m in _pairs(LMAX_EXACT)
           if not S.vanishes_on_sphere(S.s(l, m, variant) - S.s_definition(l, m))}
    assert bad == {(l, m) for l, m in _pairs(LMAX_EXACT) if l >= m + first_bad_l}
    assert min(bad) == (first_bad_l, 0)


# --- 2. angular derivatives vs the spherical ground truth -------------------------

theta, phi = sp.symbols("theta phi", real=True)
_TRIG = {sp.cos(theta): ct, sp.sin(theta): st, sp.cos(phi): cp, sp.sin(phi): sp_}


def _in_angle_symbols(e):
    e = sp.expand_trig(sp.expand(e)).xreplace(_TRIG)
    assert not e.has(theta, phi)
    return e


def test_angular_derivatives_equal_ground_truth():
    for l in range(7):
        for m in range(-l, l + 1):
            Y = H.spherical(l, m, theta, phi)
            truth = [sp.diff(Y, theta), sp.diff(Y, phi), sp.diff(Y, theta, 2),
                     sp.diff(Y, theta, phi), sp.diff(Y, phi, 2)]
            assert S.vanishes_on_sphere((S.sh_value(l, m) - _in_angle_symbols(Y)) / H.k(l, m))
            for name, scd, gt in zip(S.Angular._fields, S.angular_derivatives(l, m), truth):
                diff = sp.expand((scd - _in_angle_symbols(gt)) / H.k(l, m))
                assert S.vanishes_on_sphere(diff), (l, m, name)


# --- 3. derivatives of theta and phi ---------------------------------------------

def _flat(d):
    return list(d.theta) + list(d.phi) + [e for row in d.theta2 for e in row] + [e for row in d.phi2 for e in row]


def test_angle_derivatives_equal_atan2_diffs():
    raw = _flat(S.AngleDerivatives(
        tuple(sp.diff(S.theta_of_xyz, v) for v in H.XYZ),
        tuple(sp.diff(S.phi_of_xyz, v) for v in H.XYZ),
        tuple(tuple(sp.diff(S.theta_of_xyz, a, b) for b in H.XYZ) for a in H.XYZ),
        tuple(tuple(sp.diff(S.phi_of_xyz, a, b) for b in H.XYZ) for a in H.XYZ),
    ))
    closed, by_diff = _flat(S.angle_derivatives()), _flat(S.angle_derivatives_by_diff())
    points = list(OFF_SPHERE_POINTS) + [p.xyz for p in UNIT_POINTS]
    for xyz in points:
        at = dict(zip(H.XYZ, xyz))
        for i, (a, b, c) in enumerate(zip(closed, by_diff, raw)):
            ref = c.subs(at)
            assert sp.simplify(a.subs(at) - ref) == 0, (xyz, i)
            assert sp.simplify(b.subs(at) - ref) == 0, (xyz, i)
    # On the sphere the angle derivatives are the familiar ones in ct, st, cp, sp.
    for p in UNIT_POINTS:
        at = dict(zip(H.XYZ, p.xyz))
        d = S.angle_derivatives()
        expect_th = (p.cos_theta * p.cos_phi, p.cos_theta * p.sin_phi, -p.sin_theta)
        expect_ph = (-p.sin_phi / p.sin_theta, p.cos_phi / p.sin_theta, 0)
        assert [e.subs(at) for e in d.theta] == list(expect_th)
        assert [e.subs(at) for e in d.phi] == list(expect_ph)


# --- 4. Cartesian gradient and Hessian vs ground truth (exact) ---------------------

def test_cartesian_chain_rule_equals_ground_truth():
    for l in range(6):
        for m in range(-l, l + 1):
            G = H.zero_homogeneous_gradient(l, m)
            Hs = H.zero_homogeneous_hessian(l, m)
            for p in UNIT_POINTS:
                at = dict(zip(H.XYZ, p.xyz))
                grad, hess = S.cartesian_at(l, m, p)
                for a in range(3):
                    assert sp.expand(grad[a] - G[a].subs(at)) == 0, (l, m, p, a)
                    for b in range(3):
                        assert sp.expand(hess[a][b] - Hs[a][b].subs(at)) == 0, (l, m, p, a, b)


# --- 5. float64 evaluator ----------------------------------------------------------

LMAX_FLOAT = 8


def _ground_truth_mp(lmax, pts, dps=30):
    """Value, gradient, Hessian of Y(v/|v|) from harmonics, evaluated in mpmath."""
    n, L2 = len(pts), (lmax + 1) ** 2
    val, grad, hess = np.zeros((n, L2)), np.zeros((n, L2, 3)), np.zeros((n, L2, 3, 3))
    with mpmath.workdps(dps):
        mp_pts = [[mpmath.mpf(float(c)) for c in v] for v in pts]
        for l in range(lmax + 1):
            for m in range(-l, l + 1):
                i = sh_index(l, m)
                exprs = ([H.zero_homogeneous(l, m)] + list(H.zero_homogeneous_gradient(l, m))
                         + [e for row in H.zero_homogeneous_hessian(l, m) for e in row])
                f = sp.lambdify(H.XYZ, exprs, "mpmath")
                for j, v in enumerate(mp_pts):
                    out = [float(o) for o in f(*v)]
                    val[j, i] = out[0]
                    grad[j, i] = out[1:4]
                    hess[j, i] = np.reshape(out[4:], (3, 3))
    return val, grad, hess


def test_scd_evaluate_matches_ground_truth_away_from_poles():
    rng = np.random.default_rng(20250)
    v = rng.normal(size=(400, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v = v[np.abs(v[:, 2]) < 0.95][:8]  # away from the poles: sin(theta) > 0.31
    v[::3] *= 2.5  # and off the unit sphere: Y(v/|v|) is the extension
    got = S.scd_evaluate(LMAX_FLOAT, v, level=2)
    truth = _ground_truth_mp(LMAX_FLOAT, v)
    assert [g.shape for g in got] == [(8, 81), (8, 81, 3), (8, 81, 3, 3)]
    for g, t in zip(got, truth):
        assert np.all(np.isfinite(g))
        # relative to each harmonic's scale (entries that vanish have no relative error)
        scale = np.max(np.abs(t.reshape(t.shape[0], t.shape[1], -1)), axis=(0, 2))
        err = np.max(np.abs((g - t).reshape(t.shape[0], t.shape[1], -1)), axis=(0, 2))
        assert np.all(err <= 1e-12 * scale), np.max(err / scale)


def test_scd_evaluate_at_and_near_pole():
    # SCD divides by sin(theta) (Eqs. 27, 31) and the chain rule by rho = sqrt(x^2+y^2).
    # At the exact north pole sin(theta) = 0: the values are right, but every gradient and
    # Hessian entry is nan, even for m = 0 (0 * ct/st = 0 * inf in floats) and l = 0.
    pole = [[0.0, 0.0, 1.0]]
    with np.errstate(divide="ignore", invalid="ignore"):
        val, grad, hess = S.scd_evaluate(4, pole, level=2)
    assert np.allclose(val, _ground_truth_mp(4, pole)[0], rtol=0, atol=1e-15)
    assert not np.isfinite(grad).any()
    assert not np.isfinite(hess).any()
    # At the south pole atan2 gives theta = pi, whose float sine is 1.2e-16, not 0: the
    # x, y derivatives are still nan (0/0 in d theta / dx), only the z ones survive.
    with np.errstate(divide="ignore", invalid="ignore"):
        _, grad, hess = S.scd_evaluate(4, [[0.0, 0.0, -1.0]], level=2)
    assert not np.isfinite(grad[..., :2]).any() and np.isfinite(grad[..., 2]).all()
    # Near the pole the Hessian loses accuracy like 1/theta (cancelling ct^2/st^2 terms),
    # the values and gradient do not.
    th = 1e-6
    v = np.array([[0.6 * np.sin(th), 0.8 * np.sin(th), np.cos(th)]])
    err = [np.max(np.abs(g - t)) / np.max(np.abs(t)) for g, t in
           zip(S.scd_evaluate(4, v, level=2), _ground_truth_mp(4, v))]
    assert err[0] < 1e-14 and err[1] < 1e-14
    assert err[2] > 1e-11
