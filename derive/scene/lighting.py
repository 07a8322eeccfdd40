"""SH lighting from many spherical lights, with its gradient and Hessian in the receiver position.

Per light (centre y, radius r, RGB radiance), seen from a receiver x with u = y - x, d = |u| > r:

    L_l^m(x) = c_l Ltilde_l(alpha(x)) Y_l^m(w),   c_l = sqrt(4 pi/(2l+1)),  w = u/d,
    alpha = sqrt(1 - r^2/d^2),   Ltilde_l = sqrt(pi/(2l+1)) (P_{l-1}(alpha) - P_{l+1}(alpha)),

the zonal lobe of the light's cap rotated to its direction (supplement Eqs. 1-3).  The
formulas below are those :mod:`derive.spherical_light` derives and proves symbolically
(``zh_alpha_derivative``, ``zh_alpha_second_derivative``, ``cap_cosine_gradient``,
``cap_cosine_hessian``, ``sh_coefficient_hessian``); this module is their NumPy form,
vectorised over points, and ``tests/test_scene_lighting.py`` checks it against that
module's mpmath evaluator, Monte Carlo integration over the caps and finite differences:

    dLtilde_l/dalpha = -sqrt((2l+1) pi) P_l(alpha),   d2Ltilde_l/dalpha2 = -sqrt((2l+1) pi) P'_l(alpha),
    grad alpha = -rho u / (s alpha),   H alpha = 4 alpha'' u u^T + 2 alpha' I,
    with s = d^2, rho = r^2/s, alpha' = rho/(2 s alpha), alpha'' = -rho/(s^2 alpha) - rho^2/(4 s^2 alpha^3),
    grad_x Y(u) = -(grad Y)(w)/d,   H_x Y(u) = (H Y)(w)/d^2   (zero-homogeneous Y; du/dx = -I),

and the product rule.  Y, grad Y and H Y at w come from the generated kernels (``shh_kernels``: compiled where
built, else NumPy) of exactly the band count and level asked for, through
:class:`KernelCalls`, which counts every call so that tests can prove, for instance, that a
scene without adaptive refinement never evaluates a Hessian kernel.

Lights add (radiance is additive; lights do not occlude one another, and receivers cast no
shadows: the lighting is unshadowed, as in the SH-lighting setting of the paper).

Skipping lights: a light contributes at most  B(d) = max_c(radiance_c K_c) Omega(d)  to the
shaded radiance at distance d, where Omega(d) = 2 pi (1 - sqrt(1 - r^2/d^2)) is its solid
angle and K_c = sum_l W_cl (2l+1)/(4 pi) bounds the shading kernel (|sum_m L_l^m Y_l^m(n)|
<= Omega (2l+1)/(4 pi) per unit radiance, by the addition theorem and |Ltilde_l| <=
Omega sqrt((2l+1)/(4 pi))).  :func:`skipped_lights` skips at a point the lights of smallest
bound while the skipped bounds sum to at most the tolerance.
"""
from __future__ import annotations

import importlib
import math
from collections import Counter
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import shh_kernels

from ..conventions import Level
from ..shading import per_coefficient

#: the generated kernels, one per level (``Level.kernel``)
KERNELS = tuple(level.kernel for level in Level)


