"""Independent implementations: scipy (values) and sphericart (values, gradients, Hessians).

Conventions, written out: scipy's sph_harm_y(l, m, theta, phi) is the complex SH with the
Condon-Shortley phase, so Y_l^m = sqrt2 Re (m > 0), Re (m = 0), sqrt2 Im of m = |m| (m < 0).
sphericart's real SH omit the Condon-Shortley phase: Y_sphericart = (-1)^|m| Y_ours; its
arrays are (N, L*L), (N, 3, L*L), (N, 3, 3, L*L) with the same index i = l(l+1)+m."""
import numpy as np
import pytest
import scipy.special
import shh_kernels

import support as S

sphericart = pytest.importorskip("sphericart")


def cs_sign(bands):
    m = np.concatenate([np.arange(-l, l + 1) for l in range(bands)])
    return (-1.0) ** np.abs(m)


@pytest.mark.parametrize("bands", [1, 2, 5, 9, 16])
def test_values_against_scipy(bands):
    xyz = S.random_directions(40, seed=3)
    theta, phi = np.arccos(np.clip(xyz[:, 2], -1, 1)), np.arctan2(xyz[:, 1], xyz[:, 0])
    want = np.empty((len(xyz), bands * bands))
    for l in range(bands):
        for m in range(-l, l + 1):
            c = scipy.special.sph_harm_y(l, abs(m), theta, phi)
            want[:, l * (l + 1) + m] = np.sqrt(2) * (c.real if m > 0 else c.imag) if m else c.real
    S.assert_close("value", shh_kernels.sh(xyz, bands), want, "double", bands, what="scipy")


@pytest.mark.parametrize("bands", [1, 2, 4, 8, 12, 16])
def test_values_gradients_hessians_against_sphericart(bands):
    xyz = S.random_directions(40, seed=5)
    calc = sphericart.SphericalHarmonics(bands - 1)
    v, g, h = calc.compute_with_hessians(xyz)
    sign = cs_sign(bands)
    y, gy, hy = shh_kernels.sh_hessian(xyz, bands)
    S.assert_close("value", y * sign, v, "double", bands, what="sphericart")
    S.assert_close("grad", gy * sign[None, :, None], np.moveaxis(g, 1, 2), "double", bands, what="sphericart")
    S.assert_close("hessian", hy * sign[None, :, None, None], np.moveaxis(h, (1, 2), (2, 3)), "double", bands,
                   what="sphericart")


def test_no_condon_shortley_generation_equals_sphericart(tmp_path):
    """Kernels generated with --no-condon-shortley match sphericart without any sign conversion."""
    from derive.codegen.emit import render_all, write_all
    from derive.codegen.options import GenerateOptions
    import importlib.util
    write_all(render_all(GenerateOptions(bands=(5,), backends=("python",), condon_shortley=False)), tmp_path)
    spec = importlib.util.spec_from_file_location("nocs_l05", tmp_path / "python" / "shh_kernels" / "l05.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    xyz = S.random_directions(10, seed=9)
    out = tuple(np.empty((10, 25) + s) for s in [(), (3,), (3, 3)])
    mod.sh_hessian(xyz[:, 0], xyz[:, 1], xyz[:, 2], shh_kernels._Store(*out))
    v, g, h = sphericart.SphericalHarmonics(4).compute_with_hessians(xyz)
    S.assert_close("value", out[0], v, "double", 5, what="no-CS")
    S.assert_close("hessian", out[2], np.moveaxis(h, (1, 2), (2, 3)), "double", 5, what="no-CS")
