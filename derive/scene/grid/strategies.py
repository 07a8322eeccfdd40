"""The lighting grid's strategies, each named once: how a cell interpolates its corners (schemes)
and how an adaptive grid decides where to split (metrics).

A scene file names them (``grid.interpolation``, ``grid.metric``); the NumPy grid builder
(:mod:`derive.scene.grid.grid`, the test oracle), the C++ builder (``generated/cpp/shh_grid.hpp``,
whose policies are printed from these tables by ``derive.codegen.grid``) and the lookups read
the same entries.  Adding one is an entry here and its code in each of them; nothing else
dispatches on the names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ...conventions import Level
from . import interpolation


@dataclass(frozen=True)
class Scheme:
    """How a cell turns its 8 corners' data into a value inside (derive.scene.grid.interpolation)."""
    name: str
    interpolate: Callable          # (t, h, values, gradients, twists) -> interpolant (derive.scene.grid.interpolation)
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
    """An adaptive grid's error estimate of a cell (the builders' ``estimate``).

    What it reads is declared here and printed into the C++ builder's policy:

    * ``hessian_form``: the Hessian entries a vertex accumulates over lights ("diagonal": xx yy zz,
      "packed": all six, "none": no Hessian, the vertices are lit at the gradient level);
    * ``factor_width``: per vertex and channel, the size factors the corner metrics keep (3 per axis
      for ``diagonal``, 1 for the eigenvalue metrics, 0 for none);
    * ``relative``: divided by the corner's shaded value size (eigen_relative);
    * ``consistency``: the Hermite-consistency estimate (:func:`hermite_consistency`), from each
      vertex's value, gradient and Hessian diagonal per coefficient;
    * ``distance``: the light-distance bound (:func:`distance_bound`) over every light near the cell
      ("all"), or over the lights the corners cannot resolve ("unresolved"), or none;
    * ``oracle``: the true interpolation error at sample points inside the cell (studies only);
    * ``display``: the estimate in display units (times the tone map's slope at the cell's darkest
      corner, :func:`display_slope`), so that a tolerance means the same in every scene;
    * ``order``: the power of the cell size the estimate falls with (2: the linear blend's h^2 f'';
      4: cubic Hermite's h^4 f^(4)). A refinement pass splits the leaves whose estimate is above the
      tolerance and within a factor 2^order of the largest: splitting the worst leaf divides its
      estimate by about 2^order, so a leaf below that is not yet the worst that any split would leave
      (the greedy order, in passes).
    """
    name: str
    hessian_form: str
    factor_width: int
    relative: bool
    title: str
    consistency: bool = False
    distance: str = "none"
    oracle: bool = False
    display: bool = False
    order: int = 2


METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("diagonal", "diagonal", 3, relative=False,
           title="1/8 sum_a |H_aa| h_a^2: the leading error of the trilinear Taylor blend"),
    Metric("eigen_absolute", "packed", 1, relative=False,
           title="the paper's |lambda|_max |dx|^2 / 2, the largest-magnitude Hessian eigenvalue"),
    Metric("eigen_relative", "packed", 1, relative=True,
           title="the paper's metric relative to the shaded size of the lighting at the corner"),
    Metric("hermite_consistency", "diagonal", 0, relative=False, consistency=True, order=4,
           title="h^2/32 times the mismatch of each edge's cubic Hermite second derivative with the Hessian"),
    Metric("light_distance", "none", 0, relative=False, distance="all", order=4,
           title="a bound on cubic Hermite's error from each light's distance, radius and power"),
    Metric("hermite_combined", "diagonal", 0, relative=False, consistency=True, distance="unresolved", display=True,
           order=4,
           title="Hermite consistency, plus the distance bound of the lights the corners cannot resolve, in display units"),
    Metric("oracle", "none", 0, relative=False, oracle=True, display=True, order=4,
           title="the true interpolation error at 27 points inside the cell (studies only: it lights them)"),
)}
DEFAULT_METRIC = "diagonal"
SCHEME_DEFAULT_METRIC = {"hermite": "hermite_combined"}
"""The metric a scheme refines by unless the scene names one: hermite's is the estimate of its own error."""


