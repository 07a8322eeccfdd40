"""``shh bench``: what accuracy costs in time, for every method on the same directions in one run.

Accuracy: every method's outputs on the same accuracy set (random directions and the hard set
of ``accuracy.hard_directions``) against the 50-digit mpmath reference, as max / RMS absolute
error and error relative to the band's magnitude (``accuracy.errors``).
Time: ns per point, median of repeated runs, in two regimes: "cache" (``points`` directions,
about 1,000, evaluated repeatedly) and "stream" (outputs of about 1 GiB, at most 2^24 points,
written to memory once per run; compiled methods only).
Bounds: compute = the op counter's flops per point / the core's measured peak flops per ns;
memory = bytes written per point / the measured write bandwidth for a buffer of that size;
``bound_ns`` is the larger (the tighter lower bound) and ``fraction_of_bound`` = bound_ns /
ns_per_point.  sphericart and the Python methods have no op count: their bound is memory only.
"""
from __future__ import annotations

import functools
import math
import os
import pathlib
import tempfile
import time

import numpy as np
import shh_kernels

from .. import compile_cache, machine
from ..codegen.counts import emitted_counts
from ..codegen.methods import METHODS
from ..conventions import LEVELS, Level
from . import accuracy, ml, native, peers

CPP_HEADERS = pathlib.Path(shh_kernels.get_include())  # the generated C++ the drivers include
CHANNELS = 3
RANDOM_ACCURACY_POINTS = 200
STREAM_BYTES = 1 << 30
LARGE_POINTS = 100_000   # the Python rows' second size (NumPy arrays in and out)
# the C++ driver's label of each method of the registry (bench.cpp names them so)
CPP_METHOD = {"shh-" + m.name.replace("_", "-"): m.name for m in METHODS.values()}
CPP_METHOD.update({"shh-ssh-batch": "ssh", "shh-ssh-batch-packed": "ssh"})   # the SSH kernels, AoS entry points


def _kernel_flops(method: str, bands: int, level: str) -> int:
    """The op counter's count of the emitted double kernel that the bench runs (route 2)."""
    c = _emitted()[(method, bands, level, "double")]
    return c.mul + c.add + c.div + c.sqrt


@functools.lru_cache(maxsize=None)
def _emitted() -> dict:
    return emitted_counts(CPP_HEADERS)


# flops of detail::to_unit (2 max, 3 div, 5 for |v|^2, 4 start, 4 x 4 Newton, 4 products)
NORMALISE_FLOPS = 34


def flops_per_point(method: str, bands: int, level: str) -> int | None:
    """Arithmetic per point of a compiled method's entry point, from the op counter."""
    n = bands * bands
    scale = {"value": 0, "grad": 3 * n, "hessian": 9 * n}[level]  # derivatives times 1/|v|, 1/|v|^2
    if method in CPP_METHOD:
        return _kernel_flops(CPP_METHOD[method], bands, level) + NORMALISE_FLOPS + scale
    if method == "shh-contract-rgb":
        outputs = {"value": 1, "grad": 4, "hessian": 7}[level] * n  # y, g (3), h (6 unique) per i
        return (_kernel_flops("ssh", bands, level) + NORMALISE_FLOPS + 2 * CHANNELS * outputs
                + {"value": 0, "grad": 3, "hessian": 9}[level] * CHANNELS)
    if method == "finite-differences":
        value = _kernel_flops("ssh", bands, "value") + NORMALISE_FLOPS
        evals = {"value": 1, "grad": 7, "hessian": 25}[level]
        combine = {"value": 0, "grad": 2 * 3 * n, "hessian": 2 * 3 * n + 4 * 3 * n + 4 * 3 * n}[level]
        return evals * value + combine
    return None


