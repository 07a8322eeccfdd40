"""High-precision reference values: the proved formulas of ``derive.ssh`` evaluated in mpmath.

The term provider below returns mpmath numbers instead of symbols, so the
reference is exactly the symbolic core (recurrences proved against the
definitions) evaluated at ``dps`` digits, with each direction normalised at that
precision.  Tests and benchmarks compare the emitted kernels with it.
"""
from __future__ import annotations

from functools import lru_cache

import mpmath
import numpy as np

from . import harmonics as H
from . import ssh
from .conventions import sh_index


@lru_cache(maxsize=None)
def _k(l: int, m: int, condon_shortley: bool, dps: int):
    with mpmath.workdps(dps + 10):
        return mpmath.mpf(ssh.DefinitionTerms(condon_shortley).k(l, m).evalf(dps + 10))


class MpmathTerms(ssh.RecurrenceTerms):
    """Q_l^m, c_m, s_m as mpmath numbers at one unit direction."""

    def __init__(self, direction, bands: int, dps: int, condon_shortley: bool = True):
        super().__init__(condon_shortley)
        self.dps = dps
        self.x, self.y, self.z = direction
        self._Q = {}
        for m in range(bands):
            q_mm = mpmath.mpf(ssh.Q_recurrence(m, m))
            self._Q[(m, m)] = q_mm
            if m + 1 < bands:
                self._Q[(m + 1, m)] = (2 * m + 1) * self.z * q_mm
            for l in range(m + 2, bands):
                self._Q[(l, m)] = ((2 * l - 1) * self.z * self._Q[(l - 1, m)]
                                   - (l + m - 1) * self._Q[(l - 2, m)]) / (l - m)
        self._cs = [(mpmath.mpf(1), mpmath.mpf(0))]
        for m in range(1, bands + 1):
            c, s = self._cs[-1]
            self._cs.append((self.x * c - self.y * s, self.y * c + self.x * s))

    def Q(self, l, m):
        return self._Q.get((l, m), mpmath.mpf(0))

    def _cs_pair(self, m):
        return self._cs[m]

    def c(self, m):
        return self._cs[m][0] if m >= 0 else mpmath.mpf(0)

    def s(self, m):
        return self._cs[m][1] if m >= 0 else mpmath.mpf(0)

    def k(self, l, m):
        return _k(l, m, self.condon_shortley, self.dps)


def evaluate(xyz, bands: int, dps: int = 40, condon_shortley: bool = True):
    """Values (N, L*L), gradients (N, L*L, 3), Hessians (N, L*L, 3, 3) at the directions of
    ``xyz`` (any non-zero rows; each is normalised at ``dps`` digits), rounded to float64."""
    xyz = np.asarray(xyz, dtype=np.float64)
    n, size = len(xyz), bands * bands
    values = np.empty((n, size))
    grads = np.empty((n, size, 3))
    hessians = np.empty((n, size, 3, 3))
    with mpmath.workdps(dps):
        for p, row in enumerate(xyz):
            v = [mpmath.mpf(float(c)) for c in row]
            norm = mpmath.sqrt(sum(c * c for c in v))
            if norm == 0:
                raise ValueError(f"row {p} of xyz is the zero vector")
            T = MpmathTerms([c / norm for c in v], bands, dps, condon_shortley)
            for l in range(bands):
                for m in range(-l, l + 1):
                    i = sh_index(l, m)
                    value, grad, hess = ssh.sh_value_gradient_hessian(T, l, m)
                    values[p, i] = float(value)
                    grads[p, i] = [float(g) for g in grad]
                    hessians[p, i] = [[float(h) for h in row_] for row_ in hess]
    return values, grads, hessians
