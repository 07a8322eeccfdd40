"""How a grid cell turns its 8 corners' SH coefficients (and their gradients) into a value inside.

Three schemes, by name (``grid.interpolation`` in a scene file; registered, with what each needs of
a grid, in :mod:`derive.scene.grid.strategies`):

* ``trilinear``: the corners' values only, w_v(t) = prod_a (t_a or 1 - t_a). Error O(h^2).
* ``taylor_blend`` (the default, what the grids have always done): the trilinear blend of the
  corners' first-order Taylor expansions, sum_v w_v(t) [L_v + grad L_v . (p - v)]. Still O(h^2):
  for a quadratic field its leading error is plain trilinear's with the opposite sign (see
  :mod:`derive.scene.grid.grid`).
* ``hermite``: tricubic Hermite, the tensor product of the 1-D cubic Hermite bases
  h00 = 2t^3 - 3t^2 + 1, h10 = t^3 - 2t^2 + t, h01 = 3t^2 - 2t^3, h11 = t^3 - t^2, which
  reproduce a cubic from its end values and slopes. The tensor product also wants the mixed
  derivatives at the corners (the twists f_yz, f_xz, f_xy and f_xyz). Two sources:

  - a grid built with Hessians (the adaptive grid) stores each vertex's exact twists, and
    f_xyz is estimated per cell from them (:func:`triple_derivative`). Error O(h^4).
  - a gradient-only grid (the uniform grid) estimates each twist from the gradients on the
    face that holds it,

        f_xy(v) = 1/2 [ (f_x(v + e_y) - f_x(v)) / h_y  +  (f_y(v + e_x) - f_y(v)) / h_x ]

    (differences from the low to the high side of the face, the same for its four corners),
    and takes f_xyz as 0. The twist estimates are O(h) accurate and their bases are O(h^2), so
    the error is O(h^3).

  On a face of the cell the interpolant depends only on the face's corners (the other bases and
  their slopes vanish there, f_xyz's on every face), so two cells of one size that share a face
  agree on it: the interpolant is continuous across them. Across cells of different depth the
  grid makes it continuous by constraining the hanging vertices
  (:func:`derive.scene.grid.grid.constrain_hanging_vertices`). Orders measured by
  ``shh interpolation-order``.

All three take the corners in the order of :data:`CORNERS` (x fastest), the grid's order.
"""
from __future__ import annotations

import numpy as np

# the 8 corners of a cell, corner k = i + 2 j + 4 l (x fastest): its bit on each axis
CORNERS = np.array([[k & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], np.int64)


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


# The 1-D cubic Hermite bases at ends 0 and 1 and their derivatives in t: value bases h00, h01,
# slope bases h10, h11 (the slope bases are scaled by the cell size where used).
def _value_bases(t):
    t2 = t * t
    return np.stack([2 * t2 * t - 3 * t2 + 1, 3 * t2 - 2 * t2 * t], axis=1)


def _value_bases_dt(t):
    return np.stack([6 * t * t - 6 * t, 6 * t - 6 * t * t], axis=1)


def _slope_bases(t):
    t2 = t * t
    return np.stack([t2 * t - 2 * t2 + t, t2 * t - t2], axis=1)


def _slope_bases_dt(t):
    return np.stack([3 * t * t - 4 * t + 1, 3 * t * t - 2 * t], axis=1)


# A corner's Hermite data, in the order of the last axis of the arrays below: which derivative
# (0 or 1 per axis) each datum is. f, f_x, f_y, f_z, f_yz, f_xz, f_xy, f_xyz.
DATA = ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 1, 1), (1, 0, 1), (1, 1, 0), (1, 1, 1))
# The derivatives of the interpolant that :func:`hermite_jet` returns, the same order: a hanging
# vertex takes all of them (see :mod:`derive.scene.grid.grid`, ``constrain_hanging_vertices``).
JET = DATA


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


def hessian_twists(hessians) -> np.ndarray:
    """(..., 3) the twists [f_yz, f_xz, f_xy] of full Hessians (..., 3, 3)."""
    return np.stack([hessians[..., 1, 2], hessians[..., 0, 2], hessians[..., 0, 1]], axis=-1)