def _contract_reference(ref, bands, level):
    """f, grad f, Hessian f of the C++ driver's fixed coefficients, from the reference arrays."""
    n = bands * bands
    coeffs = np.sin(1.0 + np.arange(CHANNELS * n)).reshape(CHANNELS, n)
    values, grads, hessians = accuracy.slice_bands(ref, bands)
    f = values @ coeffs.T                                      # (P, C)
    g = np.einsum("pia,ci->pca", grads, coeffs)                 # (P, C, 3)
    h = np.einsum("piab,ci->pcab", hessians, coeffs)            # (P, C, 3, 3)
    return (f, g, h)[:LEVELS.index(level) + 1]


def _contract_errors(got, want):
    """Errors relative to the largest |want| of each (point, channel, kind)."""
    out = {"max_abs_err": 0.0, "rms_abs_err": 0.0, "max_rel_err": 0.0, "rms_rel_err": 0.0, "n_nonfinite": 0}
    sq_abs = sq_rel = 0.0
    count = 0
    for g, w in zip(got, want):
        g = g.reshape(w.shape[0], w.shape[1], -1)
        w = w.reshape(g.shape)
        scale = np.maximum(np.abs(w).max(axis=2, keepdims=True), accuracy.SCALE_FLOOR)
        with np.errstate(invalid="ignore", over="ignore"):
            err = np.abs(g - w)
        bad = ~np.isfinite(err)
        out["n_nonfinite"] += int(bad.sum())
        err[bad] = np.inf
        rel = err / scale
        out["max_abs_err"] = max(out["max_abs_err"], float(err.max()))
        out["max_rel_err"] = max(out["max_rel_err"], float(rel.max()))
        sq_abs += float((err ** 2).sum())
        sq_rel += float((rel ** 2).sum())
        count += err.size
    out["rms_abs_err"] = math.sqrt(sq_abs / count)
    out["rms_rel_err"] = math.sqrt(sq_rel / count)
    return out


def _read_cpp_outputs(path, points, bands, level, method):
    data = np.fromfile(path, dtype=np.float64)
    k = CHANNELS if method == "shh-contract-rgb" else bands * bands
    per = Level(level).per_coefficient * k
    data = data.reshape(points, per)
    parts = [data[:, :k]]
    if level != "value":
        parts.append(data[:, k:4 * k].reshape(points, k, 3))
    if level == "hessian":
        parts.append(data[:, 4 * k:].reshape(points, k, 3, 3))
    return tuple(parts)


def _score(method, got, ref, bands, level, n_random):
    """Accuracy on the random and the hard part of the accuracy set."""
    out = {}
    for name, part in (("", slice(0, n_random)), ("hard_", slice(n_random, None))):
        g = tuple(a[part] for a in got)
        r = tuple(a[part] for a in ref)
        if method == "shh-contract-rgb":
            e = _contract_errors(g, _contract_reference(r, bands, level))
        else:
            e = accuracy.errors(g, r, level)
        for key in ("max_abs_err", "rms_abs_err", "max_rel_err", "rms_rel_err", "n_nonfinite"):
            out[name + key] = e[key]
    return out


def _hard_groups(names):
    """Hard-set row indices by group: exact poles, each distance from a pole, equator, axes, diagonals."""
    groups: dict = {}
    for i, name in enumerate(names):
        if name in ("north pole", "south pole"):
            key = "pole"
        elif "pole +" in name:
            key = "pole + " + name.split("+ ")[1].split(" ")[0]
        else:
            key = name.split(" ")[0]  # equator, axis, diagonal
        groups.setdefault(key, []).append(i)
    return groups


GROUP_ORDER = ["pole", "pole + 1e-15", "pole + 1e-12", "pole + 1e-09", "pole + 1e-06", "pole + 0.001",
               "equator", "axis", "diagonal"]


