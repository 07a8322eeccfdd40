"""The operation counter: rules pinned on hand-checked expressions, its two routes agree on every
emitted kernel, and the committed Fig. 2 reproduction regenerates byte for byte."""
import re

import pytest
import sympy as sp

import support as S
from derive.codegen.methods import METHODS
from derive.codegen.printers import CppPrinter
from derive.conventions import LEVELS, Level, MAX_BANDS
from derive.opcount import OpCount, count_cpp, count_cpp_expression, count_expr, kernel_counts

x, y, z, a, b, c = sp.symbols("x y z a b c", real=True)
K = sp.Symbol("K0", real=True)  # a placeholder constant, as the kernel specs carry them
CONSTANTS = {K: sp.sqrt(3) / (2 * sp.sqrt(sp.pi))}

HAND_CHECKED = [
    (x * y * z, OpCount(mul=2)),                        # n factors: n - 1
    (-x * y, OpCount(mul=1)),                           # a sign is free
    (2 * x, OpCount(mul=1)),                            # x2 counts like any constant
    (a + b - c, OpCount(add=2)),                        # subtraction is an addition
    (x**3, OpCount(mul=2)),                             # printed x*x*x
    (a * b + c, OpCount(mul=1, add=1)),                 # no FMA fusion
    (sp.sqrt(x**2 + y**2), OpCount(mul=2, add=1, sqrt=1)),
    (1 / x, OpCount(div=1)),
    (-K, OpCount()),                                    # a literal
    (z, OpCount()),                                     # a copy
    (K * x * (a - 2 * b), OpCount(mul=3, add=1)),
    (sp.Rational(3, 2) * z * a - sp.Rational(1, 2) * b, OpCount(mul=3, add=1)),
]


@pytest.mark.parametrize("expr, want", HAND_CHECKED)
def test_counting_rules(expr, want):
    assert count_expr(expr) == want


def test_an_exact_constant_is_one_literal():
    assert count_expr(-CONSTANTS[K] * x) == OpCount(mul=1)


@pytest.mark.parametrize("expr, want", HAND_CHECKED)
@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_cpp_route_reads_the_same_from_the_printed_text(expr, want, precision):
    assert count_cpp_expression(CppPrinter(precision, CONSTANTS).doprint(expr)) == want


def _block_comments(text):
    """The route-1 counts that the emitter wrote above each degree block of a band file."""
    found = re.findall(r"^// (\w+), degree (\d+), (\w+)\. Operations \(derive\.opcount\): (\d+) mul, (\d+) add, "
                       r"(\d+) div, (\d+) sqrt, (\d+) trig\.$", text, re.M)
    return {(Level.parse({"sh": "value", "sh_grad": "grad", "sh_hessian": "hessian"}[name]), int(d), t):
            OpCount(*map(int, nums)) for name, d, t, *nums in found}


def _kernel_comments(text):
    """The route-1 counts of the kernels of L bands that a band file's banner lists."""
    found = re.findall(r"^//   (\w+)<(\d+), (\w+)>: (\d+) mul, (\d+) add, (\d+) div, (\d+) sqrt, (\d+) trig$",
                       text, re.M)
    names = {l.kernel: l for l in LEVELS}
    return {(names[name], int(L), t): OpCount(*map(int, nums)) for name, L, t, *nums in found}


def test_both_routes_agree_on_every_emitted_cpp_block_and_kernel():
    blocks = kernels = 0
    for method in METHODS.values():
        route2_blocks, route1_kernels = {}, {}
        for path in sorted((S.GENERATED / "cpp" / method.subfolder).glob("shh_l[0-9][0-9].hpp")):
            text = path.read_text()
            route1, route2 = _block_comments(text), count_cpp(text)
            assert route1 and route1.keys() == route2.keys(), path
            for key in route1:
                assert route1[key] == route2[key], (path, key, route1[key], route2[key])
                blocks += 1
            route2_blocks.update(route2)
            route1_kernels.update(_kernel_comments(text))
        route2_kernels = kernel_counts(route2_blocks)
        assert route1_kernels.keys() == route2_kernels.keys(), method.name
        for key in route1_kernels:
            assert route1_kernels[key] == route2_kernels[key], (method.name, key)
            kernels += 1
    # ssh and scd for L = 1..16, closed form to 8; 3 levels x 2 types; a kernel per block
    assert blocks == kernels == (16 + 16 + 8) * 6


def test_committed_figure_and_tables_are_reproduced(tmp_path):
    from derive.figures import opcount_json, opcount_markdown, opcount_table, plot_opcount
    rows = opcount_table(range(1, MAX_BANDS + 1), source=S.GENERATED)
    assert (S.ROOT / "paper_checks" / "opcount_table.md").read_text() == opcount_markdown(rows)
    assert (S.ROOT / "paper_checks" / "opcount.json").read_text() == opcount_json(rows)
    for path in plot_opcount(rows, tmp_path / "fig2_opcount"):
        name = path.rsplit("/", 1)[-1]
        assert (S.ROOT / "paper_checks" / name).read_bytes() == open(path, "rb").read(), name


def test_the_note_quotes_the_table():
    """Every ratio quoted in paper_checks/fig2_note.md is one the committed table (or figure data) has."""
    note = (S.ROOT / "paper_checks" / "fig2_note.md").read_text()
    table = (S.ROOT / "paper_checks" / "opcount_table.md").read_text()
    quoted = re.findall(r"(\d+\.\d\d)x", note)
    assert len(quoted) > 10
    for q in quoted:
        assert f"| {q} |" in table, q
