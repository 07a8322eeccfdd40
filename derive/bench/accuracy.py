"""Accuracy side of the benchmark: test directions, the mpmath reference, error metrics.

Conventions: orthonormal real SH with the Condon-Shortley phase, index i = l(l+1)+m;
values (N, L*L), gradients (N, L*L, 3), Hessians (N, L*L, 3, 3) of Y(v/|v|).

Error metrics (``errors``)
--------------------------
For every entry e of every quantity of the level (values; values and gradients; values,
gradients and Hessians), the absolute error is |got - ref|.  The relative error divides it
by a per-band scale: for each point p, band l and quantity kind (value, gradient,
Hessian), scale = max |ref| over the 2l+1 orders m of that band and, for derivatives, over
all components (3 or 9).  So an entry is judged against the size of its band at that point
rather than its own size, which is often zero or tiny (nodes, components that vanish by
symmetry).  The scale is floored at ``SCALE_FLOOR`` = 1e-300 only to avoid 0/0: where a
band of the reference is identically zero (the gradient and Hessian of l = 0) any non-zero
``got`` there gives an enormous relative error, deliberately: those entries must be zero.
Non-finite entries of ``got`` (NaN, +-Inf) are never dropped: they make every error of
their quantity and every aggregated error inf, and they are counted in ``n_nonfinite``.
"""
from __future__ import annotations

import math

import numpy as np

from .. import reference as _reference
from ..conventions import LEVELS

KINDS = tuple(LEVELS)
SCALE_FLOOR = 1e-300
POLE_OFFSETS = (1e-15, 1e-12, 1e-9, 1e-6, 1e-3)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_directions(n: int, seed: int) -> np.ndarray:
    """``n`` directions uniform on the sphere (normalised Gaussian rows), float64 (n, 3)."""
    return _unit(np.random.default_rng(seed).normal(size=(int(n), 3)))


def hard_directions() -> tuple[list[str], np.ndarray]:
    """Names and (M, 3) float64 unit rows of the directions that break naive formulas.

    In this order (47 rows):
      the exact north and south poles;
      for eps in 1e-15, 1e-12, 1e-9, 1e-6, 1e-3 and each pole (north first):
        (eps, 0, +-sqrt(1 - eps^2)) and (eps cos 1, eps sin 1, +-sqrt(1 - eps^2));
      the equator at azimuths k pi/6, k = 1..11, computed as (cos, sin, 0) in float64 (so the
        k = 3, 6, 9 rows are within 2e-16 of the y and x axes, not on them);
      the exact axes +x, -x, +y, -y, +z, -z (the last two repeat the poles, under axis names);
      the eight octant diagonals (+-1, +-1, +-1)/sqrt 3.
    The near-pole rows are not renormalised (that could change the offset); they are unit to
    within one rounding (for eps <= 1e-8, sqrt(1 - eps^2) rounds to exactly 1)."""
    names, rows = ["north pole", "south pole"], [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
    for eps in POLE_OFFSETS:
        zc = math.sqrt(1.0 - eps * eps)
        for pole, sign in (("north", 1.0), ("south", -1.0)):
            names.append(f"{pole} pole + {eps:g} (phi=0)")
            rows.append([eps, 0.0, sign * zc])
            names.append(f"{pole} pole + {eps:g} (phi=1)")
            rows.append([eps * math.cos(1.0), eps * math.sin(1.0), sign * zc])
    for k in range(1, 12):
        phi = k * math.pi / 6
        names.append(f"equator phi={k}pi/6")
        rows.append([math.cos(phi), math.sin(phi), 0.0])
    for name, row in (("+x", [1, 0, 0]), ("-x", [-1, 0, 0]), ("+y", [0, 1, 0]), ("-y", [0, -1, 0]),
                      ("+z", [0, 0, 1]), ("-z", [0, 0, -1])):
        names.append(f"axis {name}")
        rows.append([float(c) for c in row])
    s = 1.0 / math.sqrt(3.0)
    for sx in (1, -1):
        for sy in (1, -1):
            for sz in (1, -1):
                names.append("diagonal ({}{}{})".format(*("+" if c > 0 else "-" for c in (sx, sy, sz))))
                rows.append([sx * s, sy * s, sz * s])
    return names, np.array(rows, dtype=np.float64)


# --- the reference --------------------------------------------------------------

_CACHE: dict = {}


def _key(xyz: np.ndarray, dps: int):
    return (xyz.shape, xyz.tobytes(), int(dps))


def slice_bands(arrays, bands: int):
    """The leading bands of reference arrays (values[, grads[, hessians]]): index i = l(l+1)+m
    puts band l at columns l^2 .. (l+1)^2 - 1, so fewer bands are the first L*L columns."""
    size = bands * bands
    out = tuple(a[:, :size] for a in arrays)
    if out and out[0].shape[1] != size:
        raise ValueError(f"arrays hold {out[0].shape[1]} coefficients, fewer than {bands} bands need")
    return out


def reference(xyz, bands: int, dps: int = 50):
    """(values, grads, hessians) in float64 from ``derive.reference.evaluate`` at ``dps`` digits.

    Cached in-process by (xyz bytes, dps): a request for fewer bands than a cached entry is a
    slice of it; more bands recompute (and replace the entry).  The arrays are read-only
    (they are shared by the cache); copy them to modify."""
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"xyz must have shape (N, 3), got {xyz.shape}")
    key = _key(xyz, dps)
    cached = _CACHE.get(key)
    if cached is None or cached[0].shape[1] < bands * bands:
        arrays = _reference.evaluate(xyz, bands, dps=dps, condon_shortley=True)
        for a in arrays:
            a.setflags(write=False)
        _CACHE[key] = cached = arrays
    return slice_bands(cached, bands)