class KernelCalls:
    """The generated SH kernels (shh_kernels: compiled where built), counted per (kernel name, bands): calls and points."""

    def __init__(self, backend: Optional[str] = None) -> None:
        """``backend``: None (the compiled kernels where built, else NumPy), "native" or "numpy"."""
        if backend not in (None, "native", "numpy"):
            raise ValueError(f"backend must be native, numpy or None, got {backend!r}")
        if backend == "native" and not shh_kernels.native.available():
            raise RuntimeError(f"backend='native': shh_native is not built ({shh_kernels.native.IMPORT_ERROR})")
        self.calls: Counter = Counter()
        self.points: Counter = Counter()
        self._kernels = shh_kernels
        self.native = shh_kernels.native.available() if backend is None else backend == "native"
        self.backend = "native" if self.native else "numpy"

    def __call__(self, kernel: str, directions: np.ndarray, bands: int):
        if kernel not in KERNELS:
            raise ValueError(f"unknown kernel {kernel!r}; expected one of {sorted(KERNELS)}")
        self.calls[(kernel, bands)] += 1
        self.points[(kernel, bands)] += len(directions)
        result = getattr(self._kernels, kernel)(directions, bands, backend=self.backend)
        return result if isinstance(result, tuple) else (result,)

    def hessian_diagonal(self, directions: np.ndarray, bands: int):
        """Y, grad Y and the diagonal of H Y (N, B, 3) at unit ``directions``, from the generated
        ``sh_hessian`` kernel of ``bands`` (counted as such): the grid's error estimate reads
        nothing else.  The compiled kernels give packed Hessians (xx xy xz yy yz zz), whose
        entries 0, 3, 5 are the diagonal; the NumPy kernels run with a sink that keeps only it."""
        self.calls[(Level.HESSIAN.kernel, bands)] += 1
        self.points[(Level.HESSIAN.kernel, bands)] += len(directions)
        if self.native:
            ylm, grad, packed = self._kernels.sh_hessian(directions, bands, packed=True, backend="native")
            return ylm, grad, packed[..., [0, 3, 5]]
        n, size = len(directions), bands * bands
        sink = _DiagonalSink(np.empty((n, size)), np.empty((n, size, 3)), np.empty((n, size, 3)))
        module = importlib.import_module(f"{self._kernels.__name__}.l{bands:02d}")
        module.sh_hessian(directions[:, 0], directions[:, 1], directions[:, 2], sink)
        return sink.ylm, sink.grad, sink.diag

    def count(self, kernel: str) -> int:
        """Calls of ``kernel`` at any band count."""
        return sum(n for (name, _), n in self.calls.items() if name == kernel)

    def summary(self) -> dict:
        return {f"{name}/L{bands}": {"calls": n, "points": self.points[(name, bands)]}
                for (name, bands), n in sorted(self.calls.items())}


class _DiagonalSink:
    """Kernel sink (see generated/python/shh_kernels): values, gradients, Hessian diagonals."""

    def __init__(self, ylm, grad, diag):
        self.ylm, self.grad, self.diag = ylm, grad, diag

    def y(self, i, v):
        self.ylm[:, i] = v

    def g(self, i, a, v):
        self.grad[:, i, a] = v

    def h(self, i, a, b, v):
        if a == b:
            self.diag[:, i, a] = v


@dataclass(frozen=True)
class Lights:
    """Lights as arrays: centres (N, 3), radii (N,), RGB radiance (N, 3)."""
    centers: np.ndarray
    radii: np.ndarray
    radiance: np.ndarray

    @classmethod
    def from_scene(cls, lights) -> "Lights":
        return cls(np.array([l.center for l in lights], float).reshape(-1, 3),
                   np.array([l.radius for l in lights], float),
                   np.array([l.radiance for l in lights], float).reshape(-1, 3))

    def __len__(self) -> int:
        return len(self.radii)


# ------------------------------------------------------------------ zonal part


