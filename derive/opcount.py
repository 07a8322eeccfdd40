"""Operation counts of the emitted kernels, by two independent routes.

Counting rules (the same for every method, level and backend):

* ``mul``: each multiplication; a product of n factors costs n - 1.  A factor +1 or -1 is
  not a multiplication (a sign folds into the neighbouring addition or the constant).
  Multiplication by 2 is counted as a multiplication, like any other constant.  An
  integer power x^k is printed as k - 1 multiplications and counted so.
* ``add``: each addition or subtraction; a sum of n terms costs n - 1.  Negation is free.
* ``div``, ``sqrt``, ``trig``: one per division, square root, or trigonometric call.
* FMA candidates are not fused: a*b + c counts one ``mul`` and one ``add``.
* Copies (``Q_1_0 = z``), literals, loads and stores cost nothing.

Route 1 (``count_spec``) walks the SymPy expression of every step of a kernel spec (or of
one degree block), the tree the printer prints.  Route 2 (``count_cpp``) tokenises the
emitted C++ degree blocks; ``kernel_counts`` sums them into kernels (L bands = degrees
0 .. L-1).  Tests assert that both routes give the same numbers for every emitted block and
kernel, so a figure drawn from the counts cannot drift from the code.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, fields

import sympy as sp

TRIG = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2")


@dataclass
class OpCount:
    mul: int = 0
    add: int = 0
    div: int = 0
    sqrt: int = 0
    trig: int = 0

    def __iadd__(self, other: "OpCount") -> "OpCount":
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))
        return self

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def comment(self) -> str:
        return ", ".join(f"{v} {k}" for k, v in self.as_dict().items())


def count_expr(expr: sp.Expr) -> OpCount:
    """Route 1: the operations of one expression tree, by the rules above."""
    c = OpCount()
    _walk(sp.sympify(expr), c)
    return c


def _walk(e, c: OpCount) -> None:
    if e.is_Atom or e.is_number:  # a number is printed as one literal
        return
    if e.is_Add:
        c.add += len(e.args) - 1
    elif e.is_Mul:
        # numeric factors print as one literal (or none, for a bare sign)
        number = sp.Mul(*[f for f in e.args if f.is_number])
        factors = [f for f in e.args if not f.is_number] + ([] if number in (1, -1) else [number])
        inverse = [f for f in factors if f.is_Pow and f.exp == -1]
        c.mul += max(len(factors) - len(inverse) - 1, 0)
        c.div += len(inverse)
        for f in factors:
            _walk(f.base if f in inverse else f, c)
        return
    elif e.is_Pow:
        if e.exp.is_Integer and e.exp >= 2:
            c.mul += int(e.exp) - 1
        elif e.exp == sp.S.Half:
            c.sqrt += 1
        elif e.exp == -1:
            c.div += 1
        else:
            raise ValueError(f"no counting rule for {e}")
        _walk(e.base, c)
        return
    elif isinstance(e, sp.Function) and e.func.__name__ in TRIG:
        c.trig += 1
    for a in e.args:
        _walk(a, c)


def count_spec(spec) -> OpCount:
    """Route 1 for a kernel spec or a block: every step's expression."""
    total = OpCount()
    for step in spec.steps:
        total += count_expr(step.expr)
    return total


# --- route 2: the emitted C++ text ---------------------------------------------------

_TOKEN = re.compile(r"\s*(?:(\d+\.\d*(?:e[-+]?\d+)?f?)|([A-Za-z_][\w:.]*)|(.))")
_BLOCK = re.compile(r"^inline SHH_DEGREE_\w+ void degree\(shh::detail::Degree<(\d+)>, shh::detail::Scalar<(\w+)>,"
                    r"\s*shh::detail::At<Level::(\w+)>.*?\) \{$(.*?)^\}$", re.M | re.S)
_ASSIGN = re.compile(r"^\s*(?:const \w+ )?[\w.]+ = (.*);$")


def count_cpp_expression(text: str) -> OpCount:
    c = OpCount()
    previous = None  # kind of the previous token: "operand", ")" or an operator
    for number, name, other in _TOKEN.findall(text):
        if number or name:
            if name and name.split("::")[-1] == "sqrt":
                c.sqrt += 1
            elif name and name.split("::")[-1] in TRIG:
                c.trig += 1
            previous = "operand"
            continue
        if other == "*":
            c.mul += 1
        elif other == "/":
            c.div += 1
        elif other in "+-" and previous in ("operand", ")"):
            c.add += 1  # binary; a unary sign is free
        previous = other if other != ")" else ")"
    return c


def count_cpp(source: str) -> dict[tuple[str, int, str], OpCount]:
    """Route 2: {(level, degree, scalar type): counts} for every degree block in a generated C++ band file."""
    out = {}
    for degree, scalar, level, body in _BLOCK.findall(source):
        total = OpCount()
        for line in body.splitlines():
            m = _ASSIGN.match(line)
            if m:
                total += count_cpp_expression(m.group(1))
        out[(level, int(degree), scalar)] = total
    return out


def kernel_counts(blocks: dict) -> dict[tuple[str, int, str], OpCount]:
    """{(level, L, scalar): counts} of every kernel the blocks make: a kernel of L bands runs the
    blocks of degrees 0 .. L-1, so its count is their sum."""
    out = {}
    for level, scalar in sorted({(lv, t) for lv, _, t in blocks}):
        total, degree = OpCount(), 0
        while (level, degree, scalar) in blocks:
            total += blocks[(level, degree, scalar)]
            degree += 1
            out[(level, degree, scalar)] = OpCount(**total.as_dict())
    return out