def triple_derivative(h, corner_twists) -> np.ndarray:
    """(P, ...) the cell's estimate of f_xyz from its corners' twists (P, 8, ..., 3): the mean of
    d/dx f_yz, d/dy f_xz and d/dz f_xy, each averaged over the cell's four edges along that axis.
    One number per cell: f_xyz's basis vanishes on every face, so a per-cell value keeps the
    interpolant continuous."""
    w = corner_twists.reshape(corner_twists.shape[:1] + (2, 2, 2) + corner_twists.shape[2:])   # (P, l, j, i, ..., 3)
    extra = (1,) * (corner_twists.ndim - 3)
    hx, hy, hz = (h[:, a].reshape((-1,) + extra) for a in range(3))
    d_x = (w[:, :, :, 1, ..., 0] - w[:, :, :, 0, ..., 0]).mean(axis=(1, 2)) / hx
    d_y = (w[:, :, 1, :, ..., 1] - w[:, :, 0, :, ..., 1]).mean(axis=(1, 2)) / hy
    d_z = (w[:, 1, :, :, ..., 2] - w[:, 0, :, :, ..., 2]).mean(axis=(1, 2)) / hz
    return (d_x + d_y + d_z) / 3.0


def _axis_bases(t, h) -> np.ndarray:
    """(P, 3 axes, 2 derivative orders, 2 ends, 2 kinds): each axis's 1-D Hermite bases, kind 0
    the value bases and kind 1 the slope bases (times h: they multiply a derivative), order 1
    their d/dx (d/dt over h)."""
    value, slope = _value_bases(t), _slope_bases(t) * h[:, None, :]           # (P, 2 ends, 3 axes)
    value_dx, slope_dx = _value_bases_dt(t) / h[:, None, :], _slope_bases_dt(t)
    out = np.stack([np.stack([value, slope], -1), np.stack([value_dx, slope_dx], -1)], 1)   # (P, 2, 2, 3, 2)
    return out.transpose(0, 3, 1, 2, 4)


_DATA_BITS = np.array(DATA)


def _weights(t, h, derivatives) -> np.ndarray:
    """(P, len(derivatives), 8 corners, 8 data): the tensor-product weight of each corner's datum
    (:data:`DATA` order) in each derivative of the interpolant."""
    b = _axis_bases(t, h)
    wanted = np.array(derivatives)                                             # (W, 3)
    p = np.arange(len(t))[:, None, None, None]
    w = 1.0
    for axis in range(3):
        w = w * b[p, axis, wanted[None, :, None, None, axis], CORNERS[None, None, :, None, axis],
                  _DATA_BITS[None, None, None, :, axis]]
    return w


def hermite_jet(t, h, values, gradients, corner_twists=None, derivatives=JET) -> np.ndarray:
    """(P, ..., len(derivatives)): the tricubic Hermite interpolant and the ``derivatives`` of it
    (entries of :data:`JET`, in x, y, z) at local coordinates ``t`` (P, 3) of cells of size ``h``.

    Each corner's data are in the order of :data:`DATA`. Without ``corner_twists`` (a
    gradient-only grid) the twists are estimated per cell (:func:`twists`) and f_xyz is 0; with
    them (the grid stored them from its Hessians) f_xyz is estimated per cell from them."""
    w = _weights(t, h, derivatives)                                            # (P, W, 8, 8)
    estimated = corner_twists is None
    if estimated:
        corner_twists = twists(h, gradients)
    n, tail = len(t), values.shape[2:]

    def apply(weights, data):        # (P, W, 8, k) x (P, 8, ..., k) -> (P, W, ...) as one batched matmul
        k = weights.shape[-1]
        flat = np.moveaxis(data.reshape(n, 8, -1, k), -1, 2).reshape(n, 8 * k, -1)
        return np.matmul(weights.reshape(n, len(derivatives), 8 * k), flat)
    out = apply(w[..., :1], values[..., None]) + apply(w[..., 1:4], gradients) + apply(w[..., 4:7], corner_twists)
    if not estimated:
        out += w[..., 7].sum(axis=2)[:, :, None] * triple_derivative(h, corner_twists).reshape(n, 1, -1)
    return np.moveaxis(out.reshape((n, len(derivatives)) + tail), 1, -1)


def hermite(t, h, values, gradients, corner_twists=None) -> np.ndarray:
    """Tricubic Hermite from corner values and gradients (and twists where the grid stored them)."""
    return hermite_jet(t, h, values, gradients, corner_twists, derivatives=JET[:1])[..., 0]
