"""Peer implementations for the benchmark, all returning THIS project's convention.

Every peer is ``f(xyz, bands, level) -> tuple`` with level "value" -> (values,), "grad" ->
(values, grads), "hessian" -> (values, grads, hessians): orthonormal real SH with the
Condon-Shortley phase, i = l(l+1)+m, arrays (N, L*L), (N, L*L, 3), (N, L*L, 3, 3), the
derivatives being those of the zero-homogeneous extension Y(v/|v|) (on the unit sphere:
the Cartesian derivatives of Y(v/|v|)).

numpy_shh          the project's generated NumPy backend (generated/python/shh_kernels, backend="numpy").
native_shh         shh_kernels' compiled path (extension shh_native, backend="native"): the
                   generated C++ AoS batch kernels on NumPy arrays; ``packed=True`` returns the
                   Hessians as six entries (timed so), expanded to 3x3 only for scoring.
sphericart_python  sphericart.SphericalHarmonics: no Condon-Shortley phase, so
                   Y_ours = (-1)^|m| Y_sphericart; its derivative arrays are (N, 3, L*L) and
                   (N, 3, 3, L*L) and are moved to ours.  The conversion is a sign multiply
                   and a copy per array; pass ``convert=False`` to time sphericart's own call
                   only (then the result is in sphericart's convention).
scipy_sph_harm     scipy.special.sph_harm_y_all (complex SH with the Condon-Shortley phase,
                   derivatives in theta and phi), made real as
                   Y_l^m = sqrt2 Re Y_l^m (m > 0), Y_l^0 (m = 0), sqrt2 Im Y_l^|m| (m < 0),
                   and moved to Cartesian derivatives by the chain rule below.  It divides
                   by sin(theta): at the exact poles (x = y = 0) its gradients and Hessians are
                   NaN (set here, not an exception), and near them they lose accuracy.

Chain rule used by scipy_sph_harm (t = theta, p = phi, s = sin t, c = cos t, at |v| = 1):
    e_r = (s cos p, s sin p, c), e_t = (c cos p, c sin p, -s), e_p = (-sin p, cos p, 0).
    theta(v) and phi(v) are themselves 0-homogeneous, so Y(v/|v|) = Y(theta(v), phi(v)) and
        grad theta = e_t,            grad phi = e_p / s,
        Hess theta = -(e_r e_t^T + e_t e_r^T) + (c/s) e_p e_p^T,
        Hess phi   = -(1/s) (e_r e_p^T + e_p e_r^T) - (c/s^2) (e_t e_p^T + e_p e_t^T),
    (checked symbolically with sympy), whence
        grad Y = Y_t e_t + (Y_p/s) e_p,
        Hess Y = Y_tt e_t e_t^T + (Y_tp/s)(e_t e_p^T + e_p e_t^T) + (Y_pp/s^2) e_p e_p^T
                 + Y_t Hess theta + Y_p Hess phi.
theta is computed as atan2(hypot(x, y), z), not arccos(z): arccos(z) rounds every point
closer than about 1e-8 to a pole onto the pole.
"""
from __future__ import annotations

import functools
import importlib.util
import pathlib
import statistics
import time

import numpy as np
import shh_kernels

from ..conventions import LEVELS



def _check(xyz, bands, level):
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    if int(bands) < 1:
        raise ValueError(f"bands must be >= 1, got {bands!r}")
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"xyz must have shape (N, 3), got {xyz.shape}")
    return xyz, int(bands)


def _orders(bands: int) -> np.ndarray:
    """m for every index i = l(l+1)+m."""
    return np.concatenate([np.arange(-l, l + 1) for l in range(bands)])


@functools.lru_cache(maxsize=None)
def _cs_sign(bands: int) -> np.ndarray:
    """(-1)^|m| per index: the factor between the Condon-Shortley and sphericart's SH."""
    return (-1.0) ** np.abs(_orders(bands))


# --- the project's NumPy backend ---------------------------------------------------

