"""The exact unshadowed shading (derive.scene.render.exact) and the SH truncation error it measures:
the analytic clamped-cosine integral over a cap against quadrature (cut by the horizon or not),
the glossy quadrature against the closed form of a cap centred on the lobe, and the reference's
error against it falling as the bands grow."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive.scene.render import exact
from derive.scene.run import simulate
from test_scene_planner import DIFFUSE, ONE_LIGHT, tiny

GLOSSY = "{ albedo = [0.5, 0.5, 0.5], specular = [0.3, 0.3, 0.3], exponent = 8 }"


def _caps(n, seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis, rng.uniform(1e-4, 0.9, n)


def test_the_clamped_cosine_over_a_cap_is_the_quadrature_also_where_the_horizon_cuts_it():
    axis, sin2 = _caps(80, 1)
    normal = np.array([0.0, 0.0, 1.0])
    cos_t = axis @ normal
    def quadrature(nodes):
        dirs, weights = exact._cap_quadrature(axis, sin2, nodes)
        return np.einsum("pq,pq->p", np.maximum(dirs @ normal, 0.0), weights)
    coarse, fine = quadrature((100, 200)), quadrature((300, 600))
    analytic = exact.clamped_cosine_over_cap(cos_t, sin2)
    cut = cos_t ** 2 <= sin2
    assert 10 < cut.sum() < 70
    # where the horizon cuts the cap the quadrature converges slowly (the kink of max(cos, 0)), to the formula
    err_coarse, err_fine = np.abs(analytic - coarse)[cut], np.abs(analytic - fine)[cut]
    assert err_fine.max() < 2e-6 and err_fine.max() < err_coarse.max() / 4
    np.testing.assert_allclose(analytic[~cut], fine[~cut], rtol=1e-12, atol=1e-15)
    # wholly below the horizon: nothing; wholly above: pi sin^2 a cos t
    np.testing.assert_array_equal(exact.clamped_cosine_over_cap(np.array([-0.9]), np.array([0.1])), [0.0])
    np.testing.assert_allclose(exact.clamped_cosine_over_cap(np.array([0.9]), np.array([0.1])), np.pi * 0.1 * 0.9)
    # continuous where the horizon starts to cut the cap (cos^2 t = s)
    s = np.full(2, 0.25)
    edge = exact.clamped_cosine_over_cap(np.array([0.5 + 1e-9, 0.5 - 1e-9]), s)
    assert abs(edge[0] - edge[1]) < 1e-8


@pytest.mark.parametrize("exponent", [1.0, 8.0, 40.0])
def test_the_glossy_quadrature_is_exact_for_a_cap_centred_on_the_lobe(exponent):
    axis, sin2 = _caps(20, 2)
    got = exact.phong_over_cap(axis, axis, sin2, exponent)
    cos_a = np.sqrt(1 - sin2)
    # (e+1)/(2 pi) * 2 pi * int_{cos a}^1 u^e du
    np.testing.assert_allclose(got, 1 - cos_a ** (exponent + 1), rtol=1e-12)


def test_the_glossy_quadrature_converges_off_centre():
    axis, sin2 = _caps(40, 3)
    rng = np.random.default_rng(4)
    r = rng.normal(size=(40, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    for exponent in (1.0, 16.0):
        fine = exact.phong_over_cap(r, axis, sin2, exponent, (200, 400))
        assert np.abs(exact.phong_over_cap(r, axis, sin2, exponent) - fine).max() < 1e-4


@pytest.mark.parametrize("material", [DIFFUSE, GLOSSY], ids=["diffuse", "glossy"])
def test_the_truncation_error_falls_as_the_bands_grow(material):
    scene = tiny(mode="uniform", lights=ONE_LIGHT, material=material)
    errors = []
    for bands in (3, 6, 12):
        s = dataclasses.replace(scene, sh=dataclasses.replace(scene.sh, bands=bands))
        t = simulate.run(s).truncation
        assert t.bands == bands and t.pixels > 100
        errors.append(t.rmse_linear)
    assert errors[0] > errors[1] > errors[2] > 0
    assert simulate.run(scene).to_dict()["truncation"]["psnr"] > 20
