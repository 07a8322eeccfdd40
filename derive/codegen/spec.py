"""Kernel specs: the straight-line program that evaluates SH, gradient and Hessian.

The program follows the supplement (and sphericart): Q_l^m by the z-recurrence of
``derive.ssh.Q_recurrence`` on the unit sphere (r^2 = 1), c_m and s_m by complex
multiplication, then every output from ``derive.ssh``'s formulas evaluated on a
*symbol* provider, so the code is the proved formula with each Q_l^m, c_m, s_m
computed once and reused.  Common subexpressions are then shared by SymPy's CSE.

Irrational constants (products of radicals and 1/sqrt(pi)) are replaced by
placeholder symbols before CSE and kept exact in ``KernelSpec.constants``; the
printers print them at full precision for the target type.  Nothing here
depends on set or dict iteration order: temporaries are numbered in order of
appearance, so the same options always give the same program.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import sympy as sp

from .. import harmonics as H
from .. import ssh

LEVELS = ("value", "grad", "hessian")
METHODS = ("ssh", "scd", "closed_form")
X, Y, Z = sp.symbols("x y z", real=True)


@dataclass(frozen=True)
class KernelOptions:
    bands: int                 # L: degrees l = 0 .. L-1, L*L coefficients
    level: str                 # "value", "grad" or "hessian"
    condon_shortley: bool = True
    method: str = "ssh"        # "ssh" (the supplement's), "scd" (Mezieres et al.) or "closed_form"

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if not isinstance(self.bands, int) or not 1 <= self.bands <= 32:
            raise ValueError(f"bands must be an integer in 1..32, got {self.bands!r}")
        if self.level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {self.level!r}")


@dataclass(frozen=True)
class Step:
    """One assignment ``target = expr`` of the straight-line program."""
    target: sp.Symbol
    expr: sp.Expr
    section: str               # "recurrence", "shared" (CSE) or "output"


@dataclass(frozen=True)
class Store:
    """``array[index] = local``: where a result is written (ylm, grad or hess)."""
    array: str
    index: int
    local: sp.Symbol


@dataclass
class KernelSpec:
    options: KernelOptions
    steps: list[Step]          # recurrence, then shared (CSE) temporaries, then output locals
    stores: list[Store]        # written once each, in index order per array
    constants: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return {"value": "sh", "grad": "sh_grad", "hessian": "sh_hessian"}[self.options.level]

    @property
    def size(self) -> int:
        return self.options.bands ** 2

    def arrays(self) -> tuple[str, ...]:
        return {"value": ("ylm",), "grad": ("ylm", "grad"), "hessian": ("ylm", "grad", "hess")}[self.options.level]


# --- the symbol provider: what the emitted code names -------------------------------

def Q_name(l, m):
    return sp.Symbol(f"Q_{l}_{m}", real=True)


def c_name(m):
    return sp.Symbol(f"c_{m}", real=True)


def s_name(m):
    return sp.Symbol(f"s_{m}", real=True)


class CodeTerms(ssh.RecurrenceTerms):
    """Q_l^m, c_m, s_m as the variables of the emitted code (Q_m^m folded to its integer)."""

    x, y, z = X, Y, Z

    def Q(self, l, m):
        if l < 0 or m < 0 or m > l:
            return sp.Integer(0)
        if l == m:
            return ssh.Q_recurrence(m, m)  # (-1)^m (2m-1)!!: a constant
        return Q_name(l, m)

    def c(self, m):
        if m < 0:
            return sp.Integer(0)
        return sp.Integer(1) if m == 0 else (X if m == 1 else c_name(m))

    def s(self, m):
        if m <= 0:
            return sp.Integer(0)
        return Y if m == 1 else s_name(m)


def recurrence_steps(bands: int) -> list[Step]:
    """Q_l^m (l < bands) and c_m, s_m (m < bands), loop over m as the hand-written generators do."""
    T = CodeTerms()
    steps = []
    for m in range(bands):
        if m >= 2:
            # complex multiplication: c_m + i s_m = (x + i y)(c_(m-1) + i s_(m-1))
            steps.append(Step(c_name(m), X * T.c(m - 1) - Y * T.s(m - 1), "recurrence"))
            steps.append(Step(s_name(m), Y * T.c(m - 1) + X * T.s(m - 1), "recurrence"))
        for l in range(m + 1, bands):
            if l == m + 1:
                expr = (2 * m + 1) * Z * T.Q(m, m)
            else:
                # Bigi et al.'s z-recurrence with r^2 = 1 on the unit sphere
                expr = (sp.Rational(2 * l - 1, l - m) * Z * T.Q(l - 1, m)
                        - sp.Rational(l + m - 1, l - m) * T.Q(l - 2, m))
            steps.append(Step(Q_name(l, m), sp.expand(expr), "recurrence"))
    return steps


def value_local(i):
    return sp.Symbol(f"Y_{i}", real=True)


def grad_local(i, a):
    return sp.Symbol(f"G_{i}_{'xyz'[a]}", real=True)


def hess_local(i, a, b):
    a, b = min(a, b), max(a, b)  # symmetric: one local per pair
    return sp.Symbol(f"H_{i}_{'xyz'[a]}{'xyz'[b]}", real=True)


def output_steps(options: KernelOptions) -> tuple[list[Step], list[Store]]:
    """Value, gradient, Hessian of every Y_l^m as locals, and where each is stored.

    The gradient reuses Y_i and the Hessian reuses Y_i and G_i (Eq. 9 and the
    sphere-Hessian form of Eqs. 20, 21), as the supplement's Fig. 1 does."""
    T = CodeTerms(options.condon_shortley)
    omega = (X, Y, Z)
    steps, stores = [], []
    for l in range(options.bands):
        for m in range(-l, l + 1):
            i = H.sh_index(l, m)
            Yi = value_local(i)
            steps.append(Step(Yi, sp.expand(ssh.solid_value(T, l, m)), "output"))
            stores.append(Store("ylm", i, Yi))
            if options.level == "value":
                continue
            grad = ssh.sphere_gradient_from_solid(l, omega, Yi, ssh.solid_gradient(T, l, m))
            Gi = tuple(grad_local(i, a) for a in range(3))
            for a in range(3):
                steps.append(Step(Gi[a], sp.expand(grad[a]), "output"))
                stores.append(Store("grad", 3 * i + a, Gi[a]))
            if options.level == "grad":
                continue
            hess = ssh.sphere_hessian_from_solid(l, omega, Yi, Gi, ssh.solid_hessian(T, l, m))
            for a in range(3):
                for b in range(a, 3):
                    steps.append(Step(hess_local(i, a, b), sp.expand(hess[a][b]), "output"))
            for a in range(3):
                for b in range(3):
                    stores.append(Store("hess", 9 * i + 3 * a + b, hess_local(i, a, b)))
    return steps, stores


