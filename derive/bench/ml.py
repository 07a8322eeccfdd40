"""The bench's rows for Python and ML users: the call overhead of shh_kernels above the C++ batch
it wraps, and shh_kernels.torch / shh_kernels.jax against sphericart-torch / sphericart-jax.

Run in a subprocess of ``shh bench`` (``python -m derive.bench.ml``) with one thread everywhere:
``OMP_NUM_THREADS=1`` (sphericart's OpenMP), ``torch.set_num_threads(1)``, and XLA's CPU client on
one thread (``XLA_FLAGS``), set before torch and jax are imported.  Each figure is the best of
at least ``repeats`` timed calls (and at least half a second of them) after two warm-up calls, on the
same points for both libraries.

* overhead: ``shh_kernels.sh*(xyz, L, normalize=True, out=...)`` (the caller's arrays, so no
  allocation or first-touch page faults) minus the same kernel called from C++ on the same arrays
  (``shh_native.time_kernel``), at N = 1 and 1,000; the call with new arrays is reported beside it.
* torch (the drop-ins, ``condon_shortley=False`` so both compute the same functions):
  forward ``Y = sh(xyz)``; forward + backward of ``sum(c Y)``; forward + double backward, the
  gradient of ``sum(F^2)`` for the force ``F = -d sum(c Y) / d xyz`` (create_graph).  Beside them,
  torch's own cost of each call: the same loss and modes on an empty custom operator (an
  autograd.Function whose forward, backward and double backward allocate their outputs and compute
  nothing, shaped as shh's), so a library can be at most peer / empty times faster than the peer.
* JAX: ``jit(f)``, ``jit(grad(f))`` of ``f(xyz) = sum(c Y(xyz))``, the Hessian-vector product
  ``jit(jvp(grad(f)))`` (forward over reverse, what force training runs) and ``jit(vmap(hessian(f1)))`` of the
  one-point loss ``f1`` (the per-point Hessians: the Hessian of f over all points is a
  (3N, 3N) block-diagonal matrix, which neither library is for).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

TORCH_MODES = ("forward", "forward+backward", "forward+double backward")
JAX_MODES = ("jit(f)", "jit(grad(f))", "jit(jvp(grad(f)))", "jit(vmap(hessian(f)))")
LEVEL_SLOTS = {"value": 0, "grad": 1, "hessian": 2}


def one_thread_env(environ=os.environ) -> dict:
    return dict(environ, OMP_NUM_THREADS="1", OMP_PROC_BIND="false",
                XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def _best(fn, repeats: int, seconds: float = 0.5, most: int = 200) -> float:
    """The best of at least ``repeats`` timed calls and at least ``seconds`` of them (at most ``most``),
    after two warm-up calls: the first calls after a jit or an allocation of a new size run several
    times slower than the rest."""
    fn()
    fn()
    best, spent, runs = float("inf"), 0.0, 0
    while runs < most and (runs < repeats or spent < seconds):
        start = time.perf_counter()
        fn()
        took = time.perf_counter() - start
        best, spent, runs = min(best, took), spent + took, runs + 1
    return best


def _per_call(fn, calls: int, repeats: int) -> float:
    """Seconds per call: the best of ``repeats`` loops of ``calls`` calls."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def _directions(n: int, seed: int, dtype) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3))
    return (xyz * rng.uniform(0.5, 2.0, size=(n, 1))).astype(dtype)


