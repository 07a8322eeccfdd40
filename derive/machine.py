"""Measure the machine the benchmarks run on: peak floating-point rate of one core and write
bandwidth, for the roofline-style model the benchmark compares kernels against.

``measure(build_dir)`` compiles ``cpp/machine.cpp`` (``g++ -std=c++17 -O3 -march=native
-fopenmp``) into ``build_dir`` through ``derive.compile_cache`` (once per compiler, flags and
source), runs it and returns its JSON plus a few facts about the build.  Takes about 5 s (plus
about 2 s for the first compile).

What is reported (all rates are medians over ``reps`` repetitions):

``flops_per_ns`` {"double", "float"}
    Peak floating-point operations per ns of ONE core (the calling thread), counting a fused
    multiply-add as 2 flops: 2 * lanes * (FMA instructions per ns), maximised over the
    vector widths measured (scalar, 256-bit, 512-bit, whichever the target has).
``fp_instr_slots_per_ns`` {"double", "float"}
    The same measurement counting an FMA as ONE operation: lanes * (FMA instructions per
    ns), i.e. vector-lane arithmetic operations per ns.  A consumer that counts the adds and
    the multiplies of a kernel once each divides that count by this number to get a lower
    bound on the compute time of perfectly vectorised code without FMA contraction
    (assumption: a vector add or multiply takes the same issue slot as a vector FMA, true of
    Intel cores since Skylake and of AMD Zen; with FMA contraction a kernel can do better,
    by at most 2x).
``fma_by_width`` {"scalar", "256", "512": {"double"/"float": {...}}}
    The per-width numbers behind the two maxima: ``lanes``, ``accumulators`` (independent
    chains of the best run: 8, 16 or 24), ``fma_instr_per_ns``, ``flops_per_ns``.
``write_bytes_per_ns``
    ``cache``: bytes per ns of plain (not non-temporal) stores rewriting a buffer of
    ``cache_bytes`` that stays in cache; ``one_thread`` is one core, ``all_threads`` is every
    OpenMP thread writing its own buffer of that size, summed.  ``stream``: the same for one
    buffer of ``stream_bytes`` (default 1 GiB, pre-touched before timing), which the threads
    split between them.  Bytes are the bytes the program stores; write-allocate traffic (the
    cache line read before it is written) is not counted on top.
``fma_hardware``
    false when the target has no FMA instructions: the scalar "FMA" step is then a multiply
    and an add, and the numbers above count such a pair as one FMA.
``threads``, ``reps``, ``cpu_model``, ``compiler``, ``flags``, ``binary``, ``seconds``,
``loadavg_before``, ``loadavg_after`` (1-minute load averages: the all-threads numbers, and
    on a small box the one-thread numbers too, are only meaningful on an otherwise idle
    machine; another process compiling during the run halves them).
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import time

from . import compile_cache

SOURCE = pathlib.Path(__file__).resolve().parent / "cpp" / "machine.cpp"
FLAGS = ("-std=c++17", "-O3", "-march=native", "-fopenmp")
DEFAULT_CACHE_BYTES = 256 << 10
DEFAULT_STREAM_BYTES = 1 << 30


def _cpu_model() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform
    return platform.processor() or platform.machine()


def _loadavg() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def build(build_dir, cxx: str | None = None) -> pathlib.Path:
    """Compile machine.cpp into ``build_dir`` (``cxx`` defaults to ``$CXX``, else g++)."""
    return compile_cache.build([SOURCE], FLAGS, cache_dir=build_dir, cxx=cxx)


def measure(build_dir, cache_bytes: int = DEFAULT_CACHE_BYTES, stream_bytes: int = DEFAULT_STREAM_BYTES,
            reps: int = 5, threads: int | None = None, cxx: str | None = None) -> dict:
    """Build (if needed) and run the probe; returns the dict described in the module docstring.

    ``threads`` sets OMP_NUM_THREADS for the all-threads measurements (default: the OpenMP
    default, normally one per logical CPU)."""
    exe = build(build_dir, cxx)
    compiler = compile_cache.compiler(cxx).version.splitlines()[0].strip()
    env = dict(os.environ)
    if threads is not None:
        env["OMP_NUM_THREADS"] = str(int(threads))
    cmd = [str(exe), "--cache-bytes", str(int(cache_bytes)), "--stream-bytes", str(int(stream_bytes)),
           "--reps", str(int(reps))]
    load_before = _loadavg()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    result = json.loads(proc.stdout)
    result.pop("sink", None)
    result.update(cpu_model=_cpu_model(), compiler=compiler, flags=" ".join(FLAGS), binary=str(exe),
                  seconds=round(time.perf_counter() - t0, 3), loadavg_before=load_before, loadavg_after=_loadavg())
    return result


if __name__ == "__main__":  # python -m derive.machine [build_dir]
    import sys
    print(json.dumps(measure(sys.argv[1] if len(sys.argv) > 1 else "build/bench"), indent=2))
