"""The grid lookup on packed buffers (:mod:`.packed`) in production: :func:`native_shade` (``shh
scene``'s grid images and the Tr timing) runs ``shh::grid::shade<L, double>`` inside the extension
``shh_native`` through ``shh_kernels.native``, its buffers checked here first
(:func:`check_packed`) so that a malformed grid is an error, never a read out of bounds.

Its cost model, :func:`operations`: the floating-point operations per shaded pixel of the
emitted lookup, counted from the Hermite bases as printed (:mod:`derive.hermite`), and
:func:`lookup_flops`, with the SH value kernels counted from the C++ headers the runtime carries
(``derive.opcount``'s second route): what ``shh scene`` sets the Tr timing against.

The development drivers of the emitted lookups (the C++ harness, GLSL on llvmpipe, HLSL on
lavapipe) live with the tests that run them, ``tests/grid_lookup_drivers.py``.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from ...hermite import BASES, T, hermite_bases, printed_form
from ...opcount import OpCount, count_cpp, count_expr, kernel_counts
from . import strategies
from .packed import SCHEMES, PackedGrid, PackedPixels


def check_packed(packed: PackedGrid, pixels: PackedPixels) -> None:
    """Raise ValueError naming the first buffer that breaks the format of :mod:`.packed` (what the
    lookups read without bounds checks: node entries, leaf corners, array shapes)."""
    b = packed.bands * packed.bands
    v = len(packed.values)
    n_roots = int(np.prod(packed.root))
    nodes, corners = np.asarray(packed.nodes), np.asarray(packed.leaf_corners)
    if not 0 <= packed.scheme < len(SCHEMES):
        raise ValueError(f"packed grid: scheme id {packed.scheme} is not one of 0 .. {len(SCHEMES) - 1}")
    if nodes.dtype != np.int32 or nodes.ndim != 1 or len(nodes) < n_roots or (len(nodes) - n_roots) % 8:
        raise ValueError(f"packed grid: nodes must be int32, the {n_roots} root cells then 8 per internal node, "
                         f"got {nodes.dtype} of shape {nodes.shape}")
    if corners.dtype != np.int32 or corners.ndim != 2 or corners.shape[1] != 8:
        raise ValueError(f"packed grid: leaf_corners must be int32 (n, 8), got {corners.dtype} {corners.shape}")
    inner = nodes[nodes >= 0]
    if len(inner) and (inner.min() < n_roots or inner.max() + 8 > len(nodes) or np.any((inner - n_roots) % 8)):
        raise ValueError("packed grid: an internal node's children lie outside the node table")
    leaves = -nodes[nodes <= -2].astype(np.int64) - 2
    if len(leaves) and leaves.max() >= len(corners):
        raise ValueError(f"packed grid: a node names leaf {leaves.max()}, of {len(corners)} leaves")
    if corners.size and (corners.min() < 0 or corners.max() >= v):
        raise ValueError(f"packed grid: a leaf corner names vertex {corners.max()}, of {v} vertices")
    if packed.values.shape != (v, 3, b):
        raise ValueError(f"packed grid: values must be (V, 3, {b}), got {packed.values.shape}")
    needs_gradients = strategies.scheme(SCHEMES[packed.scheme]).uses_gradients
    if needs_gradients and packed.gradients.shape != (v, 3, b, 3):
        raise ValueError(f"packed grid: the {packed.scheme_name} lookup reads gradients (V, 3, {b}, 3), "
                         f"got {packed.gradients.shape}")
    if packed.stored_twists and packed.twists.shape != (v, 3, b, 3):
        raise ValueError(f"packed grid: stored twists must be (V, 3, {b}, 3), got {packed.twists.shape}")
    if pixels.materials.ndim != 2 or pixels.materials.shape[1] != 6 + 2 * b:
        raise ValueError(f"packed pixels: materials must be (M, {6 + 2 * b}) for {packed.bands} bands, "
                         f"got {pixels.materials.shape}")
    if pixels.geometry.ndim != 2 or pixels.geometry.shape[1] != 9 or len(pixels.material) != len(pixels.geometry):
        raise ValueError(f"packed pixels: geometry must be (n, 9) with one material each, got "
                         f"{pixels.geometry.shape} and {len(pixels.material)} materials")
    if not np.isfinite(pixels.geometry).all():
        raise ValueError("packed pixels: a pixel's position or direction is NaN or infinite")


def native_shade(packed: PackedGrid, pixels: PackedPixels, threads: int = 1):
    """(rgb (n, 3), leaves (n,) int64, seconds): every pixel shaded from the grid by the C++ lookup
    in the extension, on ``threads`` threads (0: every core), at the grid's bands, in double;
    seconds is the shading alone, as the paper's Tr."""
    import shh_kernels.native
    check_packed(packed, pixels)
    c = lambda a, dtype=np.float64: np.ascontiguousarray(a, dtype)
    rgb, leaves, seconds = shh_kernels.native.grid_shade(
        packed.bands, threads, domain=packed.domain(), header=packed.header(), nodes=c(packed.nodes, np.int32),
        leaf_corners=c(packed.leaf_corners, np.int32), values=c(packed.values), gradients=c(packed.gradients),
        twists=c(packed.twists), geometry=c(pixels.geometry), material=c(pixels.material, np.int32),
        materials=c(pixels.materials))
    return rgb, leaves.astype(np.int64), float(seconds)