def zonal_terms(alpha: np.ndarray, bands: int, derivatives: int, one_minus_alpha: Optional[np.ndarray] = None):
    """Ltilde_l(alpha) and, up to ``derivatives`` (0, 1, 2), its first and second
    alpha-derivatives, each of shape (M, bands).

    Legendre values go through q_n = 1 - P_n(alpha), whose recurrence
    q_{n+1} = ((2n+1)(1-alpha) + (2n+1) alpha q_n - n q_{n-1})/(n+1) has no cancellation
    for small caps (alpha -> 1), where P_{l-1} - P_{l+1} = q_{l+1} - q_{l-1} is tiny.  Pass
    ``one_minus_alpha`` formed without cancellation (r^2/d^2 / (1 + alpha)) for far lights:
    1 - alpha from a rounded alpha loses ~ eps d^2/r^2 relative.
    """
    alpha = np.asarray(alpha, float)
    one_minus = 1.0 - alpha if one_minus_alpha is None else np.asarray(one_minus_alpha, float)
    q = [np.zeros_like(alpha), one_minus]                   # q_0, q_1
    for n in range(1, bands + 1):
        q.append(((2 * n + 1) * one_minus + (2 * n + 1) * alpha * q[n] - n * q[n - 1]) / (n + 1))
    ls = np.arange(bands)
    lower = np.stack([q[max(l - 1, 0)] for l in ls], axis=-1)
    upper = np.stack([q[l + 1] for l in ls], axis=-1)
    value = np.sqrt(np.pi / (2 * ls + 1)) * (upper - lower)
    out = [value]
    if derivatives >= 1:
        p = np.stack([1.0 - q[l] for l in ls], axis=-1)
        out.append(-np.sqrt((2 * ls + 1) * np.pi) * p)
    if derivatives >= 2:
        # P'_0 = 0, P'_1 = 1, P'_{n+1} = P'_{n-1} + (2n+1) P_n
        dp = [np.zeros_like(alpha), np.ones_like(alpha)]
        for n in range(1, bands - 1):
            dp.append(dp[n - 1] + (2 * n + 1) * (1.0 - q[n]))
        out.append(-np.sqrt((2 * ls + 1) * np.pi) * np.stack(dp[:bands], axis=-1))
    return out


def cap_cosine(u: np.ndarray, r, derivatives: int):
    """[alpha, 1 - alpha, grad_x alpha (M, 3), H_x alpha (M, 3, 3)] at u = y - x, alpha =
    sqrt(1 - r^2/|u|^2), up to ``derivatives``."""
    s = np.einsum("ij,ij->i", u, u)
    rho = r * r / s
    alpha = np.sqrt(1.0 - rho)
    out = [alpha, rho / (1.0 + alpha)]                     # alpha and 1 - alpha, without cancellation
    if derivatives >= 1:
        out.append(-(rho / (s * alpha))[:, None] * u)
    if derivatives >= 2:
        a1 = rho / (2 * s * alpha)
        a2 = -rho / (s * s * alpha) - rho * rho / (4 * s * s * alpha**3)
        out.append(4 * a2[:, None, None] * u[:, :, None] * u[:, None, :] + 2 * a1[:, None, None] * np.eye(3))
    return out


