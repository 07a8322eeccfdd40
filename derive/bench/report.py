"""Markdown, JSON and the Pareto plot of a ``run.bench`` result."""
from __future__ import annotations

import json
import math

from . import run

def speed_target(level: str, bands: int) -> float | None:
    """Minimum speed-up over sphericart's C++ library (double, one thread, in cache) set by issue 5."""
    if level == "hessian":
        return {4: 10.0, 8: 10.0, 16: 5.0}.get(bands)
    return 2.0 if level == "grad" else 1.0


STREAM_TARGET = 0.5
ORDER = ["shh-ssh", "shh-ssh-batch", "shh-ssh-batch-packed", "shh-contract-rgb", "shh-scd", "shh-closed-form",
         "shh-native", "shh-native-out", "shh-native-packed", "numpy", "finite-differences", "sphericart-cpp", "sphericart-python",
         "scipy"]
NATIVE_VS_PYTHON_TARGET = 2.0      # shh-native over sphericart-python (issue 12)
NATIVE_VS_BATCH_TARGET = 1.5       # shh-native at most this much slower than the C++ AoS batch entry
BATCH_VS_BLOCK_TARGET = 0.8        # the AoS batch at least this fraction of the blocked path's speed


def packed_target(bands: int) -> float:
    """Packed-Hessian AoS batch over sphericart's C++ library (issue 12): 10x at L <= 8, 5x beyond."""
    return 10.0 if bands <= 8 else 5.0


def _native_parts(rows, bands, level, regime):
    """shh-native's time split by rows of the same run: the C++ AoS batch (in cache for N = 1,000,
    streaming for N = 100,000), the Python call around it (shh-native-out - batch) and fresh output
    arrays (shh-native - shh-native-out); None where a row is missing."""
    native = _find(rows, method="shh-native", precision="double", regime=regime, bands=bands, level=level)
    out = _find(rows, method="shh-native-out", precision="double", regime=regime, bands=bands, level=level)
    batch = _find(rows, method="shh-ssh-batch", precision="double", regime="cache" if regime == "cache" else "stream",
                  bands=bands, level=level)
    if not (native and out and batch):
        return None
    return dict(batch_ns=batch["ns_per_point"], call_ns=out["ns_per_point"] - batch["ns_per_point"],
                arrays_ns=native["ns_per_point"] - out["ns_per_point"])


def _signed(x) -> str:
    return ("+" if x >= 0 else "-") + _g(abs(x))


def _parts_text(p) -> str:
    return (f"C++ batch {_g(p['batch_ns'])}, `out=` call {_signed(p['call_ns'])}, fresh arrays "
            f"{_signed(p['arrays_ns'])} ns/pt")


def why_missed(kind: str, r: dict, rows) -> str:
    """The measured reason a python_targets row misses its target ("" where it is met)."""
    if r["met"]:
        return ""
    if kind == "native_vs_sphericart":
        need = r["peer_ns"] / NATIVE_VS_PYTHON_TARGET
        p = _native_parts(rows, r["bands"], r["level"], r["regime"])
        if p is None:
            return f"needs <= {_g(need)} ns/pt"
        if p["batch_ns"] > need:
            return f"needs <= {_g(need)} ns/pt; the C++ AoS batch alone takes {_g(p['batch_ns'])}"
        return f"needs <= {_g(need)} ns/pt: {_parts_text(p)}"
    if kind == "native_vs_batch":
        p = _native_parts(rows, r["bands"], r["level"], "large") if r["method"] == "shh-native" else None
        allowed = (NATIVE_VS_BATCH_TARGET - 1) * r["batch_ns"]
        if p is None:
            return f"allows {_g(allowed)} ns/pt over the batch, takes {_g(r['native_ns'] - r['batch_ns'])}"
        return (f"allows {_g(allowed)} ns/pt over the batch: `out=` call {_signed(p['call_ns'])}, fresh arrays "
                f"{_signed(p['arrays_ns'])}")
    if kind == "batch_vs_block":
        block = _find(rows, method="shh-ssh", precision=r["precision"], regime="cache", bands=r["bands"], level=r["level"])
        values = block["bytes_per_point"] / (8 if r["precision"] == "double" else 4)
        extra = r["batch_ns"] - r["block_ns"]
        return (f"rows cost +{_g(extra)} ns/pt (+{extra / values:.2f} ns per output value, {values:.0f} values/pt; "
                f"allowed +{_g(r['block_ns'] * (1 / BATCH_VS_BLOCK_TARGET - 1))})")
    if kind == "packed_vs_sphericart":
        need = r["peer_ns"] / r["target"]
        bound = r["packed_ns"] * r["packed_fraction_of_bound"]
        if need < bound:
            return f"needs <= {_g(need)} ns/pt, below its bound of {_g(bound)} ns/pt on this machine"
        return (f"needs <= {_g(need)} ns/pt (bound {_g(bound)}); runs at {r['packed_fraction_of_bound']:.2f} of its "
                f"bound (the AoS rows, above)")
    raise ValueError(kind)


