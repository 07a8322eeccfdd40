"""`shh bench` end to end at a small size: every method's outputs reach the report in this
project's convention (so a layout or sign slip in the driver shows as a large error), the rows
carry the keys the issue asks for, and the report states the targets it measured."""
import json
import math

import pytest

from derive.bench import report, run

KEYS = {"method", "precision", "bands", "level", "regime", "ns_per_point", "max_abs_err", "max_rel_err", "bound_ns"}


@pytest.fixture(scope="module")
def result():
    return run.bench(bands=(2, 3), levels=("value", "hessian"), points=64, samples=1, stream=False,
                     probe_sizes=(256 << 10,), large_points=500, ml_sizes=(64,), ml_repeats=1, ml_seconds=0.0)


def test_every_method_is_scored_and_accurate(result):
    rows = result["rows"]
    methods = {r["method"] for r in rows}
    assert methods == {"shh-ssh", "shh-ssh-batch", "shh-ssh-batch-packed", "shh-contract-rgb", "shh-scd",
                       "shh-closed-form", "finite-differences", "sphericart-cpp", "numpy", "sphericart-python",
                       "scipy", "shh-native", "shh-native-out", "shh-native-packed"}
    # the compiled Python path: both precisions, both sizes, packed Hessians only at the Hessian level
    native = {(r["method"], r["precision"], r["level"], r["regime"], r["points"]) for r in rows
              if r["method"].startswith("shh-native")}
    for precision in ("double", "float"):
        for regime, n in (("cache", 64), ("large", 500)):
            assert ("shh-native", precision, "value", regime, n) in native
            assert ("shh-native-packed", precision, "hessian", regime, n) in native
    assert not any(m == "shh-native-packed" and level == "value" for m, _, level, _, _ in native)
    for r in rows:
        assert KEYS <= r.keys(), r
        assert r["ns_per_point"] > 0 and r["bound_ns"] > 0
        # on random directions every method is accurate to its precision (FD: to its truncation error)
        limit = {"float": 1e-4, "double": 1e-12}[r["precision"]]
        if r["method"] == "finite-differences" and r["level"] != "value":
            limit = 1e-5
        assert r["max_rel_err"] < limit, r
    # the hard set: SSH has no NaN anywhere, SCD and scipy's angular derivatives fail at the poles
    by = {(r["method"], r["precision"], r["bands"], r["level"]): r for r in rows}
    assert by[("shh-ssh", "double", 3, "hessian")]["hard_n_nonfinite"] == 0
    assert by[("shh-ssh", "double", 3, "hessian")]["hard_max_rel_err"] < 1e-13
    assert by[("shh-scd", "double", 3, "hessian")]["hard_n_nonfinite"] > 0
    assert by[("scipy", "double", 3, "hessian")]["hard_n_nonfinite"] > 0


def test_report_and_json(result, tmp_path):
    text = report.to_markdown(result)
    assert "## Speed targets" in text and "| 3 | hessian |" in text
    assert "### shh-native vs sphericart's Python API" in text and "### Packed-Hessian AoS batch" in text
    payload = json.loads(report.to_json(result))
    assert {s["level"] for s in payload["speed_targets"]} == {"value", "hessian"}
    for s in payload["speed_targets"]:
        assert math.isclose(s["speedup"], s["sphericart_ns"] / s["shh_ns"])
    python = payload["python_targets"]
    assert {(r["bands"], r["level"], r["regime"]) for r in python["native_vs_sphericart"]} == \
        {(b, l, g) for b in (2, 3) for l in ("value", "hessian") for g in ("cache", "large")}
    for r in python["native_vs_sphericart"]:
        assert math.isclose(r["ratio"], r["peer_ns"] / r["native_ns"])
    assert {(r["bands"], r["precision"]) for r in python["batch_vs_block"] if r["level"] == "hessian"} == \
        {(b, p) for b in (2, 3) for p in ("double", "float")}
    assert [r["bands"] for r in python["packed_vs_sphericart"]] == [2, 3]
    # the lighting kernel's rows: the largest band count measured, each level, both Hessian forms
    assert {(r["bands"], r["level"], r["form"]) for r in payload["lighting"]} == \
        {(3, "value", "full"), (3, "hessian", "full"), (3, "hessian", "diagonal")}
    assert all(r["native_pairs_per_s"] > 0 and r["numpy_pairs_per_s"] > 0 for r in payload["lighting"])
    assert "### The lighting kernel vs the NumPy lighting path" in text
    # the Jacobian products (shh_products.hpp): every band count and precision, each over the value kernel
    assert {(r["bands"], r["precision"]) for r in payload["products"]} == {(b, p) for b in (2, 3) for p in ("double", "float")}
    for r in payload["products"]:
        assert r["value_ns"] > 0 and math.isclose(r["hvp_vjp_x"], r["hvp_vjp_ns"] / r["value_ns"])
        assert r["met"] is None                      # the targets start at L = 4
    assert "### Jacobian products vs the value kernel" in text
    written = report.plot_pareto(result, str(tmp_path / "pareto"))
    assert all((tmp_path / f"pareto.{ext}").stat().st_size > 1000 for ext in ("png", "svg")) and len(written) == 2


def test_a_report_re_rendered_from_its_json_is_the_same(result):
    again = report.from_json(report.to_json(result))
    assert report.to_markdown(again) == report.to_markdown(result)
    assert report.to_json(again) == report.to_json(result)
    with pytest.raises(ValueError, match="not the JSON of `shh bench`"):
        report.from_json("[1, 2]")


