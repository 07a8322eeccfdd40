"""The audit's verdicts, counterexamples and reproducibility.

EXPECTED is our reading of the supplement, worked out by hand (derivations in
paper_checks/audit.md); the audit computes each verdict independently, so a
flipped verdict, in the paper's favour or against it, fails here."""
import json
import os
import pathlib
import subprocess
import sys

import pytest

from derive.audit import run_audit
from derive.audit.framework import AuditError, Formula, Item, run_item
from derive.audit.common import NAMER, POLYNOMIAL, m_positive
from derive.audit.report import to_json, to_markdown
from derive.audit.terms import l_sym, m_sym
from derive.cli import DEFAULT_LMAX

ROOT = pathlib.Path(__file__).resolve().parents[1]

EXPECTED = {
    ("2", "alpha = cos a(x) (printed a = cos a(x))"): "notation",
    ("6", "grad Ltilde_l (printed grad P_l(alpha))"): "notation",
    ("7", "grad Ltilde_l (printed grad P_l(alpha))"): "notation",
    ("8", "grad Ltilde_l = sqrt((2l+1) pi) sin a grad a P_l(alpha)"): "notation",
    ("10", "d_y c_m (printed d_u c_m)"): "notation",
    ("12", "d_xx c_m"): "wrong",
    ("19", "d_zz Ytilde_l^-m"): "wrong",
    ("20", "d_yz Y_l^m"): "incomplete",
    ("20", "d_zz Y_l^m"): "wrong",
    ("21", "d_xy Y_l^-m"): "wrong",
    ("21", "d_yz Y_l^-m"): "wrong",
    ("21", "d_zz Y_l^-m"): "incomplete",
    ("21", "line 5 read as d_zz Y_l^-m"): "wrong",
    ("22", "e_l^m"): "wrong",
    ("22", "f_l^m"): "wrong",
    ("22", "g_l^m"): "incomplete",
    **{("23", f"d_{ab} Y_l^{s}"): "notation" for ab in ("xx", "yy", "xy") for s in ("m", "-m")},
    ("25", "m < 0"): "notation",
    ("25", "m > 0"): "notation",
    ("29", "m != 0"): "wrong",
    ("30", "m < 0"): "notation",
    ("30", "m > 0"): "notation",
    ("33", "s_(m+1)^m"): "wrong",
    ("33", "s_l^m, l >= m+2"): "wrong",
    ("34", "d_xy Y_l^m"): "wrong",
    ("34", "d_xz Y_l^m"): "wrong",
    ("34", "d_yy Y_l^m"): "incomplete",
    ("34", "d_yz Y_l^m"): "wrong",
    ("35", "d_zz Y_l^m"): "wrong",
}


@pytest.fixture(scope="module")
def results():
    return run_audit(DEFAULT_LMAX)


def test_every_equation_appears(results):
    eqs = {r.equation for r in results}
    assert {str(n) for n in range(1, 38)} <= eqs
    assert "Fig. 1" in eqs


def test_verdicts(results):
    got = {(r.equation, r.item): r.status for r in results}
    assert set(EXPECTED) <= set(got), set(EXPECTED) - set(got)
    for key, status in got.items():
        assert status == EXPECTED.get(key, "holds"), (key, status)
    assert not [r for r in results if "UNEXPECTED" in r.note]


def test_counterexamples_and_corrections(results):
    for r in results:
        if r.status == "holds":
            assert r.counterexample is None
            continue
        cx = r.counterexample
        assert cx is not None and cx.point and cx.printed_value != cx.true_value, r.item
        assert r.corrected and r.printed and r.note


def test_smallest_counterexamples(results):
    by = {(r.equation, r.item): r.counterexample for r in results}
    # Errors that appear only for l >= m + 2.
    assert (by[("33", "s_l^m, l >= m+2")].l, by[("33", "s_l^m, l >= m+2")].m) == (2, 0)
    assert (by[("21", "d_xy Y_l^-m")].l, by[("21", "d_xy Y_l^-m")].m) == (3, 1)
    # Eq. (12): c''_m vs -s''_m first differ at m = 2 (c''_2 = 2, s''_2 = 0).
    assert by[("12", "d_xx c_m")].m == 2
    assert by[("12", "d_xx c_m")].printed_value == "0" and by[("12", "d_xx c_m")].true_value == "2"
    assert (by[("19", "d_zz Ytilde_l^-m")].l, by[("19", "d_zz Ytilde_l^-m")].m) == (2, 1)


def test_committed_reports_are_reproduced(results):
    md = to_markdown(results, DEFAULT_LMAX)
    js = to_json(results)
    assert (ROOT / "paper_checks" / "audit.md").read_text() == md, "run `make reproduce` and commit"
    assert (ROOT / "paper_checks" / "audit.json").read_text() == js, "run `make reproduce` and commit"


def test_json_schema(results):
    rows = json.loads(to_json(results))
    keys = {"equation", "item", "status", "printed", "corrected", "counterexample", "method"}
    for row in rows:
        assert keys <= set(row)
        assert isinstance(row["equation"], str)
        assert row["status"] in ("holds", "wrong", "incomplete", "notation")
        if row["counterexample"] is not None:
            assert {"l", "m", "point"} <= set(row["counterexample"])


def test_output_is_the_same_under_any_hash_seed(tmp_path, results):
    # this process (its own hash seed; the fixture's exact derivatives are cached, so the run is
    # quick) against a fresh process under a fixed, different seed
    seed = "54321" if os.environ.get("PYTHONHASHSEED") == "12345" else "12345"
    out = tmp_path / f"audit-{seed}.md"
    env = dict(os.environ, PYTHONHASHSEED=seed)
    subprocess.run([sys.executable, "-m", "derive.cli", "audit", "--lmax", "3", "--out", str(out)],
                   check=True, env=env, cwd=ROOT)
    assert out.read_bytes() == to_markdown(run_audit(3), 3).encode("utf-8")


# --- the machinery itself can fail -------------------------------------------------

def test_a_wrong_printed_formula_is_caught():
    # d_z Q_l^m printed with (l - m) instead of (l + m): wrong from m = 1 on.
    item = Item("t", "mutant", Formula(lambda E, l, m: E.dQ(l, m, "z"), lambda E, l, m: (l - m) * E.Q(l - 1, m)),
                POLYNOMIAL, m_positive, namer=NAMER, diagnosis="wrong", note="mutant",
                corrected=Formula(lambda E, l, m: E.dQ(l, m, "z"), lambda E, l, m: (l + m) * E.Q(l - 1, m)))
    r = run_item(item, 4, l_sym, m_sym)
    assert r.status == "wrong" and (r.counterexample.l, r.counterexample.m) == (2, 1)


def test_a_false_correction_is_an_error():
    bad = Formula(lambda E, l, m: E.dQ(l, m, "z"), lambda E, l, m: (l - m) * E.Q(l - 1, m))
    item = Item("t", "mutant", bad, POLYNOMIAL, m_positive, namer=NAMER, diagnosis="wrong", corrected=bad)
    with pytest.raises(AuditError):
        run_item(item, 3, l_sym, m_sym)


def test_an_item_declared_to_hold_that_fails_is_reported():
    item = Item("t", "mutant", Formula(lambda E, l, m: E.dQ(l, m, "x"), lambda E, l, m: E.y * E.Q(l - 1, m + 1)),
                POLYNOMIAL, m_positive, namer=NAMER)
    r = run_item(item, 3, l_sym, m_sym)
    assert r.status == "wrong" and r.note.startswith("UNEXPECTED")