def default_metric(scheme_name: str) -> str:
    return SCHEME_DEFAULT_METRIC.get(scheme_name, DEFAULT_METRIC)


def _corner_factor_estimate(metric_: Metric, h2, factors, value_sizes, floor):
    if metric_.name == "diagonal":              # 1/8 sum_a |H_aa| h_a^2, largest corner (grid.py docstring)
        worst = factors.max(axis=1)             # (n, 3 channels, 3 axes)
        return np.einsum("na,nca->nc", h2 / 8, worst).max(axis=1)
    factor = factors[..., 0]                    # (n, 8, 3): the paper's |lambda|_max
    if metric_.relative:
        factor = factor / np.maximum(value_sizes, floor)
    return h2.sum(axis=1) / 2 * factor.max(axis=(1, 2))      # |lambda|_max |dx|^2 / 2, dx the diagonal


def metric(name: str) -> Metric:
    """The metric called ``name``; ValueError names the choices."""
    try:
        return METRICS[name]
    except KeyError:
        raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {name!r}") from None


def metric_factor(metric_: Metric, band_weights: np.ndarray, hessians: np.ndarray) -> np.ndarray:
    """(m, 3, factor_width) from (m, 3, B, 3) diagonals or (m, 3, B, 6) packed Hessians: what a corner
    metric keeps per vertex (``diagonal``: |H_aa,l.| per axis; the eigenvalue metrics: |lambda|_max)."""
    if metric_.factor_width == 0:
        return np.zeros(hessians.shape[:2] + (0,))
    if metric_.hessian_form == "diagonal":                                   # per axis: |H_aa,l.|
        return shaded_size(band_weights, hessians if hessians.shape[-1] == 3 else hessians[..., [0, 3, 5]])
    full = hessians[..., [[0, 1, 2], [1, 3, 4], [2, 4, 5]]]                  # (m, 3, B, 3, 3)
    largest = np.abs(np.linalg.eigvalsh(full)).max(axis=-1)                  # (m, 3, B)
    return shaded_size(band_weights, largest)[..., None]


def corner_estimate(metric_: Metric, h2: np.ndarray, factors: np.ndarray, value_sizes=None,
                    floor: float = 0.0) -> np.ndarray:
    """(n,) the corner metrics' estimate (diagonal, eigen_*) from the cell sizes squared h2 (n, 3) and
    the corners' factors (n, 8, 3, k) and (relative) value sizes (n, 8, 3) with their floor."""
    return _corner_factor_estimate(metric_, h2, factors, value_sizes, floor)


# --- Hermite consistency -----------------------------------------------------------------------
#
# On an edge of length h along axis a, the cubic Hermite segment through the end values f0, f1 and
# slopes g0, g1 has at its ends the second derivatives
#     p0 = (6 (f1 - f0) - h (4 g0 + 2 g1)) / h^2,   p1 = (6 (f0 - f1) + h (2 g0 + 4 g1)) / h^2.
# A cubic field has f_aa = p at both ends. For f with a constant fourth derivative c, the segment's
# error is c/24 t^2 (1 - t)^2 h^4 (largest c h^4 / 384 at the middle) and the mismatch f_aa - p is
# c h^2 / 12 at both ends: the largest error is h^2 / 32 times the mismatch. Per channel the
# mismatch vector over the coefficients is band-weighted (shaded_size); per axis the worst of the
# axis's 4 edges and 2 ends is taken, and the axes add (the tensor product's error is the sum of
# the 1-D errors to leading order).
CONSISTENCY_FACTOR = 1.0 / 32.0
EDGES = tuple((a, k, k | (1 << a)) for a in range(3) for k in range(8) if not k & (1 << a))
"""The cell's 12 edges: (axis, low corner, high corner), corner k = i + 2 j + 4 l."""


