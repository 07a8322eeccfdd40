"""Executing HLSL compute shaders in the tests, without a GPU.

HLSL becomes SPIR-V through glslang's HLSL front end (``glslangValidator -D``); the SPIR-V runs
as a Vulkan compute shader through ``tests/vulkan/compute.cpp`` on the first Vulkan device, which
on the test machine is Mesa's lavapipe (llvmpipe on the CPU).  SHH_VULKAN_DEVICE (a substring of
the device name) picks another one.

The shader's interface, which the runner fills (see the top of compute.cpp):

    [[vk::push_constant]] cbuffer Params { uint count; };
    [[vk::binding(0)]] StructuredBuffer<double> first_input;     // inputs at 0 .. n-1
    [[vk::binding(n)]] RWStructuredBuffer<double> result;        // the output last
    [numthreads(LOCAL_SIZE, 1, 1)] void entry(uint3 id : SV_DispatchThreadID) { if (id.x >= count) return; ... }
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import pathlib
import subprocess
import tempfile

import numpy as np

import support as S
from derive import compile_cache

RUNNER_SOURCE = S.ROOT / "tests" / "vulkan" / "compute.cpp"
# -D: HLSL input; -V: SPIR-V for Vulkan; -S comp: compute stage (the file name says nothing).
GLSLANG_FLAGS = ("-D", "-V", "-S", "comp")


class HlslError(RuntimeError):
    """glslang rejected an HLSL source; the message is glslang's."""


@functools.lru_cache(maxsize=None)
def _glslang_version() -> str:
    return subprocess.run(["glslangValidator", "--version"], capture_output=True, text=True, check=True).stdout


def compile_hlsl(source: str, entry: str, flags=()) -> pathlib.Path:
    """SPIR-V for the compute shader ``entry`` of an HLSL source, through the compile cache
    (``derive.compile_cache.stored``), keyed on the source, every flag and glslang's version."""
    cmd = ["glslangValidator", *GLSLANG_FLAGS, "-e", entry, *flags]
    key = hashlib.sha256("\0".join([source, *cmd, _glslang_version()]).encode()).hexdigest()[:16]
    folder = S.BUILD / "hlsl"

    def produce(tmp):
        # the source stays next to the SPIR-V, for reading glslang's line numbers
        src = compile_cache.stored(f"{entry}-{key}.hlsl", lambda t: t.write_text(source), folder)
        r = subprocess.run(cmd + [str(src), "-o", str(tmp)], capture_output=True, text=True)
        if r.returncode != 0:
            # glslang writes its diagnostics to stdout, after a line naming the file
            raise HlslError(f"glslangValidator failed on {src}:\n{r.stdout}{r.stderr}")

    return compile_cache.stored(f"{entry}-{key}.spv", produce, folder)


@functools.lru_cache(maxsize=None)
def build_runner() -> pathlib.Path:
    """The runner, compiled once per source, headers, compiler and flags (``derive.compile_cache``;
    once per process, as working out the cache key runs the compiler twice)."""
    return compile_cache.build([RUNNER_SOURCE], S.CXXFLAGS, ldflags=["-lvulkan"], cache_dir=S.BUILD,
                               name="vulkan-compute")


@dataclasses.dataclass
class Dispatch:
    """What one run returned: the output buffer, the device that ran it, and where the time went.

    lavapipe compiles the shader at its first dispatch, not in vkCreateComputePipelines, so there
    ``dispatch_ms`` holds the compilation too, unless Mesa's on-disk shader cache already has it
    (``MESA_SHADER_CACHE_DISABLE=true`` turns the cache off, for timing)."""
    output: bytes
    device: str
    devices: list[str]
    pipeline_ms: float
    dispatch_ms: float

    def view(self, dtype) -> np.ndarray:
        return np.frombuffer(self.output, dtype=dtype)


def run(spirv: pathlib.Path, entry: str, inputs: list[np.ndarray], out_nbytes: int, count: int,
        local_size: int, device: str | None = None, timeout: float = 600) -> Dispatch:
    """Dispatch ceil(count / local_size) groups of ``entry``; inputs at bindings 0.., the output last.

    The output buffer starts as 0xFF bytes (NaN in float and double), so an unwritten entry shows."""
    with tempfile.TemporaryDirectory(prefix="shh-vulkan-") as tmp:
        tmp = pathlib.Path(tmp)
        paths = []
        for k, array in enumerate(inputs):
            paths.append(tmp / f"in{k}.bin")
            paths[-1].write_bytes(np.ascontiguousarray(array).tobytes())
        out = tmp / "out.bin"
        cmd = [str(build_runner())] + (["--device", device] if device else [])
        cmd += [str(spirv), entry, str(count), str(local_size), str(out_nbytes), str(out)] + [str(p) for p in paths]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if r.returncode != 0:
            raise RuntimeError(f"the Vulkan runner failed: {r.stderr.strip()}\n{r.stdout}")
        report = [line.split(": ", 1) for line in r.stdout.splitlines() if ": " in line]
        values = dict(report)
        return Dispatch(output=out.read_bytes(), device=values["device"],
                        devices=[v for k, v in report if k == "found"],
                        pipeline_ms=float(values["pipeline_ms"]), dispatch_ms=float(values["dispatch_ms"]))

