"""Backend configs: what differs between C++, GLSL and Python lives here, not in the core.

Each backend names its template folder, its printer and its scalar types per precision.
How a result is stored (or contracted) is the templates' business: kernels hand each
result to a sink as ``emit.Output`` records (value i, gradient (i, a), Hessian (i, a, b)).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .printers import CppPrinter, GlslPrinter, NumpyPrinter

PRECISIONS = ("float", "double")


@dataclass(frozen=True)
class Backend:
    name: str
    templates: str                  # folder under templates/
    printer: Callable               # printer class: printer(precision, constants)
    scalar: dict                    # precision -> scalar type name
    precisions: tuple = PRECISIONS  # precisions that get their own kernel bodies


CPP = Backend("cpp", "cpp", CppPrinter, {"float": "float", "double": "double"})
GLSL = Backend("glsl", "glsl", GlslPrinter, {"float": "float", "double": "double"})
# NumPy kernels take the dtype of their input; one body, constants at double precision.
PYTHON = Backend("python", "python", NumpyPrinter, {"double": "float64"}, ("double",))

BACKENDS = {b.name: b for b in (CPP, GLSL, PYTHON)}
