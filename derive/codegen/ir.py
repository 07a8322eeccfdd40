"""The shared intermediate form: straight-line programs, one per degree, composed into kernels.

Every method (``derive.codegen.methods``) describes the degree-l part of its kernel as three
lists: **state** steps (recurrence terms: Q_l^m, c_m, s_m, ...), **output** steps (each Y_l^m
and its derivatives as a local) and **stores** (which local is output q).  ``finish_program``
turns the degrees 0 .. D-1 into one program: irrational constants become placeholders kept
exact, all outputs share subexpressions through one SymPy CSE, each temporary is placed just
before its first use, and the program is cut into one :class:`Block` per degree.  A kernel of
L <= D bands is the blocks of degrees 0 .. L-1 in order (:class:`KernelSpec`): degree l's block
is the same in every kernel of the program, so a C++ band file adds one degree and restates
nothing, and the flat backends (GLSL, NumPy) print the blocks one after the other.  The top
kernel (L = D) is exactly the program one CSE over all its outputs gives.

Nothing here depends on set or dict iteration order: temporaries and constants are numbered
in order of appearance (``t<n>``, ``K<n>``), so the same inputs give the same program.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from ..conventions import Level, degree_order, sh_index

X, Y, Z = sp.symbols("x y z", real=True)
COORDINATES = (X, Y, Z)


@dataclass(frozen=True)
class BlockOptions:
    """What one degree block computes."""
    method: str                # a name in derive.codegen.methods.METHODS
    degree: int                # l: the outputs Y_l^-l .. Y_l^l
    level: Level
    condon_shortley: bool = True

    def __post_init__(self):
        object.__setattr__(self, "level", Level.parse(self.level))


@dataclass(frozen=True)
class KernelOptions:
    """What one kernel computes: L bands (degrees 0 .. L-1) at one level."""
    bands: int
    level: Level
    condon_shortley: bool = True
    method: str = "ssh"

    def __post_init__(self):
        object.__setattr__(self, "level", Level.parse(self.level))


@dataclass(frozen=True)
class Step:
    """One assignment ``target = expr`` of the straight-line program."""
    target: sp.Symbol
    expr: sp.Expr
    section: str               # "state" (read by later degrees), "shared" (CSE) or "output"


@dataclass(frozen=True)
class Store:
    """``array[index] = local``: where a result is written (ylm, grad or hess)."""
    array: str
    index: int
    local: sp.Symbol


@dataclass(frozen=True)
class Output:
    """One result handed to the kernel's sink: kind "y" (value i), "g" (gradient i, component a)
    or "h" (Hessian i, entry (a, b) with a <= b; the sink fills the symmetric entry)."""
    kind: str
    i: int
    a: int = 0
    b: int = 0

    @staticmethod
    def of(store: Store) -> "Output | None":
        """The sink call for a store; None for the lower triangle of a Hessian (the sink mirrors it)."""
        if store.array == "ylm":
            return Output("y", store.index)
        if store.array == "grad":
            return Output("g", *divmod(store.index, 3))
        i, ab = divmod(store.index, 9)
        a, b = divmod(ab, 3)
        return Output("h", i, a, b) if a <= b else None


@dataclass
class Block:
    """The straight-line program of one degree, cut from its method's program: the degree's
    recurrence steps, then its outputs with the shared temporaries each needs first."""
    options: BlockOptions
    steps: list[Step]
    stores: list[Store]
    constants: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    state_defined: tuple = ()  # what this block defines that later degrees read (C++: members of the state)
    state_read: tuple = ()     # what this block reads from earlier degrees

@dataclass
class KernelSpec:
    """A kernel of L bands: the blocks of degrees 0 .. L-1, run in order on one state."""
    options: KernelOptions
    blocks: list[Block]

    @property
    def name(self) -> str:
        return self.options.level.kernel

    @property
    def size(self) -> int:
        return self.options.bands ** 2

    @property
    def steps(self) -> list[Step]:
        return [st for b in self.blocks for st in b.steps]

    @property
    def stores(self) -> list[Store]:
        return [s for b in self.blocks for s in b.stores]

    @property
    def constants(self) -> dict[sp.Symbol, sp.Expr]:
        out: dict = {}
        for b in self.blocks:
            out.update(b.constants)
        return out


# --- per-coefficient locals: the names every backend prints ------------------------

def value_local(i):
    return sp.Symbol(f"Y_{i}", real=True)


def grad_local(i, a):
    return sp.Symbol(f"G_{i}_{'xyz'[a]}", real=True)


def hess_local(i, a, b):
    a, b = min(a, b), max(a, b)  # symmetric: one local per pair
    return sp.Symbol(f"H_{i}_{'xyz'[a]}{'xyz'[b]}", real=True)


def coefficient_of(local: sp.Symbol) -> str:
    """"Y_3^-1" for the value local of that coefficient (a comment in the emitted code), else ""."""
    name = local.name
    if not name.startswith("Y_"):
        return ""
    l, m = degree_order(int(name[2:]))
    return f"Y_{l}^{m}"


def outputs_of_degree(level: Level, degree: int, value, gradient=None, hessian=None):
    """Output steps and stores of every Y_degree^m, m = -degree .. degree, from three callables:
    value(m) -> expr; gradient(m, Yi) -> (3 exprs); hessian(m, Yi, Gi) -> 3x3 (upper triangle used).

    Shared by the methods so the locals, their order and the store layout are the same in all."""
    steps, stores = [], []
    for m in range(-degree, degree + 1):
        i = sh_index(degree, m)
        Yi = value_local(i)
        steps.append(Step(Yi, sp.expand(value(m)), "output"))
        stores.append(Store("ylm", i, Yi))
        if level == Level.VALUE:
            continue
        grad = gradient(m, Yi)
        Gi = tuple(grad_local(i, a) for a in range(3))
        for a in range(3):
            steps.append(Step(Gi[a], sp.expand(grad[a]), "output"))
            stores.append(Store("grad", 3 * i + a, Gi[a]))
        if level == Level.GRAD:
            continue
        hess = hessian(m, Yi, Gi)
        for a in range(3):
            for b in range(a, 3):
                steps.append(Step(hess_local(i, a, b), sp.expand(hess[a][b]), "output"))
        for a in range(3):
            for b in range(3):
                stores.append(Store("hess", 9 * i + 3 * a + b, hess_local(i, a, b)))
    return steps, stores


# --- constants and CSE --------------------------------------------------------------

class ConstantTable:
    """Irrational numeric coefficients -> placeholder symbols ``K<l>_<n>``, numbered by first appearance."""

    def __init__(self, prefix: str = "K"):
        self.prefix = prefix
        self.by_value: dict[sp.Expr, sp.Symbol] = {}
        self.values: dict[sp.Symbol, sp.Expr] = {}

    def placeholder(self, value: sp.Expr) -> sp.Symbol:
        if value not in self.by_value:
            sym = sp.Symbol(f"{self.prefix}{len(self.by_value)}", real=True)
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
        if isinstance(expr, sp.Piecewise):  # the lighting kernel's stable branches carry constants too
            return sp.Piecewise(*[(self.tag(e), c) for e, c in expr.args])
        return expr


def finish_program(method: str, level: Level, condon_shortley: bool, degrees) -> list[Block]:
    """The blocks of degrees 0 .. len(degrees)-1 of one method, level and convention, from one program.

    ``degrees[l]`` is (state steps, output steps, stores) of degree l.  Constants are tagged and
    every output of every degree goes through one CSE, so a subexpression shared by several
    degrees is computed once, in the block of the first degree that needs it; each temporary
    sits just before its first use.  The program is then cut by degree: block l holds degree l's
    state steps and every step placed before its last output.  What a block defines and a later
    block reads is its ``state_defined``: the C++ band files keep it in the kernel's state."""
    table = ConstantTable()
    outputs, degree_of = [], {}
    # state steps keep their form (no CSE), their irrational constants become placeholders too
    degrees = [([Step(st.target, table.tag(st.expr), st.section) for st in state], out, stores)
               for state, out, stores in degrees]
    for l, (_, out, stores) in enumerate(degrees):
        outputs += out
        # by the output steps, not the stores: a program may compute locals that it only reads
        # (the lighting kernel's Y_i, dY_i, HY_i), which belong to their degree all the same
        degree_of.update({st.target: l for st in out})
    temps = sp.numbered_symbols("t", real=True)
    replacements, reduced = sp.cse([table.tag(st.expr) for st in outputs], symbols=temps, optimizations=None,
                                   order="canonical")
    ordered = _just_in_time(replacements, [(st.target, expr) for st, expr in zip(outputs, reduced)])
    all_stores = [st for _, _, stores in degrees for st in stores]
    live = _live([st for state, _, _ in degrees for st in state] + ordered, all_stores)
    live_targets = {st.target for st in live}
    # cut: a shared temporary belongs to the block of the output that follows it
    cut: list[list[Step]] = [[st for st in state if st.target in live_targets] for state, _, _ in degrees]
    pending = []
    for step in ordered:
        if step.target not in live_targets:
            continue
        if step.section == "output":
            cut[degree_of[step.target]] += pending + [step]
            pending = []
        else:
            pending.append(step)
    defined_in = {st.target: l for l, steps in enumerate(cut) for st in steps}
    exported = [set() for _ in cut]
    imported = [set() for _ in cut]
    for l, steps in enumerate(cut):
        for st in steps:
            for sym in st.expr.free_symbols:
                if defined_in.get(sym, l) < l:
                    exported[defined_in[sym]].add(sym)
                    imported[l].add(sym)
    blocks = []
    for l, steps in enumerate(cut):
        used = set().union(*(st.expr.free_symbols for st in steps)) if steps else set()
        blocks.append(Block(BlockOptions(method, l, level, condon_shortley), steps, degrees[l][2],
                            {k: v for k, v in table.values.items() if k in used},
                            tuple(st.target for st in steps if st.target in exported[l]),
                            tuple(sorted(imported[l], key=lambda s: s.name))))
    return blocks