def _lighting_why(r: dict, rows) -> str:
    if r["met"]:
        return ""
    pair_ns = 1e9 / r["native_pairs_per_s"]
    batch = _find(rows, method="shh-ssh-batch", precision="double", regime="cache", bands=r["bands"], level=r["level"])
    sh = f"; the C++ batch takes {_g(batch['ns_per_point'])} ns per direction" if batch else ""
    return (f"a pair costs {_g(pair_ns)} ns compiled{sh}; the target needs NumPy at <= "
            f"{r['native_pairs_per_s'] / run.LIGHTING_TARGET:.3g} pairs/s, it runs at {r['numpy_pairs_per_s']:.3g}")


def python_targets(result) -> dict:
    """The issue-12 comparisons, from rows of one run: {name: [row dicts]}, each with ``why``: the
    measured reason a missed target is missed."""
    out = _python_comparisons(result)
    for kind, entries in out.items():
        for r in entries:
            r["why"] = why_missed(kind, r, result["rows"])
    return out


def _python_comparisons(result) -> dict:
    rows = result["rows"]
    out = {"native_vs_sphericart": [], "native_vs_batch": [], "batch_vs_block": [], "packed_vs_sphericart": []}
    for r in rows:
        key = (r["method"], r["precision"], r["regime"])
        if key[:2] == ("shh-native", "double"):
            peer = _find(rows, method="sphericart-python", precision="double", regime=r["regime"], bands=r["bands"],
                         level=r["level"])
            if peer:
                ratio = peer["ns_per_point"] / r["ns_per_point"]
                out["native_vs_sphericart"].append(dict(bands=r["bands"], level=r["level"], regime=r["regime"],
                                                        points=r["points"], native_ns=r["ns_per_point"],
                                                        peer_ns=peer["ns_per_point"], ratio=ratio,
                                                        met=ratio >= NATIVE_VS_PYTHON_TARGET))
        if key[1:] == ("double", "large") and key[0] in ("shh-native", "shh-native-packed"):
            batch = _find(rows, method="shh-ssh-batch" + ("-packed" if key[0].endswith("packed") else ""),
                          precision="double", regime="stream", bands=r["bands"], level=r["level"])
            if batch:
                ratio = r["ns_per_point"] / batch["ns_per_point"]
                out["native_vs_batch"].append(dict(bands=r["bands"], level=r["level"], method=key[0],
                                                   native_ns=r["ns_per_point"], batch_ns=batch["ns_per_point"],
                                                   batch_points=batch["points"], ratio=ratio,
                                                   met=ratio <= NATIVE_VS_BATCH_TARGET))
        if key[0] == "shh-ssh-batch" and key[2] == "cache":
            block = _find(rows, method="shh-ssh", precision=r["precision"], regime="cache", bands=r["bands"],
                          level=r["level"])
            if block:
                speed = block["ns_per_point"] / r["ns_per_point"]
                out["batch_vs_block"].append(dict(bands=r["bands"], level=r["level"], precision=r["precision"],
                                                  batch_ns=r["ns_per_point"], block_ns=block["ns_per_point"],
                                                  speed=speed, met=speed >= BATCH_VS_BLOCK_TARGET))
        if key == ("shh-ssh-batch-packed", "double", "cache") and r["level"] == "hessian":
            peer = _find(rows, method="sphericart-cpp", precision="double", regime="cache", bands=r["bands"],
                         level="hessian")
            full = _find(rows, method="shh-ssh-batch", precision="double", regime="cache", bands=r["bands"],
                         level="hessian")
            if peer and full:
                ratio = peer["ns_per_point"] / r["ns_per_point"]
                out["packed_vs_sphericart"].append(dict(
                    bands=r["bands"], packed_ns=r["ns_per_point"], full_ns=full["ns_per_point"],
                    peer_ns=peer["ns_per_point"], ratio=ratio, full_ratio=peer["ns_per_point"] / full["ns_per_point"],
                    target=packed_target(r["bands"]), met=ratio >= packed_target(r["bands"]),
                    full_fraction_of_bound=full["fraction_of_bound"], packed_fraction_of_bound=r["fraction_of_bound"]))
    return out


def _find(rows, **kw):
    for r in rows:
        if all(r.get(k) == v for k, v in kw.items()):
            return r
    return None


