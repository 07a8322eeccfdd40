"""SH lighting from many spherical lights, with its gradient and Hessian in the receiver position:
the scene's one lighting source, shh_kernels.light_sum (the lighting program derive.codegen.lighting
emits from derive.spherical_light: the C++ shh::light_sum where the extension is built, else the
NumPy shh_kernels.lighting), with the planner's light culling and the grid's guard shells.

Per light (centre y, radius r, RGB radiance), seen from a receiver x with u = y - x, d = |u| > r:

    L_l^m(x) = c_l Ltilde_l(alpha(x)) Y_l^m(w),   c_l = sqrt(4 pi/(2l+1)),  w = u/d,
    alpha = sqrt(1 - r^2/d^2),   Ltilde_l = sqrt(pi/(2l+1)) (P_{l-1}(alpha) - P_{l+1}(alpha)),

the zonal lobe of the light's cap rotated to its direction (supplement Eqs. 1-3), summed over the
lights with their radiance (lights do not occlude one another, and receivers cast no shadows: the
lighting is unshadowed, as in the SH-lighting setting of the paper).  :class:`KernelCalls` counts
every kernel call, so that tests can prove, for instance, that a scene without adaptive refinement
never evaluates a Hessian kernel.

Guard shells (``shells=True``, grid vertices): a vertex may lie closer to a light than any
receiver, or inside it.  A pair closer than R = min(clearance, max(GUARD_SHELL r, support)) takes the
light as seen from distance R in the actual direction (spherical_light.frozen_coefficient), where
the clearance is the light's distance to the nearest receiver (no shaded point is closer) and the
support the diagonal of the coarsest cell using the vertex (no such cell resolves a falloff on a
smaller scale): the vertex's data stay what a receiver or the grid's resolution can see.  The
cost, measured (paper_checks/stability.md, scenes.md): a frozen vertex also hides the light's
curvature from the adaptive grid's Hessian metric, which then leaves coarse cells near lights
that a receiver sees closely (many_small_lights).

Skipping lights: a light contributes at most  B(d) = max_c(radiance_c K_c) Omega(d)  to the
shaded radiance at distance d, where Omega(d) = 2 pi (1 - sqrt(1 - r^2/d^2)) is its solid
angle and K_c = sum_l W_cl (2l+1)/(4 pi) bounds the shading kernel (|sum_m L_l^m Y_l^m(n)|
<= Omega (2l+1)/(4 pi) per unit radiance, by the addition theorem and |Ltilde_l| <=
Omega sqrt((2l+1)/(4 pi))).  :func:`skipped_lights` skips at a point the lights of smallest
bound while the skipped bounds sum to at most the tolerance.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import shh_kernels

from ...conventions import Level

#: the generated kernels, one per level (``Level.kernel``)
KERNELS = tuple(level.kernel for level in Level)

GUARD_SHELL = 1.25
"""The smallest guard shell, in light radii: a vertex never samples a light closer than this."""


class KernelCalls:
    """The generated SH and lighting kernels (shh_kernels: compiled where built), counted per (kernel
    name, bands): calls and points (lighting: light-point pairs, counted under its level's SH kernel)."""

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
        self.count_call(kernel, bands, len(directions))
        result = getattr(self._kernels, kernel)(directions, bands, backend=self.backend)
        return result if isinstance(result, tuple) else (result,)

    def count_call(self, kernel: str, bands: int, points: int) -> None:
        self.calls[(kernel, bands)] += 1
        self.points[(kernel, bands)] += points

    def count(self, kernel: str) -> int:
        """Calls of ``kernel`` at any band count."""
        return sum(n for (name, _), n in self.calls.items() if name == kernel)

    def summary(self) -> dict:
        return {f"{name}/L{bands}": {"calls": n, "points": self.points[(name, bands)]}
                for (name, bands), n in sorted(self.calls.items())}


@dataclass(frozen=True)
class Lights:
    """Lights as arrays: centres (N, 3), radii (N,), RGB radiance (N, 3), and each light's clearance
    (N,): its centre's distance to the nearest receiver (None where not known: no guard shells)."""
    centers: np.ndarray
    radii: np.ndarray
    radiance: np.ndarray
    clearance: Optional[np.ndarray] = None

    @classmethod
    def from_scene(cls, lights, receivers=()) -> "Lights":
        """The scene's lights; with ``receivers`` (Receiver objects), their clearances."""
        centers = np.array([l.center for l in lights], float).reshape(-1, 3)
        clearance = None
        if receivers:
            clearance = np.min([rec.clearance(centers) for rec in receivers], axis=0) if len(centers) else np.zeros(0)
        return cls(centers, np.array([l.radius for l in lights], float),
                   np.array([l.radiance for l in lights], float).reshape(-1, 3), clearance)

    def __len__(self) -> int:
        return len(self.radii)

    def subset(self, keep) -> "Lights":
        return Lights(self.centers[keep], self.radii[keep], self.radiance[keep],
                      None if self.clearance is None else self.clearance[keep])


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
    Hessians (M, 3, B, 3, 3 | 6 | 3) (full, packed or diagonal) or None; pairs evaluated / skipped."""
    values: np.ndarray
    gradients: Optional[np.ndarray]
    hessians: Optional[np.ndarray]
    evaluated_pairs: int
    skipped_pairs: int
    near_values: Optional[np.ndarray] = None       # with hessian_reach: the near lights' alone (M, 3, B)
    near_gradients: Optional[np.ndarray] = None    # and their gradients (M, 3, B, 3)


# The packed form of a symmetric 3x3 Hessian: its entries xx xy xz yy yz zz (shh_kernels' "packed")
PACKED_ROWS, PACKED_COLS = (0, 0, 0, 1, 1, 2), (0, 1, 2, 1, 2, 2)
HESSIAN_FORMS = ("full", "diagonal", "packed")
_HESSIAN_TAIL = {"full": (3, 3), "diagonal": (3,), "packed": (6,)}


def evaluate(kernels: KernelCalls, lights: Lights, points: np.ndarray, bands: int, level: Level | str,
             support: Optional[np.ndarray] = None, cull: Optional[tuple] = None, hessian_form: str = "full",
             chunk: int = 1024, progress: Optional[Callable[[int], None]] = None, threads: int = 1,
             shells: bool = False, shell_support: bool = True, hessian_reach: float = 0.0) -> LightingSample:
    """Sum of all lights at ``points`` (M, 3), at ``level`` (a Level or its name: value, grad, hessian),
    Hessians in ``hessian_form`` (full, packed: xx xy xz yy yz zz, diagonal: xx yy zz).

    ``cull`` = (peaks, tolerance) skips at each point the lights that :func:`skipped_lights` allows
    over the region within ``support[i]`` of it (where a grid vertex's value is used).  ``shells``
    adds the guard shells (module docstring; needs ``lights.clearance``), R = min(clearance,
    max(GUARD_SHELL r, support)), or without ``shell_support`` min(clearance, GUARD_SHELL r).  Points go
    in chunks of ``chunk``, each one call of shh_kernels.light_sum (counted as one call of the level's
    SH kernel over the chunk's evaluated pairs), on ``threads`` threads where compiled.  At the Hessian
    level, ``hessian_reach`` > 0 takes the lights farther than that many ``support`` from a point
    without their Hessians (strategies.HESSIAN_REACH: lit at the gradient level, then the near ones
    with theirs; the C++ grid builder does the same)."""
    level = Level.parse(level)
    if hessian_form not in HESSIAN_FORMS:
        raise ValueError(f"hessian_form must be one of {', '.join(HESSIAN_FORMS)}, got {hessian_form!r}")
    points = np.asarray(points, float).reshape(-1, 3)
    m, size = len(points), bands * bands
    support = np.zeros(m) if support is None else np.asarray(support, float)
    if shells and lights.clearance is None:
        raise ValueError("guard shells need the lights' clearances (Lights.from_scene(lights, receivers))")
    values = np.zeros((m, 3, size))
    gradients = np.zeros((m, 3, size, 3)) if level.includes(Level.GRAD) else None
    hessians = np.zeros((m, 3, size) + _HESSIAN_TAIL[hessian_form]) if level is Level.HESSIAN else None
    split = level is Level.HESSIAN and hessian_reach > 0
    near_values, near_gradients = (np.zeros_like(values), np.zeros_like(gradients)) if split else (None, None)
    evaluated = skipped = 0
    for start in range(0, m, chunk):
        stop = min(start + chunk, m)
        pts = points[start:stop]
        active = None
        if cull is not None and len(lights):
            distance = np.linalg.norm(pts[:, None, :] - lights.centers[None, :, :], axis=2)
            active = ~skipped_lights(distance, support[start:stop], lights.radii, cull[0], cull[1])
        pairs = len(pts) * len(lights) if active is None else int(active.sum())
        evaluated += pairs
        skipped += len(pts) * len(lights) - pairs
        kernels.count_call(level.kernel, bands, pairs)
        if len(lights):
            call = lambda lv, form, mask: shh_kernels.light_sum(
                pts, lights.centers, lights.radii, lights.radiance, bands, lv, form, mask, threads=threads,
                backend=kernels.backend, clearance=lights.clearance if shells else None,
                support=(support[start:stop] if shell_support else np.zeros(stop - start)) if shells else None,
                floor=GUARD_SHELL)
            if level is Level.HESSIAN and hessian_reach > 0:
                near = np.ones((len(pts), len(lights)), bool) if active is None else active.copy()
                diff = pts[:, None, :] - lights.centers[None, :, :]
                d2 = diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1] + diff[..., 2] * diff[..., 2]
                reach = hessian_reach * support[start:stop]
                far = near & (d2 > (reach * reach)[:, None])
                near &= ~far
                v_far, g_far, _ = call(Level.GRAD.value, "full", far)
                v, g, h = call(level.value, hessian_form, near)
                near_values[start:stop], near_gradients[start:stop] = v, g
                v, g = v_far + v, g_far + g
            else:
                v, g, h = call(level.value, hessian_form, active)
            values[start:stop] = v
            if gradients is not None:
                gradients[start:stop] = g
            if hessians is not None:
                hessians[start:stop] = h
        if progress is not None:
            progress(stop - start)
    return LightingSample(values, gradients, hessians, evaluated, skipped, near_values, near_gradients)


def kernel_bound(band_weights: np.ndarray) -> np.ndarray:
    """K_c = sum_l W_cl (2l+1)/(4 pi) for per-channel, per-band shading weights W (3, L), which
    must be magnitudes (W >= 0: the bound sums |factor|; the planner passes |D_l|, |G_l|)."""
    if np.any(band_weights < 0):
        raise ValueError("band weights must be >= 0 (magnitudes of the shading factors)")
    ls = np.arange(band_weights.shape[1])
    return (band_weights * (2 * ls + 1) / (4 * math.pi)).sum(axis=1)