def _live(steps: list[Step], stores: list[Store]) -> list[Step]:
    """Drop steps whose result nothing reads."""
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


# --- running a program (the proofs of what is printed) -------------------------------

def run_blocks(blocks, inputs: dict, number=None) -> dict:
    """Run the straight-line program of ``blocks`` (degrees in order) on ``inputs`` ({Symbol:
    value}); returns every local and stored value by name.  ``number`` None runs it exactly (SymPy
    numbers; Piecewise branches chosen exactly); else ``number`` converts each exact constant and
    input to the arithmetic to run in (e.g. ``mpmath.mpf`` under a working precision), and the
    expression tree is walked with that arithmetic: the program as printed, at any precision."""
    env = dict(inputs)
    constants = {}
    for block in blocks:
        constants.update(block.constants)
    if number is None:
        table = {k: v for k, v in constants.items()}
        for block in blocks:
            for step in block.steps:
                env[step.target] = sp.sympify(step.expr.xreplace(table).xreplace(env))
        return {s.name: v for s, v in env.items()}
    env = {k: number(v) for k, v in env.items()}
    numbers = {k: number(v) for k, v in constants.items()}

    def walk(expr):
        if expr.is_Symbol:
            return numbers[expr] if expr in numbers else env[expr]
        if expr.is_Number:
            return number(expr)
        if expr.is_Add:
            total = walk(expr.args[0])
            for a in expr.args[1:]:
                total = total + walk(a)
            return total
        if expr.is_Mul:
            total = walk(expr.args[0])
            for a in expr.args[1:]:
                total = total * walk(a)
            return total
        if expr.is_Pow:
            base, exp = expr.as_base_exp()
            b = walk(base)
            if exp.is_Integer:
                return b ** int(exp)
            if exp == sp.S.Half:
                return b ** number(sp.S.Half)
            raise ValueError(f"run_blocks: no power {expr}")
        if isinstance(expr, sp.Piecewise):
            for e, c in expr.args:
                if c == sp.true or _holds(c, walk):
                    return walk(e)
            raise ValueError(f"run_blocks: no branch of {expr} holds")
        raise ValueError(f"run_blocks: cannot run {type(expr).__name__} {expr}")

    for block in blocks:
        for step in block.steps:
            env[step.target] = walk(step.expr)
    return {s.name: v for s, v in env.items()}


def _holds(condition, walk) -> bool:
    lhs, rhs = walk(condition.lhs), walk(condition.rhs)
    ops = {"<": lhs < rhs, "<=": lhs <= rhs, ">": lhs > rhs, ">=": lhs >= rhs}
    return ops[condition.rel_op]
