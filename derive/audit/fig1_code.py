"""Supplement Fig. 1: the excerpt of generated C++ for shhessian<4>, executed and checked.

The code below is the transcription's lines 6-58 with OCR damage undone only
where the intent is unambiguous (``hlmΓ`` for ``hlm[``, and the three
scrambled lines 55-57, which assign the symmetric entries hlm[2][2][0] and
hlm[2][2][1]).  It is translated mechanically to Python and run in exact
arithmetic, its decimal constants read as exact decimals, at rational points
of the unit sphere; each output is compared with the ground truth.  The
code is float32, so agreement to 1e-14 relative is far tighter than needed.
"""
from __future__ import annotations

import re
from functools import lru_cache

import sympy as sp

from .common import NAMER, UNIT_SPHERE
from .framework import Formula, Item, PointSpace, _fmt

FIG1_CODE = r"""
float c0, c1, cm, cs, s0, s1, sm, ss, tmp, tmp0, tmp1, tmp2, tmp3, tmp4, tmp5, tmp6, tmp7, lx, ly, lz;
const float x2 = x * x;
const float y2 = y * y;
const float z2 = z * z;
const float xy = x * y;
const float xz = x * z;
const float yz = y * z;
std::array< float, 16 > qlm {};
//zonal harmonics(m=0)
ylm[ 0] = qlm[ 0] = 0.2820947917738781f;
ylm[ 2 ] = qlm[ 4 ] = 0.4886025119029199f * z;
ylm[ 6 ] = qlm[ 8 ] = 0.9461746957575601f * z2 - 0.3153915652525200f;
ylm[ 12 ] = qlm[ 12 ] = 1.9720265943665387f * z * ylm[ 6 ] - 1.0183501544346309f * ylm[ 2 ];
c0 = x; s0 = y; c1 = 1; s1 = 0;
//m = 001
qlm[5] = -0.4886025119029200f;
ylm[ 3] = qlm[ 5] * c0;
ylm[ 1 ] = qlm[ 5 ] * s0;
qlm[ 9 ] = -1.0925484305920792f * z;
ylm[ 7 ] = qlm[ 9 ] * c0;
ylm[ 5 ] = qlm[ 9 ] * s0;
qlm[ 13 ] = -2.2852289973223292f * z2 + 0.4570457994644658f;
ylm[ 13 ] = qlm[ 13 ] * c0;
ylm[11] = qlm[13] * s0;
s1 = s0; c1 = c0; c0 = x * c1 - y * s1; s0 = y * c1 + x * s1;
//m = 002
qlm[ 10 ] = 0.5462742152960396f;
ylm[ 8 ] = qlm[ 10 ] * c0;
ylm[ 4 ] = qlm[ 10 ] * s0;
qlm[14] = 1.4453057213202773f * z;
ylm[14] = qlm[14] * c0;
ylm[ 10 ] = qlm[ 14 ] * s0;
s1 = s0; c1 = c0; c0 = x * c1 - y * s1; s0 = y * c1 + x * s1;
//m = 003
qlm[15] = -0.5900435899266435f;
ylm[ 15 ] = qlm[ 15 ] * c0;
ylm[ 9] = qlm[ 15] * s0;
//calculate gradient and hessian
glm[ 0] = {};
hlm[ 0 ] = glm::mat3( 0.f );
lx = x; ly = y; lz = z;
glm[ 2].x = - x * ylm[ 2];
glm[2].y = -y * ylm[2];
glm[ 2].z = - z * ylm[ 2] + 0.4886025119029199f;
hlm[ 2 ][ 0 ][ 0 ] = - ( ( 1 - x2 ) * ylm[ 2 ] + 2 * x * glm[ 2 ].x );
hlm[2][0][1] = -(-xy * ylm[2] + y * glm[2].x + x * glm[2].y);
hlm[ 2 ][ 0 ][ 2 ] = - ( - xz * ylm[ 2 ] + z * glm[ 2 ].x + x * glm[ 2 ].z );
hlm[ 2 ][ 1 ][ 0 ] = hlm[ 2 ][ 0 ][ 1 ];
hlm[ 2 ][ 1 ][ 1 ] = - ( ( 1 - y2 ) * ylm[ 2 ] + 2 * y * glm[ 2 ].y );
hlm[ 2 ][ 1 ][ 2 ] = - ( - yz * ylm[ 2 ] + z * glm[ 2 ].y + y * glm[ 2 ].z );
hlm[ 2 ][ 2 ][ 0 ] = hlm[ 2 ][ 0 ][ 2 ];
hlm[ 2 ][ 2 ][ 1 ] = hlm[ 2 ][ 1 ][ 2 ];
hlm[ 2 ][ 2 ][ 2 ] = - ( ( 1 - z2 ) * ylm[ 2 ] + 2 * z * glm[ 2 ].z );
"""

