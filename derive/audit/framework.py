"""The audit's checking machinery: one item = one printed line of the supplement.

An item states the printed formula and the corrected one as functions
``(E, l, m) -> expression`` against a term provider (see ``terms``).  A
``Formula`` pairs the quantity the left-hand side names (``lhs``, which a
numeric provider evaluates to the ground truth) with the printed right-hand
side (``rhs``; a tuple when the line is a chain ``A = B = C``: every member is
checked).  A ``Space`` says where the identity must hold and how to decide
that a difference is zero exactly:

* ``PolynomialSpace``: identities of polynomials in R^3, proved by expansion;
  a failure is witnessed at the first exact point where the difference is not 0;
* ``PointSpace``: identities that hold only on the unit sphere (or in some
  other parameter domain), checked exactly at rational points.

The verdict is computed: ``holds`` when no counterexample exists for any
(l, m) in the item's domain up to the bound; otherwise the item's declared
diagnosis (``wrong``, ``incomplete`` or ``notation``) applies, and the
corrected formula must itself pass the same check or the audit fails loudly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import sympy as sp

STATUSES = ("holds", "wrong", "incomplete", "notation")


class AuditError(RuntimeError):
    """A corrected formula failed its own check, or a verdict contradicts the check."""


@dataclass(frozen=True)
class Formula:
    lhs: Callable
    rhs: Callable
    vector: bool = False  # lhs and rhs are vectors compared component by component

    def members(self, E, l, m) -> tuple:
        r = self.rhs(E, l, m)
        return tuple(r) if isinstance(r, (tuple, list)) else (r,)

    def pairs(self, E, l, m):
        """(printed, true) pairs to compare: the members of a chain, or vector components."""
        truth = self.lhs(E, l, m)
        if self.vector:
            return list(zip(self.rhs(E, l, m), truth))
        return [(member, truth) for member in self.members(E, l, m)]


@dataclass
class Counterexample:
    l: int | None
    m: int | None
    point: str
    printed_value: str
    true_value: str

    def as_dict(self) -> dict:
        return {"l": self.l, "m": self.m, "point": self.point,
                "printed_value": self.printed_value, "true_value": self.true_value}


class Space:
    """Where an identity must hold. Subclasses give providers and a zero test."""

    description = ""

    def providers(self) -> Sequence:  # (provider, point label) pairs
        raise NotImplementedError

    def witness(self, provider, label, difference, printed, truth):
        """Return (point label, printed value, true value) if ``difference`` is not 0, else None."""
        raise NotImplementedError


def _exact_zero(expr) -> bool:
    """Decide exactly whether ``expr`` is zero; never by a floating tolerance alone."""
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    expanded = sp.expand(expr)
    if expanded == 0 or sp.radsimp(expanded) == 0:
        return True
    if expanded.free_symbols:
        return sp.simplify(expanded) == 0
    # A number that expansion and radsimp could not reduce: if it is numerically
    # tiny, demand a symbolic proof either way rather than guess.
    if abs(sp.N(expanded, 60)) < sp.Float("1e-45"):
        if sp.simplify(expanded) == 0:
            return True
        raise AuditError(f"cannot decide whether {expanded} is zero")
    return False


class PointSpace(Space):
    def __init__(self, make_providers: Callable[[], Sequence], description: str):
        self._make = make_providers
        self._providers = None
        self.description = description

    def providers(self):
        if self._providers is None:
            self._providers = list(self._make())
        return self._providers

    def witness(self, provider, label, difference, printed, truth):
        if _exact_zero(difference):
            return None
        return label, _fmt(printed), _fmt(truth)


class PolynomialSpace(Space):
    def __init__(self, make_provider: Callable, witness_points: Sequence, description: str):
        self._make = make_provider
        self._provider = None
        self.points = witness_points  # tuples of (symbols->values dict, label)
        self.description = description

    def providers(self):
        if self._provider is None:
            self._provider = self._make()
        return [(self._provider, None)]

    def witness(self, provider, label, difference, printed, truth):
        if _exact_zero(difference):
            return None
        for at, point_label in self.points:
            d = sp.sympify(difference).xreplace(at)
            if not _exact_zero(d):
                return (point_label, _fmt(sp.sympify(printed).xreplace(at)),
                        _fmt(sp.sympify(truth).xreplace(at)))
        raise AuditError(f"difference {difference} is not zero but vanishes at every witness point")


def _fmt(v) -> str:
    v = sp.nsimplify(v) if isinstance(v, sp.Float) else v
    return str(sp.simplify(v)) if sp.count_ops(v) < 60 else str(v)


@dataclass
class Item:
    equation: str
    item: str
    printed: Formula
    space: Space
    domain: Callable[[int], Iterable[tuple]]
    corrected: Formula | None = None   # None: the printed formula is right
    diagnosis: str = "holds"           # the class of the error if the check finds one
    note: str = ""                     # what is off, in words
    printed_text: str | None = None    # overrides the rendering (lines that cannot be rendered)
    corrected_text: str | None = None
    namer: object = None               # a NamedTerms-like provider for rendering

    def __post_init__(self):
        if self.diagnosis not in STATUSES:
            raise ValueError(f"item {self.equation}/{self.item}: unknown diagnosis {self.diagnosis!r}")


@dataclass
class Result:
    equation: str
    item: str
    status: str
    printed: str
    corrected: str
    counterexample: Counterexample | None
    method: str
    note: str

    def as_dict(self) -> dict:
        return {
            "equation": self.equation,
            "item": self.item,
            "status": self.status,
            "printed": self.printed,
            "corrected": self.corrected,
            "counterexample": None if self.counterexample is None else self.counterexample.as_dict(),
            "method": self.method,
            "note": self.note,
        }


def find_counterexample(formula: Formula, space: Space, domain: Iterable[tuple]) -> Counterexample | None:
    """The first (l, m, point) in order where a member of the rhs differs from the lhs."""
    for l, m in domain:
        for provider, label in space.providers():
            for printed, truth in formula.pairs(provider, l, m):
                hit = space.witness(provider, label, sp.sympify(printed) - truth, printed, truth)
                if hit is not None:
                    return Counterexample(l, m, *hit)
    return None


def render(formula: Formula, namer, l_name, m_name) -> str:
    lhs = formula.lhs(namer, l_name, m_name)
    parts = [lhs] + ([formula.rhs(namer, l_name, m_name)] if formula.vector
                     else list(formula.members(namer, l_name, m_name)))
    return " = ".join(sp.latex(p) for p in parts)


def run_item(item: Item, lmax: int, l_name, m_name) -> Result:
    domain = list(item.domain(lmax))
    cx = find_counterexample(item.printed, item.space, domain)
    corrected = item.corrected or item.printed
    if item.corrected is not None:
        bad = find_counterexample(item.corrected, item.space, domain)
        if bad is not None:
            raise AuditError(f"corrected form of Eq. {item.equation} ({item.item}) fails at {bad}")
    note = item.note
    if cx is None:
        status = "holds"
        if item.diagnosis != "holds":
            note = f"UNEXPECTED: declared {item.diagnosis}, but no counterexample up to l = {lmax}. " + note
    elif item.diagnosis == "holds":
        status = "wrong"
        note = "UNEXPECTED: declared to hold, but a counterexample exists. " + note
    else:
        status = item.diagnosis
    if domain and all(m == 0 for _, m in domain):
        m_name = 0  # render m = 0 items as Y_l^0, as printed
    printed = item.printed_text or render(item.printed, item.namer, l_name, m_name)
    corrected_text = item.corrected_text or render(corrected, item.namer, l_name, m_name)
    return Result(item.equation, item.item, status, printed, corrected_text, cx,
                  f"{item.space.description}; every (l, m) of the item's domain up to l = {lmax}",
                  note)
