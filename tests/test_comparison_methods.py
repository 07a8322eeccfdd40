"""The comparison paths of Fig. 2 run and are right: SCD (C++ to L = 8, Python at every L to 8 and
16, away from the poles, where it divides by sin theta) and the closed form (C++ and Python, L to 8)."""
import numpy as np
import pytest
import shh_kernels
import shh_kernels.closed_form as closed_form
import shh_kernels.scd as scd

import support as S
from derive.codegen.methods import METHODS

LIMIT = {name: METHODS[name].max_bands for name in ("scd", "closed_form")}
# C++ SCD kernels compile about twice as slowly as SSH ones (55 s for L = 16): the C++ test covers
# L <= 8; the NumPy test, printed from the same specs, covers L <= 8 and 16, and `shh bench`
# scores the C++ SCD kernels at L = 16 against the 50-digit reference (paper_checks/bench.md).
CPP_BANDS = {"scd": list(range(1, 9)), "closed_form": list(range(1, 9))}


def directions(method, precision="double"):
    xyz = S.all_directions()
    if precision == "float":
        xyz = S.unit(xyz.astype(np.float32).astype(np.float64))
    # SCD only where sin(theta) >= 0.05: its error grows like 1/sin(theta) toward the poles
    return S.away_from_poles(xyz, 0.05) if method == "scd" else xyz


def scd_tolerance_factor(method):
    """SCD's chain rule carries 1/sin(theta): at sin(theta) >= 0.05 a factor <= 20 on the gradient
    bound and 400 on the Hessian's, on top of the SSH bound; the closed form gets the SSH bound."""
    return {"scd": (1, 20, 400), "closed_form": (1, 1, 1)}[method]


@pytest.mark.parametrize("method", ["scd", "closed_form"])
def test_python_comparison_kernels(method):
    mod = {"scd": scd, "closed_form": closed_form}[method]
    xyz = directions(method)
    # every L to 8 and the largest: a NumPy kernel prints its degree blocks one after the other, the
    # same text at every L, so the largest runs every block of those between
    for bands in sorted({*range(1, min(8, LIMIT[method]) + 1), LIMIT[method]}):
        ref = S.reference_for(xyz, bands)
        got = mod.sh_hessian(xyz, bands)
        for kind, g, r, f in zip(S.LEVELS, got, ref, scd_tolerance_factor(method)):
            S.assert_close(kind, g / f, r / f, "double", bands, what=f"{method} NumPy")


@pytest.mark.parametrize("method", ["scd", "closed_form"])
def test_cpp_comparison_kernels(method):
    libs = S.build_all(CPP_BANDS[method], method=method)
    for precision in ("double", "float"):
        xyz = directions(method, precision)
        for bands, path in libs.items():
            kernels = S.CppKernels(path)
            ref = S.reference_for(xyz, bands)
            for level in S.LEVELS:
                got = kernels(bands, level, xyz, precision)
                for kind, g, r, f in zip(S.LEVELS, got, ref, scd_tolerance_factor(method)):
                    S.assert_close(kind, g / f, r / f, precision, bands, what=f"{method} C++ {level}-level")


def test_scd_fails_at_the_pole_and_ssh_does_not():
    """SCD divides by sin(theta): at the pole its derivatives are not finite. This is the
    method's known weakness, shown, not hidden; the SSH kernels are exact there."""
    pole = np.array([[0.0, 0.0, 1.0]])
    with np.errstate(divide="ignore", invalid="ignore"):
        _, g, h = scd.sh_hessian(pole, 3)
    assert not np.isfinite(g).all() and not np.isfinite(h).all()
    y2, g2, h2 = shh_kernels.sh_hessian(pole, 3)
    assert np.isfinite(y2).all() and np.isfinite(g2).all() and np.isfinite(h2).all()


def test_scd_angle_derivatives_on_the_sphere_are_eqs_36_37():
    """The angle form that the SCD kernels print equals derive.scd's closed forms (checked there
    against sympy.diff of atan2) at exact rational points of the unit sphere."""
    import sympy as sp

    from derive import scd as scd_core
    from derive.codegen.methods import scd as scd_method
    from derive.points import UNIT_POINTS

    mine = scd_method.angle_derivatives_on_sphere()
    d = scd_core.angle_derivatives()
    theirs = (d.theta, d.phi, d.theta2, d.phi2)
    flat = lambda t: [e for row in t for e in (row if isinstance(row, tuple) else (row,))]
    for p in UNIT_POINTS:
        angles = {scd_method.st: p.sin_theta, scd_method.inv_st: 1 / p.sin_theta, scd_method.cp: p.cos_phi,
                  scd_method.sp_: p.sin_phi, scd_method.ct: p.cos_theta}
        cart = dict(zip((scd_core.x, scd_core.y, scd_core.z), p.xyz))
        for a, b in zip(mine, theirs):
            for e_mine, e_theirs in zip(flat(a), flat(b)):
                assert sp.simplify(sp.sympify(e_mine).xreplace(angles) - sp.sympify(e_theirs).xreplace(cart)) == 0
