"""Backend configs: what differs between C++, GLSL and Python lives here, not in the core.

Each backend names its template folder, its printer, its scalar and vector types per
precision, the files it writes for a set of kernels, and how a store
``array[index]`` is spelled (flat in C++, nested in GLSL, a column in NumPy).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .printers import CppPrinter, GlslPrinter, NumpyPrinter

PRECISIONS = ("float", "double")


def _cpp_store(array, index):
    return f"{array}[{index}]"


def _glsl_store(array, index):
    if array == "ylm":
        return f"ylm[{index}]"
    if array == "grad":
        return f"grad[{index // 3}][{index % 3}]"
    i, ab = divmod(index, 9)
    return f"hess[{i}][{ab // 3}][{ab % 3}]"


def _numpy_store(array, index):
    if array == "ylm":
        return f"ylm[:, {index}]"
    if array == "grad":
        return f"grad[:, {index // 3}, {index % 3}]"
    i, ab = divmod(index, 9)
    return f"hess[:, {i}, {ab // 3}, {ab % 3}]"


@dataclass(frozen=True)
class Backend:
    name: str
    templates: str                  # folder under templates/
    printer: Callable               # printer class: printer(precision, constants)
    scalar: dict                    # precision -> scalar type name
    store: Callable                 # (array, index) -> lvalue text
    precisions: tuple = PRECISIONS  # precisions that get their own kernel bodies


CPP = Backend("cpp", "cpp", CppPrinter, {"float": "float", "double": "double"}, _cpp_store)
GLSL = Backend("glsl", "glsl", GlslPrinter, {"float": "float", "double": "double"}, _glsl_store)
# NumPy kernels take the dtype of their input; one body, constants at double precision.
PYTHON = Backend("python", "python", NumpyPrinter, {"double": "float64"}, _numpy_store, ("double",))

BACKENDS = {b.name: b for b in (CPP, GLSL, PYTHON)}
