"""Code emission: the committed generated/ is reproduced byte for byte, under any hash seed;
banners, literals, the structure of the programs, the registries, and the C++ band files
(each adds one degree and stands alone)."""
import difflib
import os
import re
import subprocess
import sys

import mpmath
import numpy as np
import pytest
import sympy as sp

import support as S
from derive.codegen.backends import BACKENDS
from derive.codegen.emit import PROGRAMS, render_all
from derive.codegen.ir import KernelOptions
from derive.codegen.methods import METHODS, build_kernel, build_program
from derive.codegen.options import GenerateOptions, format_bands
from derive.codegen.printers import CppPrinter, decimal_digits, nearest_float32
from derive.conventions import LEVELS, MAX_BANDS, Level, sh_index


def test_committed_generated_code_is_reproduced():
    """Fails with a diff when generated/ is stale: run `make generate` (or `make reproduce`) and commit."""
    fresh = render_all(GenerateOptions(methods=tuple(METHODS)))  # as `make generate` runs it
    on_disk = {str(p.relative_to(S.GENERATED)): p.read_text() for p in S.generated_files()}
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
        subprocess.run([sys.executable, "-m", "derive.cli", "generate", "--bands", "1-4", "--methods",
                        ",".join(METHODS), "--out", str(out)], check=True, env=env, cwd=S.ROOT, capture_output=True)
        outs.append({str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()})
    assert outs[0].keys() == outs[1].keys() and outs[0] == outs[1]
    assert any(p.startswith("cpp/scd/") for p in outs[0]) and "cpp/shh_runtime.hpp" in outs[0]


def test_every_file_has_a_banner_naming_its_generator():
    for path in S.generated_files():
        head = "\n".join(path.read_text().splitlines()[:8])
        assert "DO NOT EDIT BY HAND" in head and "Regenerate with: shh generate" in head, path
        assert "Condon-Shortley" in head and "index i = l*(l+1) + m" in head, path


def test_the_manifest_lists_every_file_with_its_hash():
    import hashlib
    lines = [l for l in (S.GENERATED / "MANIFEST").read_text().splitlines() if l and not l.startswith("#")]
    listed = dict(reversed(l.split("  ", 1)) for l in lines)
    files = {str(p.relative_to(S.GENERATED)) for p in S.generated_files() if p.name != "MANIFEST"}
    assert set(listed) == files
    for path, digest in listed.items():
        assert hashlib.sha256((S.GENERATED / path).read_bytes()).hexdigest() == digest, path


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
    q = sp.Symbol("Q_3_1")
    assert CppPrinter("double", state={q}).doprint(2 * q) == "2.0*r.Q_3_1"  # state lives in r
    with pytest.raises(ValueError, match="small positive integer powers"):
        CppPrinter("double").doprint(sp.Symbol("x") ** -2)


def test_generated_code_has_no_pow_or_division():
    folders = [(S.GENERATED / "cpp" / m.subfolder, "shh_l[0-9][0-9].hpp") for m in METHODS.values() if m.simd] + \
              [(S.GENERATED / "python" / "shh_kernels", "l*.py")]
    paths = [p for folder, pattern in folders for p in sorted(folder.glob(pattern))]
    assert len(paths) == 2 * MAX_BANDS
    for path in paths:
        comment = "//" if path.suffix == ".hpp" else "#"
        code = "\n".join(l.split(comment)[0] for l in path.read_text().splitlines())
        assert "pow(" not in code and "**" not in code and "/" not in code, path


@pytest.mark.parametrize("bands", [1, 4, 9])
def test_a_kernel_computes_each_Q_once_and_stores_each_output_once(bands):
    spec = build_kernel(KernelOptions(bands, Level.HESSIAN), horizon=9)
    targets = [st.target.name for st in spec.steps]
    assert len(targets) == len(set(targets))
    q_names = [t for t in targets if t.startswith("Q_")]
    # Q_l^m for 0 <= m < l < bands (Q_m^m is a folded constant)
    assert len(q_names) == bands * (bands - 1) // 2
    for array, size in (("ylm", 1), ("grad", 3), ("hess", 9)):
        idx = sorted(s.index for s in spec.stores if s.array == array)
        assert idx == list(range(size * bands * bands))


