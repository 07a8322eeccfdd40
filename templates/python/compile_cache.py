# shh_kernels._compile_cache: the compile cache of every build in shh (one source: derive.compile_cache imports this file).
"""One compile cache for every build in shh: benchmark drivers, the machine probe, test harnesses
(and, through ``stored``, the tests' shader compiles), and the runtime's kernels compiled on first
use.  A plain source file: ``shh generate`` copies it into the runtime as
``shh_kernels/_compile_cache.py`` (so that shh_kernels imports nothing from the generator), and
the generator's ``derive.compile_cache`` is this file, imported from its templates.

``build(sources, flags)`` compiles into ``<cache_dir>/<name>-<key>[.so]`` and returns that path;
when the file already exists it only returns it.  The key is a SHA-256 of everything that can
change the binary:

- the compiler: its resolved path and its full ``--version`` text, so an upgraded or different
  compiler never reuses a stale binary;
- the driver's expansion of the flags (``cxx -### -E``), which spells out what ``-march=native``
  means on this host, so a cache folder shared between machines never hands one a binary built
  for another CPU;
- the kind (executable or shared library) and the command line: every flag in order (include
  folders and ``-D`` macros too), the source paths, the link flags;
- the bytes of every file the preprocessor reads: the sources and every header they include,
  listed by the compiler itself (``-M``, with the same flags, so include paths and macros match).
  Nobody lists headers by hand, so none can be forgotten.

Link inputs (``-l`` libraries) enter the key by their flags only, not their bytes.  Each build
writes a uniquely named temporary file and renames it into place (``os.replace``), under a
per-file lock (``flock``), so processes asking for the same thing at once build it once and each
end with a complete binary.  A failed compile raises
``CompileError`` with the command line and the tail of the compiler's messages.

The default cache folder is ``$SHH_CACHE_DIR``, else ``$XDG_CACHE_HOME/shh``, else ``~/.cache/shh``.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import pathlib
import re
import shlex
import shutil
import subprocess
import uuid
from typing import NamedTuple

KIND_FLAGS = {"exe": (), "shared": ("-shared", "-fPIC")}
SUFFIX = {"exe": "", "shared": ".so"}


class CompileError(RuntimeError):
    """A compiler command failed; the message holds the command and the tail of its stderr."""


class Compiler(NamedTuple):
    command: str  # what to run (found on PATH; a ccache symlink stays a ccache symlink)
    path: str     # the same with symlinks followed: part of the key
    version: str  # the full `--version` text: part of the key


def default_cache_dir() -> pathlib.Path:
    if os.environ.get("SHH_CACHE_DIR"):
        return pathlib.Path(os.environ["SHH_CACHE_DIR"])
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (pathlib.Path(xdg) if xdg else pathlib.Path.home() / ".cache") / "shh"


def _run(cmd, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kwargs)
    if proc.returncode != 0:
        raise CompileError(f"{shlex.join(cmd)}\nfailed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return proc


def compiler(cxx: str | None = None) -> Compiler:
    """The compiler ``cxx`` (default ``$CXX``, else ``g++``) by resolved path and version text."""
    cxx = cxx or os.environ.get("CXX") or "g++"
    found = shutil.which(cxx)
    if found is None:
        raise CompileError(f"C++ compiler {cxx!r} not found")
    return Compiler(found, os.path.realpath(found), _run([found, "--version"]).stdout)


def _dependencies(make_rule: str) -> list[str]:
    """The prerequisites in a make rule written by ``-M`` (targets end in ':', '\\ ' escapes a space)."""
    words = re.split(r"(?<!\\)\s+", make_rule.replace("\\\n", " "))
    return list(dict.fromkeys(w.replace("\\ ", " ") for w in words if w and not w.endswith(":")))


def _key(cc: Compiler, kind: str, flags: list[str], sources: list[str], ldflags: list[str]) -> str:
    """The cache key described in the module docstring."""
    h = hashlib.sha256()
    for part in (cc.path, cc.version, kind, *flags, "--", *sources, "--", *ldflags):
        h.update(part.encode() + b"\0")
    h.update(_run([cc.command, *flags, "-###", "-E", "-x", "c++", "-"], stdin=subprocess.DEVNULL).stderr.encode())
    for dep in _dependencies(_run([cc.command, *flags, "-M", *sources]).stdout):
        h.update(dep.encode() + b"\0" + hashlib.sha256(pathlib.Path(dep).read_bytes()).digest())
    return h.hexdigest()[:16]


def build(sources, flags=(), *, kind: str = "exe", ldflags=(), cache_dir=None, name: str | None = None,
          cxx: str | None = None) -> pathlib.Path:
    """Compile ``sources`` with ``flags`` (then ``ldflags``, after the sources) into an executable
    (``kind="exe"``) or a shared library (``kind="shared"``, adds -shared -fPIC); cached by content.
    ``name`` (default: the first source's stem) starts the file name."""
    sources = [str(s) for s in ([sources] if isinstance(sources, (str, os.PathLike)) else sources)]
    flags = [*map(str, flags), *KIND_FLAGS[kind]]
    ldflags = [str(f) for f in ldflags]
    cc = compiler(cxx)
    return stored(f"{name or pathlib.Path(sources[0]).stem}-{_key(cc, kind, flags, sources, ldflags)}{SUFFIX[kind]}",
                  lambda tmp: _run([cc.command, *flags, *sources, *ldflags, "-o", str(tmp)]), cache_dir)


def stored(file_name: str, produce, cache_dir=None) -> pathlib.Path:
    """``cache_dir/file_name``, made by ``produce(temporary path)`` if it is not there yet, then
    renamed into place: the store every build of this module (and the tests' shader compiles)
    goes through.  ``file_name`` carries the content key."""
    cache_dir = pathlib.Path(cache_dir) if cache_dir is not None else default_cache_dir()
    out = cache_dir / file_name
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    # one producer at a time per file across processes (test workers building the same kernels):
    # the others wait on the lock and then find the file
    # (the lock file goes once the file is in place: who waited on it then finds the file)
    lock_path = out.with_name(f".{out.name}.lock")
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if out.exists():
            return out
        tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex}.tmp")
        try:
            produce(tmp)
            os.replace(tmp, out)
        finally:
            tmp.unlink(missing_ok=True)
            lock_path.unlink(missing_ok=True)
    return out
