# shh_kernels.jax: JAX functions over the compiled SH kernels (XLA FFI), differentiable to second order (a plain source file: shh generate copies it).
"""JAX functions over the compiled kernels of shh_kernels: XLA FFI custom calls on the CPU.

    import jax, jax.numpy as jnp, shh_kernels.jax
    xyz = jnp.array([[0.3, 0.4, 0.5]])
    y = shh_kernels.jax.spherical_harmonics(xyz, 8)               # (1, 81), as sphericart.jax
    loss = lambda xyz: shh_kernels.jax.spherical_harmonics(xyz, 8).sum()
    jax.jit(jax.hessian(loss))(xyz)                               # through the Hessian kernel

``spherical_harmonics(xyz, l_max, normalized=True, condon_shortley=...)`` mirrors
``sphericart.jax.spherical_harmonics``: ``xyz`` of shape (..., 3), float32 or float64, gives
(..., (l_max+1)**2); ``normalized=False`` gives the solid harmonics r^l Y_l^m (sphericart.jax's
``solid_harmonics``); ``condon_shortley=False`` is sphericart's convention (the default is
shh_kernels': the phase included, Y_1^1 = -0.4886 x).  ``spherical_harmonics_with_gradients`` and
``spherical_harmonics_with_hessians`` return (Y, dY (..., L*L, 3)) and (Y, dY, d2Y (..., L*L, 3, 3)).

Derivatives: a custom JVP on each level, whose tangent is the next level's kernel contracted with
the tangent of xyz (linear in it, so JAX transposes it for reverse mode): ``jax.grad``,
``jax.jacfwd``, ``jax.jacrev``, ``jax.hessian``, ``jax.jit`` and ``jax.vmap`` (the custom calls take
any leading dimensions) work, to second order; the JVP of the Hessians (third order) is an error.
Rows that are zero, NaN or Inf are an error that names them (raised when the call runs).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from shh_kernels import GENERATED_CONDON_SHORTLEY, native

MAX_BANDS = native.MAX_BANDS
_registered = []


def _register() -> None:
    """Registers the extension's XLA FFI handlers once (on the first call)."""
    if _registered:
        return
    if native._extension is None:
        raise RuntimeError(f"shh_kernels.jax needs the compiled extension shh_native ({native.IMPORT_ERROR})")
    if not hasattr(native._extension, "jax_targets"):
        raise RuntimeError("shh_kernels.jax: this build of shh_native has no XLA FFI handlers (jaxlib's FFI headers "
                           "were not found when it was built); reinstall shh with jaxlib in the build environment")
    for name, capsule in native._extension.jax_targets().items():
        jax.ffi.register_ffi_target(name, capsule, platform="cpu")
    _registered.append(True)


_LEVELS = ("values", "gradients", "hessians")


def _call(level: int, xyz, bands: int, flip: bool):
    """The custom call of ``level`` (0 values, 1 gradients, 2 Hessians) on xyz (..., 3)."""
    _register()
    dtype = np.dtype(xyz.dtype)
    if dtype not in (np.float32, np.float64):
        raise TypeError(f"xyz must be float32 or float64, got {dtype}")
    native.ensure(bands, level, dtype)        # the kernel library, loaded while tracing
    lead, size = xyz.shape[:-1], bands * bands
    shapes = [lead + (size,), lead + (size, 3), lead + (size, 3, 3)][:level + 1]
    suffix = "f64" if dtype == np.float64 else "f32"
    call = jax.ffi.ffi_call(f"shh_{_LEVELS[level]}_{suffix}", [jax.ShapeDtypeStruct(s, dtype) for s in shapes],
                            vmap_method="broadcast_all")
    return tuple(call(xyz, bands=np.int64(bands), flip=bool(flip)))


