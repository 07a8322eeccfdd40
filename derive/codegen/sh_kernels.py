"""The SH kernels' files besides their band files (``derive.codegen.backends``): per method, the C++
entry points and umbrella header and the NumPy subpackage; once per generation, the C++ runtime,
the SSH kernels' products (``shh_products.hpp``: vjp, jvp, hvp), the GLM overloads and the CMake
package, and the compiled extension's sources (native/) with the runtime's Python modules (native
loader, compile cache, torch and JAX operators).

Rules per backend: ``BAND_FILES`` (rendered beside the backend's own band file), ``METHOD_FILES``
and ``SHARED_FILES``.  ``emit`` composes them with the other products' rules."""
from __future__ import annotations

from ..conventions import MAX_BANDS, Level
from .files import FileRule


def _glm_wanted(options, method) -> bool:
    return Level.HESSIAN in options.levels and "float" in options.precisions


def native_wanted(options, method) -> bool:
    """The native extension's sources: for the SSH kernels, when their C++ headers are emitted too."""
    return "cpp" in options.backends and "ssh" in options.methods and (method is None or method.name == "ssh")


def _threads_wanted(options, method) -> bool:
    """shh_threads.hpp: wherever one of its users is: the binding (the Python backend's native sources),
    or the grid lookup and builder (C++ SSH with the value kernel they shade with)."""
    if not native_wanted(options, method):
        return False
    return "python" in options.backends or (Level.VALUE in options.levels and bool(options.bands_for("ssh", "cpp")))


def _products_wanted(options, method) -> bool:
    """shh_products.hpp (vector-Jacobian, Jacobian-vector and Hessian-vector products): it runs the SSH
    kernels at every level (sh_hvp the Hessians, sh_jvp's values the value kernel), so wherever their
    C++ headers are emitted with all three levels."""
    return "cpp" in options.backends and "ssh" in options.methods and bool(options.bands_for("ssh", "cpp")) \
        and all(level in options.levels for level in (Level.VALUE, Level.GRAD, Level.HESSIAN))


def _native_context(options) -> dict:
    built = options.bands_for("ssh", "cpp") if "ssh" in options.methods else ()
    # pip install compiles every band count generated (setup.py, shh_kernels._native_build)
    return dict(install_bands=list(built) or [1], max_bands=MAX_BANDS,
                native_built=native_wanted(options, None))


BAND_FILES = {
    "python": (FileRule("native/kernels_{tag}.cpp", "native/kernels.cpp.jinja", when=native_wanted),),
}

METHOD_FILES = {
    "cpp": (FileRule("cpp/{sub}shh_entries.hpp", "cpp/entries.hpp.jinja"),
            FileRule("cpp/{method.cpp_header}", "cpp/umbrella.hpp.jinja")),
    "python": (FileRule("python/shh_kernels/{sub}__init__.py", "python/__init__.py.jinja"),),
}

SHARED_FILES = {
    "cpp": (FileRule("cpp/shh_runtime.hpp", "cpp/runtime/shh_runtime.hpp", copy=True),
            FileRule("cpp/shh_glm.hpp", "cpp/glm.hpp.jinja", when=_glm_wanted),
            FileRule("cpp/CMakeLists.txt", "cpp/CMakeLists.txt.jinja"),
            FileRule("cpp/shhConfig.cmake", "cpp/shhConfig.cmake.jinja"),
            # the one thread helper of the binding, the grid builder and the lookup
            FileRule("cpp/shh_threads.hpp", "cpp/runtime/shh_threads.hpp", when=_threads_wanted, copy=True),
            FileRule("cpp/shh_products.hpp", "cpp/runtime/shh_products.hpp", when=_products_wanted, copy=True)),
    "python": (FileRule("native/shh_native_abi.h", "native/abi.h.jinja", when=native_wanted),
               FileRule("native/shh_native.cpp", "native/module.cpp.jinja", when=native_wanted,
                        context=_native_context),
               FileRule("python/shh_kernels/native.py", "python/native.py.jinja", context=_native_context),
               FileRule("python/shh_kernels/_compile_cache.py", "python/compile_cache.py", copy=True),
               FileRule("python/shh_kernels/_native_build.py", "python/native_build.py", copy=True),
               FileRule("python/shh_kernels/torch.py", "python/torch_ops.py", copy=True),
               FileRule("python/shh_kernels/jax.py", "python/jax_ops.py", copy=True)),
}
