"""How a grid cell turns its 8 corners' SH coefficients (and their gradients) into a value inside.

Three schemes, by name (``grid.interpolation`` in a scene file):

* ``trilinear``: the corners' values only, w_v(t) = prod_a (t_a or 1 - t_a). Error O(h^2).
* ``taylor_blend`` (the default, what the grids have always done): the trilinear blend of the
  corners' first-order Taylor expansions, sum_v w_v(t) [L_v + grad L_v . (p - v)]. Still O(h^2):
  for a quadratic field its leading error is plain trilinear's with the opposite sign (see
  :mod:`derive.scene.grid`).
* ``hermite``: tricubic Hermite, the tensor product of the 1-D cubic Hermite bases
  h00 = 2t^3 - 3t^2 + 1, h10 = t^3 - 2t^2 + t, h01 = 3t^2 - 2t^3, h11 = t^3 - t^2, which
  reproduce a cubic from its end values and slopes. The tensor product also wants the mixed
  derivatives at the corners; the grid stores only values and gradients, so each twist is
  estimated from the gradients on the face that holds it,

      f_xy(v) = 1/2 [ (f_x(v + e_y) - f_x(v)) / h_y  +  (f_y(v + e_x) - f_y(v)) / h_x ]

  (differences from the low to the high side of the face, the same for its four corners), and
  f_xyz is taken as 0. On a face of the cell the interpolant depends only on the face's corners
  (the other bases and their slopes vanish there), so two cells of one size that share a face
  agree on it: the interpolant is continuous across them. The twist estimates are O(h) accurate
  and their bases are O(h^2), so the error is O(h^3) (measured: ``shh interpolation-order``).

All three take the corners in the order of :data:`CORNERS` (x fastest), the grid's order.
"""
from __future__ import annotations

import numpy as np

SCHEMES = ("taylor_blend", "trilinear", "hermite")
DEFAULT = "taylor_blend"

# the 8 corners of a cell, corner k = i + 2 j + 4 l (x fastest): its bit on each axis
CORNERS = np.array([[k & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], np.int64)


def check_scheme(scheme: str) -> str:
    if scheme not in SCHEMES:
        raise ValueError(f"interpolation must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    return scheme


def _linear_weights(t: np.ndarray) -> np.ndarray:
    """(P, 8): prod_a (t_a or 1 - t_a) per corner."""
    return np.prod(np.where(CORNERS[None] == 1, t[:, None, :], 1.0 - t[:, None, :]), axis=2)


def trilinear(t, values) -> np.ndarray:
    """``t`` (P, 3) in [0, 1]^3; ``values`` (P, 8, ...): the blend of the corner values."""
    w = _linear_weights(t)
    return np.einsum("pk,pk...->p...", w, values)


def taylor_blend(t, h, values, gradients) -> np.ndarray:
    """The trilinear blend of the corners' first-order Taylor expansions; ``gradients`` (P, 8, ..., 3)."""
    w = _linear_weights(t)
    offset = (t[:, None, :] - CORNERS[None]) * h[:, None, :]                 # p - v, (P, 8, 3)
    taylor = values + np.einsum("pk...a,pka->pk...", gradients, offset)
    return np.einsum("pk,pk...->p...", w, taylor)


def _hermite_bases(t: np.ndarray):
    """(value bases, slope bases), each (P, 2 ends, 3 axes): h00/h01 and h10/h11 at t."""
    t2, t3 = t * t, t * t * t
    value = np.stack([2 * t3 - 3 * t2 + 1, 3 * t2 - 2 * t3], axis=1)
    slope = np.stack([t3 - 2 * t2 + t, t3 - t2], axis=1)
    return value, slope


def twists(h, gradients) -> np.ndarray:
    """(P, 8, ..., 3) estimated mixed derivatives at the corners: [f_yz, f_xz, f_xy] (the one
    missing axis names the pair), each from the gradients on the face that holds it."""
    g = gradients.reshape(gradients.shape[:1] + (2, 2, 2) + gradients.shape[2:])   # (P, l, j, i, ..., 3)
    extra = (1,) * (gradients.ndim - 3)
    hx, hy, hz = (h[:, a].reshape((-1, 1, 1, 1) + extra) for a in range(3))
    # difference along an axis (low to high side), the same for both ends: axes of g are l=1, j=2, i=3
    d_along = lambda comp, axis, step: np.repeat(np.diff(g[..., comp], axis=axis), 2, axis=axis) / step
    f_xy = 0.5 * (d_along(0, 2, hy) + d_along(1, 3, hx))
    f_xz = 0.5 * (d_along(0, 1, hz) + d_along(2, 3, hx))
    f_yz = 0.5 * (d_along(1, 1, hz) + d_along(2, 2, hy))
    return np.stack([f_yz, f_xz, f_xy], axis=-1).reshape(gradients.shape)


def hermite(t, h, values, gradients) -> np.ndarray:
    """Tricubic Hermite from corner values and gradients (twists estimated, f_xyz = 0)."""
    value_b, slope_b = _hermite_bases(t)
    twist = twists(h, gradients)
    out = 0.0
    for k, (i, j, l) in enumerate(CORNERS):
        vx, vy, vz = value_b[:, i, 0], value_b[:, j, 1], value_b[:, l, 2]
        sx, sy, sz = slope_b[:, i, 0] * h[:, 0], slope_b[:, j, 1] * h[:, 1], slope_b[:, l, 2] * h[:, 2]
        weights = np.stack([vx * vy * vz,                                   # f
                            sx * vy * vz, vx * sy * vz, vx * vy * sz,        # f_x, f_y, f_z
                            vx * sy * sz, sx * vy * sz, sx * sy * vz],       # f_yz, f_xz, f_xy
                           axis=1)                                          # (P, 7)
        data = np.concatenate([values[:, k, ..., None], gradients[:, k], twist[:, k]], axis=-1)
        out = out + np.einsum("pd,p...d->p...", weights, data)
    return out


def interpolate(scheme: str, t, h, values, gradients=None) -> np.ndarray:
    """The interpolant of ``scheme`` at local coordinates ``t`` (P, 3) of cells of size ``h`` (P, 3)
    with corner ``values`` (P, 8, ...) and ``gradients`` (P, 8, ..., 3)."""
    if check_scheme(scheme) == "trilinear":
        return trilinear(t, values)
    return (taylor_blend if scheme == "taylor_blend" else hermite)(t, h, values, gradients)
