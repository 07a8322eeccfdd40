"""shh_kernels.jax: the XLA FFI custom calls, their derivatives to second order (jax.test_util.check_grads)
and equality with sphericart-jax."""
import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)     # this file's worker only (pytest-xdist keeps a file in one worker)
import jax.numpy as jnp  # noqa: E402
from jax.test_util import check_grads  # noqa: E402

import shh_kernels  # noqa: E402
from shh_kernels import native  # noqa: E402

pytestmark = pytest.mark.skipif(not native.available(), reason=f"shh_native not built: {native.IMPORT_ERROR}")
shh_jax = pytest.importorskip("shh_kernels.jax")
sphericart_jax = pytest.importorskip("sphericart.jax")


def points(n=6, seed=0, dtype=np.float64):
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3))
    xyz *= rng.uniform(0.5, 2.0, size=(n, 1)) / np.linalg.norm(xyz, axis=1, keepdims=True)
    return jnp.asarray(xyz, dtype=dtype)


@pytest.mark.parametrize("l_max", [0, 1, 3, 15])
@pytest.mark.parametrize("normalized", [True, False])
def test_check_grads_to_second_order(l_max, normalized):
    xyz = points(4, seed=l_max)
    f = lambda x: shh_jax.spherical_harmonics(x, l_max, normalized=normalized)
    check_grads(f, (xyz,), order=2, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-5)
    g = lambda x: shh_jax.spherical_harmonics_with_gradients(x, l_max)
    check_grads(g, (xyz,), order=1, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-5)


def test_the_outputs_are_the_numpy_api_s_and_every_transform_agrees():
    xyz = points(5, seed=1)
    y, dy, d2y = shh_jax.spherical_harmonics_with_hessians(xyz, 5)
    for got, want in zip((y, dy, d2y), shh_kernels.sh_hessian(np.asarray(xyz), 6, normalize=True)):
        np.testing.assert_array_equal(np.asarray(got), want)
    f = jax.jit(lambda x: shh_jax.spherical_harmonics(x, 5))    # the value kernel (its Y may differ from the
    np.testing.assert_array_equal(np.asarray(f(xyz)), shh_kernels.sh(np.asarray(xyz), 6, normalize=True))  # Hessian one's in the last bit)
    one = lambda p: shh_jax.spherical_harmonics(p, 5)           # one point (3,) -> (36,)
    for jac in (jax.jacfwd, jax.jacrev):
        np.testing.assert_allclose(np.asarray(jax.vmap(jac(one))(xyz)), np.asarray(dy), rtol=0, atol=1e-14)
    c = jnp.asarray(np.random.default_rng(2).normal(size=36))
    scalar = lambda p: (shh_jax.spherical_harmonics(p, 5) * c).sum()
    hess = jax.jit(jax.vmap(jax.hessian(scalar)))(xyz)
    np.testing.assert_allclose(np.asarray(hess), np.einsum("i,niab->nab", np.asarray(c), np.asarray(d2y)),
                               rtol=0, atol=1e-12)
    grad = jax.jit(jax.grad(lambda x: (shh_jax.spherical_harmonics(x, 5) * c).sum()))(xyz)
    np.testing.assert_allclose(np.asarray(grad), np.einsum("i,nia->na", np.asarray(c), np.asarray(dy)),
                               rtol=0, atol=1e-13)
    # vmap over a batch of point sets: the custom call takes the leading dimensions
    batch = jnp.stack([xyz, 2 * xyz])
    np.testing.assert_allclose(np.asarray(jax.vmap(lambda x: shh_jax.spherical_harmonics(x, 5))(batch)),
                               np.asarray(jnp.stack([y, y])), rtol=0, atol=1e-14)


@pytest.mark.parametrize("l_max", range(16))
def test_equal_to_sphericart_jax(l_max):
    xyz = points(40, seed=10 + l_max)
    for ours, theirs in ((lambda x: shh_jax.spherical_harmonics(x, l_max, condon_shortley=False),
                          lambda x: sphericart_jax.spherical_harmonics(x, l_max)),
                         (lambda x: shh_jax.solid_harmonics(x, l_max, condon_shortley=False),
                          lambda x: sphericart_jax.solid_harmonics(x, l_max))):
        a, b = np.asarray(ours(xyz)), np.asarray(theirs(xyz))
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        # a weighted loss (sum_m Y_lm^2 is constant on the sphere: its gradient would be roundoff)
        c = jnp.asarray(np.random.default_rng(l_max).normal(size=b.shape[-1]))
        loss = lambda f: (lambda x: (f(x) * c).sum() ** 2)
        ga, gb = np.asarray(jax.grad(loss(ours))(xyz)), np.asarray(jax.grad(loss(theirs))(xyz))
        np.testing.assert_allclose(ga, gb, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(gb).max()))


