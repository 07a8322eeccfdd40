"""The compiled part of shh: the extension ``shh_native`` (pybind11, generated/native/shh_native.cpp:
the binding, which checks the arrays and runs the kernels) and the kernels it loads, one shared
library per band count (beyond L = 8 one per level, and one for the lighting), compiled from
generated/native/kernels_lNN.cpp and the generated/cpp headers into shh_kernels/kernels/
(shh_kernels/_native_build.py says which libraries and which flags).  Everything else about the
package is declared in pyproject.toml.

* Every band count present (1-16) and every level is compiled here, so no compiler is needed at
  run time.  The libraries go through the compile cache (``$SHH_CACHE_DIR``, else
  ``~/.cache/shh``), keyed on the compiler, the flags and the bytes of every source and header, so
  a second build (a reinstall, ``pip wheel`` after ``pip install -e .``) compiles only what changed.
* ``SHH_BUILD_JOBS`` sets the number of parallel compiles (default: every core);
  ``SHH_NATIVE_FLAGS`` (default ``-O3 -march=native``) the kernels' flags: a build from source is
  for the machine that builds it.
* The extension carries the XLA FFI handlers of shh_kernels.jax where jaxlib's FFI headers are
  found (jaxlib is a build requirement, pyproject.toml).
* The extension is optional: without a working C++ compiler the install goes on, and
  shh_kernels warns and runs its NumPy kernels.
"""
import concurrent.futures
import importlib.util
import os
import pathlib
import shutil
import sys
import sysconfig

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup

NATIVE = pathlib.Path("generated/native")
RUNTIME = pathlib.Path("generated/python/shh_kernels")


def _load(name, path):
    """A plain module of the runtime, by path (importing shh_kernels would need NumPy)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


compile_cache = _load("shh_compile_cache", RUNTIME / "_compile_cache.py")
native_build = _load("shh_native_build", RUNTIME / "_native_build.py")


class build_with_kernels(build_ext):
    """build_ext: the binding, and beside it every kernel library into shh_kernels/kernels/ (next to
    the package's modules: the source folder for an editable install, the wheel's build folder
    otherwise).  Both go through the compile cache."""

    def run(self):
        try:
            compile_cache.compiler()
            self.have_compiler = True
        except compile_cache.CompileError as error:
            self.have_compiler = False
            print(f"shh: not compiling the extension or the kernel libraries ({error}): the NumPy kernels "
                  f"run instead", file=sys.stderr)
        for extension in self.extensions:   # optional only without a compiler: a compile error must not
            extension.optional = not self.have_compiler   # leave a stale or missing extension behind silently
        if not self.have_compiler:
            return super().run()
        if self.inplace:
            target = pathlib.Path(self.get_finalized_command("build_py").get_package_dir("shh_kernels"))
        else:
            target = pathlib.Path(self.build_lib, "shh_kernels")
        target = target / "kernels"
        parts = native_build.checkout_parts(str(NATIVE))
        bands = sorted({part.bands for part in parts})
        target.mkdir(parents=True, exist_ok=True)
        for stale in set(target.glob("*.so")) - {target / f"{part.name}.so" for part in parts}:
            stale.unlink()      # a library of an older layout: never loaded, and it must not ship
        jobs = int(os.environ.get("SHH_BUILD_JOBS") or 0) or os.cpu_count() or 1
        print(f"shh: compiling {len(parts)} kernel libraries of L = {bands[0]}..{bands[-1]} on {jobs} jobs "
              f"(cached in {compile_cache.default_cache_dir()})", file=sys.stderr)

        def build(part):
            path = native_build.compile_library(compile_cache, part, str(NATIVE), "generated/cpp")
            shutil.copyfile(path, target / f"{part.name}.so")
            return part

        # the libraries start first (the longest first), the binding compiles beside them
        with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
            futures = [pool.submit(build, part) for part in parts]
            super().run()
            for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
                print(f"shh: [{done}/{len(parts)}] {future.result().name}", file=sys.stderr)

    def build_extension(self, ext):
        """The binding through the compile cache as well: a second build from the same checkout and
        build environment (tests/test_wheel.py's pip wheel after the editable install) reuses it."""
        if not self.have_compiler:
            return super().build_extension(ext)
        python = sorted({sysconfig.get_paths()["include"], sysconfig.get_paths()["platinclude"]})
        flags = ["-std=c++17", *native_build.kernel_flags(), "-fvisibility=hidden", "-DNDEBUG",
                 *(f"-D{name}={value}" for name, value in ext.define_macros),
                 *(f"-I{folder}" for folder in [*ext.include_dirs, *python])]
        path = compile_cache.build(ext.sources, flags, kind="shared", name="shh_native_binding")
        out = pathlib.Path(self.get_ext_fullpath(ext.name))
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, out)


def jax_ffi_include():
    """jaxlib's include folder (the XLA FFI headers), found without importing jax; None without jaxlib."""
    spec = importlib.util.find_spec("jaxlib")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        if pathlib.Path(folder, "include", "xla", "ffi", "api", "ffi.h").is_file():
            return str(pathlib.Path(folder, "include"))
    return None


JAX_INCLUDE = jax_ffi_include()
if JAX_INCLUDE is None:
    print("shh: jaxlib's XLA FFI headers not found: shh_native is built without the handlers of shh_kernels.jax",
          file=sys.stderr)

setup(
    ext_modules=[Pybind11Extension(
        "shh_native", [str(NATIVE / "shh_native.cpp")],
        include_dirs=[str(NATIVE), "generated/cpp"] + ([JAX_INCLUDE] if JAX_INCLUDE else []), cxx_std=17, optional=True,
        define_macros=[("SHH_NATIVE_JAX", "1")] if JAX_INCLUDE else [],
        depends=[str(NATIVE / "shh_native_abi.h"), "generated/cpp/shh_threads.hpp"],
        extra_compile_args=native_build.kernel_flags())],   # (as build_extension compiles it)
    cmdclass={"build_ext": build_with_kernels},
)
