# shh_kernels.torch: torch operators over the compiled SH kernels, with autograd through the Hessian (a plain source file: shh generate copies it).
"""torch operators over the compiled kernels of shh_kernels, with autograd to second order.

    import torch, shh_kernels.torch
    sh = shh_kernels.torch.SphericalHarmonics(l_max=8)          # as sphericart.torch.SphericalHarmonics
    xyz = torch.randn(100, 3, dtype=torch.float64, requires_grad=True)
    y = sh(xyz)                                                 # (100, 81)
    force, = torch.autograd.grad(y.square().sum(), xyz, create_graph=True)
    force.square().sum().backward()                             # double backward: the Hessian kernel

The operators (``torch.library``, namespace ``shh``; ``torch.compile`` and ``torch.jit.script`` see them):

* ``torch.ops.shh.spherical_harmonics(xyz, bands, normalized, condon_shortley, threads)`` -> Y (N, L*L)
* ``torch.ops.shh.spherical_harmonics_with_gradients(...)`` -> (Y, dY (N, L*L, 3))
* ``torch.ops.shh.spherical_harmonics_with_hessians(...)`` -> (Y, dY, d2Y (N, L*L, 3, 3))

* ``torch.ops.shh.spherical_harmonics_vjp(xyz, cot, bands, ...)`` -> sum_i cot_i dY_i (N, 3)
* ``torch.ops.shh.spherical_harmonics_jvp(xyz, tangent, bands, ...)`` -> sum_a tangent_a d_a Y (N, L*L)
* ``torch.ops.shh.spherical_harmonics_hvp(xyz, cot, tangent, bands, ...)`` -> (sum_i cot_i H_i tangent, vjp)

with ``bands`` = L = l_max + 1.  Autograd: the backward of Y is the vjp, whose backward is the hvp (in
xyz) and the jvp (in the cotangent): the compiled Jacobian products (shh_products.hpp), which write no
row of the (N, L*L, 3) gradients or (N, L*L, 3, 3) Hessians.  The backward of dY (an output of
``spherical_harmonics_with_gradients``) runs the Hessian kernel.  Third derivatives are not
implemented (an error says so).  CPU, float32 and float64; ``threads`` 0 means ``torch.get_num_threads()``.

``SphericalHarmonics`` and ``SolidHarmonics`` are drop-ins for sphericart.torch's: the same
constructor (``l_max``), ``forward``/``compute``, ``compute_with_gradients`` and
``compute_with_hessians``, in sphericart's layouts (gradients (N, 3, L*L), Hessians (N, 3, 3, L*L),
returned as views of shh's (N, L*L, 3) and (N, L*L, 3, 3) arrays).  ``condon_shortley`` defaults
to shh_kernels' convention (the Condon-Shortley phase, Y_1^1 = -0.4886 x); ``condon_shortley=False``
is sphericart's (Y_1^1 = +0.4886 x), whose outputs then match sphericart's.
"""

from typing import List, Tuple

import torch

from shh_kernels import GENERATED_CONDON_SHORTLEY, native

MAX_BANDS = native.MAX_BANDS
_SLOT = {"value": 0, "grad": 1, "hessian": 2}


def _run_checks(xyz: torch.Tensor) -> None:
    if xyz.device.type != "cpu":
        raise ValueError(f"shh_kernels.torch runs on the CPU; xyz is on {xyz.device}")
    if xyz.dtype not in (torch.float32, torch.float64):
        raise TypeError(f"xyz must be float32 or float64, got {xyz.dtype}")
    if xyz.dim() != 2 or xyz.shape[1] != 3:
        raise ValueError(f"xyz must have shape (N, 3), got {tuple(xyz.shape)}")
    if native._extension is None:
        raise RuntimeError(f"shh_kernels.torch needs the compiled extension shh_native ({native.IMPORT_ERROR})")


