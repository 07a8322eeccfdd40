# shh_kernels.lighting: SH lighting of spherical lights with RGB radiance, vectorised over pairs (NumPy).
#
# The per-pair arithmetic is generated (lighting/lNN.py, from derive.codegen.lighting); this file drives it.
"""SH lighting of spherical lights with RGB radiance, summed over lights, with its gradient and
Hessian in the receiver: the NumPy form of the C++ ``shh::light_sum`` (shh_lighting.hpp), the same
inputs, rules and outputs.

    values, grads, hess, bad, first_bad = light_sum(points, centers, radii, radiance, bands, "hessian")

Per light (centre y, radius r) seen from a point x, u = y - x, d = |u| > r, w = u/d, rho = r^2/d^2,
alpha = sqrt(1 - rho): L_l^m(x) = c_l Ltilde_l(alpha) Y_l^m(w) (supplement Eqs. 1-3), summed over the
lights weighted by their RGB radiance; by level its gradient and Hessian in x.  The per-pair kernels
(``lNN.py``) are generated from derive.spherical_light's derivation; this module forms their inputs
without cancellation (d^2 - r^2 near the surface by error-free transformations, as the C++ does) and
sums the pairs.

Guard shells (``clearance``, per light; ``support``, per point; ``floor``): a pair closer than
R = min(clearance_j, max(floor r, support_p)) takes the light as seen from distance R in the actual
direction, f_l(R) Y_l^m(w(x)) (the zonal factor frozen), with that field's derivatives; a point at
the centre takes the direction +z.  Without shells, a pair with the point inside or on the light is
left out and counted (``bad``; ``first_bad`` = p * n_lights + j of the first, or -1).
"""
from __future__ import annotations

import importlib
import pkgutil

import numpy as np

FORMS = ("full", "packed", "diagonal")
"""Hessians per coefficient: full (3, 3), packed (6: xx xy xz yy yz zz) or diagonal (3: xx yy zz)."""
LEVELS = ("value", "grad", "hessian")
PACKED = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
BANDS = tuple(sorted(int(m.name[1:]) for m in pkgutil.iter_modules(__path__) if m.name[:1] == "l"))
"""The band counts whose kernels are here (modules l01 .. l16)."""
_KERNEL = {"value": "light", "grad": "light_grad", "hessian": "light_hessian"}
_SPLIT = 134217729.0   # 2^27 + 1: Veltkamp's split of a double into two halves that multiply exactly


def _two_product_error(a, b):
    """a*b - fl(a*b) exactly (Dekker's TwoProduct; NumPy has no fused multiply-add)."""
    def split(v):
        c = _SPLIT * v
        hi = c - (c - v)
        return hi, v - hi
    ah, al = split(a)
    bh, bl = split(b)
    return ((ah * bh - a * b) + ah * bl + al * bh) + al * bl


def gap_squared(x, y, r):
    """|y - x|^2 - r^2 without cancellation near the surface: every difference, square and partial sum
    split into its rounded value and its exact error (TwoSum, TwoProduct), the errors summed at the end
    (Ogita, Rump and Oishi's Sum2), as the C++ gap_squared does; rows of x, y (n, 3), r (n,)."""
    total = np.zeros(len(r))
    err = np.zeros(len(r))

    def add(v):
        nonlocal total, err
        s = total + v
        bv = s - total
        err = err + ((total - (s - bv)) + (v - bv))
        total = s

    for a in range(3):
        u = y[:, a] - x[:, a]
        bu = u - y[:, a]
        lo = (y[:, a] - (u - bu)) + (-x[:, a] - bu)      # y - x = u + lo exactly
        sq = u * u
        err = err + (_two_product_error(u, u) + lo * (2.0 * u + lo))
        add(sq)
    r2 = r * r
    err = err - _two_product_error(r, r)
    add(-r2)
    return total + err


class _Terms:
    """Kernel sink: each pair's outputs, y (P, B), g (P, B, 3), h (P, B, 6 packed or 3 diagonal)."""

    def __init__(self, n, size, level, form):
        self.y_ = np.zeros((n, size))
        self.g_ = np.zeros((n, size, 3)) if level != "value" else None
        self.diagonal = form == "diagonal"
        self.h_ = np.zeros((n, size, 3 if self.diagonal else 6)) if level == "hessian" else None

    def y(self, i, v):
        self.y_[:, i] = v

    def g(self, i, a, v):
        self.g_[:, i, a] = v

    def h(self, i, a, b, v):
        if self.diagonal:
            if a == b:
                self.h_[:, i, a] = v
            return
        self.h_[:, i, PACKED.index((a, b))] = v


def _check(name, array, shape, ndim):
    a = np.asarray(array, dtype=np.float64)
    if a.ndim != ndim or any(want is not None and got != want for got, want in zip(a.shape, shape)):
        raise ValueError(f"{name} must have shape {tuple('n' if s is None else s for s in shape)}, got {a.shape}")
    return np.ascontiguousarray(a)


