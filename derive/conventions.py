"""The conventions every part of shh shares, each defined once.

* **Levels** of a kernel: ``Level.VALUE`` (Y), ``Level.GRAD`` (Y and its Cartesian gradient),
  ``Level.HESSIAN`` (Y, gradient and full 3x3 Hessian).  One spelling: ``value``, ``grad``,
  ``hessian``, on the command line, in JSON and in Python.  A ``Level`` is a ``str``, so
  ``Level.GRAD == "grad"``; ``Level.parse`` turns user text into one with a clear error.
* **Bands**: L bands are the degrees l = 0 .. L-1, L*L coefficients; at most ``MAX_BANDS``.
* **Flat index** of Y_l^m: ``i = l*(l+1) + m``; per point, gradients at ``3*i + a`` and
  Hessians at ``9*i + 3*a + b`` (a, b in x, y, z).
* **Packed Hessians** (an option of every backend): the six distinct entries of the symmetric
  3x3 Hessian per harmonic, at ``6*i + k`` in the order xx, xy, xz, yy, yz, zz
  (``PACKED_HESSIAN``, ``packed_index``): a third less memory than the full nine.
* **Kernel names**: ``sh``, ``sh_grad``, ``sh_hessian`` (``Level.kernel``), in every backend;
  band files are tagged ``lNN`` (``band_tag``).
* **Precisions**: ``float`` and ``double``.
"""
from __future__ import annotations

import enum
import math

MAX_BANDS = 16
"""The most bands the generator emits and every consumer accepts (degrees 0 .. 15)."""

PRECISIONS = ("float", "double")


class Level(str, enum.Enum):
    """How many derivatives a kernel computes."""

    VALUE = "value"
    GRAD = "grad"
    HESSIAN = "hessian"

    # Print as the plain spelling ("grad") in f-strings and str(), and hash as it: a Level and its
    # string are the same dict key.
    __str__ = str.__str__
    __format__ = str.__format__
    __hash__ = str.__hash__

    @classmethod
    def parse(cls, text) -> "Level":
        """``text`` ("value", "grad", "hessian", or a Level) as a Level; ValueError names the choices."""
        try:
            return cls(text)
        except ValueError:
            raise ValueError(f"level must be one of {', '.join(l.value for l in cls)}, got {text!r}") from None

    @property
    def order(self) -> int:
        """Derivatives computed: 0, 1 or 2."""
        return _ORDER[self]

    @property
    def kernel(self) -> str:
        """The kernel name in every backend: sh, sh_grad, sh_hessian."""
        return _KERNEL[self]

    @property
    def arrays(self) -> tuple[str, ...]:
        """The output arrays, in order: ylm[, grad[, hess]]."""
        return ("ylm", "grad", "hess")[: self.order + 1]

    @property
    def per_coefficient(self) -> int:
        """Scalars per coefficient in the full outputs: 1, 1 + 3, 1 + 3 + 9."""
        return (1, 4, 13)[self.order]

    @property
    def title(self) -> str:
        return ("values", "values and gradients", "values, gradients and Hessians")[self.order]

    def includes(self, other: "Level") -> bool:
        """Whether this level computes everything ``other`` does."""
        return self.order >= Level(other).order


LEVELS = tuple(Level)
_ORDER = {Level.VALUE: 0, Level.GRAD: 1, Level.HESSIAN: 2}
_KERNEL = {Level.VALUE: "sh", Level.GRAD: "sh_grad", Level.HESSIAN: "sh_hessian"}
ARRAY_WIDTH = {"ylm": 1, "grad": 3, "hess": 9}
"""Scalars per coefficient in each output array."""

PACKED_HESSIAN = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
"""The (a, b) of packed Hessian entry k = 0..5: xx, xy, xz, yy, yz, zz (upper triangle, row by row)."""


def packed_index(a: int, b: int) -> int:
    """k of entry (a, b) (either order) of a packed symmetric Hessian."""
    return PACKED_HESSIAN.index((min(a, b), max(a, b)))


def sh_index(l: int, m: int) -> int:
    """Flat index of Y_l^m: l*(l+1) + m."""
    return l * (l + 1) + m


def degree_order(i: int) -> tuple[int, int]:
    """(l, m) of flat index i."""
    l = math.isqrt(i)
    return l, i - l * (l + 1)


def degrees_of_coefficients(bands: int) -> list[int]:
    """l of every flat index i < L*L: 0, 1, 1, 1, 2, ..."""
    return [math.isqrt(i) for i in range(bands * bands)]


def coefficients(bands: int) -> int:
    """L*L: the number of coefficients of L bands."""
    return bands * bands


def band_tag(bands: int) -> str:
    """The tag of L bands in file names: l01 .. l16."""
    return f"l{bands:02d}"


def check_bands(bands, maximum: int = MAX_BANDS) -> int:
    """``bands`` if it is an integer in 1..maximum, else ValueError naming it."""
    if isinstance(bands, bool) or not isinstance(bands, int) or not 1 <= bands <= maximum:
        raise ValueError(f"bands must be an integer in 1..{maximum}, got {bands!r}")
    return bands


def condon_shortley_text(condon_shortley: bool) -> str:
    """The phase convention in words, as every generated banner states it."""
    return ("Condon-Shortley phase included (Y_1^1 = -0.4886 x)" if condon_shortley
            else "no Condon-Shortley phase (Y_1^1 = +0.4886 x, as sphericart)")