def _run(level: str, xyz: torch.Tensor, bands: int, normalized: bool, condon_shortley: bool, threads: int):
    """The compiled kernels of ``level`` on xyz (checked by the extension; the error of a bad
    argument names it), into new tensors."""
    _run_checks(xyz)
    arrays = native._extension.evaluate(xyz.detach().numpy(), bands, _SLOT[level], normalized,
                                        condon_shortley != GENERATED_CONDON_SHORTLEY,
                                        threads or torch.get_num_threads(), None)
    return tuple(map(torch.from_numpy, arrays))


# The operators are defined with torch.library.Library (schemas, CPU kernels, fake kernels and autograd
# registered one by one) rather than torch.library.custom_op, whose kernels import torch._dynamo (and
# with it triton) on their first call: in a process where Mesa's llvmpipe has loaded its LLVM, that
# import crashes (two LLVMs), and a plain kernel needs none of it.
_library = torch.library.Library("shh", "DEF")
_OPTIONS = "int bands, bool normalized=True, bool condon_shortley=True, int threads=0"
_ARGUMENTS = "Tensor xyz, " + _OPTIONS
_library.define(f"spherical_harmonics({_ARGUMENTS}) -> Tensor")
_library.define(f"spherical_harmonics_with_gradients({_ARGUMENTS}) -> (Tensor, Tensor)")
_library.define(f"spherical_harmonics_with_hessians({_ARGUMENTS}) -> (Tensor, Tensor, Tensor)")
_library.define(f"spherical_harmonics_vjp(Tensor xyz, Tensor cot, {_OPTIONS}) -> Tensor")
_library.define(f"spherical_harmonics_jvp(Tensor xyz, Tensor tangent, {_OPTIONS}) -> Tensor")
_library.define(f"spherical_harmonics_hvp(Tensor xyz, Tensor cot, Tensor tangent, {_OPTIONS}) -> (Tensor, Tensor)")


def spherical_harmonics(xyz: torch.Tensor, bands: int, normalized: bool = True, condon_shortley: bool = True,
                        threads: int = 0) -> torch.Tensor:
    """Y (N, L*L) at the rows of xyz (normalized: of Y(v/|v|), any non-zero rows; else unit rows)."""
    return _run("value", xyz, bands, normalized, condon_shortley, threads)[0]


def spherical_harmonics_with_gradients(xyz: torch.Tensor, bands: int, normalized: bool = True,
                                       condon_shortley: bool = True, threads: int = 0) -> Tuple[torch.Tensor, torch.Tensor]:
    """(Y (N, L*L), dY (N, L*L, 3)), dY[n, i, a] = dY_i/dx_a."""
    return _run("grad", xyz, bands, normalized, condon_shortley, threads)


def spherical_harmonics_with_hessians(xyz: torch.Tensor, bands: int, normalized: bool = True,
                                      condon_shortley: bool = True,
                                      threads: int = 0) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(Y, dY, d2Y (N, L*L, 3, 3)), d2Y[n, i, a, b] = d2Y_i/dx_a dx_b."""
    return _run("hessian", xyz, bands, normalized, condon_shortley, threads)


_PRODUCTS = {"vjp": 0, "jvp": 1, "hvp": 2}


def _product(kind: str, xyz: torch.Tensor, cot, tangent, bands: int, normalized: bool, condon_shortley: bool,
             threads: int):
    """The compiled Jacobian product ``kind`` (vjp, jvp, hvp) at xyz, into new tensors."""
    _run_checks(xyz)
    array = lambda t: None if t is None else t.detach().to(xyz.dtype).contiguous().numpy()
    arrays = native._extension.product(xyz.detach().numpy(), bands, _PRODUCTS[kind], array(cot), array(tangent),
                                       normalized, condon_shortley != GENERATED_CONDON_SHORTLEY,
                                       threads or torch.get_num_threads())
    return tuple(map(torch.from_numpy, arrays))


def spherical_harmonics_vjp(xyz: torch.Tensor, cot: torch.Tensor, bands: int, normalized: bool = True,
                            condon_shortley: bool = True, threads: int = 0) -> torch.Tensor:
    """sum_i cot[n, i] dY_i/dx (N, 3): the backward of Y, without the gradients' rows."""
    return _product("vjp", xyz, cot, None, bands, normalized, condon_shortley, threads)[0]