def test_shh_bench_from_json_re_renders_without_measuring(result, tmp_path, monkeypatch):
    from derive.cli import main
    (tmp_path / "run.json").write_text(report.to_json(result))
    monkeypatch.setattr(run, "bench", lambda **kw: pytest.fail("measured again"))
    assert main(["bench", "--from-json", str(tmp_path / "run.json"), "--out", str(tmp_path / "run.md")]) == 0
    assert (tmp_path / "run.md").read_text() == report.to_markdown(result)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit, match="--from-json .*bad.json.*not the JSON"):
        main(["bench", "--from-json", str(tmp_path / "bad.json")])


def _row(method, ns, bands=4, level="hessian", precision="double", regime="cache", **extra):
    return dict(method=method, ns_per_point=ns, bands=bands, level=level, precision=precision, regime=regime,
                points=1000, **extra)


def test_a_missed_target_says_why_from_the_same_runs_rows():
    rows = [_row("shh-native", 300.0), _row("shh-native-out", 250.0), _row("shh-ssh-batch", 200.0),
            _row("sphericart-python", 500.0), _row("shh-ssh", 100.0, bytes_per_point=16 * 13 * 8)]
    t = report.python_targets({"rows": rows})
    (native,) = t["native_vs_sphericart"]
    assert not native["met"] and native["why"] == \
        "needs <= 250 ns/pt: C++ batch 200, `out=` call +50, fresh arrays +50 ns/pt"
    (batch,) = t["batch_vs_block"]
    assert batch["speed"] == 0.5 and batch["why"] == \
        "rows cost +100 ns/pt (+0.48 ns per output value, 208 values/pt; allowed +25)"
    # a kernel slower than the whole budget is named as the reason
    rows[2] = _row("shh-ssh-batch", 260.0)
    assert report.python_targets({"rows": rows})["native_vs_sphericart"][0]["why"] == \
        "needs <= 250 ns/pt; the C++ AoS batch alone takes 260"
    # met: no reason
    rows[3] = _row("sphericart-python", 700.0)
    assert report.python_targets({"rows": rows})["native_vs_sphericart"][0]["why"] == ""


def test_targets_follow_the_issue():
    assert report.speed_target("hessian", 4) == report.speed_target("hessian", 8) == 10
    assert report.speed_target("hessian", 16) == 5 and report.speed_target("grad", 16) == 2
    assert report.speed_target("value", 2) == 1 and report.speed_target("hessian", 2) is None


def test_bad_bench_options_are_named():
    with pytest.raises(ValueError, match="level must be one of"):
        run.bench(bands=(2,), levels=("jerk",))


def test_the_ml_rows_reach_the_report(result):
    """Call overhead at N = 1 and 1,000 for every level; torch and JAX against their peers in every
    mode, both precisions (the frameworks are test dependencies)."""
    ml = result["ml"]
    assert {(r["bands"], r["level"], r["n"]) for r in ml["overhead"]} == \
        {(b, level, n) for b in (2, 3) for level in ("value", "grad", "hessian") for n in (1, 1000)}
    # every timing measured; their order is the bench report's to show, not a test's to assert: at
    # N = 1,000 the call's overhead is within the timings' noise (a kernel at 8.83 us against its call
    # at 8.68 us failed here on a quiet machine)
    for r in ml["overhead"]:
        assert r["kernel_us"] > 0 and r["call_out_us"] > 0 and r["call_new_us"] > 0
    modes = {(r["framework"], r["mode"], r["dtype"], r["bands"]) for r in ml["frameworks"]}
    # torch's three modes and JAX's four, both dtypes, both band counts
    assert len(modes) == (3 + 4) * 2 * 2 and not ml.get("missing")
    assert all(r["shh_ns"] > 0 and r["peer_ns"] > 0 for r in ml["frameworks"])
    # torch's own cost of each call (the empty operator) beside every torch row
    assert all(r["empty_ns"] > 0 for r in ml["frameworks"] if r["framework"] == "torch")
    text = report.to_markdown(result)
    for heading in ("### Call overhead above the C++ batch (target: at most 2 µs)", "### torch vs sphericart-torch",
                    "### jax vs sphericart-jax", "### NumPy API vs sphericart's Python API",
                    "| empty operator ns/pt | most a library can gain |"):
        assert heading in text, heading


def test_the_ml_targets_follow_the_issue():
    rows = [dict(framework="torch", mode=mode, bands=b, n=1000, dtype="float64", shh_ns=10.0, peer_ns=peer)
            for mode, b, peer in (("forward", 2, 10.0), ("forward+backward", 2, 10.0), ("forward+backward", 4, 19.0),
                                  ("jit(grad(f))", 16, 21.0))]
    got = report.framework_targets({"ml": {"frameworks": rows}})
    assert [(r["target"], r["met"]) for r in got] == [(1.0, True), (None, None), (2.0, False), (2.0, True)]
    machine = {"write_bytes_per_ns": {"stream": {"one_thread": 8.0}}}
    rows = [_row("shh-native", 10.5, regime="large", level="value", bytes_per_point=80),
            _row("sphericart-python", 11.0, regime="large", level="value"),
            _row("shh-native", 100.0, level="hessian"), _row("sphericart-python", 199.0, level="hessian")]
    by_level = {r["level"]: r for r in report.numpy_api_targets({"rows": rows, "machine": machine})}
    value, hessian = by_level["value"], by_level["hessian"]
    assert value["met"] and "10 ns/pt" in value["target"]          # 10.5 <= 1.1 x 80 B / 8 B/ns
    assert not hessian["met"] and hessian["achieved"] == "1.99x"
