"""The CMake package of the generated C++ (target shh::shh): the README's C++ example builds with
CMake through add_subdirectory, through find_package on the installed headers, and through
find_package on the generated folder in place."""
import re
import shutil
import subprocess

import pytest

import support as S

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")

README_EXAMPLE = re.findall(r"```cpp\n(.*?)```", (S.ROOT / "README.md").read_text(), re.S)[0]

PROJECT = """cmake_minimum_required(VERSION 3.15)
project(readme_example LANGUAGES CXX)
{use}
add_executable(example example.cpp)
target_link_libraries(example PRIVATE shh::shh)
"""


def cmake(*args, cwd):
    r = subprocess.run(["cmake", *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert r.returncode == 0, f"cmake {' '.join(map(str, args))}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def build_and_run(project, tmp_path, use, *configure):
    project.mkdir()
    (project / "CMakeLists.txt").write_text(PROJECT.format(use=use))
    (project / "example.cpp").write_text(README_EXAMPLE)
    build = tmp_path / (project.name + "-build")
    cmake("-S", project, "-B", build, "-DCMAKE_BUILD_TYPE=Release", *configure, cwd=tmp_path)
    cmake("--build", build, cwd=tmp_path)
    out = subprocess.run([str(build / "example")], capture_output=True, text=True, check=True).stdout
    assert out.startswith("Y_2^1 = ")
    return out


def test_add_subdirectory(tmp_path):
    build_and_run(tmp_path / "sub", tmp_path, f'add_subdirectory("{S.GENERATED / "cpp"}" shh)')


def test_find_package_after_install(tmp_path):
    prefix = tmp_path / "prefix"
    cmake("-S", S.GENERATED / "cpp", "-B", tmp_path / "shh-build", cwd=tmp_path)
    cmake("--install", tmp_path / "shh-build", "--prefix", prefix, cwd=tmp_path)
    assert (prefix / "include" / "shh" / "shh.hpp").is_file() and (prefix / "include" / "shh" / "scd" / "shh_l16.hpp").is_file()
    build_and_run(tmp_path / "installed", tmp_path, "find_package(shh CONFIG REQUIRED)", f"-DCMAKE_PREFIX_PATH={prefix}")


def test_find_package_in_place(tmp_path):
    build_and_run(tmp_path / "in_place", tmp_path, "find_package(shh CONFIG REQUIRED)", f"-Dshh_DIR={S.GENERATED / 'cpp'}")