def spherical_harmonics_jvp(xyz: torch.Tensor, tangent: torch.Tensor, bands: int, normalized: bool = True,
                            condon_shortley: bool = True, threads: int = 0) -> torch.Tensor:
    """sum_a tangent[n, a] dY_i/dx_a (N, L*L)."""
    return _product("jvp", xyz, None, tangent, bands, normalized, condon_shortley, threads)[0]


def spherical_harmonics_hvp(xyz: torch.Tensor, cot: torch.Tensor, tangent: torch.Tensor, bands: int,
                            normalized: bool = True, condon_shortley: bool = True,
                            threads: int = 0) -> Tuple[torch.Tensor, torch.Tensor]:
    """(sum_i cot[n, i] d2Y_i/dx dx . tangent[n] (N, 3), the vjp (N, 3)), without the Hessians' rows."""
    hvp, vjp = _product("hvp", xyz, cot, tangent, bands, normalized, condon_shortley, threads)
    return hvp, vjp


for _kernel in (spherical_harmonics, spherical_harmonics_with_gradients, spherical_harmonics_with_hessians,
                spherical_harmonics_vjp, spherical_harmonics_jvp, spherical_harmonics_hvp):
    _library.impl(_kernel.__name__, _kernel, "CPU")


# --- shapes for torch.compile (fake tensors)

def _fake(xyz, bands, extra):
    return xyz.new_empty((xyz.shape[0], bands * bands) + extra)


@torch.library.register_fake("shh::spherical_harmonics", lib=_library)
def _(xyz, bands, normalized=True, condon_shortley=True, threads=0):
    return _fake(xyz, bands, ())


@torch.library.register_fake("shh::spherical_harmonics_with_gradients", lib=_library)
def _(xyz, bands, normalized=True, condon_shortley=True, threads=0):
    return _fake(xyz, bands, ()), _fake(xyz, bands, (3,))


@torch.library.register_fake("shh::spherical_harmonics_with_hessians", lib=_library)
def _(xyz, bands, normalized=True, condon_shortley=True, threads=0):
    return _fake(xyz, bands, ()), _fake(xyz, bands, (3,)), _fake(xyz, bands, (3, 3))


@torch.library.register_fake("shh::spherical_harmonics_vjp", lib=_library)
def _(xyz, cot, bands, normalized=True, condon_shortley=True, threads=0):
    return xyz.new_empty((xyz.shape[0], 3))


@torch.library.register_fake("shh::spherical_harmonics_jvp", lib=_library)
def _(xyz, tangent, bands, normalized=True, condon_shortley=True, threads=0):
    return _fake(xyz, bands, ())


@torch.library.register_fake("shh::spherical_harmonics_hvp", lib=_library)
def _(xyz, cot, tangent, bands, normalized=True, condon_shortley=True, threads=0):
    return xyz.new_empty((xyz.shape[0], 3)), xyz.new_empty((xyz.shape[0], 3))


# --- autograd: Y's backward is the vjp, whose backward is the hvp and the jvp (each an operator with
# its own backward, so a double backward stays on the products); the backward of dY, an output of
# spherical_harmonics_with_gradients, runs the Hessian kernel

def _save(ctx, inputs, output):
    xyz, bands, normalized, condon_shortley, threads = inputs
    ctx.options = (bands, normalized, condon_shortley, threads)
    ctx.set_materialize_grads(False)        # an output that the loss does not use has no gradient (None)
    outputs = output if isinstance(output, tuple) else (output,)
    ctx.save_for_backward(xyz, *outputs)


