"""The compile cache of every build in shh (templates/python/compile_cache.py, which ``shh generate``
also copies into the runtime as ``shh_kernels/_compile_cache.py``: one source, so the runtime never
imports the generator and the two never differ)."""
from .templates.python.compile_cache import (  # noqa: F401
    KIND_FLAGS, SUFFIX, CompileError, Compiler, build, compiler, default_cache_dir, stored,
)
