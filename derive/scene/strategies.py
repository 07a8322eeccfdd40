"""The lighting grid's strategies, each named once: how a cell interpolates its corners (schemes)
and how an adaptive grid decides where to split (metrics).

A scene file names them (``grid.interpolation``, ``grid.metric``); the NumPy grid builder
(:mod:`derive.scene.grid`, the test oracle), the C++ builder (``generated/cpp/shh_grid.hpp``,
whose policies are printed from these tables by ``derive.codegen.grid``) and the lookups read
the same entries.  Adding one is an entry here and its code in each of them; nothing else
dispatches on the names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..conventions import Level
from . import interpolation


@dataclass(frozen=True)
class Scheme:
    """How a cell turns its 8 corners' data into a value inside (derive.scene.interpolation)."""
    name: str
    interpolate: Callable          # (t, h, values, gradients, twists) -> interpolant (derive.scene.interpolation)
    uses_gradients: bool           # vertices store gradients (else values only)
    stores_twists: bool            # an adaptive grid keeps each vertex's twists (f_yz, f_xz, f_xy) from its Hessian
    continuous: bool               # hanging vertices constrained to the coarse leaf make it continuous across depths
    slope_bound: Optional[float]   # the slope limiter's bound (see Scheme.limit), None: no derivative data
    title: str

    @property
    def uniform_level(self) -> Level:
        """What a uniform grid's vertices need of the lighting."""
        return Level.GRAD if self.uses_gradients else Level.VALUE


# The slope limiter (grid.limit_slopes): a vertex whose derivative data the grid cannot resolve
# has them scaled down, theta = min(1, bound S / sum_a h_a G_a), S and G_a the shaded sizes of its
# value and its a-derivative (band-weighted norms: bounds on the shaded radiance and its derivative
# for any normal), h the largest leaf using it.  The bound is where the scheme stays positive on a
# segment from the vertex across the cell: along a segment of parameter t in [0, 1], the
# derivative data enter as sum_a h_a f_a <= sum_a h_a G_a, so
#   * the first-order Taylor term of taylor_blend, f + t sum_a h_a f_a, stays >= 0 if that is <= f: 1;
#   * a cubic Hermite segment stays >= 0 when its end slopes are within 3 f of its ends
#     (the classical sufficient condition for positive cubic Hermite interpolation): 3.
SCHEMES: dict[str, Scheme] = {s.name: s for s in (
    Scheme("taylor_blend", lambda t, h, v, g, w: interpolation.taylor_blend(t, h, v, g), uses_gradients=True, stores_twists=False, continuous=False,
           slope_bound=1.0, title="the trilinear blend of the corners' first-order Taylor expansions (order 2)"),
    Scheme("trilinear", lambda t, h, v, g, w: interpolation.trilinear(t, v), uses_gradients=False, stores_twists=False, continuous=True,
           slope_bound=None, title="trilinear interpolation of the corner values (order 2)"),
    Scheme("hermite", interpolation.hermite, uses_gradients=True, stores_twists=True, continuous=True,
           slope_bound=3.0, title="tricubic Hermite from values, gradients and twists (the paper's; order 3-4)"),
)}
DEFAULT_SCHEME = "taylor_blend"


def scheme(name: str) -> Scheme:
    """The scheme called ``name``; ValueError names the choices."""
    try:
        return SCHEMES[name]
    except KeyError:
        raise ValueError(f"interpolation must be one of {', '.join(SCHEMES)}, got {name!r}") from None


RELATIVE_FLOOR = 1e-3
"""eigen_relative divides by the shaded size of the lighting, floored at this fraction of the largest
over the root cells' vertices, so that dark regions do not split without end."""