def _row_contract(rows, columns):
    """sum_k rows[n, k] columns[n, k, a]: (N, 3).  Inside a backward that builds a graph (create_graph:
    the double backward differentiates it) a torch product; otherwise the extension's loop, which is
    several times faster than torch's batched product of N tiny matrices."""
    n = rows.shape[0]
    rows, columns = rows.reshape(n, -1), columns.reshape(n, -1, 3)
    traced = type(rows) is not torch.Tensor or type(columns) is not torch.Tensor   # fake tensors: torch.compile
    if traced or (torch.is_grad_enabled() and (rows.requires_grad or columns.requires_grad)):
        return torch.bmm(rows.unsqueeze(1), columns).squeeze(1)
    return torch.from_numpy(native._extension.row_contract(rows.detach().contiguous().numpy(),
                                                           columns.detach().contiguous().numpy()))


def _xyz_gradient(grad_y, dy, grad_dy, hessians):
    """The gradient in xyz of a loss on (Y, dY): grad_y . dY + grad_dY : d2Y, with ``hessians()`` giving
    d2Y only where dY's gradient is used; None where neither output's is."""
    if grad_y is None and grad_dy is None:
        return None
    grad = _row_contract(grad_y, dy) if grad_y is not None else None
    if grad_dy is not None:
        term = _row_contract(grad_dy, hessians())
        grad = term if grad is None else grad + term
    return grad


def _third_order(grad_d2y) -> None:
    if grad_d2y is not None:
        raise NotImplementedError("shh_kernels.torch: third derivatives of the spherical harmonics (the backward "
                                  "of their Hessian) are not implemented")


def _backward_values(ctx, grad_y):
    xyz, _ = ctx.saved_tensors
    grad = torch.ops.shh.spherical_harmonics_vjp(xyz, grad_y, *ctx.options) if grad_y is not None else None
    return grad, None, None, None, None


def _save_product(ctx, inputs, output):
    ctx.options = tuple(inputs[-4:])
    ctx.set_materialize_grads(False)
    ctx.save_for_backward(*inputs[:-4])


def _backward_vjp(ctx, grad_vjp):
    """vjp = sum_i cot_i dY_i: its gradient in xyz is sum_i cot_i H_i grad_vjp (the hvp), in cot
    sum_a grad_vjp_a d_a Y (the jvp)."""
    xyz, cot = ctx.saved_tensors
    if grad_vjp is None:
        return None, None, None, None, None, None
    grad_xyz = torch.ops.shh.spherical_harmonics_hvp(xyz, cot, grad_vjp, *ctx.options)[0] \
        if ctx.needs_input_grad[0] else None
    grad_cot = torch.ops.shh.spherical_harmonics_jvp(xyz, grad_vjp, *ctx.options) if ctx.needs_input_grad[1] else None
    return grad_xyz, grad_cot, None, None, None, None


def _backward_jvp(ctx, grad_jvp):
    """jvp_i = sum_a tangent_a d_a Y_i: its gradient in xyz is sum_i grad_jvp_i H_i tangent, in the
    tangent sum_i grad_jvp_i dY_i (the vjp)."""
    xyz, tangent = ctx.saved_tensors
    if grad_jvp is None:
        return None, None, None, None, None, None
    grad_xyz = torch.ops.shh.spherical_harmonics_hvp(xyz, grad_jvp, tangent, *ctx.options)[0] \
        if ctx.needs_input_grad[0] else None
    grad_tangent = torch.ops.shh.spherical_harmonics_vjp(xyz, grad_jvp, *ctx.options) if ctx.needs_input_grad[1] else None
    return grad_xyz, grad_tangent, None, None, None, None


def _third_order_product() -> None:
    raise NotImplementedError("shh_kernels.torch: third derivatives of the spherical harmonics (the backward "
                              "of their Hessian-vector product) are not implemented")


def _backward_hvp(ctx, grad_hvp, grad_vjp):
    if grad_hvp is not None or grad_vjp is not None:
        _third_order_product()
    return None, None, None, None, None, None, None


def _backward_gradients(ctx, grad_y, grad_dy):
    xyz, _, dy = ctx.saved_tensors
    hessians = lambda: torch.ops.shh.spherical_harmonics_with_hessians(xyz, *ctx.options)[2]
    return _xyz_gradient(grad_y, dy, grad_dy, hessians), None, None, None, None