def hermite_consistency(h: np.ndarray, values, gradients, diagonals, band_weights) -> np.ndarray:
    """(n, 3 channels): sum_a h_a^2 / 32 max over the a-edges and ends of the band-weighted mismatch
    between the corners' f_aa and the second derivative of the edge's cubic Hermite segment.
    h (n, 3); values (n, 8, 3, B); gradients and diagonals (n, 8, 3, B, 3) [f_x..] and [f_xx, f_yy, f_zz]."""
    total = np.zeros(values.shape[0:1] + (3,))
    for a in range(3):
        ha = h[:, a][:, None, None]
        worst = np.zeros_like(total)
        for axis, k0, k1 in EDGES:
            if axis != a:
                continue
            f0, f1 = values[:, k0], values[:, k1]
            g0, g1 = gradients[:, k0, ..., a], gradients[:, k1, ..., a]
            p0 = (6 * (f1 - f0) - ha * (4 * g0 + 2 * g1)) / (ha * ha)
            p1 = (6 * (f0 - f1) + ha * (2 * g0 + 4 * g1)) / (ha * ha)
            for mismatch in (diagonals[:, k0, ..., a] - p0, diagonals[:, k1, ..., a] - p1):
                worst = np.maximum(worst, shaded_size(band_weights, mismatch))
        total += CONSISTENCY_FACTOR * h[:, a][:, None] ** 2 * worst
    return total


# --- the light-distance bound -------------------------------------------------------------------
#
# A light j (centre y, radius r) gives each coefficient A(d) g(w), d = |y - x|, w its direction, A
# falling as the cap's solid angle Omega(r, d) ~ pi r^2 / d^2 and g a band-limited function of degree
# <= l of the direction. On a segment of the cell along axis a, cubic Hermite errs by at most
# h_a^4 / 384 max |d^4 f / dx_a^4| (the classical remainder). Bounding the fourth derivative by
# Leibniz's rule with |A^(k)| <= (k+1)! A / rho^k (the radial profile 1/d^2's) and
# |g^(j)| <= (l+1)(l+2)...(l+j) max|g| / rho^j (Bernstein's inequality for degree-l harmonics, one
# more factor per order for the normalisation x/|x|), rho the distance to the light's surface, gives
#     |d^4 f| <= C4(l) A / rho^4,   C4(l) = sum_k binom(4, k) (k+1)! (l+1)_(4-k).
# The three axes' errors add, each interpolated again by the other axes' Hermite operators (norm at
# most 1.3 each: TENSOR_FACTOR = 1.3^2 covers two of them). The shaded size of A is at most
# radiance_c K_c Omega (K_c = lighting.kernel_bound, as the culling bound), and only shading points
# count: none is closer to the light than its clearance, so d = max(distance from the cell to y,
# clearance). The combined metric takes only the lights its corners cannot resolve, rho below the
# cell's largest side: none of them is farther than DISTANCE_REACH cell diagonals (for r below three
# sides), which the builders use to skip the rest quickly.
TENSOR_FACTOR = 1.69
DISTANCE_REACH = 4.0


def fourth_derivative_factor(bands: int) -> float:
    """C4(l) / 384 times TENSOR_FACTOR for l = bands - 1 (see above)."""
    l = bands - 1
    total = 0.0
    for k in range(5):
        rising = math.prod(range(l + 1, l + 1 + 4 - k))
        total += math.comb(4, k) * math.factorial(k + 1) * rising
    return TENSOR_FACTOR * total / 384.0


