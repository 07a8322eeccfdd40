"""The generated NumPy kernels (generated/python/shh_kernels), imported from the working tree.

One loader for every user inside the package (the bench's peers, the scene lighting): the
kernels are emitted code, not part of the installed package, so their folder goes on sys.path.
"""
from __future__ import annotations

import functools
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
GENERATED_PYTHON = ROOT / "generated" / "python"


@functools.lru_cache(maxsize=None)
def shh_kernels():
    """The ``shh_kernels`` package of generated/python."""
    if str(GENERATED_PYTHON) not in sys.path:
        sys.path.insert(0, str(GENERATED_PYTHON))
    import shh_kernels as kernels
    return kernels
