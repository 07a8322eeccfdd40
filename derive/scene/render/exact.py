"""The physically exact unshadowed shading of spherical lights, without SH truncation.

What the SH reference image approximates with L bands (:mod:`.render`'s shading), here exact:

    radiance_c = albedo_c / pi  sum_j radiance_jc  int_cap_j max(n . w, 0) dw
               + specular_c     sum_j radiance_jc  int_cap_j (e+1)/(2 pi) max(r . w, 0)^e dw,

cap_j the cone of directions from the receiver point to light j (half-angle a_j, sin a_j =
r_j / d_j); lights add and do not occlude one another, as in the lighting.

* Diffuse: the clamped-cosine integral over a cap is analytic, also where the horizon cuts the
  cap (Snyder 1996, "Area light sources for real-time graphics"; the form of Lagarde & de
  Rousiers 2014): with s = sin^2 a and t the angle between n and the cap's axis,
  pi s cos t when cos^2 t > s (the cap wholly above or wholly below the horizon, clamped at
  0), and otherwise

      (cos t acos(y) - x sin t sqrt(1 - y^2)) s + atan(sin t sqrt(1 - y^2) / x),
      x = sqrt(1/s - 1),  y = -x cos t / sin t.

  ``tests/test_scene_exact.py`` checks it against quadrature over the cap.
* Glossy: Gauss-Legendre in the cosine from the cap's axis times the trapezoid rule in the
  azimuth (exact for the azimuthal Fourier modes up to its node count), CAP_NODES each.
"""
from __future__ import annotations

import numpy as np

from ..grid.lighting import Lights

CAP_NODES = (24, 48)          # (polar Gauss-Legendre nodes, azimuth nodes) of the glossy quadrature
GLOSSY_PAIRS = 2048           # (pixel, light) pairs whose quadrature nodes are held at once (~60 MB)


def clamped_cosine_over_cap(cos_t: np.ndarray, sin2_a: np.ndarray) -> np.ndarray:
    """int over the cap of max(n . w, 0) dw, for caps of sin^2(half-angle) ``sin2_a`` whose axis
    makes cos_t with n (arrays of one shape)."""
    cos_t = np.clip(cos_t, -1.0, 1.0)
    sin2_a = np.asarray(sin2_a, float)
    out = np.pi * sin2_a * np.maximum(cos_t, 0.0)
    cut = cos_t * cos_t <= sin2_a                        # the horizon passes through the cap
    if cut.any():
        c, s = cos_t[cut], sin2_a[cut]
        sin_t = np.sqrt(np.maximum(1.0 - c * c, 0.0))
        x = np.sqrt(np.maximum(1.0 / s - 1.0, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.clip(-x * c / sin_t, -1.0, 1.0)
            root = sin_t * np.sqrt(1.0 - y * y)
            cut_value = (c * np.arccos(y) - x * root) * s + np.arctan2(root, x)
        out[cut] = np.maximum(np.where(sin_t > 0, cut_value, np.pi * s * np.maximum(c, 0.0)), 0.0)
    return out


def _cap_quadrature(axis: np.ndarray, sin2_a: np.ndarray, nodes=CAP_NODES):
    """Directions (P, Q, 3) and weights (P, Q) of a quadrature over each cap (axis (P, 3) unit)."""
    k, m = nodes
    cos_a = np.sqrt(1.0 - sin2_a)
    x, w = np.polynomial.legendre.leggauss(k)                  # on [-1, 1]
    u = cos_a[:, None] + (1 - cos_a[:, None]) * (x[None, :] + 1) / 2     # cos of the polar angle, (P, k)
    wu = (1 - cos_a[:, None]) / 2 * w[None, :]
    phi = 2 * np.pi * (np.arange(m) + 0.5) / m
    # a frame (e1, e2, axis) per cap
    helper = np.where(np.abs(axis[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(helper, axis)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axis, e1)
    sin_u = np.sqrt(np.maximum(1 - u * u, 0.0))
    dirs = (u[:, :, None, None] * axis[:, None, None, :]
            + (sin_u[:, :, None] * np.cos(phi)[None, None, :])[..., None] * e1[:, None, None, :]
            + (sin_u[:, :, None] * np.sin(phi)[None, None, :])[..., None] * e2[:, None, None, :])
    weights = np.repeat(wu[:, :, None] * (2 * np.pi / m), m, axis=2)
    return dirs.reshape(len(axis), -1, 3), weights.reshape(len(axis), -1)


def phong_over_cap(r: np.ndarray, axis: np.ndarray, sin2_a: np.ndarray, exponent: float,
                   nodes=CAP_NODES) -> np.ndarray:
    """int over each cap of (e+1)/(2 pi) max(r . w, 0)^e dw (r, axis (P, 3) unit)."""
    dirs, weights = _cap_quadrature(axis, sin2_a, nodes)
    cos = np.maximum(np.einsum("pqj,pj->pq", dirs, r), 0.0)
    return (exponent + 1) / (2 * np.pi) * np.einsum("pq,pq->p", cos ** exponent, weights)


def unshadowed_radiance(scene, hits, rows: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
    """Exact outgoing radiance (len(rows), 3) at the shaded pixels ``rows`` of ``hits``."""
    lights = Lights.from_scene(scene.lights)
    centers, radii, radiance = lights.centers, lights.radii, lights.radiance
    out = np.zeros((len(rows), 3))
    receiver = hits.receiver[rows]
    for k, rec in enumerate(scene.receivers):
        sel = rows[receiver == k]
        where = np.flatnonzero(receiver == k)
        if not len(sel):
            continue
        albedo, specular = np.asarray(rec.material.albedo), np.asarray(rec.material.specular)
        step = max(1, chunk // len(centers))
        for first in range(0, len(sel), step):
            px, at = sel[first:first + step], where[first:first + step]
            u = centers[None, :, :] - hits.position[px][:, None, :]            # (P, N, 3)
            d2 = np.einsum("pnj,pnj->pn", u, u)
            axis = u / np.sqrt(d2)[..., None]
            sin2_a = np.minimum(radii[None, :] ** 2 / d2, 1.0)
            cos_t = np.einsum("pnj,pj->pn", axis, hits.normal[px])
            diffuse = clamped_cosine_over_cap(cos_t, sin2_a) @ radiance / np.pi       # (P, 3)
            out[at] += albedo[None, :] * diffuse
            if rec.material.glossy:
                p, n = axis.shape[:2]
                refl = np.repeat(hits.reflected[px], n, axis=0)
                flat_axis, flat_sin2 = axis.reshape(-1, 3), sin2_a.reshape(-1)
                lobe = np.empty(p * n)
                for a in range(0, p * n, GLOSSY_PAIRS):       # the nodes of GLOSSY_PAIRS pairs at a time
                    b = a + GLOSSY_PAIRS
                    lobe[a:b] = phong_over_cap(refl[a:b], flat_axis[a:b], flat_sin2[a:b], rec.material.exponent)
                out[at] += specular[None, :] * (lobe.reshape(p, n) @ radiance)
    return out