def distance_bound(lo: np.ndarray, hi: np.ndarray, centers, radii, clearance, peaks_rgb, bands: int,
                   unresolved_only: bool) -> np.ndarray:
    """(n, 3 channels) the bound above for cells [lo, hi] (n, 3), summed over the lights (with
    ``unresolved_only``: over those within DISTANCE_REACH cell diagonals whose distance to their surface,
    rho, is below the cell's largest side, which its corners cannot resolve). ``peaks_rgb`` (M, 3):
    radiance_jc K_c per light and channel."""
    h = hi - lo
    nearest = np.clip(centers[None, :, :], lo[:, None, :], hi[:, None, :])
    d = np.linalg.norm(nearest - centers[None, :, :], axis=2)                     # (n, M)
    d_eff = np.maximum(d, clearance[None, :])
    rho = d_eff - radii[None, :]
    diagonal = np.linalg.norm(h, axis=1)[:, None]
    near = np.ones(d.shape, bool)
    if unresolved_only:
        near = (d <= DISTANCE_REACH * diagonal) & (rho < h.max(axis=1)[:, None])
    ratio = np.einsum("na,nm->nm", h ** 4, rho ** -4.0)
    rho2 = (radii[None, :] / d_eff) ** 2
    omega = 2 * np.pi * rho2 / (1 + np.sqrt(1 - rho2))
    term = np.where(near, fourth_derivative_factor(bands) * omega * ratio, 0.0)
    return term @ peaks_rgb


# --- display units ------------------------------------------------------------------------------
#
# Images are compared after the tone map clip(e x, 0, 1)^(1/gamma) (derive.scene.render.render.tone_map),
# so an error dx of radiance x shows as (e / gamma) (e x)^(1/gamma - 1) dx. A display-referred
# estimate multiplies by that slope at the cell's darkest corner (the shaded value size, floored
# at DISPLAY_FLOOR of the display's white and capped at the white): its tolerance is a display
# error, the same in every scene.
DISPLAY_FLOOR = 1e-3


def display_slope(value_sizes: np.ndarray, exposure: float, gamma: float) -> np.ndarray:
    """(n, 3) the tone map's slope at the darkest corner's shaded size per channel; value_sizes (n, 8, 3)."""
    level = np.clip(exposure * value_sizes.min(axis=1), DISPLAY_FLOOR, 1.0)
    return exposure / gamma * level ** (1.0 / gamma - 1.0)


# --- which lights a Hessian-level vertex takes with their Hessians ----------------------------------
#
# A light at distance d from a vertex whose cells have size ~support s contributes second derivatives
# ~ f / d^2: to the stored twists, which the tricubic weighs by h^2 (4/27)^2, a part of relative size
# below (s / d)^2 (4/27)^2. With hessian_reach = k > 0 the lights beyond k supports are lit at the
# gradient level (values and gradients exact), the near ones with their Hessians: only for metrics
# that read no Hessian (light_distance, oracle), where the Hessians serve the twists alone. The
# estimates that read Hessians need every light's: the corner metrics read whole Hessians, and the
# consistency estimate compares each edge's two ends, whose near lights differ (measured: a cell
# straddling the reach took a jump of a light's whole value into its mismatch). The default lights
# every light with its Hessian.
HESSIAN_REACH = 0.0


# --- the oracle --------------------------------------------------------------------------------
ORACLE_T = (0.25, 0.5, 0.75)
ORACLE_POINTS = np.array([[x, y, z] for z in ORACLE_T for y in ORACLE_T for x in ORACLE_T])
"""The oracle's 27 sample points in a cell's local coordinates (x fastest)."""