# --- the cost model -------------------------------------------------------------------

@lru_cache(maxsize=None)
def _basis_operations():
    total = count_expr(1 - T)
    for name in BASES:
        total += count_expr(printed_form(hermite_bases()[name]))
    return OpCount(**total.as_dict())


def operations(bands: int, scheme: str, stored_twists: bool = False, sh_value=None) -> dict:
    """Floating-point operations per located, shaded pixel of the emitted lookup, by part, and
    their ``total`` (``derive.opcount.OpCount``: mul, add, div; FMAs not fused).

    Counted from the structure of the emitted code (templates/cpp/runtime/shh_grid_lookup.hpp; the
    shaders' body has the same operations), by derive.opcount's rules, for K = bands^2 coefficients:

    * ``locate``: per axis (hi - lo), / root, / 2^D, (p - lo), / h_D, then for the leaf h_k =
      base / 2^k, lo + ijk h_k, (p - cell_lo) / h_k: 4 add, 1 mul, 5 div per axis.  Integer work
      (the traversal's shifts and loads, one node per level) and comparisons are not counted;
    * ``weights``: trilinear 3 add (1 - t) and 2 mul per corner; taylor_blend also 3 add and 6
      mul for the Taylor steps t h and (t - 1) h, and 3 mul per corner; hermite the bases of each axis
      (from the printed SymPy expressions, :func:`printed_form`), 2 mul for the slope bases
      times h, and per corner 2 mul each for the value and the three gradient weights, then
      estimated twists: 4 mul 2 add per axis and corner; stored twists: 2 mul 1 div for the
      cell's f_xyz weight, 2 mul per axis for it, and 2 mul 1 add per twist weight and corner;
    * ``interpolate``: 8 corners x 3 channels x K coefficients x n data (1 trilinear, 4 with
      gradients, 7 with stored twists): n mul and n add each (the products, their sum, the
      accumulation over corners);
    * ``shade``: per coefficient 2 mul (factor times Y, diffuse and glossy) and per channel 2 mul
      2 add; then per channel 2 mul 1 add;
    * ``sh``: the two SH value kernels (normal and reflected direction), when ``sh_value`` (the
      OpCount of one, e.g. ``sh_value_counts``) is given.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    stored = bool(stored_twists) and scheme == "hermite"
    k = bands * bands
    parts = {"locate": OpCount(mul=3, add=12, div=15)}
    if scheme == "hermite":
        w = OpCount()
        for _ in range(3):
            w += _basis_operations()
        w += OpCount(mul=6 + 8 * 8)
        w += OpCount(mul=6 + 2 + 8 * 6, add=8 * 3, div=1) if stored else OpCount(mul=8 * 12, add=8 * 6)
        data = 7 if stored else 4
    else:
        w = OpCount(mul=16, add=3)
        data = 1
        if scheme == "taylor_blend":
            w += OpCount(mul=6 + 8 * 3, add=3)
            data = 4
    parts["weights"] = w
    parts["interpolate"] = OpCount(mul=8 * 3 * k * data, add=8 * 3 * k * data)
    parts["shade"] = OpCount(mul=k * (2 + 3 * 2) + 3 * 2, add=k * 3 * 2 + 3)
    if sh_value is not None:
        parts["sh"] = OpCount(**{f: 2 * v for f, v in sh_value.as_dict().items()})
    total = OpCount()
    for part in parts.values():
        total += part
    parts["total"] = total
    return parts


def operations_lines(bands: int) -> list[str]:
    """Per scheme, the total of :func:`operations` (without the SH kernels), for a banner."""
    rows = []
    for scheme in SCHEMES:
        for stored in ((False, True) if scheme == "hermite" else (False,)):
            c = operations(bands, scheme, stored)["total"]
            name = scheme + (" (stored twists)" if stored else "")
            rows.append(f"{name}: {c.mul} mul, {c.add} add, {c.div} div")
    return rows


def sh_value_counts(include_dir) -> dict:
    """{L: OpCount} of the SSH value kernel of every band count in the C++ headers under
    ``include_dir`` (``shh_kernels.get_include()``: what the runtime carries), by route 2."""
    blocks = {}
    for path in sorted(Path(include_dir).glob("shh_l[0-9][0-9].hpp")):
        blocks.update(count_cpp(path.read_text()))
    return {bands: c for (level, bands, scalar), c in kernel_counts(blocks).items()
            if level == "value" and scalar == "double"}


@lru_cache(maxsize=None)
def _runtime_sh_value_counts() -> dict:
    import shh_kernels
    return sh_value_counts(shh_kernels.get_include())


def lookup_flops(bands: int, scheme: str, stored_twists: bool) -> int:
    """Flops of the C++ lookup for one shaded pixel: :func:`operations` with its two SH value kernels
    counted from the headers the runtime carries (every mul, add and div one flop)."""
    total = operations(bands, scheme, stored_twists, sh_value=_runtime_sh_value_counts()[bands])["total"]
    return int(total.mul + total.add + total.div)
