"""Build and run the C++ benchmark driver (``cpp/bench.cpp``), one executable per band count.

Each executable links shh's generated headers (SSH, SCD, closed form), sphericart's C++
library from its PyPI wheel, and OpenMP.  Builds are cached under ``build_dir`` by a hash of
the driver, the headers it includes and the flags, so a second run only runs.
"""
from __future__ import annotations

import concurrent.futures
import hashlib
import json
import os
import pathlib
import subprocess

from .peers import sphericart_cpp_paths

SOURCE = pathlib.Path(__file__).resolve().parent / "cpp" / "bench.cpp"
CXX = "g++"
# -fno-math-errno lets the auto-vectoriser vectorise sqrt in the SCD kernels (shh's SSH path is
# explicit SIMD and needs no flag); nothing here changes a correctly rounded result.
FLAGS = ("-std=c++17", "-O3", "-march=native", "-fno-math-errno", "-fopenmp")


def _headers(generated: pathlib.Path, bands: int) -> list[pathlib.Path]:
    cpp = generated / "cpp"
    names = ["shh.hpp", "shh_scd.hpp", f"shh_l{bands:02d}.hpp", f"scd/shh_l{bands:02d}.hpp"]
    if bands <= 8:
        names += ["shh_closed_form.hpp", f"closed_form/shh_l{bands:02d}.hpp"]
    return [cpp / n for n in names]


def build(bands: int, build_dir, generated) -> pathlib.Path:
    """The driver for ``bands``, compiled if its inputs changed."""
    generated, build_dir = pathlib.Path(generated), pathlib.Path(build_dir)
    paths = sphericart_cpp_paths()
    digest = hashlib.sha256()
    for part in [SOURCE, *_headers(generated, bands)]:
        digest.update(part.read_bytes())
    digest.update(" ".join(FLAGS).encode())
    exe = build_dir / f"bench_l{bands:02d}_{digest.hexdigest()[:12]}"
    if exe.exists():
        return exe
    build_dir.mkdir(parents=True, exist_ok=True)
    cmd = [CXX, *FLAGS, f"-DBENCH_L={bands}", f"-I{generated / 'cpp'}", f"-I{paths['include']}", str(SOURCE),
           f"-L{paths['lib']}", f"-l{paths['libname']}", f"-Wl,-rpath,{paths['lib']}", "-o", str(exe) + ".tmp"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"building the benchmark for L = {bands} failed:\n{' '.join(cmd)}\n{proc.stderr[-4000:]}")
    os.replace(str(exe) + ".tmp", exe)
    return exe


def build_all(bands_list, build_dir, generated, jobs: int | None = None) -> dict[int, pathlib.Path]:
    """Compile the drivers in parallel (the L = 16 one takes the longest: start it first)."""
    jobs = jobs or os.cpu_count() or 1
    order = sorted(bands_list, reverse=True)
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        futures = {b: pool.submit(build, b, build_dir, generated) for b in order}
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