# --- hanging vertices and the slope limiter ---------------------------------------------------------
HANGING_RULES = ("constrain", "subdivide")
"""constrain: each hanging vertex is overwritten with its coarser leaf's interpolant (the rule before);
subdivide: the coarser leaf is split for lookup only, its new corners derived from its interpolant,
every lit vertex keeping its own data (derive.scene.grid.grid.subdivide_hanging)."""
DEFAULT_HANGING = "subdivide"
TWIST_LIMITS = ("joint", "separate", "gradients")
"""joint: the stored twists' reach adds to the gradients' in one theta (the rule before); separate: the
gradients and the twists each get their own theta (grid.limit_slopes); gradients: a uniform grid's
rule for every grid, the gradients' theta from their own reach alone, and estimated twists then taken
from the limited gradients (as a uniform grid's are, per cell), lit twists with a theta of their own."""
DEFAULT_TWIST_LIMIT = "joint"
"""With estimated twists (the default) the twists are differences of the gradients, and counting their
reach fully is what keeps the grids positive. The gradients rule limits an adaptive grid as a
uniform one (on near_lights at depth 4 it scales 189 of 18,909 adaptive vertices, the uniform grid
297 of 18,914, the joint rule 1,927) and, tried as the default, its adaptive PSNR was higher on 27
of 45 rows of paper_checks/stability.md and lower on 2 (by 0.56 dB at most), but it left 4 and 2 negative pixels
on the stability test's small near_lights at depths 1 and 2, the joint rule none: near-black pixels
(reference 2-5e-4, brightest 0.27, the most negative -2.1e-4) in virtual leaves of a coarse leaf with
4 or 7 derived corners. Not the cause (each measured, each still left
1-4 negative pixels): the per-vertex twists (per-cell twists from the gradients, as a uniform grid
has, left 3 and 2), their size (a theta of their own, or of the gradients' slack), a hanging vertex's
h (from the leaf it hangs on), the hanging rule (constrain left 4, 2 and 1). The separate rule left
3 there too (with lit twists it was the better one; estimators.md shows both)."""
TWIST_WEIGHT = 4.0 / 27.0
"""The separate limiter: what a twist's reach h_b h_c T_bc counts against a slope's h_a G_a in the
gradients' theta. Along an edge a corner's slope enters through a cubic Hermite slope basis, at most
4/27; on a face a corner's twist enters through the product of two, at most (4/27)^2: a twist of the
same reach moves the interpolant 4/27 as far. (Counting it fully, the joint rule, flattens the
gradients beside a light whose twists are steep; leaving it out let a coarse adaptive grid of the
stability test go negative at dark pixels.)"""


TWIST_SOURCES = ("lit", "estimated")
"""Where an adaptive hermite grid's twists (f_yz, f_xz, f_xy) come from. lit: each vertex's from its
Hessian (the lighting accumulates all six Hessian entries per light); estimated: from the lit gradients,
per vertex, by differences along the edges of its coarsest leaves (grid.vertex_twists), so that the
lighting accumulates only the Hessian entries the metric reads (the diagonal, for the Hermite
consistency): the paper's lit data, values and gradients, at the cost of a gradient vertex plus the
diagonal. Either way the twists are stored per vertex, which keeps the grid continuous across depths."""
DEFAULT_TWIST_SOURCE = "estimated"


def twist_source(name: str) -> str:
    if name not in TWIST_SOURCES:
        raise ValueError(f"twists must be one of {', '.join(TWIST_SOURCES)}, got {name!r}")
    return name


def stores_twists(scheme_: Scheme, source: str) -> bool:
    """Whether an adaptive grid of ``scheme_`` keeps per-vertex twists from its Hessians."""
    return scheme_.stores_twists and twist_source(source) == "lit"


def hanging_rule(name: str) -> str:
    if name not in HANGING_RULES:
        raise ValueError(f"hanging must be one of {', '.join(HANGING_RULES)}, got {name!r}")
    return name


def twist_limit(name: str) -> str:
    if name not in TWIST_LIMITS:
        raise ValueError(f"twist_limit must be one of {', '.join(TWIST_LIMITS)}, got {name!r}")
    return name


def hessian_form(metric_: Metric, scheme_: Scheme, source: str = DEFAULT_TWIST_SOURCE) -> str:
    """What an adaptive vertex accumulates of its Hessians: the metric's entries, all six where the
    grid keeps lit twists too; "none" (gradient-level vertices) where neither reads a Hessian."""
    if stores_twists(scheme_, source):
        return "packed"
    return metric_.hessian_form