def numpy_shh(xyz, bands, level):
    """The generated NumPy kernels (public functions sh, sh_grad, sh_hessian only)."""
    xyz, bands = _check(xyz, bands, level)
    k = shh_kernels
    if level == "value":
        return (k.sh(xyz, bands, backend="numpy"),)
    if level == "grad":
        return tuple(k.sh_grad(xyz, bands, backend="numpy"))
    return tuple(k.sh_hessian(xyz, bands, backend="numpy"))


def native_shh(xyz, bands, level, *, packed: bool = False, dtype=np.float64, expand: bool = True, out=None):
    """The compiled kernels (one thread), arrays allocated per call as a user's call does (or the
    caller's ``out``); float32 with ``dtype``. ``expand`` turns packed Hessians into 3x3 (for
    scoring; timed without)."""
    xyz = np.asarray(xyz, dtype=dtype)
    bands = int(bands)
    k = shh_kernels
    if level == "value":
        return (k.sh(xyz, bands, backend="native", out=None if out is None else out[0]),)
    if level == "grad":
        return tuple(k.sh_grad(xyz, bands, backend="native", out=out))
    out = k.sh_hessian(xyz, bands, packed=packed, backend="native", out=out)
    if not (packed and expand):
        return tuple(out)
    rows = [[0, 1, 2], [1, 3, 4], [2, 4, 5]]
    return out[0], out[1], out[2][..., rows]


# --- sphericart ---------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _sphericart_calculator(bands: int):
    import sphericart
    return sphericart.SphericalHarmonics(bands - 1)


def sphericart_python(xyz, bands, level, *, convert: bool = True):
    """sphericart's Python (NumPy, C++ inside) calculator, converted to this convention.

    sphericart's CPU code is OpenMP-parallel over points: the timing uses every thread that
    OMP_NUM_THREADS allows (set it before sphericart is first loaded to change that)."""
    xyz, bands = _check(xyz, bands, level)
    calc = _sphericart_calculator(bands)
    if level == "value":
        out = (calc.compute(xyz),)
    elif level == "grad":
        out = tuple(calc.compute_with_gradients(xyz))
    else:
        out = tuple(calc.compute_with_hessians(xyz))
    if not convert:
        return out
    sign = _cs_sign(bands)
    values = out[0] * sign
    if level == "value":
        return (values,)
    grads = np.moveaxis(out[1], 1, 2) * sign[None, :, None]  # (N, 3, L*L) -> (N, L*L, 3)
    if level == "grad":
        return values, grads
    hessians = np.moveaxis(out[2], (1, 2), (2, 3)) * sign[None, :, None, None]
    return values, grads, hessians


def sphericart_cpp_paths() -> dict:
    """Include and library directories of the sphericart C++ library shipped in the installed
    Python package: {"include": dir with sphericart.hpp, "lib": dir with libsphericart.so,
    "lib_file": that file, "libname": "sphericart"} (link with -L{lib} -l{libname}, and
    -Wl,-rpath,{lib} to find it at run time)."""
    spec = importlib.util.find_spec("sphericart")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("the sphericart Python package is not installed (pip install sphericart)")
    for base in map(pathlib.Path, spec.submodule_search_locations):
        include, lib = base / "include", base / "lib"
        lib_file = lib / "libsphericart.so"
        if (include / "sphericart.hpp").is_file() and lib_file.is_file():
            return {"include": str(include), "lib": str(lib), "lib_file": str(lib_file), "libname": "sphericart"}
    raise RuntimeError(f"sphericart is installed at {list(spec.submodule_search_locations)} but has no "
                       "include/sphericart.hpp and lib/libsphericart.so (a build without the C++ library?)")


# --- scipy --------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _real_parts(bands: int):
    """Per index i: degree l, |m|, whether to take the imaginary part, and the factor."""
    m = _orders(bands)
    l = np.repeat(np.arange(bands), 2 * np.arange(bands) + 1)
    factor = np.where(m == 0, 1.0, np.sqrt(2.0))
    return l, np.abs(m), m < 0, factor


def _to_real(c: np.ndarray, bands: int) -> np.ndarray:
    """scipy's (L, 2L-1, N, ...) complex array -> ours (N, L*L, ...) real."""
    l, am, imag, factor = _real_parts(bands)
    sel = c[l, am]  # (L*L, N, ...); order |m| sits at column |m| (negative orders wrap)
    real = np.where(imag.reshape((-1,) + (1,) * (sel.ndim - 1)), sel.imag, sel.real)
    real *= factor.reshape((-1,) + (1,) * (sel.ndim - 1))
    return np.moveaxis(real, 0, 1)