def _backward_hessians(ctx, grad_y, grad_dy, grad_d2y):
    _third_order(grad_d2y)
    _, _, dy, d2y = ctx.saved_tensors
    return _xyz_gradient(grad_y, dy, grad_dy, lambda: d2y), None, None, None, None


torch.library.register_autograd("shh::spherical_harmonics", _backward_values, setup_context=_save, lib=_library)
torch.library.register_autograd("shh::spherical_harmonics_with_gradients", _backward_gradients, setup_context=_save,
                                lib=_library)
torch.library.register_autograd("shh::spherical_harmonics_with_hessians", _backward_hessians, setup_context=_save,
                                lib=_library)
for _name, _backward in (("vjp", _backward_vjp), ("jvp", _backward_jvp), ("hvp", _backward_hvp)):
    torch.library.register_autograd(f"shh::spherical_harmonics_{_name}", _backward, setup_context=_save_product,
                                    lib=_library)


# --- the eager path of the drop-ins: the same kernels and derivatives through torch.autograd.Function,
# without the dispatcher's Python-kernel round trip (about 17 µs a call here); torch.compile and
# torch.jit.script take the operators above

class _Values(torch.autograd.Function):
    @staticmethod
    def forward(ctx, xyz, bands: int, condon_shortley: bool, threads: int):
        ctx.options = (bands, condon_shortley, threads)
        ctx.save_for_backward(xyz)
        return _run("value", xyz, bands, True, condon_shortley, threads)[0]

    @staticmethod
    def backward(ctx, grad_y):
        xyz, = ctx.saved_tensors
        if not torch.is_grad_enabled():   # no graph to build (no create_graph): the product alone
            return _product("vjp", xyz, grad_y, None, ctx.options[0], True, *ctx.options[1:])[0], None, None, None
        return _Vjp.apply(xyz, grad_y, *ctx.options), None, None, None


class _Vjp(torch.autograd.Function):
    @staticmethod
    def forward(ctx, xyz, cot, bands: int, condon_shortley: bool, threads: int):
        ctx.options = (bands, condon_shortley, threads)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(xyz, cot)
        return _product("vjp", xyz, cot, None, bands, True, condon_shortley, threads)[0]

    @staticmethod
    def backward(ctx, grad_vjp):
        xyz, cot = ctx.saved_tensors
        if grad_vjp is None:
            return None, None, None, None, None
        grad_xyz = _Hvp.apply(xyz, cot, grad_vjp, *ctx.options) if ctx.needs_input_grad[0] else None
        grad_cot = _Jvp.apply(xyz, grad_vjp, *ctx.options) if ctx.needs_input_grad[1] else None
        return grad_xyz, grad_cot, None, None, None


class _Jvp(torch.autograd.Function):
    @staticmethod
    def forward(ctx, xyz, tangent, bands: int, condon_shortley: bool, threads: int):
        ctx.options = (bands, condon_shortley, threads)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(xyz, tangent)
        return _product("jvp", xyz, None, tangent, bands, True, condon_shortley, threads)[0]

    @staticmethod
    def backward(ctx, grad_jvp):
        xyz, tangent = ctx.saved_tensors
        if grad_jvp is None:
            return None, None, None, None, None
        grad_xyz = _Hvp.apply(xyz, grad_jvp, tangent, *ctx.options) if ctx.needs_input_grad[0] else None
        grad_tangent = _Vjp.apply(xyz, grad_jvp, *ctx.options) if ctx.needs_input_grad[1] else None
        return grad_xyz, grad_tangent, None, None, None


class _Hvp(torch.autograd.Function):
    """sum_i cot_i H_i tangent alone (the vjp it comes with is dropped); no backward: third order."""
    @staticmethod
    def forward(ctx, xyz, cot, tangent, bands: int, condon_shortley: bool, threads: int):
        return _product("hvp", xyz, cot, tangent, bands, True, condon_shortley, threads)[0]

    @staticmethod
    def backward(ctx, grad_hvp):
        _third_order_product()


