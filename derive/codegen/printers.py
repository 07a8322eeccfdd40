"""One SymPy printer per backend; each override says why it exists.

Shared rules (``LiteralRules``): numbers are printed as literals typed for the
target precision — the exact value rounded once, to 17 significant digits for
double and 9 for float (the nearest float32, not a double rounded again);
placeholder constants ``K<n>`` print as the literal of their exact value; small
integer powers print as products (``pow`` is slower, and GLSL's ``pow`` is
undefined for negative bases).
"""
from __future__ import annotations


import functools

import mpmath
import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.cxx import CXX17CodePrinter
from sympy.printing.glsl import GLSLPrinter
from sympy.printing.pycode import PythonCodePrinter


def nearest_float32(value: sp.Expr) -> np.float32:
    """The float32 nearest to an exact value (ties: even), by comparison at 50 digits."""
    exact = mpmath.mpf(sp.N(value, 50))
    f = np.float32(float(exact))
    candidates = [f, np.nextafter(f, np.float32(np.inf)), np.nextafter(f, np.float32(-np.inf))]
    return min(candidates, key=lambda c: (abs(mpmath.mpf(float(c)) - exact), int(np.frombuffer(c.tobytes(), np.uint32)[0]) & 1))


@functools.lru_cache(maxsize=None)   # the same constants recur in every backend and band file
def decimal_digits(value: sp.Expr, precision: str) -> str:
    """The value's literal digits (no suffix): 17 significant for double, 9 for float."""
    if precision == "double":
        f = float(sp.N(value, 50))  # correctly rounded from 50 digits
        text = format(f, ".17g")
    else:
        text = format(float(nearest_float32(value)), ".9g")
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text


@functools.lru_cache(maxsize=None)
def _ordered_terms(expr: sp.Expr, order: str) -> tuple:
    return tuple(expr.as_ordered_terms(order=order))


class LiteralRules:
    """Mixin: typed literals, placeholder constants, powers as products."""

    def _as_ordered_terms(self, expr, order=None):
        # SymPy sorts a sum's terms each time it prints one; every backend prints the same sums
        # (a quarter of `shh generate`'s printing time), so the order is computed once per sum
        order = order or self.order
        if order in ("old", "none"):
            return super()._as_ordered_terms(expr, order)
        return list(_ordered_terms(expr, order))

    precision = "double"
    constants: dict = {}
    state: frozenset = frozenset()  # symbols that live in the kernel's state (C++: members of r)
    state_prefix = ""

    def configure(self, precision, constants=None, state=()):
        self.precision, self.constants, self.state = precision, constants or {}, frozenset(state)

    def literal(self, value) -> str:
        raise NotImplementedError

    def _print_Integer(self, expr):
        return self.literal(expr)

    def _print_Rational(self, expr):
        return self.literal(expr)

    def _print_Float(self, expr):
        return self.literal(expr)

    def _print_Half(self, expr):
        return self.literal(expr)

    def _print_One(self, expr):
        return self.literal(expr)

    def _print_Zero(self, expr):
        return self.literal(expr)

    def _print_NegativeOne(self, expr):
        return self.literal(expr)

    def parenthesize(self, item, level, strict=False):
        # A non-negative literal needs no parentheses in a product: "1.5*z", not "(1.5)*z".
        if getattr(item, "is_Number", False) and item >= 0:
            return self._print(item)
        return super().parenthesize(item, level, strict)

    def _print_Symbol(self, expr):
        if expr in self.constants:  # exact constant from the kernel spec
            return self.literal(self.constants[expr])
        if expr in self.state:  # a recurrence term of this or an earlier degree
            return self.state_prefix + expr.name
        return expr.name

    sqrt_function = "sqrt"

    def _print_Piecewise(self, expr):
        # One line, (c ? a : b): SymPy's C printers break the ternary over lines; the lighting
        # kernel's numerically stable branches are selections, and a SIMD vector type selects per lane.
        if expr.args[-1].cond != True:  # noqa: E712 (SymPy's true)
            raise ValueError(f"a kernel's Piecewise must end with a True branch: {expr}")
        text = self._print(expr.args[-1].expr)
        for e, c in reversed(expr.args[:-1]):
            text = f"({self._print(c)} ? {self._print(e)} : {text})"
        return text

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"])
        if exp.is_Integer and 2 <= exp <= 32:
            return "*".join([b] * int(exp))
        # The SCD method needs sqrt(x^2 + y^2) and 1/sin(theta): one call and one division.
        if exp == sp.S.Half:
            return f"{self.sqrt_function}({self._print(base)})"
        if exp == -1:
            return f"{self.literal(sp.Integer(1))}/{b}"
        raise ValueError(f"kernel expressions must not contain {expr}: only small positive integer powers, "
                         "sqrt and a reciprocal")


class CppPrinter(LiteralRules, CXX17CodePrinter):
    sqrt_function = "std::sqrt"
    state_prefix = "r."  # C++ degree blocks share the recurrence terms through the state r

    def _print_Piecewise(self, expr):
        # a branch that is a number is broadcast to V (the blocks' template type, a SIMD vector
        # or T): GCC's vector ?: wants both branches of the vector type
        args = [(sp.Symbol(f"(V{{}} + {self.literal(e)})") if e.is_number else e, c) for e, c in expr.args]
        return super()._print_Piecewise(sp.Piecewise(*args, evaluate=False))

    def __init__(self, precision="double", constants=None, state=()):
        super().__init__({"strict": False})
        self.configure(precision, constants, state)

    def literal(self, value):
        return decimal_digits(value, self.precision) + ("f" if self.precision == "float" else "")


class GlslPrinter(LiteralRules, GLSLPrinter):
    def __init__(self, precision="float", constants=None, state=()):
        super().__init__()
        self.configure(precision, constants, state)

    def literal(self, value):
        # GLSL: an unsuffixed literal is a float; doubles need "lf" or they lose precision.
        return decimal_digits(value, self.precision) + ("lf" if self.precision == "double" else "")


class HlslPrinter(LiteralRules, C99CodePrinter):
    """HLSL expressions are C expressions; only the literals differ."""

    def __init__(self, precision="float", constants=None, state=()):
        super().__init__({"strict": False})
        self.configure(precision, constants, state)

    def literal(self, value):
        # "f" for float; "L" for double (glslang and DXC both read it as double; "lf" is a GLSL-only suffix)
        return decimal_digits(value, self.precision) + ("L" if self.precision == "double" else "f")


class NumpyPrinter(LiteralRules, PythonCodePrinter):
    """Plain arithmetic on NumPy arrays: +, -, * (and np.sqrt, a reciprocal in SCD kernels)."""

    sqrt_function = "np.sqrt"

    def _print_Piecewise(self, expr):
        # np.where, not Python's "a if c else b": the condition is an array
        if expr.args[-1].cond != True:  # noqa: E712
            raise ValueError(f"a kernel's Piecewise must end with a True branch: {expr}")
        text = self._print(expr.args[-1].expr)
        for e, c in reversed(expr.args[:-1]):
            text = f"np.where({self._print(c)}, {self._print(e)}, {text})"
        return text

    def __init__(self, precision="double", constants=None, state=()):
        super().__init__({"strict": False})
        self.configure(precision, constants, state)

    def literal(self, value):
        return decimal_digits(value, self.precision)
