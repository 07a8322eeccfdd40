"""The Jacobian products through the compiled binding (shh_kernels.sh_vjp, sh_jvp, sh_hvp) and behind
the torch operators: equal to the NumPy kernels' full rows contracted (backend="numpy"), to 1e-12
relative in double at L = 1-4, 8 and 16, in both Condon-Shortley conventions; bad input refused by
name; and torch's backward of Y, and its double backward, run the products, not the gradient or
Hessian rows."""
from __future__ import annotations

import numpy as np
import pytest

import shh_kernels
from shh_kernels import native

pytestmark = pytest.mark.skipif(not native.available(), reason=f"shh_native not built: {native.IMPORT_ERROR}")

BANDS = (1, 2, 3, 4, 8, 16)


def _inputs(bands, n, seed):
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3)) * rng.uniform(0.5, 2.0, size=(n, 1))
    xyz[:3] = [[0, 0, 1.3], [0, 0, -0.7], [1e-9, 0, 1]][:min(3, n)]   # the poles and beside one
    return xyz, rng.normal(size=(n, bands * bands)), rng.normal(size=(n, 3))


def _close(got, want, rtol):
    scale = max(1.0, float(np.abs(want).max()))
    np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * scale)


@pytest.mark.parametrize("condon_shortley", (True, False))
@pytest.mark.parametrize("bands", BANDS)
def test_the_binding_s_products_are_the_full_rows_contracted(bands, condon_shortley):
    xyz, cot, tangent = _inputs(bands, 37, bands)    # 37: a padded last register in float and double
    options = dict(normalize=True, condon_shortley=condon_shortley)
    for backend_options in (dict(threads=1), dict(threads=3)):
        vjp = shh_kernels.sh_vjp(xyz, cot, **options, **backend_options)
        jvp = shh_kernels.sh_jvp(xyz, tangent, bands, **options, **backend_options)
        hvp, hvp_vjp = shh_kernels.sh_hvp(xyz, cot, tangent, **options, **backend_options)
        _close(vjp, shh_kernels.sh_vjp(xyz, cot, **options, backend="numpy"), 1e-12)
        _close(jvp, shh_kernels.sh_jvp(xyz, tangent, bands, **options, backend="numpy"), 1e-12)
        want_hvp, want_vjp = shh_kernels.sh_hvp(xyz, cot, tangent, **options, backend="numpy")
        _close(hvp, want_hvp, 1e-12)
        _close(hvp_vjp, want_vjp, 1e-12)
    # the NumPy reference itself, from the written-out rows (the Hessian kernel's, whose gradients
    # differ from the gradient kernel's in the last bits)
    y, dy, d2y = shh_kernels.sh_hessian(xyz, bands, normalize=True, backend="numpy", condon_shortley=condon_shortley)
    _close(vjp, np.einsum("ni,nia->na", cot, dy), 1e-12)
    _close(jvp, np.einsum("nia,na->ni", dy, tangent), 1e-12)
    _close(hvp, np.einsum("ni,niab,nb->na", cot, d2y, tangent), 1e-12)


def test_float32_products_round_as_float32():
    xyz, cot, tangent = _inputs(6, 21, 5)
    for name, call in (("vjp", lambda a, c, t: shh_kernels.sh_vjp(a, c, normalize=True)),
                       ("jvp", lambda a, c, t: shh_kernels.sh_jvp(a, t, 6, normalize=True)),
                       ("hvp", lambda a, c, t: shh_kernels.sh_hvp(a, c, t, normalize=True)[0])):
        single = call(xyz.astype(np.float32), cot.astype(np.float32), tangent.astype(np.float32))
        double = call(xyz, cot, tangent)
        assert single.dtype == np.float32, name
        _close(single, double, 2e-5)


def test_bad_input_is_refused_by_name():
    xyz, cot, tangent = _inputs(4, 5, 1)
    with pytest.raises(ValueError, match=r"cot must have shape \(N, L\*L\) with N = 5"):
        shh_kernels.sh_vjp(xyz, cot[:, :15], normalize=True)
    with pytest.raises(ValueError, match=r"cot must have shape \(N, L\*L\) with N = 5"):
        shh_kernels.sh_vjp(xyz, cot[:4], normalize=True)
    with pytest.raises(ValueError, match=r"tangent must have shape \(N, 3\) with N = 5"):
        shh_kernels.sh_hvp(xyz, cot, tangent[:, :2], normalize=True)
    with pytest.raises(TypeError, match="cot must be real numbers"):
        shh_kernels.sh_vjp(xyz, cot.astype(complex), normalize=True)
    with pytest.raises(ValueError, match="bands must be one of"):
        shh_kernels.sh_jvp(xyz, tangent, 17, normalize=True)
    zero = xyz.copy()
    zero[3] = 0
    with pytest.raises(ValueError, match=r"xyz rows \[3\] are zero, NaN or Inf"):
        shh_kernels.sh_vjp(zero, cot, normalize=True)
    with pytest.raises(ValueError, match=r"xyz rows \[0, 1, 2, 3, 4\] are not unit vectors"):
        shh_kernels.sh_vjp(xyz * 3, cot)                      # normalize=False takes unit rows only