def single_light(kernels: KernelCalls, points: np.ndarray, center, radius: float, bands: int, level: Level | str,
                 diagonal: bool = False):
    """L_l^m of a light of unit radiance at ``points`` (M, 3) (``center`` (3,) or one per
    point (M, 3), ``radius`` scalar or (M,)): (values (M, B), gradients
    (M, B, 3) or None, Hessians (M, B, 3, 3) or None), B = bands^2.  With ``diagonal`` the
    Hessians are only their diagonals (M, B, 3): all the grid's error estimate reads.
    ``level``: a :class:`~derive.conventions.Level` or its name."""
    level = Level.parse(level)
    order = level.order
    center = np.broadcast_to(np.asarray(center, float), points.shape)
    radius = np.broadcast_to(np.asarray(radius, float), points.shape[:1])
    u = center - points
    d = np.sqrt(np.einsum("ij,ij->i", u, u))
    if np.any(d <= radius):
        bad = int(np.flatnonzero(d <= radius)[0])
        raise ValueError(f"point {points[bad].tolist()} is inside or on the light at {center[bad].tolist()} "
                         f"(radius {radius[bad]}); the lighting is defined outside the lights only")
    w = u / d[:, None]
    if diagonal and level is Level.HESSIAN:
        ylm = kernels.hessian_diagonal(w, bands)
    else:
        ylm = kernels(level.kernel, w, bands)
    alpha_terms = cap_cosine(u, radius, order)
    zonal = zonal_terms(alpha_terms[0], bands, order, one_minus_alpha=alpha_terms[1])
    l_of_i = per_coefficient(np.arange(bands)).astype(int)    # l of every index i = l(l+1) + m
    rotation = np.sqrt(4 * np.pi / (2 * l_of_i + 1))
    a = [rotation * z[:, l_of_i] for z in zonal]               # c_l Ltilde_l and its alpha-derivatives
    y = ylm[0]
    values = a[0] * y
    if order == 0:
        return values, None, None
    grad_alpha = alpha_terms[2]
    grad_y = -ylm[1] / d[:, None, None]                        # grad_x Y(u)
    gradients = (a[1] * y)[:, :, None] * grad_alpha[:, None, :] + a[0][:, :, None] * grad_y
    if order == 1:
        return values, gradients, None
    hess_alpha = alpha_terms[3]
    inv_d2 = 1.0 / (d * d)
    if diagonal:
        diag_alpha = np.diagonal(hess_alpha, axis1=1, axis2=2)                     # (M, 3)
        diag_y = ylm[2] * inv_d2[:, None, None]                                      # (M, B, 3)
        # Y (Ltilde'' (d_a alpha)^2 + Ltilde' H_aa alpha) as one batched (B x 2) @ (2 x 3) product
        zonal_part = np.matmul(np.stack([y * a[2], y * a[1]], axis=-1), np.stack([grad_alpha**2, diag_alpha], axis=1))
        return values, gradients, (zonal_part + (2 * a[1])[:, :, None] * grad_alpha[:, None, :] * grad_y
                                   + a[0][:, :, None] * diag_y)
    hess_y = ylm[2] * inv_d2[:, None, None, None]              # H_x Y(u)
    outer_aa = grad_alpha[:, :, None] * grad_alpha[:, None, :]
    cross = grad_alpha[:, None, :, None] * grad_y[:, :, None, :]
    hessians = (y[:, :, None, None] * (a[2][:, :, None, None] * outer_aa[:, None] + a[1][:, :, None, None] * hess_alpha[:, None])
                + a[1][:, :, None, None] * (cross + np.swapaxes(cross, 2, 3))
                + a[0][:, :, None, None] * hess_y)
    return values, gradients, hessians


# ------------------------------------------------------------------ skipping lights