def pair_inputs(x, y, r, clearance=None, support=None, floor=1.25):
    """The kernels' inputs of pairs (rows of x, y: (P, 3); r, clearance, support: (P,)):
    (w (P, 3), inv_d, rho, alpha, slope, ok) where ok marks the pairs that are not inside or on
    their light (always true with shells)."""
    u = y - x
    s = u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1] + u[:, 2] * u[:, 2]
    r2 = r * r
    sz, slope = s.copy(), np.ones(len(s))
    qz = s - r2
    near = qz < 0.5 * s
    if near.any():
        qz[near] = gap_squared(x[near], y[near], r[near])
    ok = qz > 0
    if clearance is not None:
        shell = np.minimum(clearance, np.maximum(floor * r, np.inf if support is None else support))
        inside = s < shell * shell
        sz[inside] = shell[inside] ** 2
        qz[inside] = sz[inside] - r2[inside]
        slope[inside] = 0.0
        centre = inside & (s == 0)
        u[centre] = 0.0
        u[centre, 2] = shell[centre]
        s[centre] = sz[centre]
        ok = ok | inside
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_d = np.sqrt(1.0 / s)
        inv_sz = 1.0 / sz
        return u * inv_d[:, None], inv_d, r2 * inv_sz, np.sqrt(qz * inv_sz), slope, ok


def light_sum(points, centers, radii, radiance, bands, level="value", form="full", active=None,
              clearance=None, support=None, floor=1.25):
    """(values (n, 3, B), grads (n, 3, B, 3) or None, hess (n, 3, B, 3, 3 | 6 | 3) or None, bad, first_bad),
    B = bands^2: the sum over lights of radiance_j,c L_l^m at each point, by ``level`` with its gradient
    and Hessian (``form``: full, packed or diagonal).  ``active`` (n, n_lights) bool includes only the
    pairs marked; ``clearance`` (n_lights,) and ``support`` (n,) add the guard shells (module docstring)."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    if form not in FORMS:
        raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    if bands not in BANDS:
        raise ValueError(f"bands must be one of {BANDS}, got {bands!r}")
    points = _check("points", points, (None, 3), 2)
    centers = _check("centers", centers, (None, 3), 2)
    m = len(centers)
    radii = _check("radii", radii, (m,), 1)
    radiance = _check("radiance", radiance, (m, 3), 2)
    n, size = len(points), bands * bands
    tail = {"full": (3, 3), "packed": (6,), "diagonal": (3,)}[form]
    values = np.zeros((n, 3, size))
    grads = np.zeros((n, 3, size, 3)) if level != "value" else None
    hess = np.zeros((n, 3, size) + tail) if level == "hessian" else None
    if clearance is not None:
        clearance = _check("clearance", clearance, (m,), 1)
    if support is not None:
        support = _check("support", support, (n,), 1)
    if active is not None:
        active = np.asarray(active, dtype=bool)
        if active.shape != (n, m):
            raise ValueError(f"active must have shape ({n}, {m}), got {active.shape}")
    bad, first_bad = 0, -1
    if n == 0 or m == 0:
        return values, grads, hess, bad, first_bad
    kernel = getattr(importlib.import_module(f"{__name__}.l{bands:02d}"), _KERNEL[level])
    per_pair = size * (1 + (3 if grads is not None else 0) + (0 if hess is None else 9))
    batch = max(1, (1 << 21) // (3 * per_pair))       # pairs per kernel call: ~50 MB of weighted terms at most
    points_per_batch = max(1, batch // m)
    for start in range(0, n, points_per_batch):
        stop = min(n, start + points_per_batch)
        mask = np.ones((stop - start, m), bool) if active is None else active[start:stop]
        rows, lights = np.nonzero(mask)                  # point-major: each point's pairs are contiguous
        rows_global = rows + start
        w, inv_d, rho, alpha, slope, ok = pair_inputs(
            points[rows_global], centers[lights], radii[lights],
            None if clearance is None else clearance[lights], None if support is None else support[rows_global],
            floor)
        if not ok.all():
            bad += int((~ok).sum())
            if first_bad < 0:
                k = int(np.flatnonzero(~ok)[0])
                first_bad = int(rows_global[k]) * m + int(lights[k])
            keep = np.flatnonzero(ok)
            rows, rows_global, lights = rows[keep], rows_global[keep], lights[keep]
            w, inv_d, rho, alpha, slope = w[keep], inv_d[keep], rho[keep], alpha[keep], slope[keep]
        if not len(rows):
            continue
        terms = _Terms(len(rows), size, level, form)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # the unselected branches
            kernel(w[:, 0], w[:, 1], w[:, 2], inv_d, rho, alpha, slope, terms)
        rgb = radiance[lights]                                            # (P, 3)
        starts = np.flatnonzero(np.r_[True, rows_global[1:] != rows_global[:-1]])
        at = rows_global[starts]

        def add(target, t):
            weighted = rgb.reshape(rgb.shape + (1,) * (t.ndim - 1)) * t[:, None]
            target[at] += np.add.reduceat(weighted, starts, axis=0)
        add(values, terms.y_)
        if grads is not None:
            add(grads, terms.g_)
        if hess is not None:
            if form == "full":
                full = terms.h_[..., [[0, 1, 2], [1, 3, 4], [2, 4, 5]]]
                add(hess, full)
            else:
                add(hess, terms.h_)
    return values, grads, hess, bad, first_bad
