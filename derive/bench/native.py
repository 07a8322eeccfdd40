"""Build and run the C++ benchmark driver (``cpp/bench.cpp``), one executable per band count.

Each executable links shh's generated headers (SSH, SCD, closed form), sphericart's C++
library from its PyPI wheel, and OpenMP.  Builds go through ``derive.compile_cache`` into
``build_dir`` (keyed on the compiler, the flags, the driver and every header it includes), so a
second run only runs.
"""
from __future__ import annotations

import concurrent.futures
import json
import os
import pathlib
import subprocess

from shh_kernels import _native_build

from .. import compile_cache
from .peers import sphericart_cpp_paths

SOURCE = pathlib.Path(__file__).resolve().parent / "cpp" / "bench.cpp"
# -fno-math-errno lets the auto-vectoriser vectorise sqrt in the SCD kernels (shh's SSH path is
# explicit SIMD and needs no flag); nothing here changes a correctly rounded result.
FLAGS = ("-std=c++17", "-O3", "-march=native", "-fno-math-errno", "-fopenmp")


def shipped_flags(bands: int) -> list[str]:
    """What the installed kernel libraries add to FLAGS at ``bands`` (shh_kernels/_native_build.py):
    beyond INLINED_BANDS the Hessian degree blocks are outlined (-DSHH_OUTLINE_FROM_LEVEL=2), so the
    bench times the kernels users get. Inlined, the L = 16 driver took about 20 minutes to compile."""
    return list(_native_build.OUTLINE_FLAGS) if bands > _native_build.INLINED_BANDS else []


def build(bands: int, build_dir, include) -> pathlib.Path:
    """The driver for ``bands`` against the generated C++ headers in ``include``, compiled if its
    inputs changed.  SHH_MAX_BANDS keeps the larger band counts out of the translation unit."""
    paths = sphericart_cpp_paths()
    flags = [*FLAGS, *shipped_flags(bands), f"-DBENCH_L={bands}", f"-DSHH_MAX_BANDS={bands}", f"-I{include}",
             f"-I{paths['include']}"]
    ldflags = [f"-L{paths['lib']}", f"-l{paths['libname']}", f"-Wl,-rpath,{paths['lib']}"]
    return compile_cache.build([SOURCE], flags, ldflags=ldflags, cache_dir=build_dir, name=f"bench_l{bands:02d}")


def build_all(bands_list, build_dir, include, jobs: int | None = None) -> dict[int, pathlib.Path]:
    """Compile the drivers in parallel (the L = 16 one takes the longest: start it first)."""
    jobs = jobs or os.cpu_count() or 1
    order = sorted(bands_list, reverse=True)
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        futures = {b: pool.submit(build, b, build_dir, include) for b in order}
        return {b: futures[b].result() for b in bands_list}


def run(exe, points_file, n_accuracy: int, out_dir, n_cache: int, stream_bytes: float, samples: int,
        threads: int, level_mask: int) -> list[dict]:
    """Run one driver; returns its timing rows (outputs for accuracy land in ``out_dir``)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OMP_PROC_BIND="false")
    cmd = [str(exe), str(points_file), str(n_accuracy), str(out_dir), str(n_cache), repr(float(stream_bytes)),
           str(samples), str(threads), str(level_mask)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
