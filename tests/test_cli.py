"""The shh command line: help, bad input, output files."""
import json
import subprocess
import sys

import pytest

SHH = [sys.executable, "-m", "derive.cli"]


def run(*args):
    return subprocess.run(SHH + list(args), capture_output=True, text=True)


@pytest.mark.parametrize("args", [[], ["audit"]])
def test_help(args):
    r = run(*args, "--help")
    assert r.returncode == 0 and "usage: shh" in r.stdout


@pytest.mark.parametrize("bad, message", [
    ("0", "at least 1"), ("-3", "at least 1"), ("2.5", "positive integer"), ("abc", "positive integer"),
])
def test_bad_lmax(bad, message):
    r = run("audit", "--lmax", bad)
    assert r.returncode == 2 and message in r.stderr and "--lmax" in r.stderr


def test_bad_format():
    r = run("audit", "--format", "pdf")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_unwritable_out(tmp_path):
    r = run("audit", "--lmax", "1", "--out", str(tmp_path / "missing" / "a.md"))
    assert r.returncode != 0 and "does not exist" in r.stderr
    r = run("audit", "--lmax", "1", "--out", str(tmp_path))
    assert r.returncode != 0 and "is a directory" in r.stderr


def test_json_to_file(tmp_path):
    out = tmp_path / "a.json"
    r = run("audit", "--lmax", "2", "--format", "json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr              # stderr is a pipe: no progress bar
    rows = json.loads(out.read_text())
    assert {row["equation"] for row in rows} >= {str(n) for n in range(1, 38)}


@pytest.mark.parametrize("args, message", [
    (["--threads", "3"], "invalid choice"), (["--points", "0"], "--points must be at least 1"),
    (["--samples", "x"], "--samples must be a positive integer"), (["--levels", "jerk"], "jerk not among"),
    (["--bands", "17"], "must lie within 1-16"),
])
def test_bad_bench_options_fail_before_any_work(args, message):
    r = run("bench", *args)
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_bench_checks_its_output_paths_first(tmp_path):
    r = run("bench", "--bands", "2", "--out", str(tmp_path / "missing" / "b.md"))
    assert r.returncode != 0 and "does not exist" in r.stderr and "reference" not in r.stderr