# --- constants and CSE --------------------------------------------------------------

class ConstantTable:
    """Irrational numeric coefficients -> placeholder symbols, numbered by first appearance."""

    def __init__(self):
        self.by_value: dict[sp.Expr, sp.Symbol] = {}
        self.values: dict[sp.Symbol, sp.Expr] = {}

    def placeholder(self, value: sp.Expr) -> sp.Symbol:
        if value not in self.by_value:
            sym = sp.Symbol(f"K{len(self.by_value)}", real=True)
            self.by_value[value] = sym
            self.values[sym] = value
        return self.by_value[value]

    def tag(self, expr: sp.Expr) -> sp.Expr:
        """Replace each irrational coefficient of a product by its placeholder."""
        if expr.is_number:
            if expr.is_Rational:
                return expr
            sign = -1 if sp.sign(expr) < 0 else 1
            return sign * self.placeholder(sign * expr)
        if expr.is_Add:
            return sp.Add(*[self.tag(a) for a in expr.args])
        if expr.is_Mul:
            coeff, rest = expr.as_independent(*expr.free_symbols, as_Add=False)
            if coeff.is_number and not coeff.is_Rational and rest != 1:
                sign = 1
                if sp.sign(coeff) < 0:  # keep the sign outside so -K and K share a constant
                    coeff, sign = -coeff, -1
                return sign * self.placeholder(coeff) * self.tag(rest)
            return sp.Mul(*[self.tag(a) for a in expr.args])
        return expr


def _cse(exprs: list[sp.Expr]):
    temps = sp.numbered_symbols("t", real=True)
    return sp.cse(exprs, symbols=temps, optimizations=None, order="canonical")


@lru_cache(maxsize=None)
def build(options: KernelOptions) -> KernelSpec:
    """The kernel spec for ``options`` (cached: the same options give the same object)."""
    if options.method == "ssh":
        recurrence = recurrence_steps(options.bands)
        outputs, stores = output_steps(options)
    elif options.method == "scd":
        from .scd_spec import scd_steps
        recurrence, outputs, stores = scd_steps(options)
    else:
        from .closed_form_spec import closed_form_steps
        recurrence, outputs, stores = closed_form_steps(options)
    table = ConstantTable()
    tagged = [table.tag(st.expr) for st in outputs]
    replacements, reduced = _cse(tagged)
    ordered = _just_in_time(replacements, [(st.target, expr) for st, expr in zip(outputs, reduced)])
    return KernelSpec(options, _live(recurrence + ordered, stores), stores, dict(table.values))


def _live(steps: list[Step], stores: list[Store]) -> list[Step]:
    """Drop steps whose result nothing reads (e.g. 1/sin(theta) in a one-band SCD value kernel)."""
    live = {s.local for s in stores}
    kept = []
    for step in reversed(steps):
        if step.target in live:
            kept.append(step)
            live |= step.expr.free_symbols
    return kept[::-1]


def _just_in_time(shared, outputs) -> list[Step]:
    """Outputs in their order, each preceded by the shared temporaries it needs and that are
    not yet defined.  CSE temporaries may read earlier outputs (Y_i, G_i), so they cannot
    all go first; placing each just before its first use also keeps them near their use."""
    definition = dict(shared)
    rank = {sym: n for n, (sym, _) in enumerate(shared)}
    done: set = set()
    steps: list[Step] = []

    def need(expr):
        for sym in sorted((s for s in expr.free_symbols if s in rank), key=rank.__getitem__):
            if sym in definition and sym not in done:
                need(definition[sym])
                done.add(sym)
                steps.append(Step(sym, definition[sym], "shared"))

    for target, expr in outputs:
        need(expr)
        steps.append(Step(target, expr, "output"))
    return steps
