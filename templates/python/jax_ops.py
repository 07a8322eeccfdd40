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

Derivatives: the tangent of Y is the compiled Jacobian-vector product (``shh_jvp``, a primitive
whose transpose is the vector-Jacobian product ``shh_vjp``), so ``jax.grad`` runs the value kernel and
the vjp, and writes no row of the (..., L*L, 3) gradients; the derivatives of those (``shh_hvp``,
the Hessian-vector product, and ``shh_jhv``, its transpose in the cotangent) take ``jax.jvp(jax.grad(f))``,
``jax.hessian`` and ``jax.grad`` of a ``jax.grad`` to second order without the Hessians' rows, but
where a result needs them: ``shh_jhv`` itself (forward over forward) contracts the Hessian kernel's
rows.  ``spherical_harmonics_with_gradients`` and ``_with_hessians`` keep a custom JVP whose tangent is
the next level's kernel contracted with the tangent of xyz.  ``jax.jacfwd``, ``jax.jacrev``,
``jax.jit`` and ``jax.vmap`` (the custom calls take any leading dimensions) work, to second order;
third derivatives are an error.  Rows that are zero, NaN or Inf are an error that names them
(raised when the call runs).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Primitive
from jax.interpreters import ad, batching, mlir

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


# --- the Jacobian products as primitives (shh_products.hpp through XLA FFI), each with the JVP and
# transpose rules that keep every first and second derivative of Y on them:
#   shh_vjp(x, c)    = sum_i c_i dY_i              (..., 3)    linear in c
#   shh_jvp(x, t)    = sum_a t_a d_a Y_i           (..., L*L)  linear in t
#   shh_hvp(x, c, v) = sum_i c_i H_i v             (..., 3)    linear in c and in v
#   shh_jhv(x, t, v) = sum_ab t_a H_i,ab v_b       (..., L*L)  linear in t and in v
# vjp and jvp are each other's transposes; the derivative of either in x is hvp or jhv, which are
# each other's transposes (H_i is symmetric, so hvp is its own transpose in v).

def _product_call(kind: str, xyz, *vectors, bands: int, flip: bool):
    """The custom call of the product ``kind`` (vjp, jvp, hvp) on xyz (..., 3) and its vectors."""
    _register()
    dtype = np.dtype(xyz.dtype)
    native.ensure(bands, 2 if kind == "hvp" else 1, dtype)     # the library holding the product, while tracing
    width = bands * bands if kind == "jvp" else 3
    suffix = "f64" if dtype == np.float64 else "f32"
    call = jax.ffi.ffi_call(f"shh_{kind}_{suffix}", jax.ShapeDtypeStruct(xyz.shape[:-1] + (width,), dtype),
                            vmap_method="broadcast_all")
    return call(xyz, *vectors, bands=np.int64(bands), flip=bool(flip))


def _jhv_rows(xyz, t, v, *, bands: int, flip: bool):
    """sum_ab t_a H_i,ab v_b from the Hessian kernel's rows (the one product that needs them: only
    forward-over-forward derivatives evaluate it; reverse mode transposes it into shh_hvp)."""
    d2y = _call(2, xyz, bands, flip)[2]
    return (d2y * t[..., None, :, None] * v[..., None, None, :]).sum((-1, -2))


def _primitive(name: str, impl, width):
    prim = Primitive(name)
    prim.def_impl(impl)
    prim.def_abstract_eval(lambda xyz, *vectors, bands, flip: jax.core.ShapedArray(
        xyz.shape[:-1] + (width(bands),), xyz.dtype))
    mlir.register_lowering(prim, mlir.lower_fun(impl, multiple_results=False), platform="cpu")

    def batch(args, dims, **params):
        size = next(a.shape[d] for a, d in zip(args, dims) if d is not batching.not_mapped)
        moved = [jnp.broadcast_to(a, (size,) + a.shape) if d is batching.not_mapped else jnp.moveaxis(a, d, 0)
                 for a, d in zip(args, dims)]
        return prim.bind(*moved, **params), 0
    batching.primitive_batchers[prim] = batch
    return prim