_REWRITES = [
    (r"//.*", ""),
    (r"^\s*float [^;]*;", ""),
    (r"const float ", ""),
    (r"std::array< float, 16 > qlm \{\};", "qlm = [0] * 16"),
    (r"glm::mat3\( 0\.f \)", "[[0] * 3 for _ in range(3)]"),
    (r"= \{\};", "= [0, 0, 0];"),
    (r"\]\s*\.([xyz])", lambda m: "][" + "xyz".index(m.group(1)).__str__() + "]"),
    (r"(\d+\.\d+)f", r"D('\1')"),
]


def to_python(code: str) -> str:
    """Mechanical C++ -> Python translation of the excerpt (one statement per line)."""
    out = []
    for line in code.splitlines():
        for pattern, repl in _REWRITES:
            line = re.sub(pattern, repl, line)
        out.extend(s.strip() for s in line.split(";") if s.strip())
    return "\n".join(out)


@lru_cache(maxsize=None)
def run_fig1(xyz: tuple) -> dict:
    """Execute the excerpt exactly at ``xyz``; returns ylm (16), glm (16 x 3), hlm (16 x 3 x 3)."""
    env = {
        "D": lambda s: sp.Rational(s),
        "x": xyz[0], "y": xyz[1], "z": xyz[2],
        "ylm": [None] * 16,
        "glm": [[None] * 3 for _ in range(16)],
        "hlm": [[[None] * 3 for _ in range(3)] for _ in range(16)],
        "range": range,
    }
    exec(to_python(FIG1_CODE), {"__builtins__": {}}, env)  # noqa: S102 - our own transcription
    return env


class _DecimalSpace(PointSpace):
    """The excerpt's constants are 16-digit decimals: equal means within 1e-14 relative."""

    def witness(self, provider, label, difference, printed, truth):
        diff, scale = abs(sp.N(difference, 30)), max(abs(sp.N(truth, 30)), sp.Float(1e-300))
        if diff <= sp.Float("1e-14") * scale or diff <= sp.Float("1e-15"):
            return None
        return label, _fmt(sp.N(printed, 20)), _fmt(sp.N(truth, 20))


SPACE = _DecimalSpace(
    UNIT_SPHERE._make,
    "the excerpt executed exactly (constants as exact decimals) at rational unit points, "
    "equal to the ground truth within 1e-14 relative")


def _code_value(kind, i, a=None, b=None):
    def f(E, l, m):
        if not hasattr(E, "xyz"):
            return sp.Symbol(f"\\mathtt{{{kind}[{i}]}}" + ("" if a is None else f"_{{{a}{'' if b is None else b}}}"))
        env = run_fig1(E.xyz)
        if kind == "ylm":
            return env["ylm"][i]
        if kind == "glm":
            return env["glm"][i][a]
        return env["hlm"][i][a][b]
    return f


def items():
    from ..conventions import sh_index
    out = []
    for l in range(4):
        for m in range(-l, l + 1):
            i = sh_index(l, m)
            out.append(Item("Fig. 1", f"ylm[{i}] = Y_{l}^{m}", Formula(
                lambda E, l_, m_, l=l, m=m: E.Y(l, m), _code_value("ylm", i)), SPACE,
                lambda L, l=l, m=m: [(l, m)], namer=NAMER,
                printed_text=rf"\mathtt{{ylm[{i}]}} = Y_{{{l}}}^{{{m}}}"))
    return out + _component_items()


def _component_items():
    """Every gradient and Hessian component the excerpt computes (glm[0], hlm[0], glm[2], hlm[2])."""
    out = []
    for i, (l, m) in ((0, (0, 0)), (2, (1, 0))):
        for a, ax in enumerate("xyz"):
            out.append(Item("Fig. 1", f"glm[{i}].{ax} = d_{ax} Y_{l}^{m}", Formula(
                lambda E, l_, m_, l=l, m=m, ax=ax: E.dY(l, m, ax), _code_value("glm", i, a)),
                SPACE, lambda L, l=l, m=m: [(l, m)], namer=NAMER,
                printed_text=rf"\mathtt{{glm[{i}].{ax}}} = \partial_{{{ax}}}Y_{{{l}}}^{{{m}}}"))
        for a, ax in enumerate("xyz"):
            for b, bx in enumerate("xyz"):
                out.append(Item("Fig. 1", f"hlm[{i}][{a}][{b}] = d_{ax}{bx} Y_{l}^{m}", Formula(
                    lambda E, l_, m_, l=l, m=m, ax=ax, bx=bx: E.d2Y(l, m, ax, bx), _code_value("hlm", i, a, b)),
                    SPACE, lambda L, l=l, m=m: [(l, m)], namer=NAMER,
                    printed_text=rf"\mathtt{{hlm[{i}][{a}][{b}]}} = \partial_{{{ax}{bx}}}Y_{{{l}}}^{{{m}}}"))
    return out

