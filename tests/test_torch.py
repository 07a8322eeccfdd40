"""shh_kernels.torch: the torch operators and the drop-ins for sphericart.torch.

Autograd is checked numerically (torch.autograd.gradcheck, gradgradcheck) in double at every level;
the drop-ins against sphericart-torch, after the convention switch, at L = 1..16."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")
import shh_kernels  # noqa: E402
import shh_kernels.torch as shh_torch  # noqa: E402
from shh_kernels import native  # noqa: E402

pytestmark = pytest.mark.skipif(not native.available(), reason=f"shh_native not built: {native.IMPORT_ERROR}")
sphericart_torch = pytest.importorskip("sphericart.torch")

OPS = (torch.ops.shh.spherical_harmonics, torch.ops.shh.spherical_harmonics_with_gradients,
       torch.ops.shh.spherical_harmonics_with_hessians)


def points(n=7, seed=0, dtype=torch.float64, scale=True):
    """Random points off the unit sphere (lengths 0.5 .. 2), requiring gradients."""
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3))
    if scale:
        xyz *= rng.uniform(0.5, 2.0, size=(n, 1)) / np.linalg.norm(xyz, axis=1, keepdims=True)
    return torch.tensor(xyz, dtype=dtype, requires_grad=True)


# L = 16 in one convention (the other flips signs of the same kernels' outputs): 20 s each
@pytest.mark.parametrize("bands, condon_shortley", [(b, cs) for b in (1, 2, 4) for cs in (True, False)] + [(16, True)])
def test_gradcheck_and_gradgradcheck_at_every_level(bands, condon_shortley):
    xyz = points(2 if bands == 16 else 4, seed=bands)   # gradgradcheck perturbs every grad output too: few points
    values = lambda x: torch.ops.shh.spherical_harmonics(x, bands, True, condon_shortley, 1)
    gradients = lambda x: torch.ops.shh.spherical_harmonics_with_gradients(x, bands, True, condon_shortley, 1)
    hessians = lambda x: torch.ops.shh.spherical_harmonics_with_hessians(x, bands, True, condon_shortley, 1)[:2]
    assert torch.autograd.gradcheck(values, (xyz,))
    assert torch.autograd.gradgradcheck(values, (xyz,))          # the backward's backward: Hessian kernel
    assert torch.autograd.gradcheck(gradients, (xyz,))           # dY's backward: Hessian kernel
    assert torch.autograd.gradgradcheck(lambda x: gradients(x)[0], (xyz,))
    assert torch.autograd.gradcheck(hessians, (xyz,))
    module = shh_torch.SphericalHarmonics(bands - 1, condon_shortley=condon_shortley)
    assert torch.autograd.gradcheck(module, (xyz,))              # the values-and-gradients path of forward
    assert torch.autograd.gradgradcheck(module, (xyz,))
    # r^l at l = 15 spans 1e-5 .. 3e4 over lengths 0.5 .. 2: finite differences near 1 (0.9 .. 1.1)
    solid = shh_torch.SolidHarmonics(bands - 1, condon_shortley=condon_shortley)
    near_one = (xyz / xyz.norm(dim=1, keepdim=True) * torch.linspace(0.9, 1.1, len(xyz))[:, None]).detach()
    assert torch.autograd.gradgradcheck(solid, (near_one.requires_grad_(),))


def test_the_outputs_are_the_numpy_api_s_and_the_derivatives_agree_with_autograd():
    xyz = points(9, seed=3)
    y, dy, d2y = torch.ops.shh.spherical_harmonics_with_hessians(xyz, 6, True, True, 1)
    want = shh_kernels.sh_hessian(xyz.detach().numpy(), 6, normalize=True)
    for got, expected in zip((y, dy, d2y), want):
        np.testing.assert_array_equal(got.detach().numpy(), expected)
    # autograd's Jacobian of Y is dY, its Hessian of sum(c Y) is sum(c d2Y)
    c = torch.tensor(np.random.default_rng(1).normal(size=36))
    f = lambda x: (torch.ops.shh.spherical_harmonics(x, 6, True, True, 1) * c).sum()
    for p in range(3):
        g = torch.autograd.functional.jacobian(lambda x: torch.ops.shh.spherical_harmonics(x, 6, True, True, 1),
                                               xyz[p:p + 1].detach())
        np.testing.assert_allclose(g[0, :, 0].numpy(), dy[p].detach().numpy(), rtol=0, atol=1e-14)
        h = torch.autograd.functional.hessian(f, xyz[p:p + 1].detach())
        np.testing.assert_allclose(h[0, :, 0, :].numpy(), np.einsum("i,iab->ab", c.numpy(), d2y[p].detach().numpy()),
                                   rtol=0, atol=1e-12)


def test_third_derivatives_are_refused_by_name():
    xyz = points(3)
    _, _, d2y = torch.ops.shh.spherical_harmonics_with_hessians(xyz, 3, True, True, 1)
    with pytest.raises(NotImplementedError, match="third derivatives"):
        d2y.sum().backward()


@pytest.mark.parametrize("l_max", range(16))
def test_the_drop_ins_match_sphericart_torch(l_max):
    xyz = points(50, seed=l_max).detach()
    ours = shh_torch.SphericalHarmonics(l_max, condon_shortley=False)
    theirs = sphericart_torch.SphericalHarmonics(l_max)
    for a, b in zip((ours.compute(xyz),) + ours.compute_with_gradients(xyz) + ours.compute_with_hessians(xyz),
                    (theirs.compute(xyz),) + theirs.compute_with_gradients(xyz) + theirs.compute_with_hessians(xyz)):
        assert a.shape == b.shape
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-11 * max(1.0, float(b.abs().max())))
    ours, theirs = shh_torch.SolidHarmonics(l_max, condon_shortley=False), sphericart_torch.SolidHarmonics(l_max)
    for a, b in zip((ours.compute(xyz),) + ours.compute_with_gradients(xyz) + ours.compute_with_hessians(xyz),
                    (theirs.compute(xyz),) + theirs.compute_with_gradients(xyz) + theirs.compute_with_hessians(xyz)):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-11 * max(1.0, float(b.abs().max())))
    # and autograd through both gives the same force (a weighted loss: sum_m Y_lm^2 is constant)
    c = torch.tensor(np.random.default_rng(l_max).normal(size=(l_max + 1) ** 2))
    x1, x2 = xyz.clone().requires_grad_(), xyz.clone().requires_grad_()
    (shh_torch.SphericalHarmonics(l_max, condon_shortley=False)(x1) * c).sum().square().backward()
    (sphericart_torch.SphericalHarmonics(l_max)(x2) * c).sum().square().backward()
    np.testing.assert_allclose(x1.grad.numpy(), x2.grad.numpy(), rtol=1e-10, atol=1e-10 * max(1.0, float(x2.grad.abs().max())))


def test_float32_and_the_convention_switch():
    xyz = points(20, seed=4, dtype=torch.float32).detach()
    y = shh_torch.SphericalHarmonics(4)(xyz)
    assert y.dtype == torch.float32 and y.shape == (20, 25)
    flipped = shh_torch.SphericalHarmonics(4, condon_shortley=False)(xyz)
    sign = torch.tensor([(-1.0) ** (i - int(i ** 0.5) * (int(i ** 0.5) + 1)) for i in range(25)])
    torch.testing.assert_close(flipped, y * sign, rtol=0, atol=0)
    np.testing.assert_allclose(y.numpy(), shh_kernels.sh(xyz.numpy(), 5, normalize=True), rtol=0, atol=0)


def test_double_backward_is_a_force_loss():
    """Training on forces: the gradient of a loss on -dE/dx, E = sum of weighted harmonics."""
    xyz = points(30, seed=5)
    weights = torch.tensor(np.random.default_rng(2).normal(size=64), requires_grad=True)
    energy = (shh_torch.SphericalHarmonics(7)(xyz) * weights).sum()
    force, = torch.autograd.grad(-energy, xyz, create_graph=True)
    loss = force.square().sum()
    loss.backward()
    # the same from the explicit Hessians: d loss / dx = -2 sum_i w_i d2Y_i force
    _, dy, d2y = torch.ops.shh.spherical_harmonics_with_hessians(xyz.detach(), 8, True, True, 1)
    f = -torch.einsum("i,nia->na", weights.detach(), dy)
    want = -2 * torch.einsum("i,niab,nb->na", weights.detach(), d2y, f)
    torch.testing.assert_close(xyz.grad, want, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(weights.grad, 2 * torch.einsum("na,nia->i", f, -dy), rtol=1e-12, atol=1e-12)


COMPILE_AND_SCRIPT = """
import numpy as np, torch
import shh_kernels.torch as shh_torch
module = shh_torch.SphericalHarmonics(5)
xyz = torch.tensor(np.random.default_rng(6).normal(size=(11, 3)), requires_grad=True)
eager = module(xyz)
(eager_grad,) = torch.autograd.grad(eager.sum(), xyz)
compiled = torch.compile(lambda x: module(x), backend="aot_eager", fullgraph=True)   # no graph break
scripted = torch.jit.script(shh_torch.SphericalHarmonics(5))
for f in (compiled, scripted):
    x = xyz.detach().clone().requires_grad_()
    out = f(x)
    torch.testing.assert_close(out, eager, rtol=0, atol=0)
    (grad,) = torch.autograd.grad(out.sum(), x)
    torch.testing.assert_close(grad, eager_grad, rtol=0, atol=0)
