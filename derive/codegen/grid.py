"""The C++ lighting grid builder (``generated/cpp/shh_grid.hpp``, namespace ``shh::grid``).

The algorithm is plain C++ under ``templates/cpp/runtime/`` (``shh_grid.hpp`` and the headers of its
steps, ``shh_grid_*.hpp``), copied into generated/cpp as it is: the step-for-step port of
``derive.scene.grid.grid.GridBuilder``, which tests/test_grid_builder.py holds it to.  What varies is
printed from the strategy registries (:mod:`derive.scene.grid.strategies`) into one generated policy
header, ``shh_grid_enums.hpp``, that those headers include: the ids of every grid option (Metric,
Scheme, Hanging, TwistLimit, TwistSource: the one numbering, which the extension shh_native hands to
Python) and what each metric and scheme needs (factors per axis, relative sizes, Hessian entries,
twists, constraints, the slope limiter's bound).

``FILES[backend]``: the FileRules of this product, composed by ``derive.codegen.emit``.
"""
from __future__ import annotations

from ..conventions import Level
from ..scene.grid import strategies
from .files import FileRule

HEADER = "cpp/shh_grid.hpp"
ENUMS = "cpp/shh_grid_enums.hpp"
ENUMS_TEMPLATE = "cpp/grid_enums.hpp.jinja"
RUNTIME = "cpp/runtime"
SETTINGS = "shh_grid_settings.hpp"
STEPS = ("shh_grid_geometry.hpp", "shh_grid_interpolant.hpp", "shh_grid_inputs.hpp", "shh_grid_cells.hpp",
         "shh_grid_vertices.hpp", "shh_grid_estimates.hpp", "shh_grid_constraints.hpp", "shh_grid_finish.hpp",
         "shh_grid_refine.hpp", "shh_grid.hpp")
"""The builder's headers under templates/cpp/runtime/, copied as they are (shh_grid.hpp includes the rest)."""


def wanted(options, method=None) -> bool:
    """Written with the C++ lighting kernels of every level (a builder runs each) and the lookup."""
    return ("ssh" in options.methods and "cpp" in options.backends and set(options.levels) == set(Level))


def policy_wanted(options, method=None) -> bool:
    """The policy header and the settings: wherever the C++ lookup is (it reads Scheme; the builder's
    condition implies it), which is where the SSH value kernel is."""
    return "ssh" in options.methods and Level.VALUE in options.levels and bool(options.bands_for("ssh", "cpp"))


def enums_context(options) -> dict:
    return dict(metrics=list(strategies.METRICS.values()), schemes=list(strategies.SCHEMES.values()),
                relative_floor=repr(strategies.RELATIVE_FLOOR), hanging_rules=strategies.HANGING_RULES,
                twist_limits=strategies.TWIST_LIMITS, twist_sources=strategies.TWIST_SOURCES,
                consistency_factor=repr(strategies.CONSISTENCY_FACTOR),
                tensor_factor=repr(strategies.TENSOR_FACTOR), distance_reach=repr(strategies.DISTANCE_REACH),
                display_floor=repr(strategies.DISPLAY_FLOOR), twist_weight=repr(strategies.TWIST_WEIGHT),
                oracle_t=[repr(t) for t in strategies.ORACLE_T])


FILES = {"cpp": (FileRule(ENUMS, ENUMS_TEMPLATE, when=policy_wanted, context=enums_context),
                 FileRule(f"cpp/{SETTINGS}", f"{RUNTIME}/{SETTINGS}", when=policy_wanted, copy=True),
                 *(FileRule(f"cpp/{name}", f"{RUNTIME}/{name}", when=wanted, copy=True) for name in STEPS))}
