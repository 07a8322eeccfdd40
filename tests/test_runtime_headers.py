"""The hand-written C++ runtime (templates/cpp/runtime/: the grid builder's steps, the lookup, the
thread helper, the lighting runtime) compiles in place, each header alone in a translation unit
(``#include "<header>"`` and nothing else), warning-clean under -Wall -Wextra -Werror; the generated
policy header it includes (shh_grid_enums.hpp) and the SH kernels come from generated/cpp.  Every
runtime header is copied into generated/cpp by a rule of shh generate."""
from __future__ import annotations

import concurrent.futures
import shutil
import subprocess

import pytest

import support as S
from derive.codegen.emit import shared_rules
from derive.codegen.lighting import LIGHTING

RUNTIME = S.ROOT / "templates" / "cpp" / "runtime"
HEADERS = sorted(p.name for p in RUNTIME.glob("*.hpp"))
FLAGS = ["-std=c++17", "-Wall", "-Wextra", "-Werror", "-fsyntax-only", "-DSHH_MAX_BANDS=2",
         f"-I{RUNTIME}", f"-I{S.GENERATED / 'cpp'}"]

compiler = shutil.which("g++")
pytestmark = pytest.mark.skipif(compiler is None, reason="no g++")


def _compile_alone(header: str) -> subprocess.CompletedProcess:
    return subprocess.run([compiler, *FLAGS, "-x", "c++", "-"], input=f'#include "{header}"\n', text=True,
                          capture_output=True)


def test_every_runtime_header_compiles_alone_without_warnings():
    assert {"shh_grid.hpp", "shh_grid_lookup.hpp", "shh_threads.hpp", "shh_grid_settings.hpp"} <= set(HEADERS)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        results = dict(zip(HEADERS, pool.map(_compile_alone, HEADERS)))
    failed = {h: r.stderr[-2000:] for h, r in results.items() if r.returncode != 0 or r.stderr}
    assert not failed, failed


def test_a_header_that_does_not_compile_fails():
    """The check itself: a header with a warning is caught (an unused variable under -Werror)."""
    bad = subprocess.run([compiler, *FLAGS, "-x", "c++", "-"], input="inline void f() { int unused = 0; }\n",
                         text=True, capture_output=True)
    assert bad.returncode != 0 and "unused" in bad.stderr


def test_every_runtime_header_is_copied_into_generated():
    copied = {rule.template for rule in shared_rules("cpp") if rule.copy}
    copied |= {rule.template for rules in LIGHTING.files["cpp"] for rule in rules if rule.copy}
    assert {f"cpp/runtime/{h}" for h in HEADERS} == copied