def speed_targets(result) -> list[dict]:
    """shh-ssh vs sphericart-cpp, double, in cache, at every (bands, level) measured."""
    out = []
    rows = result["rows"]
    for r in rows:
        if (r["method"], r["precision"], r["regime"]) != ("shh-ssh", "double", "cache"):
            continue
        peer = _find(rows, method="sphericart-cpp", precision="double", regime="cache", bands=r["bands"],
                     level=r["level"])
        if peer is None:
            continue
        ratio = peer["ns_per_point"] / r["ns_per_point"]
        target = speed_target(r["level"], r["bands"])
        out.append(dict(bands=r["bands"], level=r["level"], shh_ns=r["ns_per_point"], sphericart_ns=peer["ns_per_point"],
                        speedup=ratio, target=target, met=None if target is None else ratio >= target))
    return out


def stream_targets(result) -> list[dict]:
    return [dict(bands=r["bands"], level=r["level"], precision=r["precision"], ns=r["ns_per_point"],
                 memory_bound_ns=r["memory_bound_ns"], bound_ns=r["bound_ns"],
                 fraction_of_memory_bound=r["memory_bound_ns"] / r["ns_per_point"],
                 met=r["memory_bound_ns"] / r["ns_per_point"] >= STREAM_TARGET)
            for r in result["rows"] if r["method"] == "shh-ssh" and r["regime"] == "stream"]


def _g(x, digits=3):
    if x is None:
        return "—"
    if isinstance(x, float) and (math.isinf(x) or math.isnan(x)):
        return "inf" if math.isinf(x) else "nan"
    return f"{x:.{digits}g}"


def _target(t):
    return "—" if t is None else f"{t:g}x"


DERIVED_KEYS = ("speed_targets", "stream_targets", "python_targets", "numpy_api_targets", "framework_targets")


def _map_scalars(value, leaf):
    """``value`` with ``leaf`` applied to every entry that is not a dict or a list."""
    if isinstance(value, dict):
        return {k: _map_scalars(x, leaf) for k, x in value.items()}
    if isinstance(value, list):
        return [_map_scalars(x, leaf) for x in value]
    return leaf(value)


def from_json(text: str) -> dict:
    """The result :func:`to_json` wrote, as ``run.bench`` returned it (derived tables dropped,
    "inf" / "nan" back to floats): a report can be re-rendered without measuring again."""
    def restore(v):
        return float(v) if isinstance(v, str) and v in ("inf", "-inf", "nan") else v
    data = json.loads(text)
    if not isinstance(data, dict) or "rows" not in data:
        raise ValueError("not the JSON of `shh bench` (no \"rows\")")
    return {k: _map_scalars(v, restore) for k, v in data.items() if k not in DERIVED_KEYS}


def to_json(result) -> str:
    def clean(v):
        return str(v) if isinstance(v, float) and (math.isinf(v) or math.isnan(v)) else v
    payload = dict(result, speed_targets=speed_targets(result), stream_targets=stream_targets(result),
                   python_targets=python_targets(result), numpy_api_targets=numpy_api_targets(result),
                   framework_targets=framework_targets(result))
    return json.dumps(_map_scalars(payload, clean), indent=1, sort_keys=True) + "\n"