def clear_reference_cache() -> None:
    _CACHE.clear()


# --- error metrics ----------------------------------------------------------------

def _bands_of(values: np.ndarray) -> int:
    size = values.shape[1]
    bands = math.isqrt(size)
    if bands * bands != size:
        raise ValueError(f"{size} coefficients is not a square number of bands")
    return bands


def band_scale(ref: np.ndarray, bands: int) -> np.ndarray:
    """Per (point, band) max |ref| over the band's orders and all components: (N, bands),
    floored at SCALE_FLOOR."""
    a = np.abs(ref.reshape(ref.shape[0], ref.shape[1], -1)).max(axis=2)  # (N, L*L)
    starts = np.arange(bands) ** 2
    return np.maximum(np.maximum.reduceat(a, starts, axis=1), SCALE_FLOOR)


def errors(got, ref, level: str) -> dict:
    """Absolute and band-relative errors of ``got`` against ``ref`` (see the module docstring).

    ``got`` and ``ref`` are tuples (values[, grads[, hessians]]); the first 1, 2 or 3 entries
    are used for level "value", "grad", "hessian".  ``ref`` may hold more bands than ``got``
    (it is sliced).  Returns

        {"max_abs_err", "rms_abs_err", "max_rel_err", "rms_rel_err",  # over all entries
         "n_entries", "n_nonfinite",
         "value": {"max_abs", "max_rel", "rms_abs", "rms_rel", "n_nonfinite"}, "grad": {...}, ...,
         "worst": {"kind", "point", "index", "component"}}   # largest relative error

    where the per-kind dicts are present for the kinds of the level only, and "worst" locates
    the first non-finite entry if there is one."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    n_kinds = LEVELS.index(level) + 1
    if isinstance(got, np.ndarray):
        got = (got,)
    if isinstance(ref, np.ndarray):
        ref = (ref,)
    if len(got) < n_kinds or len(ref) < n_kinds:
        raise ValueError(f"level {level!r} needs {n_kinds} arrays, got {len(got)} and {len(ref)}")
    bands = _bands_of(np.asarray(got[0]))
    ref = slice_bands(tuple(np.asarray(r, dtype=np.float64) for r in ref[:n_kinds]), bands)
    band_of_i = np.repeat(np.arange(bands), 2 * np.arange(bands) + 1)

    out: dict = {}
    abs_max = rel_max = 0.0
    abs_sq = rel_sq = 0.0
    n_entries = n_nonfinite = 0
    worst, worst_rel = None, -1.0
    for kind, g, r in zip(KINDS, got, ref):
        g = np.asarray(g)
        if g.shape != r.shape:
            raise ValueError(f"{kind}: got shape {g.shape}, reference {r.shape}")
        g = g.astype(np.float64)
        scale = band_scale(r, bands)[:, band_of_i]  # (N, L*L)
        scale = scale.reshape(scale.shape + (1,) * (r.ndim - 2))
        finite = np.isfinite(g)
        nf = int(g.size - np.count_nonzero(finite))
        with np.errstate(invalid="ignore", over="ignore"):
            err = np.abs(g - r)
        err[~finite] = np.inf
        rel = err / scale
        if nf:
            k_abs_max = k_rel_max = k_abs_rms = k_rel_rms = math.inf
            loc = np.argwhere(~finite)[0]
            if worst_rel < math.inf:
                worst, worst_rel = (kind, loc), math.inf
        else:
            k_abs_max, k_rel_max = float(err.max(initial=0.0)), float(rel.max(initial=0.0))
            k_abs_rms = float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0
            k_rel_rms = float(np.sqrt(np.mean(rel ** 2))) if rel.size else 0.0
            if rel.size and k_rel_max > worst_rel:
                worst, worst_rel = (kind, np.unravel_index(np.argmax(rel), rel.shape)), k_rel_max
        out[kind] = {"max_abs": k_abs_max, "max_rel": k_rel_max, "rms_abs": k_abs_rms, "rms_rel": k_rel_rms,
                     "n_nonfinite": nf}
        abs_max, rel_max = max(abs_max, k_abs_max), max(rel_max, k_rel_max)
        if nf:
            abs_sq = rel_sq = math.inf
        else:
            abs_sq += float(np.sum(err ** 2))
            rel_sq += float(np.sum(rel ** 2))
        n_entries += g.size
        n_nonfinite += nf
    out.update(max_abs_err=abs_max, max_rel_err=rel_max,
               rms_abs_err=math.sqrt(abs_sq / n_entries) if n_entries else 0.0,
               rms_rel_err=math.sqrt(rel_sq / n_entries) if n_entries else 0.0,
               n_entries=n_entries, n_nonfinite=n_nonfinite)
    if worst is not None:
        kind, loc = worst
        loc = [int(c) for c in loc]
        out["worst"] = {"kind": kind, "point": loc[0], "index": loc[1], "component": loc[2:]}
    return out
