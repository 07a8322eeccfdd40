"""The C++ lighting grid builder (``generated/cpp/shh_grid.hpp``, namespace ``shh::grid``).

What varies is printed from the strategy registries (:mod:`derive.scene.grid.strategies`): the metric
ids and what each metric and scheme needs (factors per axis, relative sizes, Hessian entries,
twists, constraints, the slope limiter's bound).  The algorithm is static C++, the plain header
``templates/cpp/grid_build_body.hpp``, copied after them: the step-for-step port of
``derive.scene.grid.grid.GridBuilder``, which tests/test_grid_builder.py holds it to.

``FILES[backend]``: the FileRules of this product, composed by ``derive.codegen.emit``.
"""
from __future__ import annotations

from ..conventions import Level
from ..scene.grid import strategies
from .files import FileRule
from .templates import read_template

HEADER = "cpp/shh_grid.hpp"
TEMPLATE = "cpp/grid.hpp.jinja"
BODY = "cpp/grid_build_body.hpp"


def wanted(options, method=None) -> bool:
    """Written with the C++ lighting kernels of every level (a builder runs each) and the lookup."""
    return ("ssh" in options.methods and "cpp" in options.backends and set(options.levels) == set(Level))


def context(options) -> dict:
    return dict(metrics=list(strategies.METRICS.values()), schemes=list(strategies.SCHEMES.values()),
                relative_floor=repr(strategies.RELATIVE_FLOOR), hanging_rules=strategies.HANGING_RULES,
                twist_limits=strategies.TWIST_LIMITS, twist_sources=strategies.TWIST_SOURCES,
                consistency_factor=repr(strategies.CONSISTENCY_FACTOR),
                tensor_factor=repr(strategies.TENSOR_FACTOR), distance_reach=repr(strategies.DISTANCE_REACH),
                display_floor=repr(strategies.DISPLAY_FLOOR), twist_weight=repr(strategies.TWIST_WEIGHT),
                oracle_t=[repr(t) for t in strategies.ORACLE_T],
                body_path=f"templates/{BODY}", body=read_template(BODY))


FILES = {"cpp": (FileRule(HEADER, TEMPLATE, when=wanted, context=context),)}
