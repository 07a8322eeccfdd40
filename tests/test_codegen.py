"""Code emission: the committed generated/ is reproduced byte for byte, under any hash seed;
banners, literals and the structure of the kernel specs."""
import difflib
import os
import subprocess
import sys

import mpmath
import numpy as np
import pytest
import sympy as sp

import support as S
from derive.codegen.emit import GenerateOptions, format_bands, render_all
from derive.codegen.printers import CppPrinter, decimal_digits, nearest_float32
from derive.codegen.spec import METHODS, KernelOptions, build


def test_committed_generated_code_is_reproduced():
    """Fails with a diff when generated/ is stale: run `make generate` (or `make reproduce`) and commit."""
    fresh = render_all(GenerateOptions(methods=METHODS))  # as `make generate` runs it
    on_disk = {str(p.relative_to(S.GENERATED)): p.read_text()
               for p in sorted(S.GENERATED.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}
    assert sorted(on_disk) == sorted(fresh), "file sets differ: " + str(set(on_disk) ^ set(fresh))
    for path, text in fresh.items():
        if on_disk[path] != text:
            diff = difflib.unified_diff(on_disk[path].splitlines(), text.splitlines(), "committed/" + path,
                                        "fresh/" + path, lineterm="", n=1)
            pytest.fail("generated/ is stale; run `make generate`:\n" + "\n".join(list(diff)[:60]))


def test_generation_is_the_same_under_any_hash_seed(tmp_path):
    outs = []
    for seed in ("0", "4242"):
        out = tmp_path / seed
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-m", "derive.cli", "generate", "--bands", "1-6", "--out", str(out)],
                       check=True, env=env, cwd=S.ROOT, capture_output=True)
        outs.append({str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()})
    assert outs[0].keys() == outs[1].keys() and outs[0] == outs[1]


def test_every_file_has_a_banner_naming_its_generator():
    for path in sorted(S.GENERATED.rglob("*")):
        if not path.is_file() or "__pycache__" in path.parts:
            continue
        head = "\n".join(path.read_text().splitlines()[:8])
        assert "DO NOT EDIT BY HAND" in head and "Regenerate with: shh generate" in head, path
        assert "Condon-Shortley" in head and "index i = l*(l+1) + m" in head, path


def test_literals_are_typed_and_correctly_rounded():
    k11 = sp.sqrt(3) / (2 * sp.sqrt(sp.pi))
    assert decimal_digits(k11, "double") == "0.48860251190291992"
    assert len(decimal_digits(k11, "double").replace("0.", "", 1)) == 17
    f = nearest_float32(k11)
    exact = mpmath.mpf(sp.N(k11, 40))
    for neighbour in (np.nextafter(f, np.float32(1)), np.nextafter(f, np.float32(0))):
        assert abs(mpmath.mpf(float(f)) - exact) < abs(mpmath.mpf(float(neighbour)) - exact)
    assert np.float32(decimal_digits(k11, "float")) == f
    assert CppPrinter("float").doprint(2 * sp.Symbol("x") ** 3) == "2.0f*x*x*x"
    assert CppPrinter("double").doprint(sp.Rational(3, 2) * sp.Symbol("z")) == "1.5*z"
    assert CppPrinter("double").doprint(1 / sp.Symbol("x")) == "1.0/x"
    assert CppPrinter("float").doprint(sp.sqrt(sp.Symbol("x"))) == "std::sqrt(x)"
    with pytest.raises(ValueError, match="small positive integer powers"):
        CppPrinter("double").doprint(sp.Symbol("x") ** -2)


def test_generated_code_has_no_pow_or_division():
    for path in sorted((S.GENERATED / "cpp").glob("shh_l*.hpp")) + sorted((S.GENERATED / "python" / "shh_kernels").glob("l*.py")):
        comment = "//" if path.suffix == ".hpp" else "#"
        code = "\n".join(l.split(comment)[0] for l in path.read_text().splitlines())
        assert "pow(" not in code and "**" not in code and "/" not in code, path


@pytest.mark.parametrize("bands", [1, 4, 9])
def test_spec_computes_each_Q_once_and_stores_each_output_once(bands):
    spec = build(KernelOptions(bands, "hessian"))
    targets = [st.target.name for st in spec.steps]
    assert len(targets) == len(set(targets))
    q_names = [t for t in targets if t.startswith("Q_")]
    # Q_l^m for 0 <= m < l < bands (Q_m^m is a folded constant)
    assert len(q_names) == bands * (bands - 1) // 2
    for array, size in (("ylm", 1), ("grad", 3), ("hess", 9)):
        idx = sorted(s.index for s in spec.stores if s.array == array)
        assert idx == list(range(size * bands * bands))


def test_only_the_requested_files_are_generated():
    files = render_all(GenerateOptions(bands=(3,), levels=("grad",), backends=("cpp", "glsl"), precisions=("float",)))
    assert sorted(files) == ["cpp/shh.hpp", "cpp/shh_l03.hpp", "glsl/shh_l03.glsl"]
    text = files["cpp/shh_l03.hpp"]
    assert "sh_grad<3, float>" in text and "double" not in text and "sh_hessian<3" not in text
    assert format_bands((1, 2, 3, 4, 8, 10, 11)) == "1-4,8,10-11"


@pytest.mark.parametrize("args, message", [
    (["--bands", "0-3"], "must lie within 1-16"), (["--bands", "17"], "must lie within 1-16"),
    (["--bands", "a"], "not a number"), (["--levels", "jerk"], "jerk not among"),
    (["--backends", "fortran"], "fortran not among"), (["--precision", "half"], "half not among"),
])
def test_generate_rejects_bad_options(args, message):
    r = subprocess.run([sys.executable, "-m", "derive.cli", "generate"] + args, capture_output=True, text=True,
                       cwd=S.ROOT)
    assert r.returncode == 2 and message in r.stderr


def test_generate_refuses_a_file_as_out(tmp_path):
    target = tmp_path / "file"
    target.write_text("keep me")
    r = subprocess.run([sys.executable, "-m", "derive.cli", "generate", "--bands", "1", "--out", str(target)],
                       capture_output=True, text=True, cwd=S.ROOT)
    assert r.returncode != 0 and "not a directory" in r.stderr and target.read_text() == "keep me"