class _Gradients(torch.autograd.Function):
    @staticmethod
    def forward(ctx, xyz, bands: int, condon_shortley: bool, threads: int):
        y, dy = _run("grad", xyz, bands, True, condon_shortley, threads)
        ctx.options = (bands, condon_shortley, threads)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(xyz, dy)
        return y, dy

    @staticmethod
    def backward(ctx, grad_y, grad_dy):
        xyz, dy = ctx.saved_tensors
        return _xyz_gradient(grad_y, dy, grad_dy, lambda: _Hessians.apply(xyz, *ctx.options)[2]), None, None, None


class _Hessians(torch.autograd.Function):
    @staticmethod
    def forward(ctx, xyz, bands: int, condon_shortley: bool, threads: int):
        y, dy, d2y = _run("hessian", xyz, bands, True, condon_shortley, threads)
        ctx.set_materialize_grads(False)
        ctx.save_for_backward(dy, d2y)
        return y, dy, d2y

    @staticmethod
    def backward(ctx, grad_y, grad_dy, grad_d2y):
        _third_order(grad_d2y)
        dy, d2y = ctx.saved_tensors
        return _xyz_gradient(grad_y, dy, grad_dy, lambda: d2y), None, None, None


# --- the drop-ins for sphericart.torch.SphericalHarmonics and SolidHarmonics

@torch.jit.ignore
def _compiling() -> bool:
    """Whether torch.compile is tracing (it takes the operators, whose fake kernels it can trace)."""
    return torch.compiler.is_compiling()


def _check_l_max(l_max) -> int:
    if isinstance(l_max, bool) or not isinstance(l_max, int) or not 0 <= l_max < MAX_BANDS:
        raise ValueError(f"l_max must be an integer 0 .. {MAX_BANDS - 1} (L = l_max + 1 bands), got {l_max!r}")
    return l_max