def to_markdown(result) -> str:
    m = result["machine"]
    t = result["threads"]
    lines = ["# What accuracy costs in time (`shh bench`)", "",
             "Generated by `shh bench` (derive/bench); regenerate with `make bench` (part of `make reproduce`). "
             "Every method ran on the same directions in one run.", "",
             f"- Machine: {m.get('cpu_model')}, {t} thread(s); peak {m['flops_per_ns']['double']:.1f} double / "
             f"{m['flops_per_ns']['float']:.1f} float flops per ns per core (FMA = 2 flops); write bandwidth "
             f"{m['write_bytes_per_ns']['cache']['one_thread']:.1f} B/ns into a 256 KiB buffer, "
             f"{m['write_bytes_per_ns']['stream']['one_thread']:.1f} B/ns streaming (one thread); "
             f"load average {m.get('loadavg_before')} before the probe.",
             f"- C++ built with `g++ {result['flags']}`"
             + "".join(f", at L = {b} with `{f}` too" for b, f in result.get("shipped_flags", {}).items())
             + " (as the installed kernel libraries are built); shh's SSH kernels run on explicit SIMD vectors "
             "(SHH_SIMD_BYTES from the target); SCD and closed form rely on the auto-vectoriser.",
             f"- Accuracy: {result['accuracy_points']['random']} random directions and the "
             f"{result['accuracy_points']['hard']} hard directions (poles, 1e-15..1e-3 from them, equator, axes, "
             "octant diagonals), against mpmath at 50 digits. Relative error = |error| / the largest |reference| "
             "of the same band and kind (value, gradient, Hessian) at that point.",
             f"- Time: ns per point, median of repeated runs. *cache*: {result['points']} directions evaluated "
             f"repeatedly; *stream*: outputs of about {result['stream_bytes'] >> 20} MiB (at most 2^24 points) "
             "written once per run (compiled methods only). Every shh and sphericart entry point takes "
             "non-unit input and normalises it; shh writes its blocked layout (cache-line blocks of points), "
             "sphericart its AoS layout; the same values, gradients and full 3x3 Hessians (9 entries) are "
             "written. sphericart's Python API is timed without the conversion to this convention.",
             "- Bounds: compute = op-counter flops per point / peak flops per ns; memory = bytes written per "
             "point / measured write bandwidth for a buffer of that size. `bound` is the larger; `of bound` = "
             "bound / time. sphericart and the Python methods have no op count (memory bound only). The "
             "bandwidth probe writes with 256-bit plain stores; shh's blocked kernels store whole SIMD "
             "vectors into whole cache lines and can beat it (by up to about 30% with 512-bit vectors), so an "
             "`of bound` above 1 means the kernel runs at the write bandwidth, and the memory bound is "
             "approximate to that extent.",
             "- Contracted rows (`shh-contract-rgb`: f = sum_i c_i Y_i for three fixed channels "
             "c_i = sin(1 + index), its gradient and Hessian) are scored against the same contraction of the "
             "reference, relative to the largest |f|, |grad f| or |Hess f| of that point and channel: with "
             "L*L coefficients of both signs the sum cancels, so this includes the conditioning of the sum "
             "(the tests bound the error by sum_i |c_i| times the per-harmonic bound).", ""]

    lines += ["## Speed targets: shh (SSH, double) vs sphericart's C++ library, one thread, in cache", "",
              "| L | level | shh ns/pt | sphericart ns/pt | speed-up | target | met |", "|---|---|---|---|---|---|---|"]
    for s in speed_targets(result):
        lines.append(f"| {s['bands']} | {s['level']} | {_g(s['shh_ns'])} | {_g(s['sphericart_ns'])} | "
                     f"{s['speedup']:.2f}x | {_target(s['target'])} | "
                     f"{'—' if s['met'] is None else ('yes' if s['met'] else '**no**')} |")
    for s in speed_targets(result):
        if s["met"] is False:
            r = _find(result["rows"], method="shh-ssh", precision="double", regime="cache", bands=s["bands"],
                      level=s["level"])
            need = s["sphericart_ns"] / s["target"]
            bw = r["bytes_per_point"] / r["memory_bound_ns"]
            lines += ["", f"**Missed: L = {s['bands']} {s['level']}, {s['speedup']:.2f}x of {s['target']:g}x.** "
                      f"{s['target']:g}x needs {need:.1f} ns per point. The outputs are {r['bytes_per_point']:.0f} "
                      f"bytes per point ({r['points']} points: {r['bytes_per_point'] * r['points'] / 2**20:.1f} MiB), "
                      f"which the measured write bandwidth for that size ({bw:.1f} B/ns) takes {r['memory_bound_ns']:.1f} "
                      f"ns to write; shh takes {s['shh_ns']:.1f} ns, so it already writes at "
                      f"{r['bytes_per_point'] / s['shh_ns']:.1f} B/ns ({r['memory_bound_ns'] / s['shh_ns']:.2f}x the "
                      f"probe's rate), while its arithmetic alone needs {_g(r['compute_bound_ns'])} ns. The target "
                      f"needs {r['bytes_per_point'] / need:.1f} B/ns of writes: the kernel is bound by writing its "
                      "outputs, not by computing them."
                      + (" Writing the six distinct Hessian entries instead of nine would cut the bytes by "
                         f"{3 * s['bands'] ** 2 * 8 / r['bytes_per_point']:.0%}; the comparison keeps sphericart's "
                         "full 3x3 output." if s["level"] == "hessian" else "")]
    lines += ["", f"Streaming (target: at least {STREAM_TARGET:.0%} of the memory-write bound):", "",
              "| L | level | precision | ns/pt | memory bound ns | fraction | met |", "|---|---|---|---|---|---|---|"]
    for s in stream_targets(result):
        lines.append(f"| {s['bands']} | {s['level']} | {s['precision']} | {_g(s['ns'])} | {_g(s['memory_bound_ns'])} | "
                     f"{s['fraction_of_memory_bound']:.2f} | {'yes' if s['met'] else '**no**'} |")

    lines += _python_section(result)
    lines += _ml_section(result)
    lines += ["", "## Every method", ""]
    rows = sorted(result["rows"], key=lambda r: (r["bands"], run.LEVELS.index(r["level"]),
                                                 r["regime"] != "cache", ORDER.index(r["method"]), r["precision"]))
    current = None
    for r in rows:
        if (r["bands"], r["level"]) != current:
            current = (r["bands"], r["level"])
            lines += ["", f"### L = {r['bands']}, {r['level']}", "",
                      "| method | precision | regime | ns/pt | max abs err | max rel err | rms rel err | "
                      "hard: max rel err | hard: non-finite | bound ns | of bound |",
                      "|---|---|---|---|---|---|---|---|---|---|---|"]
        lines.append(f"| {r['method']} | {r['precision']} | {r['regime']} | {_g(r['ns_per_point'])} | "
                     f"{_g(r['max_abs_err'], 2)} | {_g(r['max_rel_err'], 2)} | {_g(r['rms_rel_err'], 2)} | "
                     f"{_g(r['hard_max_rel_err'], 2)} | {r['hard_n_nonfinite']} | {_g(r['bound_ns'])} | "
                     f"{r['fraction_of_bound']:.2f} |")

    lines += ["", "## Hard cases by group, Hessian level (max relative error; NaN/Inf entries in brackets)", "",
              "Groups: the exact poles, directions 1e-15 .. 1e-3 (sin theta) from them, the equator, the six axes "
              "(including the poles) and the octant diagonals; every level is in bench.json.", "",
              "SCD divides by sin(theta): at the exact poles its derivatives are NaN and near them its error "
              "grows like 1/sin(theta); scipy's angular derivatives converted to Cartesian ones do the same. "
              "shh's SSH kernels, sphericart and the finite differences of shh's value kernel have no such "
              "division.", ""]
    hard = [h for h in result["hard_cases"] if h["level"] == "hessian"]
    groups = [g for g in run.GROUP_ORDER if any(h["group"] == g for h in hard)]
    lines += ["| L | level | method | precision | " + " | ".join(groups) + " |",
              "|---|---|---|---|" + "---|" * len(groups)]
    seen = sorted({(h["bands"], run.LEVELS.index(h["level"]), ORDER.index(h["method"]), h["precision"]) for h in hard})
    for b, li, mi, prec in seen:
        cells = []
        for g in groups:
            h = next(x for x in hard if (x["bands"], x["level"], x["method"], x["precision"], x["group"])
                     == (b, run.LEVELS[li], ORDER[mi], prec, g))
            cells.append(_g(h["max_rel_err"], 2) + (f" ({h['n_nonfinite']})" if h["n_nonfinite"] else ""))
        lines.append(f"| {b} | {run.LEVELS[li]} | {ORDER[mi]} | {prec} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _yes(met: bool) -> str:
    return "yes" if met else "**no**"


def _python_section(result) -> list[str]:
    t = python_targets(result)
    if not any(t.values()):
        return []
    lines = ["", "## The compiled Python path and the AoS entry points", "",
             "`shh-native` is `shh_kernels.sh*` with the compiled kernels (extension `shh_native`): a NumPy "
             "(N, 3) array in, new NumPy arrays out (allocated on every call: call overhead and first-touch "
             "page faults included), one thread. `sphericart-python` is timed the same way. `shh-ssh-batch` is "
             "the C++ AoS entry `shh::sh*_normalized_batch` (outputs preallocated and reused). \"large\" is "
             "N = 100,000 directions; the C++ batch's out-of-cache figure is its \"stream\" regime (about 1 GiB "
             "of outputs). `shh-native-out` is the same call writing into `out=` arrays made once (no allocation, "
             "no first-touch page faults): the difference to `shh-native` is what fresh output arrays cost.", "",
             f"### shh-native vs sphericart's Python API (target: {NATIVE_VS_PYTHON_TARGET:g}x, double)", "",
             "Each missed row says why, from rows of the same run: shh-native's time is the C++ batch (in cache "
             "at N = 1,000, streaming at N = 100,000), plus the `out=` call over it (shh-native-out minus the "
             "batch: the Python call, and for L > 8 the difference of the first-use build, which outlines the "
             "Hessian blocks), plus fresh output arrays (shh-native minus shh-native-out). Differences below "
             "the noise can be negative.", "",
             "| L | level | N | shh-native ns/pt | sphericart-python ns/pt | speed-up | met | why (measured) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in sorted(t["native_vs_sphericart"], key=lambda r: (r["regime"] != "cache", r["bands"], run.LEVELS.index(r["level"]))):
        lines.append(f"| {r['bands']} | {r['level']} | {r['points']:,} | {_g(r['native_ns'])} | {_g(r['peer_ns'])} | "
                     f"{r['ratio']:.2f}x | {_yes(r['met'])} | {r['why']} |")
    lines += ["", f"### shh-native vs the C++ AoS batch, out of cache (target: at most {NATIVE_VS_BATCH_TARGET:g}x its time)", "",
              "| L | level | layout | shh-native ns/pt (N = 100,000) | C++ batch ns/pt (stream) | ratio | met | why (measured) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in sorted(t["native_vs_batch"], key=lambda r: (r["bands"], run.LEVELS.index(r["level"]), r["method"])):
        lines.append(f"| {r['bands']} | {r['level']} | {'packed' if r['method'].endswith('packed') else 'full'} | "
                     f"{_g(r['native_ns'])} | {_g(r['batch_ns'])} | {r['ratio']:.2f}x | {_yes(r['met'])} | {r['why']} |")
    lines += ["", f"### The AoS batch vs the blocked path, in cache (target: at least {BATCH_VS_BLOCK_TARGET:g}x its speed)", "",
              "Both write the same values; a missed row gives what the row layout adds per point and per output "
              "value (the batch entries also normalise their inputs: one square root and division per point).", "",
              "| L | level | precision | batch ns/pt | blocked ns/pt | speed | met | why (measured) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in sorted(t["batch_vs_block"], key=lambda r: (r["precision"], r["bands"], run.LEVELS.index(r["level"]))):
        lines.append(f"| {r['bands']} | {r['level']} | {r['precision']} | {_g(r['batch_ns'])} | {_g(r['block_ns'])} | "
                     f"{r['speed']:.2f} | {_yes(r['met'])} | {r['why']} |")
    if result.get("lighting"):
        lines += ["", f"### The lighting kernel vs the NumPy lighting path (target: {run.LIGHTING_TARGET:g}x, pairs per second)", "",
                  "`shh_kernels.light_sum` (the emitted C++ `shh::light_sum`, one thread, double) and "
                  "`derive.scene.grid.lighting.evaluate` on its NumPy path, on one scene of 64 points and 64 spherical "
                  "lights with RGB radiance; \"diagonal\" keeps only the Hessians' diagonals (what the grid's "
                  "error estimate reads).", "",
                  "A missed row compares one pair's cost with the C++ AoS batch's time per direction at the same "
                  "L and level (the SH part of a pair).", "",
                  "| L | level | Hessians | compiled pairs/s | NumPy pairs/s | speed-up | met | why (measured) |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in result["lighting"]:
            lines.append(f"| {r['bands']} | {r['level']} | {r['form'] if r['level'] == 'hessian' else '—'} | "
                         f"{r['native_pairs_per_s']:.3g} | {r['numpy_pairs_per_s']:.3g} | {r['speedup']:.0f}x | "
                         f"{_yes(r['met'])} | {_lighting_why(r, result['rows'])} |")
    if result.get("products"):
        targets = run.PRODUCT_TARGETS
        lines += ["", f"### Jacobian products vs the value kernel (target from L = {run.PRODUCT_TARGET_FROM_BANDS}: "
                  f"vjp at most {targets['vjp']:g}x, hvp with its vjp at most {targets['hvp_vjp']:g}x)", "",
                  "`shh_products.hpp` (C++, AoS, one thread, in cache): `sh_vjp` gives sum_i c_i grad Y_i per point, "
                  "`sh_jvp` sum_a t_a dY_i/dx_a, `sh_hvp` sum_i c_i H_i t, each folding the kernel's derivatives "
                  "into its sums without writing a row. Times in ns per point and over the value kernel "
                  "(`sh_normalized_batch`, the same points); beside them the whole-Jacobian rows that a "
                  "framework contracts afterwards (`sh_grad_normalized_batch`, `sh_hessian_normalized_batch`). "
                  "Correctness is tests/test_products.py's (1e-12 against the full kernels contracted).", "",
                  "| L | precision | value | vjp | vjp + value | jvp | hvp | hvp + vjp | gradient rows | Hessian rows | met |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        cell = lambda r, name: f"{_g(r[name + '_ns'])} ({r[name + '_x']:.2f}x)"
        for r in sorted(result["products"], key=lambda r: (r["precision"], r["bands"])):
            met = "—" if r["met"] is None else ", ".join(f"{k}: {_yes(v)}" for k, v in r["met"].items())
            lines.append(f"| {r['bands']} | {r['precision']} | {_g(r['value_ns'])} | " +
                         " | ".join(cell(r, k) for k in ("vjp", "vjp_value", "jvp", "hvp", "hvp_vjp", "grad_rows",
                                                         "hessian_rows")) + f" | {met} |")
    lines += ["", "### Packed-Hessian AoS batch vs sphericart's C++ library (double, in cache)", "",
              "sphericart always writes nine Hessian entries; the full layout is shown beside the packed one, "
              "with both layouts' fraction of their bound (the larger of the op-count and write-bandwidth bounds).", "",
              "| L | packed ns/pt | full ns/pt | sphericart ns/pt | packed speed-up | target | met | full speed-up | "
              "full: fraction of bound | packed: fraction of bound | why (measured) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(t["packed_vs_sphericart"], key=lambda r: r["bands"]):
        lines.append(f"| {r['bands']} | {_g(r['packed_ns'])} | {_g(r['full_ns'])} | {_g(r['peer_ns'])} | "
                     f"{r['ratio']:.1f}x | {r['target']:g}x | {_yes(r['met'])} | {r['full_ratio']:.1f}x | "
                     f"{r['full_fraction_of_bound']:.2f} | {r['packed_fraction_of_bound']:.2f} | {r['why']} |")
    return lines


def plot_pareto(result, path: str) -> list[str]:
    """Error (max relative, random directions) vs time (in cache), log-log; PATH.png and PATH.svg."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = path[:-4] if path.endswith((".png", ".svg")) else path
    rows = [r for r in result["rows"] if r["regime"] == "cache"]
    bands = sorted({r["bands"] for r in rows})
    levels = [l for l in run.LEVELS if any(r["level"] == l for r in rows)]
    fig, axes = plt.subplots(len(levels), len(bands), figsize=(3.2 * len(bands), 2.8 * len(levels)),
                             squeeze=False, constrained_layout=True)
    markers = dict(zip(ORDER, "o*sDv^PXh<>dp8"))
    colours = dict(zip(ORDER, plt.get_cmap("tab20").colors))
    for i, level in enumerate(levels):
        for j, b in enumerate(bands):
            ax = axes[i][j]
            for r in sorted((r for r in rows if r["bands"] == b and r["level"] == level),
                            key=lambda r: (ORDER.index(r["method"]), r["precision"])):
                err = r["max_rel_err"]
                err = 1e2 if not math.isfinite(err) else max(err, 1e-17)
                ax.scatter(r["ns_per_point"], err, marker=markers[r["method"]], color=colours[r["method"]],
                           facecolors="none" if r["precision"] == "float" else colours[r["method"]],
                           label=f"{r['method']} ({r['precision']})", s=36)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"L = {b}, {level}", fontsize=9)
            ax.grid(True, which="major", alpha=0.3)
            if i == len(levels) - 1:
                ax.set_xlabel("ns per point (in cache)")
            if j == 0:
                ax.set_ylabel("max relative error")
    handles, labels = axes[-1][-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle("Accuracy vs cost (filled: double, hollow: float; lower left is better)", fontsize=10)
    written = []
    fig.savefig(base + ".png", dpi=110, metadata={"Software": None})
    written.append(base + ".png")
    fig.savefig(base + ".svg", metadata={"Date": None, "Creator": None})
    written.append(base + ".svg")
    plt.close(fig)
    return written


# --- issue 23: the NumPy API's targets, the call overhead, torch and JAX

OVERHEAD_TARGET_US = 2.0           # a shh_kernels call above the C++ batch it wraps
FRAMEWORK_TARGET = 2.0             # torch and JAX over their sphericart peers, from forward + backward up ...
FORWARD_TARGET = 1.0               # ... and forward only
FRAMEWORK_TARGET_BANDS = (4, 8, 16)
WRITE_BOUND_SLACK = 1.1            # values at large N: within this factor of the write bound


def numpy_api_targets(result) -> list[dict]:
    """shh-native against sphericart-python (issue 23): 2x at the Hessian level at every L and N;
    values at N = 100,000, where sphericart writes at the streaming bound, within 1.1x of that bound."""
    rows, out = result["rows"], []
    stream = result["machine"]["write_bytes_per_ns"]["stream"]["one_thread"]
    for r in rows:
        if (r["method"], r["precision"]) != ("shh-native", "double"):
            continue
        peer = _find(rows, method="sphericart-python", precision="double", regime=r["regime"], bands=r["bands"],
                     level=r["level"])
        if not peer:
            continue
        if r["level"] == "hessian":
            ratio = peer["ns_per_point"] / r["ns_per_point"]
            out.append(dict(bands=r["bands"], level=r["level"], points=r["points"], native_ns=r["ns_per_point"],
                            peer_ns=peer["ns_per_point"], target=f"{NATIVE_VS_PYTHON_TARGET:g}x sphericart",
                            achieved=f"{ratio:.2f}x", met=ratio >= NATIVE_VS_PYTHON_TARGET))
        elif r["level"] == "value" and r["regime"] == "large":
            bound = r["bytes_per_point"] / stream
            out.append(dict(bands=r["bands"], level=r["level"], points=r["points"], native_ns=r["ns_per_point"],
                            peer_ns=peer["ns_per_point"], target=f"<= {WRITE_BOUND_SLACK:g}x the write bound "
                            f"({_g(bound)} ns/pt)", achieved=f"{r['ns_per_point'] / bound:.2f}x the bound",
                            met=r["ns_per_point"] <= WRITE_BOUND_SLACK * bound))
    return sorted(out, key=lambda r: (r["level"] != "hessian", r["points"], r["bands"]))


def framework_targets(result) -> list[dict]:
    out = []
    for r in (result.get("ml") or {}).get("frameworks", []):
        forward = r["mode"] in ("forward", "jit(f)")
        target = FORWARD_TARGET if forward else (FRAMEWORK_TARGET if r["bands"] in FRAMEWORK_TARGET_BANDS else None)
        ratio = r["peer_ns"] / r["shh_ns"]
        out.append(dict(r, ratio=ratio, target=target, met=None if target is None else ratio >= target))
    return out


def _ml_section(result) -> list[str]:
    ml = result.get("ml")
    if not ml:
        return []
    lines = ["", "## Python and ML users: call overhead, torch and JAX (issue 23)", "",
             "Measured in one subprocess on one thread (OMP_NUM_THREADS=1, torch.set_num_threads(1), XLA's CPU "
             "client on one thread); the best of repeated calls after a warm-up (derive/bench/ml.py).", "",
             "### NumPy API vs sphericart's Python API", "",
             "| L | level | N | shh-native ns/pt | sphericart-python ns/pt | target | achieved | met |",
             "|---|---|---|---|---|---|---|---|"]
    for r in numpy_api_targets(result):
        lines.append(f"| {r['bands']} | {r['level']} | {r['points']:,} | {_g(r['native_ns'])} | {_g(r['peer_ns'])} | "
                     f"{r['target']} | {r['achieved']} | {_yes(r['met'])} |")
    lines += ["", f"### Call overhead above the C++ batch (target: at most {OVERHEAD_TARGET_US:g} µs)", "",
              "`shh_kernels.sh*(xyz, L, normalize=True, out=...)` into the caller's arrays, minus the same kernel "
              "called from C++ on the same arrays (`shh_native.time_kernel`: no checks, no allocation). The "
              "overhead holds the Python call, every argument check (in the compiled call) and the scan of the "
              "rows that protects `out=` from a refused row. \"new arrays\" is the same call allocating its "
              "outputs (allocation and first-touch page faults, not the binding).", "",
              "| L | level | N | C++ kernel µs | call with out= µs | overhead µs | met | call with new arrays µs |",
              "|---|---|---|---|---|---|---|---|"]
    for r in ml["overhead"]:
        lines.append(f"| {r['bands']} | {r['level']} | {r['n']:,} | {_g(r['kernel_us'])} | {_g(r['call_out_us'])} | "
                     f"{r['overhead_us']:+.2f} | {_yes(r['overhead_us'] <= OVERHEAD_TARGET_US)} | {_g(r['call_new_us'])} |")
    rows = framework_targets(result)
    if ml.get("missing"):
        lines += ["", "Not measured (not installed): " + "; ".join(ml["missing"])]
    for framework, peer, modes in (("torch", "sphericart-torch", "forward: `sh(xyz)` without grad; forward+backward: "
                                    "`sum(c Y)` backward; forward+double backward: the force `F = -d sum(c Y)/dx` with "
                                    "create_graph, then `sum(F^2)` backward (the drop-ins, `condon_shortley=False`)"),
                                   ("jax", "sphericart-jax", "`jit(f)` of `Y(xyz)`; `jit(grad(f))` of `f = sum(c Y)`; "
                                    "`jit(jvp(grad(f)))` its Hessian-vector product (forward over reverse); "
                                    "`jit(vmap(hessian(f1)))` of the one-point loss (the per-point 3x3 Hessians)")):
        mine = [r for r in rows if r["framework"] == framework]
        if not mine:
            continue
        lines += ["", f"### {framework} vs {peer} (target: {FRAMEWORK_TARGET:g}x from forward + backward up at "
                  f"L = {', '.join(map(str, FRAMEWORK_TARGET_BANDS))}, {FORWARD_TARGET:g}x forward)", "", modes + ".", "",
                  f"| mode | L | N | dtype | shh ns/pt | {peer} ns/pt | speed-up | target | met |"
                  + (" empty operator ns/pt | most a library can gain |" if any("empty_ns" in r for r in mine) else ""),
                  "|---|---|---|---|---|---|---|---|---|" + ("---|---|" if any("empty_ns" in r for r in mine) else "")]
        if any("empty_ns" in r for r in mine):
            lines[-2:-2] = [f"The empty operator is {framework}'s own cost of the call: the same loss and modes on a "
                            "custom operator that computes nothing (derive/bench/ml.py). No library can be more than "
                            f"{peer} / empty times faster than {peer}; where that is under the target, the target "
                            "cannot be met at that size.", ""]
        for r in sorted(mine, key=lambda r: (r["dtype"], r["n"], r["bands"], r["mode"])):
            target = "—" if r["target"] is None else f"{r['target']:g}x"
            met = "—" if r["met"] is None else _yes(r["met"])
            empty = (f" {_g(r['empty_ns'])} | {r['peer_ns'] / r['empty_ns']:.2f}x |" if "empty_ns" in r else "")
            lines.append(f"| {r['mode']} | {r['bands']} | {r['n']:,} | {r['dtype']} | {_g(r['shh_ns'])} | "
                         f"{_g(r['peer_ns'])} | {r['ratio']:.2f}x | {target} | {met} |" + empty)
    return lines