def test_float32_runs_in_float32():
    xyz = points(8, seed=3, dtype=np.float32)
    y = shh_jax.spherical_harmonics(xyz, 4)
    assert y.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(y), shh_kernels.sh(np.asarray(xyz), 5, normalize=True))


def test_third_derivatives_and_bad_input_are_refused_by_name():
    xyz = points(2)
    third = jax.jacfwd(jax.hessian(lambda p: shh_jax.spherical_harmonics(p, 2).sum()))
    with pytest.raises(NotImplementedError, match="third derivatives"):
        third(xyz[0])
    with pytest.raises(Exception, match=r"xyz rows \[1\] .* are zero, NaN or Inf"):
        np.asarray(shh_jax.spherical_harmonics(jnp.asarray([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), 2))
    with pytest.raises(ValueError, match="l_max must be an integer 0 .. 15"):
        shh_jax.spherical_harmonics(xyz, 16)
    with pytest.raises(ValueError, match="last axis of xyz must have size 3"):
        shh_jax.spherical_harmonics(jnp.ones((2, 4)), 2)
    with pytest.raises(TypeError, match="float32 or float64"):
        shh_jax.spherical_harmonics(jnp.ones((2, 3), dtype=jnp.int32), 2)


def test_the_transforms_run_the_jacobian_products_not_the_rows():
    """jax.grad runs the vjp, the Hessian-vector product (forward over reverse) and jax.hessian the hvp,
    and none of them the gradient or Hessian kernel (whose custom calls are shh_gradients, shh_hessians)."""
    xyz = points(7, seed=4)
    c = jnp.asarray(np.random.default_rng(5).normal(size=25))
    f = lambda x: jnp.sin(shh_jax.spherical_harmonics(x, 4) @ c).sum()      # not linear in Y
    v = jnp.asarray(np.random.default_rng(6).normal(size=(7, 3)))
    hvp = lambda x: jax.jvp(jax.grad(f), (x,), (v,))[1]
    one = lambda p: jnp.sin(shh_jax.spherical_harmonics(p, 4) @ c)
    for transform, wanted in ((jax.grad(f), "shh_vjp"), (hvp, "shh_hvp"), (jax.vmap(jax.hessian(one)), "shh_hvp")):
        text = str(jax.make_jaxpr(transform)(xyz))
        assert wanted in text
        assert "shh_gradients" not in text and "shh_hessians" not in text and "shh_jhv" not in text
    # and they are the rows' figures: the Hessian of f from the written-out rows
    y, dy, d2y = (np.asarray(a) for a in shh_jax.spherical_harmonics_with_hessians(xyz, 4))
    s, cs = np.sin(y @ np.asarray(c)), np.cos(y @ np.asarray(c))
    g = np.einsum("i,nia->na", np.asarray(c), dy)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.grad(f))(xyz)), cs[:, None] * g, rtol=1e-12, atol=1e-12)
    hessian = -s[:, None, None] * g[:, :, None] * g[:, None, :] + cs[:, None, None] * np.einsum(
        "i,niab->nab", np.asarray(c), d2y)
    np.testing.assert_allclose(np.asarray(jax.jit(hvp)(xyz)), np.einsum("nab,nb->na", hessian, np.asarray(v)),
                               rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(jax.hessian(one)))(xyz)), hessian, rtol=1e-11, atol=1e-11)
    # reverse over reverse: the gradient of a loss on the gradient (a force loss)
    force_loss = lambda x: jnp.square(jax.grad(f)(x)).sum()
    text = str(jax.make_jaxpr(jax.grad(force_loss))(xyz))
    assert "shh_hvp" in text and "shh_hessians" not in text
    np.testing.assert_allclose(np.asarray(jax.grad(force_loss)(xyz)),
                               2 * np.einsum("nab,nb->na", hessian, cs[:, None] * g), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("condon_shortley", (True, False))
def test_the_product_primitives_pass_check_grads(condon_shortley):
    xyz = points(3, seed=7)
    f = lambda x: shh_jax.spherical_harmonics(x, 3, condon_shortley=condon_shortley)
    check_grads(f, (xyz,), order=2, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-5)
    w = jnp.asarray(np.random.default_rng(8).normal(size=16))
    check_grads(lambda x: jnp.sin(f(x) @ w), (xyz,), order=2, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-5)