class SphericalHarmonics(torch.nn.Module):
    """Real spherical harmonics Y_l^m(x/|x|) up to degree ``l_max`` (sphericart.torch's interface):
    ``forward(xyz)`` (N, (l_max+1)**2), differentiable twice in xyz.  ``condon_shortley=False`` is
    sphericart's convention; ``threads`` 0 means torch.get_num_threads()."""

    def __init__(self, l_max: int, *, condon_shortley: bool = GENERATED_CONDON_SHORTLEY, threads: int = 0):
        super().__init__()
        self._l_max = _check_l_max(l_max)
        self._bands = l_max + 1
        self._condon_shortley = bool(condon_shortley)
        self._threads = int(threads)
        self._normalized = True
        # the degree l of each flat index i = l*(l+1) + m (the solid harmonics' powers of r)
        self.register_buffer("_degree", torch.tensor([float(l) for l in range(self._bands) for _ in range(2 * l + 1)],
                                                     dtype=torch.float64), persistent=False)

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        return self._values(xyz)

    def _values(self, xyz: torch.Tensor) -> torch.Tensor:
        if torch.jit.is_scripting() or _compiling():
            # the backward is the operator's vjp (no gradient rows are written, in the forward or after)
            return torch.ops.shh.spherical_harmonics(xyz, self._bands, self._normalized, self._condon_shortley,
                                                     self._threads)
        return self._eager(xyz, 0)[0]

    @torch.jit.unused
    def _eager(self, xyz: torch.Tensor, level: int) -> List[torch.Tensor]:
        """The eager path: the kernels of ``level`` (0, 1, 2), differentiable as the operators are."""
        if level == 2:
            return list(_Hessians.apply(xyz, self._bands, self._condon_shortley, self._threads))
        if level == 1:
            return list(_Gradients.apply(xyz, self._bands, self._condon_shortley, self._threads))
        if xyz.requires_grad and torch.is_grad_enabled():   # the backward is the vjp, its backward the hvp
            return [_Values.apply(xyz, self._bands, self._condon_shortley, self._threads)]
        return list(_run("value", xyz, self._bands, True, self._condon_shortley, self._threads))

    def compute(self, xyz: torch.Tensor) -> torch.Tensor:
        """Equivalent to ``forward``."""
        return self.forward(xyz)

    def compute_with_gradients(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """(Y (N, L*L), dY (N, 3, L*L)), sphericart's layout (a view of shh's (N, L*L, 3))."""
        y, dy = self._with_gradients(xyz)
        return y, dy.permute(0, 2, 1)

    def _with_gradients(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        if torch.jit.is_scripting() or _compiling():
            return torch.ops.shh.spherical_harmonics_with_gradients(xyz, self._bands, self._normalized,
                                                                    self._condon_shortley, self._threads)
        r = self._eager(xyz, 1)
        return r[0], r[1]

    def _with_hessians(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if torch.jit.is_scripting() or _compiling():
            return torch.ops.shh.spherical_harmonics_with_hessians(xyz, self._bands, self._normalized,
                                                                   self._condon_shortley, self._threads)
        r = self._eager(xyz, 2)
        return r[0], r[1], r[2]

    def compute_with_hessians(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(Y, dY (N, 3, L*L), d2Y (N, 3, 3, L*L)), sphericart's layouts (views of shh's)."""
        y, dy, d2y = self._with_hessians(xyz)
        return y, dy.permute(0, 2, 1), d2y.permute(0, 2, 3, 1)

    def omp_num_threads(self) -> int:
        """The threads the kernels run on."""
        return self._threads or torch.get_num_threads()

    def l_max(self) -> int:
        return self._l_max


class SolidHarmonics(SphericalHarmonics):
    """Solid harmonics r^l Y_l^m(x/|x|) up to degree ``l_max`` (sphericart.torch's interface): the
    spherical harmonics of the compiled kernels, scaled by r^l with the product rule (torch
    operations, so autograd goes through them and the kernels' own derivatives)."""

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        return self._values(xyz) * self._scale(xyz)[1]

    def _scale(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """(l (L*L,), r^l (N, L*L))."""
        l = self._degree.to(xyz.dtype)
        r = torch.linalg.vector_norm(xyz, dim=1, keepdim=True)
        return l, r ** l

    def compute_with_gradients(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """(S, dS (N, 3, L*L)): dS = l r^(l-2) x Y + r^l dY."""
        y, dy = self._with_gradients(xyz)
        l, rl = self._scale(xyz)
        r2 = (xyz * xyz).sum(1, keepdim=True)
        radial = (l * rl / r2).unsqueeze(-1) * xyz.unsqueeze(1)            # (N, L*L, 3): d(r^l)/dx
        ds = radial * y.unsqueeze(-1) + rl.unsqueeze(-1) * dy
        return y * rl, ds.permute(0, 2, 1)

    def compute_with_hessians(self, xyz: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(S, dS (N, 3, L*L), d2S (N, 3, 3, L*L)) by the product rule on r^l Y."""
        y, dy, d2y = self._with_hessians(xyz)
        l, rl = self._scale(xyz)
        r2 = (xyz * xyz).sum(1, keepdim=True)
        x = xyz.unsqueeze(1)                                                # (N, 1, 3)
        first = (l * rl / r2).unsqueeze(-1) * x                            # d(r^l)/dx_a, (N, L*L, 3)
        eye = torch.eye(3, dtype=xyz.dtype)
        # d2(r^l)/dx_a dx_b = l r^(l-2) delta_ab + l (l-2) r^(l-4) x_a x_b
        second = ((l * rl / r2)[..., None, None] * eye
                  + (l * (l - 2) * rl / (r2 * r2))[..., None, None] * (x.unsqueeze(-1) * x.unsqueeze(-2)))
        ds = first * y.unsqueeze(-1) + rl.unsqueeze(-1) * dy
        d2s = (second * y[..., None, None] + first.unsqueeze(-1) * dy.unsqueeze(-2)
               + dy.unsqueeze(-1) * first.unsqueeze(-2) + rl[..., None, None] * d2y)
        return y * rl, ds.permute(0, 2, 1), d2s.permute(0, 2, 3, 1)
