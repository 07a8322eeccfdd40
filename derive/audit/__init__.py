"""The equation audit of the supplement: one module per equation group.

=====================  =========================================
module                 equations
=====================  =========================================
``eq01_08_lights``     (1)-(8): spherical-light ZH coefficients
``eq09_19_ssh``        (9)-(19): SSH first and second derivatives
``eq20_23_sh_hessian`` (20)-(23): SH Hessian on the unit sphere
``eq24_37_scd``        (24)-(37): the SCD method
``fig1_code``          Fig. 1: the generated C++ excerpt
=====================  =========================================
"""
from __future__ import annotations

import importlib

from .framework import Result, run_item
from .terms import l_sym, m_sym

MODULES = ("eq01_08_lights", "eq09_19_ssh", "eq20_23_sh_hessian", "eq24_37_scd", "fig1_code")


def all_items():
    out = []
    for name in MODULES:
        out.extend(importlib.import_module(f"{__name__}.{name}").items())
    return out


def run_audit(lmax: int, progress=None) -> list[Result]:
    """Check every item up to degree ``lmax``; ``progress(done, total, item)`` is called per item."""
    items = all_items()
    results = []
    for n, item in enumerate(items):
        if progress:
            progress(n, len(items), item)
        results.append(run_item(item, lmax, l_sym, m_sym))
    if progress:
        progress(len(items), len(items), None)
    return results