def _along(derivative, dxyz):
    """derivative[..., a] contracted with the tangent dxyz[..., a] (over the harmonics' axes): a product
    and a sum, which XLA fuses into one loop (a batched dot of N tiny matrices runs several times slower
    on the CPU); linear in dxyz, so JAX transposes it for reverse mode."""
    tangent = dxyz.reshape(dxyz.shape[:-1] + (1,) * (derivative.ndim - dxyz.ndim) + (3,))
    return (derivative * tangent).sum(-1)


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _values(xyz, bands, flip):
    return _call(0, xyz, bands, flip)[0]


@_values.defjvp
def _values_jvp(bands, flip, primals, tangents):
    (xyz,), (dxyz,) = primals, tangents
    y, dy = _gradients(xyz, bands, flip)
    return y, _along(dy, dxyz)


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _gradients(xyz, bands, flip):
    return _call(1, xyz, bands, flip)


@_gradients.defjvp
def _gradients_jvp(bands, flip, primals, tangents):
    (xyz,), (dxyz,) = primals, tangents
    y, dy, d2y = _hessians(xyz, bands, flip)
    return (y, dy), (_along(dy, dxyz), _along(d2y, dxyz))


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _hessians(xyz, bands, flip):
    return _call(2, xyz, bands, flip)


@_hessians.defjvp
def _hessians_jvp(bands, flip, primals, tangents):
    raise NotImplementedError("shh_kernels.jax: third derivatives of the spherical harmonics (the JVP of their "
                              "Hessian) are not implemented")


def _bands(l_max) -> int:
    if isinstance(l_max, bool) or not isinstance(l_max, (int, np.integer)) or not 0 <= l_max < MAX_BANDS:
        raise ValueError(f"l_max must be an integer 0 .. {MAX_BANDS - 1} (a static argument under jit), got {l_max!r}")
    return int(l_max) + 1


def _points(xyz):
    xyz = jnp.asarray(xyz)
    if xyz.ndim < 1 or xyz.shape[-1] != 3:
        raise ValueError(f"the last axis of xyz must have size 3, got shape {xyz.shape}")
    return xyz


def _degrees(bands: int, dtype):
    return jnp.asarray([l for l in range(bands) for _ in range(2 * l + 1)], dtype=dtype)


def spherical_harmonics(xyz, l_max: int, normalized: bool = True, condon_shortley: bool = GENERATED_CONDON_SHORTLEY):
    """Y_l^m(x/|x|) (normalized=True) or r^l Y_l^m (normalized=False, the solid harmonics) at xyz
    (..., 3): (..., (l_max+1)**2), differentiable twice."""
    bands, xyz = _bands(l_max), _points(xyz)
    flip = condon_shortley != GENERATED_CONDON_SHORTLEY
    y = _values(xyz, bands, flip)
    if normalized:
        return y
    r = jnp.linalg.norm(xyz, axis=-1, keepdims=True)
    return y * r ** _degrees(bands, xyz.dtype)


def solid_harmonics(xyz, l_max: int, condon_shortley: bool = GENERATED_CONDON_SHORTLEY):
    """r^l Y_l^m at xyz (..., 3), as sphericart.jax.solid_harmonics."""
    return spherical_harmonics(xyz, l_max, normalized=False, condon_shortley=condon_shortley)


def spherical_harmonics_with_gradients(xyz, l_max: int, condon_shortley: bool = GENERATED_CONDON_SHORTLEY):
    """(Y (..., L*L), dY (..., L*L, 3)) of Y(x/|x|), from one kernel."""
    return _gradients(_points(xyz), _bands(l_max), condon_shortley != GENERATED_CONDON_SHORTLEY)


def spherical_harmonics_with_hessians(xyz, l_max: int, condon_shortley: bool = GENERATED_CONDON_SHORTLEY):
    """(Y, dY (..., L*L, 3), d2Y (..., L*L, 3, 3)) of Y(x/|x|), from one kernel."""
    return _hessians(_points(xyz), _bands(l_max), condon_shortley != GENERATED_CONDON_SHORTLEY)