print("ok")
"""


def test_torch_compile_and_torch_jit_script_see_the_operators():
    """In a process of its own: torch.compile imports triton, whose LLVM crashes a process that
    has Mesa's llvmpipe (another LLVM) loaded, as the GLSL tests' workers have."""
    import os
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", COMPILE_AND_SCRIPT], capture_output=True, text=True,
                       env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert r.returncode == 0 and r.stdout.split() == ["ok"], r.stderr[-3000:]


def test_bad_input_is_refused_by_name():
    module = shh_torch.SphericalHarmonics(3)
    with pytest.raises(ValueError, match=r"xyz rows \[1\] are zero, NaN or Inf"):
        module(torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], dtype=torch.float64))
    with pytest.raises(TypeError, match="float32 or float64"):
        module(torch.ones((2, 3), dtype=torch.int64))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        module(torch.ones((2, 4), dtype=torch.float64))
    with pytest.raises(ValueError, match="l_max must be an integer 0 .. 15"):
        shh_torch.SphericalHarmonics(16)
    with pytest.raises(ValueError, match="bands must be one of"):
        torch.ops.shh.spherical_harmonics(torch.ones((2, 3), dtype=torch.float64), 17, True, True, 1)


def test_threads_give_the_same_bits():
    xyz = points(3000, seed=7).detach()
    one = torch.ops.shh.spherical_harmonics_with_hessians(xyz, 8, True, True, 1)
    for a, b in zip(one, torch.ops.shh.spherical_harmonics_with_hessians(xyz, 8, True, True, 3)):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_a_non_contiguous_input_is_read_correctly():
    base = points(40, seed=8).detach()
    strided = base[::2]
    assert not strided.is_contiguous()
    torch.testing.assert_close(torch.ops.shh.spherical_harmonics(strided, 4, True, True, 1),
                               torch.ops.shh.spherical_harmonics(strided.contiguous(), 4, True, True, 1), rtol=0, atol=0)


BESIDE_MESA = """
import moderngl, torch
context = moderngl.create_context(standalone=True, backend="egl")   # Mesa's llvmpipe loads its LLVM
import shh_kernels.torch as shh_torch
x = torch.tensor([[0.3, -0.2, 0.9], [1.0, 0.5, -0.4]], dtype=torch.float64, requires_grad=True)
force, = torch.autograd.grad(shh_torch.SphericalHarmonics(4)(x).sum(), x, create_graph=True)
force.square().sum().backward()
torch.ops.shh.spherical_harmonics(x.detach(), 3, True, True, 1)
print("ok")
"""


def test_the_operators_run_beside_mesas_llvm():
    """The operators' kernels import nothing of torch._dynamo (torch.library.custom_op's do, and with it
    triton, whose LLVM crashed a process where Mesa's llvmpipe had loaded its own)."""
    import os
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", BESIDE_MESA], capture_output=True, text=True,
                       env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert r.returncode == 0 and r.stdout.split() == ["ok"], r.stderr[-3000:]
