"""The compiled part of shh: the extension ``shh_native``, built with pybind11 from the generated
C++ (generated/native: bindings and one kernel file per band count; generated/cpp: the kernels'
headers).  Everything else about the package is declared in pyproject.toml.

* Bands in generated/native/install_sources.txt (L <= 8) are compiled here, one file per band
  count, on every core (``SHH_BUILD_JOBS`` sets the number of jobs); the others are compiled on
  first use (shh_kernels.native).
* ``SHH_NATIVE_FLAGS`` (default ``-O3 -march=native``) are the kernels' flags: a build from source
  is for the machine that builds it.
* The extension is optional: without a working C++ compiler the install goes on, and
  shh_kernels warns and runs its NumPy kernels.
"""
import os
import pathlib
import shlex

from pybind11.setup_helpers import ParallelCompile, Pybind11Extension, build_ext
from setuptools import setup

NATIVE = pathlib.Path("generated/native")
ParallelCompile("SHH_BUILD_JOBS", default=0).install()
kernels = [str(NATIVE / line.strip()) for line in (NATIVE / "install_sources.txt").read_text().splitlines()
           if line.strip() and not line.startswith("#")]
setup(
    ext_modules=[Pybind11Extension(
        "shh_native", [str(NATIVE / "shh_native.cpp"), *kernels],
        include_dirs=[str(NATIVE), "generated/cpp"], cxx_std=17, optional=True,
        # the headers they include: a changed kernel or builder header rebuilds the extension
        depends=sorted(str(p) for p in pathlib.Path("generated/cpp").rglob("*.hpp")) + [str(NATIVE / "shh_native_abi.h")],
        extra_compile_args=shlex.split(os.environ.get("SHH_NATIVE_FLAGS", "-O3 -march=native")))],
    cmdclass={"build_ext": build_ext},
)