def solid_angle(radius: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """Omega = 2 pi (1 - cos a) with sin a = r/d, in the form without cancellation."""
    rho = (radius / distance) ** 2
    return 2 * np.pi * rho / (1 + np.sqrt(1 - rho))


def light_peaks(lights: Lights, kernel_bound: np.ndarray) -> np.ndarray:
    """max_c radiance_c K_c per light: its shaded contribution is at most this times its solid angle."""
    return (lights.radiance * kernel_bound[None, :]).max(axis=1)


def skipped_lights(distance: np.ndarray, support: np.ndarray, radii: np.ndarray, peaks: np.ndarray,
                   tolerance: float) -> np.ndarray:
    """Which lights (n, N) may be skipped at each of n points: the lights of smallest bound,
    as many as keep the sum of their bounds at most ``tolerance``.

    The bound of light j at a point is peaks[j] Omega(d_j - support): the most it shades
    anywhere within ``support`` of the point (inf when that region reaches the light).
    """
    n, n_lights = distance.shape
    if tolerance <= 0 or n_lights == 0:
        return np.zeros((n, n_lights), bool)
    reach = distance - support[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(reach > radii[None, :], peaks[None, :] * solid_angle(radii[None, :], reach), np.inf)
    order = np.argsort(bound, axis=1, kind="stable")
    running = np.cumsum(np.take_along_axis(bound, order, axis=1), axis=1)
    skip = np.zeros((n, n_lights), bool)
    np.put_along_axis(skip, order, running <= tolerance, axis=1)
    return skip


# ------------------------------------------------------------------ many lights


@dataclass
class LightingSample:
    """RGB SH lighting at M points: values (M, 3, B), gradients (M, 3, B, 3) or None,
    Hessians (M, 3, B, 3, 3) or a reduction of them, or None; pairs evaluated / skipped."""
    values: np.ndarray
    gradients: Optional[np.ndarray]
    hessians: Optional[np.ndarray]
    evaluated_pairs: int
    skipped_pairs: int


# The packed form of a symmetric 3x3 Hessian: its entries xx xy xz yy yz zz (shh_kernels' "packed")
PACKED_ROWS, PACKED_COLS = (0, 0, 0, 1, 1, 2), (0, 1, 2, 1, 2, 2)
HESSIAN_FORMS = ("full", "diagonal", "packed")


def evaluate(kernels: KernelCalls, lights: Lights, points: np.ndarray, bands: int, level: Level | str,
             support: Optional[np.ndarray] = None, cull: Optional[tuple] = None,
             reduce_hessian: Optional[Callable[[np.ndarray], np.ndarray]] = None, diagonal: bool = False,
             chunk: int = 1024, pair_batch: int = 2048,
             progress: Optional[Callable[[int], None]] = None, threads: int = 1,
             guard: Optional[np.ndarray] = None, hessian_form: Optional[str] = None) -> LightingSample:
    """Sum of all lights at ``points`` (M, 3), at ``level`` (a Level or its name: value, grad, hessian).

    ``cull`` = (peaks, tolerance) skips at each point the lights that :func:`skipped_lights`
    allows over the region within ``support[i]`` of it (where a grid vertex's value is used).
    ``diagonal`` keeps only the Hessians' diagonals (m, 3, B, 3) (``hessian_form="diagonal"``);
    ``hessian_form="packed"`` keeps their 6 distinct entries (m, 3, B, 6), xx xy xz yy yz zz;
    the default is the full (m, 3, B, 3, 3). ``reduce_hessian`` maps a
    chunk's Hessians (or diagonals) to what is kept.  Points go in chunks of ``chunk``; the
    (point, light) pairs of a chunk that are not skipped go to the kernels ``pair_batch`` at a
    time, so the number of kernel calls does not grow with the number of lights.

    With the compiled kernels (``kernels.native``) each chunk is one call of the generated C++
    lighting kernel (``shh_kernels.light_sum``, on ``threads`` threads), counted as one call of
    the level's SH kernel over the chunk's evaluated pairs.

    ``guard`` (light indices) gives those lights a guard shell: a point closer than
    GUARD_SHELL r to the centre takes that light's lighting (value and derivatives) at the
    shell point, where the ray from the centre through it meets the sphere of radius
    GUARD_SHELL r (along +z from the centre itself).  The grid guards the lights that reach
    into its domain: its vertices may then fall inside or next to a light, where the lighting
    is undefined or its derivatives unbounded (grad ~ 1/sqrt(d - r)); receivers never do.
    """
    level = Level.parse(level)
    form = "diagonal" if diagonal else (hessian_form or "full")
    if form not in HESSIAN_FORMS:
        raise ValueError(f"hessian_form must be one of {', '.join(HESSIAN_FORMS)}, got {hessian_form!r}")
    diagonal = form == "diagonal"
    points = np.asarray(points, float).reshape(-1, 3)
    m, size = len(points), bands * bands
    support = np.zeros(m) if support is None else np.asarray(support, float)
    guard = np.zeros(0, np.int64) if guard is None else np.asarray(guard, np.int64)
    if kernels.native:
        return _evaluate_native(kernels, lights, points, bands, level, support, cull, reduce_hessian, form, chunk,
                                progress, threads, guard)
    values = np.zeros((m, 3, size))
    gradients = np.zeros((m, 3, size, 3)) if level.includes(Level.GRAD) else None
    hessians = None
    evaluated = skipped = 0
    for start in range(0, m, chunk):
        stop = min(start + chunk, m)
        pts = points[start:stop]
        h_shape = (stop - start, 3, size, 3) if diagonal else (stop - start, 3, size, 3, 3)
        h_chunk = np.zeros(h_shape) if level is Level.HESSIAN else None
        distance = np.linalg.norm(pts[:, None, :] - lights.centers[None, :, :], axis=2)
        if cull is None:
            active = np.ones(distance.shape, bool)
        else:
            active = ~skipped_lights(distance, support[start:stop], lights.radii, cull[0], cull[1])
        shell = _guarded_pairs(pts, lights, guard)
        active[shell] = False
        cols, rows = np.nonzero(active.T)               # sorted by light: a light's rows are distinct
        for first in range(0, len(rows), pair_batch):
            r, j = rows[first:first + pair_batch], cols[first:first + pair_batch]
            # every (point, light) pair of the batch in one kernel call
            v, g, h = single_light(kernels, pts[r], lights.centers[j], lights.radii[j], bands, level, diagonal)
            bounds = np.r_[np.flatnonzero(np.r_[True, j[1:] != j[:-1]]), len(j)]
            for a, b in zip(bounds[:-1], bounds[1:]):   # one light: add its pairs by fancy indexing
                rgb, at = lights.radiance[j[a]], r[a:b]
                values[start:stop][at] += rgb[None, :, None] * v[a:b, None, :]
                if g is not None:
                    gradients[start:stop][at] += rgb[None, :, None, None] * g[a:b, None]
                if h is not None:
                    h_chunk[at] += rgb.reshape((1, 3) + (1,) * (h.ndim - 1)) * h[a:b, None]
        _add_shell_pairs(kernels, lights, pts, shell, bands, level, diagonal,
                         values[start:stop], None if gradients is None else gradients[start:stop], h_chunk)
        evaluated += len(rows) + len(shell[0])
        skipped += active.size - int(active.sum()) - len(shell[0])
        if h_chunk is not None:
            if form == "packed":
                h_chunk = h_chunk[..., PACKED_ROWS, PACKED_COLS]
            kept = h_chunk if reduce_hessian is None else reduce_hessian(h_chunk)
            if hessians is None:
                hessians = np.empty((m,) + kept.shape[1:])
            hessians[start:stop] = kept
        if progress is not None:
            progress(stop - start)
    if level is Level.HESSIAN and hessians is None:    # no points
        hessians = np.zeros((0, 3, size) + _HESSIAN_TAIL[form])
    return LightingSample(values, gradients, hessians, evaluated, skipped)


_HESSIAN_TAIL = {"full": (3, 3), "diagonal": (3,), "packed": (6,)}


def _evaluate_native(kernels, lights, points, bands, level, support, cull, reduce_hessian, form, chunk, progress,
                     threads, guard) -> LightingSample:
    """:func:`evaluate` through the compiled lighting kernel, chunk by chunk (same outputs)."""
    m, size = len(points), bands * bands
    values = np.zeros((m, 3, size))
    gradients = np.zeros((m, 3, size, 3)) if level.includes(Level.GRAD) else None
    hessians = None
    evaluated = skipped = 0
    for start in range(0, m, chunk):
        stop = min(start + chunk, m)
        pts = points[start:stop]
        if cull is None or len(lights) == 0:
            active = None
            pairs = len(pts) * len(lights)
        else:
            distance = np.linalg.norm(pts[:, None, :] - lights.centers[None, :, :], axis=2)
            active = ~skipped_lights(distance, support[start:stop], lights.radii, cull[0], cull[1])
            pairs = int(active.sum())
        shell = _guarded_pairs(pts, lights, guard)
        if len(shell[0]):                                # evaluated at their shell points, never skipped
            if active is None:
                active = np.ones((len(pts), len(lights)), bool)
            active[shell] = False
            pairs = int(active.sum())
        skipped += len(pts) * len(lights) - pairs - len(shell[0])
        evaluated += pairs
        kernels.calls[(level.kernel, bands)] += 1
        kernels.points[(level.kernel, bands)] += pairs
        if len(lights):
            v, g, h = shh_kernels.light_sum(pts, lights.centers, lights.radii, lights.radiance, bands, level.value,
                                            form=form, active=active, threads=threads)
            _add_shell_pairs(kernels, lights, pts, shell, bands, level, form == "diagonal", v, g, h,
                             packed=form == "packed")
            evaluated += len(shell[0])
            values[start:stop] = v
            if gradients is not None:
                gradients[start:stop] = g
        else:
            h = np.zeros((len(pts), 3, size) + _HESSIAN_TAIL[form]) if level is Level.HESSIAN else None
        if h is not None:
            kept = h if reduce_hessian is None else reduce_hessian(h)
            if hessians is None:
                hessians = np.empty((m,) + kept.shape[1:])
            hessians[start:stop] = kept
        if progress is not None:
            progress(stop - start)
    if level is Level.HESSIAN and hessians is None:    # no points
        hessians = np.zeros((0, 3, size) + _HESSIAN_TAIL[form])
    return LightingSample(values, gradients, hessians, evaluated, skipped)


GUARD_SHELL = 1.25
"""A guarded light's shell radius over its radius (see :func:`evaluate`)."""


def _guarded_pairs(pts: np.ndarray, lights: Lights, guard: np.ndarray) -> tuple:
    """(point rows, light indices) of the pairs closer than the shell of a guarded light."""
    if not len(guard):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d = np.linalg.norm(pts[:, None, :] - lights.centers[guard][None, :, :], axis=2)
    rows, k = np.nonzero(d < GUARD_SHELL * lights.radii[guard][None, :])
    return rows, guard[k]


def _add_shell_pairs(kernels, lights, pts, shell, bands, level, diagonal, values, gradients, hessians,
                     packed: bool = False) -> None:
    """Add each shell pair's RGB lighting, taken at its shell point, to the chunk's outputs
    (``packed``: the chunk's Hessians are in the packed form)."""
    rows, j = shell
    if not len(rows):
        return
    outward = pts[rows] - lights.centers[j]
    length = np.linalg.norm(outward, axis=1)
    at_centre = length == 0
    outward[at_centre] = (0.0, 0.0, 1.0)
    length[at_centre] = 1.0
    on_shell = lights.centers[j] + (GUARD_SHELL * lights.radii[j] / length)[:, None] * outward
    v, g, h = single_light(kernels, on_shell, lights.centers[j], lights.radii[j], bands, level, diagonal)
    if packed and h is not None:
        h = h[..., PACKED_ROWS, PACKED_COLS]
    rgb = lights.radiance[j]                                             # (P, 3)
    np.add.at(values, rows, rgb[:, :, None] * v[:, None, :])
    if gradients is not None:
        np.add.at(gradients, rows, rgb[:, :, None, None] * g[:, None])
    if hessians is not None:
        np.add.at(hessians, rows, rgb.reshape(rgb.shape + (1,) * (h.ndim - 1)) * h[:, None])


def lights_reaching(lights: Lights, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Indices of the lights that reach into the box lo..hi (distance from the centre <= radius)."""
    gap = np.maximum(np.maximum(lo[None, :] - lights.centers, lights.centers - hi[None, :]), 0.0)
    return np.flatnonzero(np.linalg.norm(gap, axis=1) <= lights.radii)


def kernel_bound(band_weights: np.ndarray) -> np.ndarray:
    """K_c = sum_l W_cl (2l+1)/(4 pi) for per-channel, per-band shading weights W (3, L), which
    must be magnitudes (W >= 0: the bound sums |factor|; the planner passes |D_l|, |G_l|)."""
    if np.any(band_weights < 0):
        raise ValueError("band weights must be >= 0 (magnitudes of the shading factors)")
    ls = np.arange(band_weights.shape[1])
    return (band_weights * (2 * ls + 1) / (4 * math.pi)).sum(axis=1)