def _outer_sym(a, b):
    """a b^T + b a^T for (N, 3) rows: (N, 3, 3)."""
    ab = a[:, :, None] * b[:, None, :]
    return ab + np.swapaxes(ab, 1, 2)


def scipy_sph_harm(xyz, bands, level):
    """scipy.special.sph_harm_y_all with the chain rule of the module docstring.

    Gradients and Hessians are NaN at the exact poles (x = y = 0)."""
    import scipy.special
    xyz, bands = _check(xyz, bands, level)
    x, y, z = xyz.T
    rho = np.hypot(x, y)
    t, p = np.arctan2(rho, z), np.arctan2(y, x)
    diff_n = LEVELS.index(level)
    res = scipy.special.sph_harm_y_all(bands - 1, bands - 1, t, p, diff_n=diff_n)
    if diff_n == 0:
        return (_to_real(res, bands),)
    values = _to_real(res[0], bands)
    d1 = _to_real(res[1], bands)  # (N, L*L, 2): d/dtheta, d/dphi
    s, c, cp, sp = np.sin(t), np.cos(t), np.cos(p), np.sin(p)
    pole = rho == 0  # exact poles; sin(atan2(0, -1)) is 1.2e-16, not 0, at the south pole
    e_r = np.stack([s * cp, s * sp, c], axis=1)
    e_t = np.stack([c * cp, c * sp, -s], axis=1)
    e_p = np.stack([-sp, cp, np.zeros_like(sp)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_s = np.where(pole, np.nan, 1.0 / s)
        Y_t, Y_p = d1[..., 0], d1[..., 1] * inv_s[:, None]  # Y_p here is (1/s) dY/dphi
        grads = Y_t[..., None] * e_t[:, None, :] + Y_p[..., None] * e_p[:, None, :]
        if diff_n == 1:
            return values, grads
        d2 = _to_real(res[2], bands)  # (N, L*L, 2, 2)
        cot = c * inv_s
        tt = e_t[:, :, None] * e_t[:, None, :]
        pp = e_p[:, :, None] * e_p[:, None, :]
        tp = _outer_sym(e_t, e_p)
        hess_theta = -_outer_sym(e_r, e_t) + cot[:, None, None] * pp
        # s * Hess phi; dY/dphi * Hess phi = (dY/dphi / s) * (s Hess phi) = Y_p * hess_phi_s
        hess_phi_s = -(_outer_sym(e_r, e_p) + cot[:, None, None] * tp)
        q = lambda a: a[..., None, None]  # noqa: E731  (N, L*L) -> (N, L*L, 1, 1)
        w = lambda a: a[:, None, :, :]  # noqa: E731  (N, 3, 3) -> (N, 1, 3, 3)
        hessians = (q(d2[..., 0, 0]) * w(tt)
                    + q(d2[..., 0, 1] * inv_s[:, None]) * w(tp)
                    + q(d2[..., 1, 1] * (inv_s * inv_s)[:, None]) * w(pp)
                    + q(Y_t) * w(hess_theta)
                    + q(Y_p) * w(hess_phi_s))
    return values, grads, hessians


PYTHON_METHODS = {"numpy": numpy_shh, "sphericart-python": sphericart_python, "scipy": scipy_sph_harm}


def time_python(fn, xyz, bands, level, repeats, *, input_dtype=np.float64, **kwargs) -> float:
    """Median wall time per point in ns of ``fn(xyz, bands, level, **kwargs)``: one untimed
    warm-up call, then ``repeats`` timed calls (time.perf_counter_ns), median / len(xyz);
    ``xyz`` is handed over as a C-contiguous array of ``input_dtype``."""
    xyz = np.ascontiguousarray(xyz, dtype=input_dtype)
    if len(xyz) == 0:
        raise ValueError("time_python needs at least one point")
    fn(xyz, bands, level, **kwargs)
    times = []
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter_ns()
        fn(xyz, bands, level, **kwargs)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / len(xyz)
