"""derive.compile_cache: a binary is reused exactly when the compiler, the flags, the sources and
every header they include are unchanged, and concurrent builds all end with a working binary."""
import ctypes
import shutil
import subprocess
import threading

import pytest

from derive import compile_cache as C

pytestmark = pytest.mark.skipif(shutil.which("g++") is None, reason="g++ not installed")

PROGRAM = '#include "answer.h"\n#include <cstdio>\nint main() { std::printf("%d %d\\n", ANSWER, SCALE); }\n'


def wrapper(tmp_path, name="cxx", version=None):
    """A compiler that runs g++, counts the compiles (calls with -o) and may claim another version."""
    script = tmp_path / name
    claim = f'if [ "$1" = --version ]; then echo "{version}"; exit 0; fi\n' if version else ""
    script.write_text(f'#!/bin/sh\n{claim}case " $* " in *" -o "*) echo >> "$0.count";; esac\nexec g++ "$@"\n')
    script.chmod(0o755)
    return script


def compiles(script) -> int:
    count = script.with_name(script.name + ".count")
    return len(count.read_text().splitlines()) if count.exists() else 0


@pytest.fixture
def program(tmp_path):
    """main.cpp including answer.h from a folder with a space in its name (make-rule escaping)."""
    inc = tmp_path / "inc dir"
    inc.mkdir()
    (inc / "answer.h").write_text("#define ANSWER 42\n")
    (tmp_path / "main.cpp").write_text(PROGRAM)
    return tmp_path / "main.cpp", inc / "answer.h", [f"-I{inc}", "-DSCALE=1"]


def output(exe) -> str:
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout


def test_identical_inputs_reuse_the_binary(tmp_path, program):
    src, _, flags = program
    cxx = wrapper(tmp_path)
    exe = C.build([src], flags, cache_dir=tmp_path / "cache", cxx=str(cxx))
    mtime = exe.stat().st_mtime_ns
    assert C.build([src], flags, cache_dir=tmp_path / "cache", cxx=str(cxx)) == exe
    assert compiles(cxx) == 1 and exe.stat().st_mtime_ns == mtime
    assert exe.name.startswith("main-") and output(exe) == "42 1\n"


def test_a_changed_flag_source_or_header_rebuilds(tmp_path, program):
    src, header, flags = program
    cxx = wrapper(tmp_path)
    build = lambda f=flags: C.build([src], f, cache_dir=tmp_path / "cache", cxx=str(cxx))
    first = build()
    other_flag = build(flags[:1] + ["-DSCALE=2"])
    assert output(other_flag) == "42 2\n"
    header.write_text("#define ANSWER 43\n")
    other_header = build()
    assert output(other_header) == "43 1\n"
    src.write_text(PROGRAM.replace("main() {", "main() { std::puts(\"hi\");"))
    other_source = build()
    assert output(other_source) == "hi\n43 1\n"
    assert len({first, other_flag, other_header, other_source}) == 4 and compiles(cxx) == 4
    src.write_text(PROGRAM)
    header.write_text("#define ANSWER 42\n")
    assert build() == first and compiles(cxx) == 4  # the key is the content, not the mtime


def test_a_different_compiler_rebuilds(tmp_path, program):
    src, _, flags = program
    build = lambda cxx: C.build([src], flags, cache_dir=tmp_path / "cache", cxx=str(cxx))
    plain = build("g++")
    cxx = wrapper(tmp_path, version="fake-g++ 1.0")
    v1 = build(cxx)
    cxx = wrapper(tmp_path, version="fake-g++ 2.0")  # same path, an upgraded compiler
    v2 = build(cxx)
    assert len({plain, v1, v2}) == 3 and compiles(cxx) == 2
    assert C.compiler(str(cxx)).version == "fake-g++ 2.0\n"


def test_a_failing_compile_raises_with_the_compilers_message(tmp_path):
    bad = tmp_path / "bad.cpp"
    bad.write_text("int main() { return undeclared_name; }\n")
    with pytest.raises(C.CompileError, match="undeclared_name") as err:
        C.build([bad], ["-O1"], cache_dir=tmp_path / "cache")
    assert isinstance(err.value, RuntimeError) and f"-O1 {bad} -o" in str(err.value)
    assert not any((tmp_path / "cache").iterdir())  # no temporary left behind
    bad.write_text('#include "missing.h"\n')
    with pytest.raises(C.CompileError, match="missing.h"):
        C.build([bad], cache_dir=tmp_path / "cache")
    with pytest.raises(C.CompileError, match="not found"):
        C.build([bad], cache_dir=tmp_path / "cache", cxx=str(tmp_path / "no-such-compiler"))


def test_concurrent_builds_all_return_a_working_binary(tmp_path, program):
    src, _, flags = program
    barrier, results = threading.Barrier(6), []

    def one():
        barrier.wait()
        results.append(C.build([src], flags, cache_dir=tmp_path / "cache"))

    threads = [threading.Thread(target=one) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 6 and len(set(results)) == 1 and output(results[0]) == "42 1\n"
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [results[0].name]


def test_a_shared_library_loads(tmp_path):
    src = tmp_path / "lib.cpp"
    src.write_text('extern "C" int twice(int x) { return 2 * x; }\n')
    lib = C.build([src], ["-O2"], kind="shared", cache_dir=tmp_path, name="twice")
    assert lib.name.startswith("twice-") and lib.suffix == ".so"
    assert ctypes.CDLL(str(lib)).twice(21) == 42


def test_the_default_cache_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("SHH_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert C.default_cache_dir() == tmp_path / ".cache" / "shh"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert C.default_cache_dir() == tmp_path / "xdg" / "shh"
    monkeypatch.setenv("SHH_CACHE_DIR", str(tmp_path / "shh"))
    assert C.default_cache_dir() == tmp_path / "shh"