def overhead_rows(bands_list, sizes=(1, 1000), repeats=7) -> list[dict]:
    import shh_kernels
    from shh_kernels import native
    rows = []
    calls = {1: 2000, 1000: 50}
    for b in bands_list:
        for level, slot in LEVEL_SLOTS.items():
            fn = {"value": shh_kernels.sh, "grad": shh_kernels.sh_grad, "hessian": shh_kernels.sh_hessian}[level]
            for n in sizes:
                xyz = _directions(n, 1, np.float64)
                made = fn(xyz, b, normalize=True)
                out = made if isinstance(made, tuple) else (made,)
                k = max(1, calls.get(n, 10) // max(1, b * b // 16))
                kernel = native._extension.time_kernel(xyz, b, slot, out, k, repeats)
                python_out = _per_call(lambda: fn(xyz, b, normalize=True, out=out if len(out) > 1 else out[0]), k, repeats)
                python_new = _per_call(lambda: fn(xyz, b, normalize=True), k, repeats)
                rows.append(dict(bands=b, level=level, n=n, kernel_us=kernel * 1e6, call_out_us=python_out * 1e6,
                                 call_new_us=python_new * 1e6, overhead_us=(python_out - kernel) * 1e6))
    return rows


def _empty_operator(torch, bands: int):
    """Y(xyz) as a custom operator that computes nothing: uninitialised (N, L*L) values, whose
    backward is an equally empty vjp (N, 3), whose backward is empty too (what shh_kernels.torch's
    products cost with the kernels taken out)."""
    size = bands * bands

    class EmptyVjp(torch.autograd.Function):
        @staticmethod
        def forward(ctx, xyz, cot):
            ctx.save_for_backward(xyz, cot)
            return xyz.new_empty((xyz.shape[0], 3))

        @staticmethod
        def backward(ctx, grad):
            xyz, cot = ctx.saved_tensors
            return (xyz.new_empty(xyz.shape) if ctx.needs_input_grad[0] else None,
                    cot.new_empty(cot.shape) if ctx.needs_input_grad[1] else None)

    class EmptyValues(torch.autograd.Function):
        @staticmethod
        def forward(ctx, xyz):
            ctx.save_for_backward(xyz)
            return xyz.new_empty((xyz.shape[0], size))

        @staticmethod
        def backward(ctx, grad):
            xyz, = ctx.saved_tensors
            return EmptyVjp.apply(xyz, grad)

    return lambda xyz: EmptyValues.apply(xyz) if xyz.requires_grad and torch.is_grad_enabled() else \
        xyz.new_empty((xyz.shape[0], size))


def torch_rows(bands_list, sizes, dtypes, repeats, seconds=0.5) -> list[dict]:
    import torch
    torch.set_num_threads(1)
    import sphericart.torch as peer
    import shh_kernels.torch as ours
    rows = []
    for dtype_name in dtypes:
        dtype = {"float64": torch.float64, "float32": torch.float32}[dtype_name]
        for b in bands_list:
            c = torch.tensor(np.random.default_rng(b).normal(size=b * b), dtype=dtype)
            for n in sizes:
                xyz = torch.tensor(_directions(n, 2, np.float64), dtype=dtype)
                timing = {}
                for lib, module in (("shh", ours.SphericalHarmonics(b - 1, condon_shortley=False, threads=1)),
                                    ("sphericart", peer.SphericalHarmonics(b - 1)),
                                    ("empty", _empty_operator(torch, b))):
                    def forward():
                        with torch.no_grad():
                            module(xyz)

                    def backward():
                        x = xyz.clone().requires_grad_()
                        (module(x) * c).sum().backward()

                    def double_backward():
                        x = xyz.clone().requires_grad_()
                        force, = torch.autograd.grad(-(module(x) * c).sum(), x, create_graph=True)
                        force.square().sum().backward()

                    for mode, fn in zip(TORCH_MODES, (forward, backward, double_backward)):
                        timing[(lib, mode)] = _best(fn, repeats, seconds)
                for mode in TORCH_MODES:
                    rows.append(dict(framework="torch", mode=mode, bands=b, n=n, dtype=dtype_name,
                                     shh_ns=timing[("shh", mode)] / n * 1e9,
                                     peer_ns=timing[("sphericart", mode)] / n * 1e9,
                                     empty_ns=timing[("empty", mode)] / n * 1e9))
    return rows


def jax_rows(bands_list, sizes, dtypes, repeats, seconds=0.5) -> list[dict]:
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import sphericart.jax as peer
    import shh_kernels.jax as ours
    rows = []
    for dtype_name in dtypes:
        for b in bands_list:
            c = jnp.asarray(np.random.default_rng(b).normal(size=b * b), dtype=dtype_name)
            for n in sizes:
                xyz = jnp.asarray(_directions(n, 3, np.float64), dtype=dtype_name)
                timing = {}
                for lib, sh in (("shh", lambda x: ours.spherical_harmonics(x, b - 1, condon_shortley=False)),
                                ("sphericart", lambda x: peer.spherical_harmonics(x, b - 1))):
                    f = lambda x, sh=sh: (sh(x) * c).sum()
                    tangent = jnp.ones_like(xyz)
                    hvp = lambda x, f=f: jax.jvp(jax.grad(f), (x,), (tangent,))[1]   # forward over reverse
                    fns = (jax.jit(sh), jax.jit(jax.grad(f)), jax.jit(hvp), jax.jit(jax.vmap(jax.hessian(f))))
                    for mode, fn in zip(JAX_MODES, fns):
                        timing[(lib, mode)] = _best(lambda fn=fn: jax.block_until_ready(fn(xyz)), repeats, seconds)
                for mode in JAX_MODES:
                    rows.append(dict(framework="jax", mode=mode, bands=b, n=n, dtype=dtype_name,
                                     shh_ns=timing[("shh", mode)] / n * 1e9,
                                     peer_ns=timing[("sphericart", mode)] / n * 1e9))
    return rows


def run(bands_list, sizes=(1000, 100_000), dtypes=("float64", "float32"), repeats=5, seconds=0.5, say=print) -> dict:
    """Every ML row, measured in a one-thread subprocess; {"overhead": [...], "frameworks": [...]}."""
    cmd = [sys.executable, "-m", "derive.bench.ml", ",".join(map(str, bands_list)), ",".join(map(str, sizes)),
           ",".join(dtypes), str(repeats), repr(float(seconds))]
    say("bench: torch, JAX and call-overhead rows (one thread)")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=one_thread_env())
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.splitlines()[-1])


def main(argv) -> None:
    bands_list = [int(b) for b in argv[0].split(",")]
    sizes = [int(n) for n in argv[1].split(",")]
    dtypes = argv[2].split(",")
    repeats, seconds = int(argv[3]), float(argv[4])
    result = {"overhead": overhead_rows(bands_list), "frameworks": []}
    for rows in (torch_rows, jax_rows):
        try:
            result["frameworks"] += rows(bands_list, sizes, dtypes, repeats, seconds)
        except ImportError as error:     # a framework or its peer is not installed: no rows, said why
            result.setdefault("missing", []).append(str(error))
    print(json.dumps(result))


if __name__ == "__main__":
    main(sys.argv[1:])