def bench(bands=(2, 4, 8, 16), levels=LEVELS, points=1000, threads=1, samples=7, stream=True,
          build_dir=None, progress=None, probe_sizes=(256 << 10, 2 << 20, 32 << 20),
          large_points=None, ml_sizes=(1000, 100_000), ml_repeats=5, ml_seconds=0.5) -> dict:
    """Run the whole benchmark; returns {"rows": [...], "machine": {...}, "hard_cases": [...], ...}."""
    say = progress or (lambda msg: None)
    for level in levels:
        if level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    if threads == "all":
        threads = os.cpu_count() or 1
    # sphericart's Python module runs OpenMP threads: same thread count as the C++ methods
    # (takes effect if sphericart is not loaded yet, as in `shh bench`)
    os.environ["OMP_NUM_THREADS"] = str(threads)
    build_dir = pathlib.Path(build_dir) if build_dir else compile_cache.default_cache_dir() / "bench"
    mask = sum(1 << LEVELS.index(l) for l in levels)

    random_acc = accuracy.random_directions(RANDOM_ACCURACY_POINTS, seed=20251212)
    hard_names, hard = accuracy.hard_directions()
    acc = np.concatenate([random_acc, hard])
    timing = accuracy.random_directions(points, seed=77)
    large = accuracy.random_directions(large_points or LARGE_POINTS, seed=78)
    top = max(bands)
    say(f"reference: {len(acc)} directions at 50 digits, L = {top}")
    ref_top = accuracy.reference(acc, top, dps=50)

    say("machine: peak flops and write bandwidth")
    probes = {size: machine.measure(build_dir / "machine", cache_bytes=size) for size in probe_sizes}
    mach = probes[min(probes)]

    def write_bw(nbytes, regime):
        if regime == "stream":
            return mach["write_bytes_per_ns"]["stream"]["one_thread" if threads == 1 else "all_threads"]
        for size in sorted(probes):
            if nbytes <= size:
                return probes[size]["write_bytes_per_ns"]["cache"]["one_thread" if threads == 1 else "all_threads"]
        return mach["write_bytes_per_ns"]["stream"]["one_thread" if threads == 1 else "all_threads"]

    say(f"building the C++ drivers for L = {', '.join(map(str, bands))}")
    exes = native.build_all(bands, build_dir, CPP_HEADERS)
    rows, hard_rows, product_rows = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        pts_file = pathlib.Path(tmp) / "points.bin"
        np.concatenate([acc, timing]).astype(np.float64).tofile(pts_file)
        for b in bands:
            ref = accuracy.slice_bands(ref_top, b)
            say(f"L = {b}: C++ methods")
            timed = native.run(exes[b], pts_file, len(acc), tmp, points, STREAM_BYTES if stream else 0, samples,
                               threads, mask)
            scores = {}
            product_rows += [row for row in timed if row.get("products")]
            for row in (row for row in timed if not row.get("products")):
                key = (row["method"], row["precision"], row["level"])
                if key not in scores:
                    got = _read_cpp_outputs(pathlib.Path(tmp) / f"{key[0]}-{key[1]}-{key[2]}.bin", len(acc), b,
                                            key[2], key[0])
                    scores[key] = _score(key[0], got, ref, b, key[2], len(random_acc))
                    if key[0] != "shh-contract-rgb":
                        hard_rows += _hard_rows(key, got, ref, b, len(random_acc), hard_names)
                rows.append(_row(row, scores[key], write_bw, threads, mach))
            for name, fn in peers.PYTHON_METHODS.items():
                for level in levels:
                    say(f"L = {b}: {name} {level}")
                    got = fn(acc, b, level)
                    # sphericart is timed without the conversion to this convention (its own call)
                    extra = {"convert": False} if name == "sphericart-python" else {}
                    ns = peers.time_python(fn, timing, b, level, repeats=max(3, samples // 2), **extra)
                    row = dict(method=name, precision="double", bands=b, level=level, regime="cache",
                               ns_per_point=ns, points=points, bytes_per_point=8 * Level(level).per_coefficient * b * b)
                    rows.append(_row(row, _score(name, got, ref, b, level, len(random_acc)), write_bw, threads, mach))
                    hard_rows += _hard_rows((name, "double", level), got, ref, b, len(random_acc), hard_names)
            rows += _native_rows(b, levels, acc, timing, large, ref, len(random_acc), samples, write_bw, threads, mach,
                                 say)
    say("the lighting kernel: light-vertex pairs per second")
    lighting_rows = lighting_throughput([b for b in bands if b in LIGHTING_BANDS] or [max(bands)], levels)
    ml_rows = ml.run(bands, sizes=ml_sizes, repeats=ml_repeats, seconds=ml_seconds, say=say) if shh_kernels.native.available() and threads == 1 else None
    return {"rows": rows, "hard_cases": hard_rows, "lighting": lighting_rows, "products": _products(product_rows),
            "ml": ml_rows, "machine": mach,
            "threads": threads,
            "points": points,
            "accuracy_points": {"random": len(random_acc), "hard": len(hard)}, "stream_bytes": STREAM_BYTES,
            "flags": " ".join(native.FLAGS),
            "shipped_flags": {str(b): " ".join(native.shipped_flags(b)) for b in bands if native.shipped_flags(b)}}


# shh_products.hpp against the value kernel (issue 32): a vector-Jacobian product at most 1.3x, a
# Hessian-vector product (with its vjp) at most 2.5x the value kernel's time, from L = 4
PRODUCT_TARGETS = {"vjp": 1.3, "hvp_vjp": 2.5}
PRODUCT_TARGET_FROM_BANDS = 4


def _products(rows: list) -> list:
    """The products' rows with their ratios to the value kernel and whether each target is met."""
    out = []
    for r in rows:
        r = dict(r)
        r.pop("products", None)
        for name in ("grad_rows", "hessian_rows", "vjp", "vjp_value", "jvp", "hvp", "hvp_vjp"):
            r[f"{name}_x"] = r[f"{name}_ns"] / r["value_ns"]
        r["met"] = {name: r[f"{name}_x"] <= target for name, target in PRODUCT_TARGETS.items()} \
            if r["bands"] >= PRODUCT_TARGET_FROM_BANDS else None
        out.append(r)
    return out


def _native_rows(b, levels, acc, timing, large, ref, n_random, samples, write_bw, threads, mach, say) -> list:
    """shh_kernels' compiled path and sphericart's Python API, NumPy arrays in and out (allocated per
    call, call overhead included), at N = len(timing) ("cache") and N = len(large) ("large", LARGE_POINTS):
    float64 and float32, full and packed Hessians. NumPy's path is timed at N = len(timing) only
    (at L = 16 its Hessians take seconds and gigabytes of temporaries at N = 100,000)."""
    if not shh_kernels.native.available():
        say("shh_kernels.native is not built: no native rows")
        return []
    out = []
    variants = [("shh-native", "double", {}), ("shh-native", "float", {"dtype": np.float32})]
    for level in levels:
        for name, precision, kw in variants + ([("shh-native-packed", "double", {"packed": True}),
                                                 ("shh-native-packed", "float", {"packed": True, "dtype": np.float32})]
                                                if level == "hessian" else []):
            say(f"L = {b}: {name} {precision} {level}")
            got = peers.native_shh(acc, b, level, **kw)
            score = _score(name, tuple(a.astype(np.float64) for a in got), ref, b, level, n_random)
            per = (4 + (6 if kw.get("packed") else 9)) * b * b if level == "hessian" else Level(level).per_coefficient * b * b
            for regime, pts in (("cache", timing), ("large", large)):
                dtype = kw.get("dtype", np.float64)
                ns = peers.time_python(peers.native_shh, pts, b, level, repeats=max(3, samples // 2),
                                       input_dtype=dtype, expand=False, **kw)
                row = dict(method=name, precision=precision, bands=b, level=level, regime=regime, ns_per_point=ns,
                           points=len(pts), bytes_per_point=(4 if precision == "float" else 8) * per)
                out.append(_row(row, score, write_bw, threads, mach))
                if (name, precision) == ("shh-native", "double"):
                    # the same call writing into out= arrays made once: no allocation, no first-touch faults
                    arrays = peers.native_shh(pts, b, level, expand=False)
                    ns = peers.time_python(peers.native_shh, pts, b, level, repeats=max(3, samples // 2),
                                           expand=False, out=arrays)
                    out.append(_row(dict(row, method="shh-native-out", ns_per_point=ns), score, write_bw, threads,
                                    mach))
        say(f"L = {b}: sphericart-python {level}, N = {len(large)}")
        ns = peers.time_python(peers.sphericart_python, large, b, level, repeats=3, convert=False)
        row = dict(method="sphericart-python", precision="double", bands=b, level=level, regime="large",
                   ns_per_point=ns, points=len(large), bytes_per_point=8 * Level(level).per_coefficient * b * b)
        got = peers.sphericart_python(acc, b, level)
        out.append(_row(row, _score("sphericart-python", got, ref, b, level, n_random), write_bw, threads, mach))
    return out


LIGHTING_BANDS = (4, 8, 16)


def lighting_throughput(bands_list, levels, n_points=64, n_lights=64, numpy_points=8, seed=12) -> list[dict]:
    """Light-vertex pairs per second of the compiled lighting kernel (shh_kernels.light_sum, one
    thread, Hessians full and diagonal) and of the NumPy path of derive.scene.grid.lighting.evaluate,
    on one random scene of spherical lights (the NumPy path on the first ``numpy_points`` points:
    its cost per pair does not depend on how many there are)."""
    from ..scene.grid import lighting
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1, 1, size=(n_points, 3))
    centers = rng.uniform(-3, 3, size=(n_lights, 3)) + np.array([0.0, 0.0, 8.0])
    radii = rng.uniform(0.1, 0.8, size=n_lights)
    radiance = rng.uniform(0, 1, size=(n_lights, 3))
    lights = lighting.Lights(centers, radii, radiance)
    out = []

    def best(fn, repeats):
        fn()
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    for b in bands_list:
        for level in levels:
            numpy_s = best(lambda: lighting.evaluate(lighting.KernelCalls("numpy"), lights, points[:numpy_points], b,
                                                     level), 2)
            numpy_rate = numpy_points * n_lights / numpy_s
            for form in ("full", "diagonal") if level == "hessian" else ("full",):
                native_s = best(lambda: shh_kernels.light_sum(points, centers, radii, radiance, b, level, form=form), 3)
                rate = n_points * n_lights / native_s
                out.append(dict(bands=b, level=level, form=form, native_pairs_per_s=rate, numpy_pairs_per_s=numpy_rate,
                                speedup=rate / numpy_rate, met=rate / numpy_rate >= LIGHTING_TARGET))
    return out


LIGHTING_TARGET = 30.0   # the compiled lighting kernel over the NumPy path, in pairs per second (issue 12)

PYTHON_ROWS = set(peers.PYTHON_METHODS) | {"shh-native", "shh-native-out", "shh-native-packed"}


def _row(timed, score, write_bw, threads, mach):
    row = {k: timed[k] for k in ("method", "precision", "bands", "level", "regime", "ns_per_point", "points",
                                 "bytes_per_point")}
    row["threads"] = threads
    row.update(score)
    flops = None if row["method"] in PYTHON_ROWS else flops_per_point(row["method"], row["bands"], row["level"])
    row["flops_per_point"] = flops
    peak = mach["flops_per_ns"][row["precision"]] * threads  # every core at its measured peak
    row["compute_bound_ns"] = None if flops is None else flops / peak
    row["memory_bound_ns"] = row["bytes_per_point"] / write_bw(row["bytes_per_point"] * row["points"], row["regime"])
    row["bound_ns"] = max(b for b in (row["compute_bound_ns"], row["memory_bound_ns"]) if b is not None)
    row["fraction_of_bound"] = row["bound_ns"] / row["ns_per_point"]
    return row


def _hard_rows(key, got, ref, bands, n_random, names):
    method, precision, level = key
    out = []
    for group, idx in _hard_groups(names).items():
        sel = np.array(idx) + n_random
        e = accuracy.errors(tuple(a[sel] for a in got), tuple(a[sel] for a in ref), level)
        out.append(dict(method=method, precision=precision, bands=bands, level=level, group=group,
                        max_rel_err=e["max_rel_err"], n_nonfinite=e["n_nonfinite"]))
    return out