def test_unit_rows_without_normalize_give_the_normalized_products():
    xyz, cot, tangent = _inputs(5, 9, 2)
    unit = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    np.testing.assert_array_equal(shh_kernels.sh_vjp(unit, cot), shh_kernels.sh_vjp(unit, cot, normalize=True))
    np.testing.assert_array_equal(shh_kernels.sh_hvp(unit, cot, tangent)[0],
                                  shh_kernels.sh_hvp(unit, cot, tangent, normalize=True)[0])


# --- behind torch

torch = pytest.importorskip("torch")
import shh_kernels.torch as shh_torch  # noqa: E402


def _points(n, seed):
    return torch.tensor(_inputs(4, n, seed)[0], requires_grad=True)


@pytest.mark.parametrize("condon_shortley", (True, False))
def test_the_product_operators_pass_gradcheck(condon_shortley):
    bands = 4
    xyz = _points(4, 3)
    cot = torch.tensor(np.random.default_rng(1).normal(size=(4, bands * bands)), requires_grad=True)
    tangent = torch.tensor(np.random.default_rng(2).normal(size=(4, 3)), requires_grad=True)
    options = (bands, True, condon_shortley, 1)
    assert torch.autograd.gradcheck(lambda x, c: torch.ops.shh.spherical_harmonics_vjp(x, c, *options), (xyz, cot))
    assert torch.autograd.gradcheck(lambda x, t: torch.ops.shh.spherical_harmonics_jvp(x, t, *options), (xyz, tangent))
    module = shh_torch.SphericalHarmonics(bands - 1, condon_shortley=condon_shortley, threads=1)
    # the eager path's own Functions: the vjp's backward in xyz and in the cotangent
    vjp = lambda x, c: shh_torch._Vjp.apply(x, c, bands, condon_shortley, 1)
    assert torch.autograd.gradcheck(vjp, (xyz, cot))
    assert torch.autograd.gradgradcheck(module, (xyz,))
    # a loss that is not linear in Y: its cotangent depends on xyz, so the double backward takes the jvp too
    w = torch.tensor(np.random.default_rng(3).normal(size=bands * bands))
    assert torch.autograd.gradgradcheck(lambda x: torch.sin(module(x) @ w), (xyz,))


class _Calls:
    """Counts the binding's calls by kind: evaluate by slot, product by kind."""

    def __init__(self, monkeypatch):
        self.seen = []
        extension = native._extension
        evaluate, product = extension.evaluate, extension.product

        def counted_evaluate(xyz, bands, slot, *rest):
            self.seen.append(("evaluate", ("value", "grad", "hessian", "hessian_packed")[slot]))
            return evaluate(xyz, bands, slot, *rest)

        def counted_product(xyz, bands, kind, *rest):
            self.seen.append(("product", ("vjp", "jvp", "hvp")[kind]))
            return product(xyz, bands, kind, *rest)

        monkeypatch.setattr(extension, "evaluate", counted_evaluate)
        monkeypatch.setattr(extension, "product", counted_product)


@pytest.mark.parametrize("path", ("module", "operator"))
def test_backward_and_double_backward_run_the_products_not_the_rows(monkeypatch, path):
    calls = _Calls(monkeypatch)
    sh = shh_torch.SphericalHarmonics(5, threads=1) if path == "module" else \
        (lambda x: torch.ops.shh.spherical_harmonics(x, 6, True, True, 1))
    c = torch.tensor(np.random.default_rng(4).normal(size=36))
    x = _points(20, 4)
    energy = (sh(x) * c).sum()
    force, = torch.autograd.grad(-energy, x, create_graph=True)
    force.square().sum().backward()
    assert calls.seen == [("evaluate", "value"), ("product", "vjp"), ("product", "hvp")]
    # and the figures are the Hessian rows': d/dx sum(F^2) = -2 sum_i c_i H_i F
    _, dy, d2y = shh_kernels.sh_hessian(x.detach().numpy(), 6, normalize=True)
    f = -np.einsum("i,nia->na", c.numpy(), dy)
    _close(force.detach().numpy(), f, 1e-12)
    _close(x.grad.numpy(), -2 * np.einsum("i,niab,nb->na", c.numpy(), d2y, f), 1e-12)


def test_third_derivatives_through_the_products_are_refused_by_name():
    x = _points(3, 5)
    for sh in (shh_torch.SphericalHarmonics(3), lambda x: torch.ops.shh.spherical_harmonics(x, 4, True, True, 1)):
        g, = torch.autograd.grad(sh(x).square().sum(), x, create_graph=True)
        h, = torch.autograd.grad(g.square().sum(), x, create_graph=True)
        with pytest.raises(NotImplementedError, match="third derivatives"):
            h.sum().backward()