_vjp_p = _primitive("shh_vjp", functools.partial(_product_call, "vjp"), lambda bands: 3)
_jvp_p = _primitive("shh_jvp", functools.partial(_product_call, "jvp"), lambda bands: bands * bands)
_hvp_p = _primitive("shh_hvp", functools.partial(_product_call, "hvp"), lambda bands: 3)
_jhv_p = _primitive("shh_jhv", _jhv_rows, lambda bands: bands * bands)


def _third_order(dxyz) -> None:
    if type(dxyz) is not ad.Zero:
        raise NotImplementedError("shh_kernels.jax: third derivatives of the spherical harmonics (the JVP of their "
                                  "Hessian-vector products) are not implemented")




def _linear_jvp(prim, derivative_in_x, linear_slots):
    """The JVP rule of a product that is linear in the vectors at ``linear_slots``: the derivative in
    x from ``derivative_in_x`` (None: third order), plus the product of each vector's tangent."""
    def rule(primals, tangents, **params):
        xyz, *vectors = primals
        out = prim.bind(xyz, *vectors, **params)
        terms = []
        if derivative_in_x is None:
            _third_order(tangents[0])
        elif type(tangents[0]) is not ad.Zero:
            terms.append(derivative_in_x(xyz, *vectors, tangents[0], **params))
        for k in linear_slots:
            if type(tangents[k]) is not ad.Zero:
                args = list(primals)
                args[k] = tangents[k]
                terms.append(prim.bind(*args, **params))
        return out, functools.reduce(lambda a, b: a + b, terms) if terms else jnp.zeros_like(out)
    ad.primitive_jvps[prim] = rule


_linear_jvp(_vjp_p, lambda x, c, dx, **p: _hvp_p.bind(x, c, dx, **p), (1,))
_linear_jvp(_jvp_p, lambda x, t, dx, **p: _jhv_p.bind(x, t, dx, **p), (1,))
_linear_jvp(_hvp_p, None, (1, 2))
_linear_jvp(_jhv_p, None, (1, 2))


def _transpose(rules):
    """A transpose rule from {slot: (ct, the other operands) -> the cotangent of that slot}."""
    def rule(ct, xyz, *vectors, **params):
        if ad.is_undefined_primal(xyz):
            raise ValueError("shh_kernels.jax: a product is not linear in xyz")
        ct = ad.instantiate_zeros(ct)
        out = [None]
        for k, v in enumerate(vectors, start=1):
            out.append(rules[k](ct, xyz, *vectors, **params) if ad.is_undefined_primal(v) else None)
        return out
    return rule


ad.primitive_transposes[_vjp_p] = _transpose({1: lambda ct, x, c, **p: _jvp_p.bind(x, ct, **p)})
ad.primitive_transposes[_jvp_p] = _transpose({1: lambda ct, x, t, **p: _vjp_p.bind(x, ct, **p)})
ad.primitive_transposes[_hvp_p] = _transpose({1: lambda ct, x, c, v, **p: _jhv_p.bind(x, ct, v, **p),
                                              2: lambda ct, x, c, v, **p: _hvp_p.bind(x, c, ct, **p)})
ad.primitive_transposes[_jhv_p] = _transpose({1: lambda ct, x, t, v, **p: _hvp_p.bind(x, ct, v, **p),
                                              2: lambda ct, x, t, v, **p: _hvp_p.bind(x, ct, t, **p)})


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _values(xyz, bands, flip):
    return _call(0, xyz, bands, flip)[0]


@_values.defjvp
def _values_jvp(bands, flip, primals, tangents):
    (xyz,), (dxyz,) = primals, tangents
    return _values(xyz, bands, flip), _jvp_p.bind(xyz, dxyz, bands=bands, flip=flip)   # the primal through
    # _values itself, so that a derivative of this rule (second order) takes the rule again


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