def band_sizes(band_weights: np.ndarray):
    """(W_cl sqrt((2l+1)/(4 pi)) (3, L), the first index of each band): what every per-vertex size
    weights a band's coefficients with (|sum_m c_lm Y_lm| <= sqrt((2l+1)/(4 pi)) |c_l.|), and where
    the band starts (band l holds i = l^2 .. (l+1)^2 - 1)."""
    bands = band_weights.shape[1]
    return band_weights * np.sqrt((2 * np.arange(bands) + 1) / (4 * math.pi))[None, :], np.arange(bands) ** 2


def shaded_size(band_weights: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """sum_l W_cl sqrt((2l+1)/(4 pi)) |c_l.,c|_2 of (m, 3, B, ...) coefficients: (m, 3, ...)."""
    scale, starts = band_sizes(band_weights)
    per_band = np.sqrt(np.add.reduceat(coefficients * coefficients, starts, axis=2))
    return np.einsum("cl,mcl...->mc...", scale, per_band)


@dataclass(frozen=True)
class Metric:
    """An adaptive grid's error estimate of a cell from its corners' Hessians.

    ``hessian_form``: the Hessian entries a vertex accumulates over lights ("diagonal": xx yy zz, or
    "packed": all six); ``factor``: per vertex, from those, the (m, 3 channels, k) that the estimate
    reads; ``estimate``: per cell, from the cell sizes squared h2 (n, 3) and its corners' factors
    (n, 8, 3, k) and (for a relative metric) value sizes (n, 8, 3) with their floor."""
    name: str
    hessian_form: str
    factor_width: int
    relative: bool
    title: str

    def factor(self, band_weights: np.ndarray, hessians: np.ndarray) -> np.ndarray:
        """(m, 3, factor_width) from (m, 3, B, 3) diagonals or (m, 3, B, 6) packed Hessians."""
        if self.hessian_form == "diagonal":                                  # per axis: |H_aa,l.|
            return shaded_size(band_weights, hessians if hessians.shape[-1] == 3 else hessians[..., [0, 3, 5]])
        full = hessians[..., [[0, 1, 2], [1, 3, 4], [2, 4, 5]]]              # (m, 3, B, 3, 3)
        largest = np.abs(np.linalg.eigvalsh(full)).max(axis=-1)              # (m, 3, B)
        return shaded_size(band_weights, largest)[..., None]

    def estimate(self, h2: np.ndarray, factors: np.ndarray, value_sizes=None, floor: float = 0.0) -> np.ndarray:
        if self.name == "diagonal":                 # 1/8 sum_a |H_aa| h_a^2, largest corner (grid.py docstring)
            worst = factors.max(axis=1)             # (n, 3 channels, 3 axes)
            return np.einsum("na,nca->nc", h2 / 8, worst).max(axis=1)
        factor = factors[..., 0]                    # (n, 8, 3): the paper's |lambda|_max
        if self.relative:
            factor = factor / np.maximum(value_sizes, floor)
        return h2.sum(axis=1) / 2 * factor.max(axis=(1, 2))      # |lambda|_max |dx|^2 / 2, dx the diagonal


METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("diagonal", "diagonal", 3, relative=False,
           title="1/8 sum_a |H_aa| h_a^2: the leading error of the trilinear Taylor blend (the default)"),
    Metric("eigen_absolute", "packed", 1, relative=False,
           title="the paper's |lambda|_max |dx|^2 / 2, the largest-magnitude Hessian eigenvalue"),
    Metric("eigen_relative", "packed", 1, relative=True,
           title="the paper's metric relative to the shaded size of the lighting at the corner"),
)}
DEFAULT_METRIC = "diagonal"


def metric(name: str) -> Metric:
    """The metric called ``name``; ValueError names the choices."""
    try:
        return METRICS[name]
    except KeyError:
        raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {name!r}") from None


def hessian_form(metric_: Metric, scheme_: Scheme) -> str:
    """What an adaptive vertex accumulates of its Hessians: the metric's entries, all six where the
    scheme keeps the twists too."""
    return "packed" if scheme_.stores_twists else metric_.hessian_form