@pytest.mark.parametrize("method", list(PROGRAMS))
def test_blocks_are_cut_by_degree_with_no_dead_code(method):
    """Block l stores exactly the outputs of degree l; each block reads only what earlier blocks
    define (their state) and the program's inputs; no kernel of L bands computes what it does not use."""
    horizon = min(6, PROGRAMS[method].max_bands)
    inputs = {"x", "y", "z"} | {s.name for s in PROGRAMS[method].inputs}
    blocks = build_program(PROGRAMS[method], Level.HESSIAN, True, horizon)
    defined: dict = {}
    for l, block in enumerate(blocks):
        assert {s.index // {"ylm": 1, "grad": 3, "hess": 9}[s.array] for s in block.stores} == \
            set(range(sh_index(l, -l), sh_index(l, l) + 1))
        mine = {st.target for st in block.steps}
        for st in block.steps:
            for sym in st.expr.free_symbols - mine - set(block.constants):
                if sym.name not in inputs:
                    assert defined.get(sym, l) < l, (method, l, sym)
        assert set(block.state_read) == {s for st in block.steps for s in st.expr.free_symbols if s in defined}
        defined.update({t: l for t in mine})
    for bands in range(1, horizon + 1):  # every kernel cut from the program uses all it computes
        kernel = blocks[:bands]
        read = {s for b in kernel for st in b.steps for s in st.expr.free_symbols}
        stored = {s.local for b in kernel for s in b.stores}
        assert all(st.target in read | stored for b in kernel for st in b.steps), (method, bands)


def test_the_top_kernel_of_a_program_is_the_kernel_of_its_own_program():
    """Cutting L = 5 from the program of 9 degrees computes the same values as its own program."""
    xyz = S.random_directions(5, seed=3)
    values = []
    for horizon in (5, 9):
        spec = build_kernel(KernelOptions(5, Level.GRAD), horizon=horizon)
        env = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
        for k, v in spec.constants.items():
            env[k.name] = float(v)
        for st in spec.steps:
            env[st.target.name] = sp.lambdify(sorted(st.expr.free_symbols, key=str), st.expr)(
                *[env[s.name] for s in sorted(st.expr.free_symbols, key=str)]) if st.expr.free_symbols \
                else float(st.expr)
        values.append(np.array([np.broadcast_to(env[s.local.name], (5,)) for s in spec.stores]))
    np.testing.assert_allclose(values[0], values[1], rtol=1e-14, atol=1e-14)


def test_only_the_requested_files_are_generated():
    files = render_all(GenerateOptions(bands=(3,), levels=("grad",), backends=("cpp", "glsl"), precisions=("float",)))
    # C++ composes L = 3 from the band files of degrees 0, 1, 2; GLSL has one file per L
    # the lighting program with them (it runs SSH's degree steps); the grid lookups need the value level
    assert sorted(files) == ["MANIFEST", "cpp/CMakeLists.txt", "cpp/lighting/shh_entries.hpp", "cpp/lighting/shh_l01.hpp",
                             "cpp/lighting/shh_l02.hpp", "cpp/lighting/shh_l03.hpp", "cpp/shh.hpp",
                             "cpp/shhConfig.cmake", "cpp/shh_entries.hpp", "cpp/shh_l01.hpp", "cpp/shh_l02.hpp",
                             "cpp/shh_l03.hpp", "cpp/shh_light_kernels.hpp", "cpp/shh_lighting.hpp",
                             "cpp/shh_runtime.hpp", "glsl/shh_l03.glsl", "glsl/shh_light_l03.glsl"]
    text = files["cpp/shh_l03.hpp"]
    assert "sh_grad<3, float>" in text and "Scalar<double>" not in text and "At<Level::hessian>" not in text
    assert format_bands((1, 2, 3, 4, 8, 10, 11)) == "1-4,8,10-11"


def test_every_backend_renders_only_into_its_own_folder():
    for name, backend in BACKENDS.items():
        files = render_all(GenerateOptions(bands=(2,), backends=(name,), methods=tuple(METHODS)))
        assert {p.split("/")[0] for p in files} == {name, "MANIFEST"}, name
        assert any(p.endswith(backend.extension) for p in files), name


def test_options_name_what_is_wrong():
    with pytest.raises(ValueError, match="backend must be among cpp"):
        GenerateOptions(backends=("fortran",))
    with pytest.raises(ValueError, match="method must be among ssh"):
        GenerateOptions(methods=("magic",))
    with pytest.raises(ValueError, match="level must be one of value, grad, hessian, got 'jerk'"):
        GenerateOptions(levels=("jerk",))
    with pytest.raises(ValueError, match="bands must be an integer in 1..16, got 17"):
        GenerateOptions(bands=(4, 17))
    with pytest.raises(ValueError, match="precision must be among float, double, got half"):
        GenerateOptions(precisions=("half",))


@pytest.mark.parametrize("args, message", [
    (["--bands", "0-3"], "must lie within 1-16"), (["--bands", "17"], "must lie within 1-16"),
    (["--bands", "a"], "not a number"), (["--levels", "jerk"], "jerk not among"),
    (["--backends", "fortran"], "fortran not among"), (["--precision", "half"], "half not among"),
    (["--methods", "magic"], "magic not among"),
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


# --- the C++ band files --------------------------------------------------------------

_BLOCK = re.compile(r"void degree\(shh::detail::Degree<(\d+)>")
_STORE = re.compile(r"out\.[ygh]\((\d+),")


@pytest.mark.parametrize("method", list(PROGRAMS))
def test_band_files_do_not_restate_lower_bands(method):
    """shh_lNN.hpp defines the blocks of degree NN-1 only and stores only that degree's outputs."""
    folder = S.GENERATED / "cpp" / PROGRAMS[method].subfolder
    paths = sorted(folder.glob("shh_l[0-9][0-9].hpp"))
    assert len(paths) == PROGRAMS[method].max_bands
    for path in paths:
        degree = int(path.stem[-2:]) - 1
        text = path.read_text()
        assert set(map(int, _BLOCK.findall(text))) == {degree}, path
        stored = set(map(int, _STORE.findall(text)))
        assert stored == set(range(sh_index(degree, -degree), sh_index(degree, degree) + 1)), path
        include = re.findall(r'^#include "(.*)"$', text, re.M)
        assert include == (["shh_entries.hpp"] if degree == 0 else [f"shh_l{degree:02d}.hpp"]), path


USE = """
{include}
int main() {{
    double ylm[{n}], grad[3 * {n}], hess[9 * {n}];
    {ns}::sh_hessian<{L}, double>(0.0, 0.6, 0.8, ylm, grad, hess);
    return 0;
}}
"""


@pytest.mark.parametrize("method, bands", [("ssh", 1), ("ssh", 4), ("ssh", 16), ("scd", 5), ("closed_form", 3)])
def test_each_band_file_stands_alone(tmp_path, method, bands):
    m = METHODS[method]
    src = tmp_path / "use.cpp"
    src.write_text(USE.format(include=f'#include "{m.subfolder + "/" if m.subfolder else ""}shh_l{bands:02d}.hpp"',
                              n=bands * bands, ns=m.cpp_namespace, L=bands))
    r = subprocess.run(["g++"] + S.CXXFLAGS + ["-fsyntax-only", f"-I{S.GENERATED / 'cpp'}", str(src)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_shh_max_bands_selects_the_bands_included(tmp_path):
    src = tmp_path / "use.cpp"
    ok = "#define SHH_MAX_BANDS 4\n#include \"shh.hpp\"\n#include \"shh_scd.hpp\"\n"
    src.write_text(USE.format(include=ok, n=16, ns="shh", L=4))
    flags = S.CXXFLAGS + ["-fsyntax-only", f"-I{S.GENERATED / 'cpp'}", str(src)]
    assert subprocess.run(["g++", *flags], capture_output=True, text=True).returncode == 0
    src.write_text(USE.format(include=ok, n=25, ns="shh", L=5))  # L = 5 was left out
    r = subprocess.run(["g++", *flags], capture_output=True, text=True)
    assert r.returncode != 0 and "no sh_hessian kernel was generated" in r.stderr and "SHH_MAX_BANDS" in r.stderr
    # the default of one umbrella header does not leak into the next one
    src.write_text(USE.format(include="#include \"shh_closed_form.hpp\"\n#include \"shh.hpp\"\n", n=256, ns="shh", L=16))
    assert subprocess.run(["g++", *flags], capture_output=True, text=True).returncode == 0
    src.write_text(USE.format(include="#define SHH_MAX_BANDS 0\n#include \"shh.hpp\"\n", n=1, ns="shh", L=1))
    r = subprocess.run(["g++", *flags], capture_output=True, text=True)
    assert r.returncode != 0 and "SHH_MAX_BANDS must be an integer from 1 to 16" in r.stderr
