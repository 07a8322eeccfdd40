"""Drivers of the emitted grid lookups (:mod:`derive.codegen.lookup`) on packed buffers
(:mod:`derive.scene.grid.packed`), for the tests; each returns :class:`Shaded` (rgb, coefficients and
leaf per pixel):

* :func:`cpp_shade`: ``shh::grid::shade<L, T>`` through a small compiled harness
  (``tests/cpp/grid_lookup_main.cpp``, built once per band count through ``derive.compile_cache``),
  float or double, on any number of threads;
* :class:`GlslLookup`: the GLSL lookup in a compute shader (``derive.codegen.lookup.compute_shader``)
  on an OpenGL 4.5 context (moderngl; headless EGL, Mesa llvmpipe on the test machine), compiled
  once per band count and run on any number of grids;
* :class:`EsLookup`: the GLSL ES 3.00 (WebGL2) lookup, its buffers in textures, in a fragment
  shader (one pixel per fragment) on an OpenGL 3.3 context (moderngl, headless EGL);
* :func:`hlsl_shade`: the HLSL lookup in a compute shader, compiled to SPIR-V by glslang's HLSL
  front end and run by the Vulkan runner of the tests (``tests/vulkan/compute.cpp``; Mesa lavapipe).

The shaders compute in float: the grid's and the pixels' floats are rounded to float32 first.
The lookup files are rendered from the templates (``derive.codegen.lookup.render``), so the
drivers check what ``shh generate`` would write; the SH kernels they call are read from
``generated`` (the committed ``generated/`` by default).  The production path, the extension's
lookup, is ``derive.scene.grid.lookup.native_shade``.
"""
from __future__ import annotations

import functools
import hashlib
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import support
from derive import compile_cache
from derive.codegen import lookup as emitted
from derive.scene.grid.packed import PackedGrid, PackedPixels
from support import BUILD, GENERATED, ROOT

CPP_HARNESS = ROOT / "tests" / "cpp" / "grid_lookup_main.cpp"
VULKAN_RUNNER = ROOT / "tests" / "vulkan" / "compute.cpp"
# the tests' flags, so that the Vulkan runner is the tests' cached binary
CXXFLAGS = tuple(support.CXXFLAGS)
GLSLANG_HLSL = ("-D", "-V", "-S", "comp")   # HLSL in, SPIR-V for Vulkan out, compute stage
LOCAL_SIZE = 32                             # the harnesses' work-group size


@dataclass
class Shaded:
    """What a lookup returned for n pixels."""
    rgb: np.ndarray            # (n, 3)
    coefficients: np.ndarray   # (n, 3, L*L)
    leaves: np.ndarray         # (n,) int64, -1 where no kept leaf holds the pixel


def _arrays(packed: PackedGrid, pixels: PackedPixels, dtype) -> list[np.ndarray]:
    """The inputs in binding order (emitted.BUFFERS, then the pixels), at ``dtype``."""
    arrays = {"header": packed.header(), "domain": packed.domain(dtype), "nodes": packed.nodes,
              "leaf_corners": packed.leaf_corners, "values": packed.values.astype(dtype),
              "gradients": packed.gradients.astype(dtype), "twists": packed.twists.astype(dtype),
              "materials": pixels.materials.astype(dtype), "pixel_geometry": pixels.geometry.astype(dtype),
              "pixel_material": pixels.material.astype(np.int32)}
    return [np.ascontiguousarray(arrays[name]) for name, _ in emitted.BUFFERS + emitted.HARNESS_BUFFERS[:-1]]


def _buffers(packed: PackedGrid, pixels: PackedPixels) -> list[np.ndarray]:
    """The same at float32 for a shader, none empty (a zero-size storage buffer is an error in
    OpenGL and Vulkan: an unread one holds one 0)."""
    return [a if a.size else np.zeros(1, a.dtype) for a in _arrays(packed, pixels, np.float32)]


def _check_bands(packed: PackedGrid, bands) -> int:
    bands = packed.bands if bands is None else bands
    if not 1 <= bands <= packed.bands:
        raise ValueError(f"the lookup reads at most the grid's {packed.bands} bands, got {bands}")
    return bands


def _unpack_results(results: np.ndarray, n: int, bands: int) -> Shaded:
    res = results.reshape(n, emitted.RESULTS + 3 * bands * bands).astype(np.float64)
    return Shaded(res[:, :3].copy(), res[:, emitted.RESULTS:].reshape(n, 3, bands * bands).copy(),
                  np.rint(res[:, 3]).astype(np.int64))


# --- C++ harness (development) ---------------------------------------------------------

def cpp_header_folder(cache_dir=BUILD) -> Path:
    """A folder holding the C++ lookup's files as rendered now (shh_grid_lookup.hpp and its Hermite
    bases; cached by their content); the rest it includes comes from ``generated``."""
    files = {Path(path).name: text for path, text in emitted.cpp_files().items()}
    key = hashlib.sha256("".join(f"{name}\n{text}" for name, text in sorted(files.items())).encode()).hexdigest()[:16]
    for name, text in files.items():
        header = compile_cache.stored(f"grid-lookup-{key}/{name}", lambda tmp, text=text: tmp.write_text(text),
                                      cache_dir)
    return header.parent


@functools.lru_cache(maxsize=None)
def build_cpp(bands: int, cache_dir=BUILD, generated=GENERATED, flags=()) -> Path:
    """The C++ harness for ``bands`` (compiled once per content: derive.compile_cache; looked up
    once per process, as working out the cache key runs the compiler twice)."""
    include = cpp_header_folder(cache_dir)
    all_flags = [*CXXFLAGS, "-pthread", *flags, f"-I{include}", f"-I{Path(generated) / 'cpp'}",
                 f"-DSHH_GRID_BANDS={bands}", f"-DSHH_MAX_BANDS={bands}"]
    return compile_cache.build([CPP_HARNESS], all_flags, ldflags=["-pthread"], cache_dir=cache_dir,
                               name=f"grid-lookup-L{bands:02d}")


def cpp_shade(packed: PackedGrid, pixels: PackedPixels, precision: str = "double", threads: int = 1,
              bands: int | None = None, cache_dir=BUILD, generated=GENERATED) -> Shaded:
    """Shade every pixel through ``shh::grid::shade<L, T>`` on ``threads`` threads (L = ``bands``,
    default the grid's; T = ``precision``)."""
    if precision not in ("float", "double"):
        raise ValueError(f"precision must be float or double, got {precision!r}")
    bands = _check_bands(packed, bands)
    dtype = np.float64 if precision == "double" else np.float32
    exe = build_cpp(bands, Path(cache_dir), Path(generated))
    n, k = len(pixels), bands * bands
    with tempfile.TemporaryDirectory(prefix="shh-grid-lookup-") as tmp:
        tmp = Path(tmp)
        inputs = []
        for i, array in enumerate(_arrays(packed, pixels, dtype)):
            inputs.append(tmp / f"in{i}.bin")
            inputs[-1].write_bytes(array.tobytes())
        outputs = [tmp / name for name in ("rgb.bin", "coefficients.bin", "leaves.bin")]
        r = subprocess.run([str(exe), precision, str(threads), *map(str, inputs), *map(str, outputs)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"the C++ grid lookup failed: {r.stderr.strip()}")
        rgb = np.fromfile(outputs[0], dtype).reshape(n, 3)
        coefficients = np.fromfile(outputs[1], dtype).reshape(n, 3, k)
        leaves = np.fromfile(outputs[2], np.int32).astype(np.int64)
    return Shaded(rgb, coefficients, leaves)


# --- GLSL ----------------------------------------------------------------------------

class GlslLookup:
    """The GLSL lookup of ``bands`` bands in a compute shader, compiled once on ``ctx`` (a
    moderngl context, OpenGL 4.5; default a headless EGL one, released by :meth:`release`)."""

    def __init__(self, bands: int, ctx=None, generated=GENERATED):
        import moderngl
        self.owns = ctx is None
        self.ctx = ctx if ctx is not None else moderngl.create_standalone_context(backend="egl", require=450)
        self.bands = bands
        self.program = self.ctx.compute_shader(emitted.compute_shader("glsl", bands, generated))

    def __call__(self, packed: PackedGrid, pixels: PackedPixels) -> Shaded:
        with self.ctx:   # current on this thread: another driver's context may have been made since
            return self._run(packed, pixels)

    def _run(self, packed: PackedGrid, pixels: PackedPixels) -> Shaded:
        _check_bands(packed, self.bands)
        n = len(pixels)
        stride = emitted.RESULTS + 3 * self.bands * self.bands
        buffers = [self.ctx.buffer(a.tobytes()) for a in _buffers(packed, pixels)]
        buffers.append(self.ctx.buffer(reserve=max(n * stride, 1) * 4))
        try:
            for binding, buf in enumerate(buffers):
                buf.bind_to_storage_buffer(binding)
            self.program["count"].value = n
            if n:
                self.program.run(group_x=(n + LOCAL_SIZE - 1) // LOCAL_SIZE)
            results = np.frombuffer(buffers[-1].read(), np.float32)[:n * stride]
        finally:
            for buf in buffers:
                buf.release()
        return _unpack_results(results, n, self.bands)

    def release(self) -> None:
        self.program.release()
        if self.owns:
            self.ctx.release()


# --- HLSL ----------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _glslang_version() -> str:
    return subprocess.run(["glslangValidator", "--version"], capture_output=True, text=True, check=True).stdout


def compile_hlsl(source: str, cache_dir=BUILD, entry: str = "main") -> Path:
    """SPIR-V of an HLSL compute shader (glslang), cached by source, flags and glslang version."""
    cmd = ["glslangValidator", *GLSLANG_HLSL, "-e", entry]
    key = hashlib.sha256("\0".join([source, *cmd, _glslang_version()]).encode()).hexdigest()[:16]
    folder = Path(cache_dir) / "hlsl"

    def produce(tmp):
        src = compile_cache.stored(f"grid-{key}.hlsl", lambda t: t.write_text(source), folder)
        r = subprocess.run(cmd + [str(src), "-o", str(tmp)], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"glslangValidator failed on {src}:\n{r.stdout}{r.stderr}")

    return compile_cache.stored(f"grid-{key}.spv", produce, folder)


@functools.lru_cache(maxsize=None)
def vulkan_runner(cache_dir=BUILD) -> Path:
    return compile_cache.build([VULKAN_RUNNER], CXXFLAGS, ldflags=["-lvulkan"], cache_dir=cache_dir,
                               name="vulkan-compute")


def hlsl_shade(packed: PackedGrid, pixels: PackedPixels, bands: int | None = None, cache_dir=BUILD,
               generated=GENERATED, device: str | None = None) -> Shaded:
    """Shade every pixel through the HLSL lookup, as SPIR-V on the first Vulkan device (or the
    first whose name holds ``device``)."""
    bands = _check_bands(packed, bands)
    spirv = compile_hlsl(emitted.compute_shader("hlsl", bands, generated), cache_dir)
    n = len(pixels)
    stride = emitted.RESULTS + 3 * bands * bands
    if n == 0:
        return _unpack_results(np.zeros(0, np.float32), 0, bands)
    with tempfile.TemporaryDirectory(prefix="shh-grid-hlsl-") as tmp:
        tmp = Path(tmp)
        inputs = []
        for i, array in enumerate(_buffers(packed, pixels)):
            inputs.append(tmp / f"in{i}.bin")
            inputs[-1].write_bytes(array.tobytes())
        out = tmp / "out.bin"
        cmd = [str(vulkan_runner(Path(cache_dir)))] + (["--device", device] if device else [])
        cmd += [str(spirv), "main", str(n), str(LOCAL_SIZE), str(n * stride * 4), str(out), *map(str, inputs)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"the Vulkan runner failed: {r.stderr.strip()}\n{r.stdout}")
        results = np.frombuffer(out.read_bytes(), np.float32)
    return _unpack_results(results, n, bands)


# --- GLSL ES 3.00 (WebGL2) -------------------------------------------------------------

ES_VERTEX = """#version 330 core
void main() {
    vec2 corner = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);   // one triangle over the viewport
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
"""

ES_FRAGMENT = """#version 330 core
precision highp float;
precision highp int;
#define SHH_GRID_TEXTURE_WIDTH {width}
{kernel}
{lookup}
uniform highp sampler2D pixel_geometry_texture;
uniform highp isampler2D pixel_material_texture;
uniform int count;
uniform int chunk;
out vec4 result;

float geometry(int i) {{
    return texelFetch(pixel_geometry_texture, shh_grid_texel(i), 0)[i & 3];
}}

void main() {{
    int pixel = int(gl_FragCoord.y) * {columns} + int(gl_FragCoord.x);
    float r[{stride}];
    for (int j = 0; j < {stride}; ++j) r[j] = 0.0;
    if (pixel < count) {{
        vec3 p = vec3(geometry(9 * pixel), geometry(9 * pixel + 1), geometry(9 * pixel + 2));
        vec3 normal = vec3(geometry(9 * pixel + 3), geometry(9 * pixel + 4), geometry(9 * pixel + 5));
        vec3 reflected = vec3(geometry(9 * pixel + 6), geometry(9 * pixel + 7), geometry(9 * pixel + 8));
        int material = texelFetch(pixel_material_texture, shh_grid_texel(pixel), 0)[pixel & 3];
        int leaf;
        float c[{coefficients}];
        vec3 rgb = vec3(0.0);
        if (shh_grid_interpolate_{bands}(p, leaf, c)) rgb = shh_grid_shade_coefficients_{bands}(c, normal, reflected, material);
        r[0] = rgb.x;
        r[1] = rgb.y;
        r[2] = rgb.z;
        r[3] = float(leaf);
        for (int j = 0; j < {coefficients}; ++j) r[{first} + j] = c[j];
    }}
    for (int k = 0; k < 4; ++k) result[k] = 4 * chunk + k < {stride} ? r[4 * chunk + k] : 0.0;
}}
"""


class EsLookup:
    """The GLSL ES 3.00 lookup of ``bands`` bands (``glsl/es``: the buffers in textures) in a
    fragment shader that shades one pixel per fragment, 4 results per draw. It runs on an OpenGL
    3.3 core context (moderngl, headless EGL): the ES source is GLSL 3.30 once its version line is
    swapped (glslang validates it as ES 3.00 elsewhere; the browser runs it as such). ``width``:
    SHH_GRID_TEXTURE_WIDTH, small by default so that the buffers wrap over many texture rows."""

    COLUMNS = 64

    def __init__(self, bands: int, width: int = 16, ctx=None, generated=GENERATED):
        import moderngl
        self.moderngl = moderngl
        self.owns = ctx is None
        self.ctx = ctx if ctx is not None else moderngl.create_standalone_context(backend="egl", require=330)
        self.bands, self.width = bands, width
        self.stride = emitted.RESULTS + 3 * bands * bands
        kernel = (Path(generated) / emitted.es_kernel_file(bands)).read_text()
        fragment = ES_FRAGMENT.format(width=width, kernel=kernel, lookup=emitted.render("glsl", bands, es=True),
                                      columns=self.COLUMNS, stride=self.stride, coefficients=3 * bands * bands,
                                      first=emitted.RESULTS, bands=bands)
        self.program = self.ctx.program(vertex_shader=ES_VERTEX, fragment_shader=fragment)
        self.triangle = self.ctx.vertex_array(self.program, [])

    def _texture(self, array: np.ndarray):
        """``array`` flattened into an RGBA texture of ``width`` texels per row (RGBA32F or RGBA32I)."""
        flat = array.reshape(-1)
        rows = max(1, -(-len(flat) // (4 * self.width)))
        padded = np.zeros(rows * 4 * self.width, flat.dtype)
        padded[:len(flat)] = flat
        texture = self.ctx.texture((self.width, rows), 4, padded.tobytes(), dtype="i4" if flat.dtype.kind == "i" else "f4")
        texture.filter = (self.moderngl.NEAREST, self.moderngl.NEAREST)
        return texture

    def __call__(self, packed: PackedGrid, pixels: PackedPixels) -> Shaded:
        with self.ctx:   # current on this thread, as GlslLookup's
            return self._run(packed, pixels)

    def _run(self, packed: PackedGrid, pixels: PackedPixels) -> Shaded:
        _check_bands(packed, self.bands)
        n = len(pixels)
        arrays = dict(zip([name for name, _ in emitted.BUFFERS + emitted.HARNESS_BUFFERS[:-1]],
                          _buffers(packed, pixels)))
        self.program["shh_grid_header"].value = [int(v) for v in arrays.pop("header")]
        self.program["shh_grid_domain"].value = [float(v) for v in arrays.pop("domain")]
        textures = []
        for unit, (name, array) in enumerate(arrays.items()):
            textures.append(self._texture(array))
            textures[-1].use(location=unit)
            uniform = f"shh_grid_{name}_texture" if not name.startswith("pixel_") else f"{name}_texture"
            if uniform in self.program:
                self.program[uniform].value = unit
        rows = max(1, -(-n // self.COLUMNS))
        target = self.ctx.texture((self.COLUMNS, rows), 4, dtype="f4")
        frame = self.ctx.framebuffer(color_attachments=[target])
        results = np.zeros((-(-self.stride // 4), rows * self.COLUMNS, 4), np.float32)
        try:
            frame.use()
            self.program["count"].value = n
            for chunk in range(results.shape[0]):
                self.program["chunk"].value = chunk
                self.triangle.render(self.moderngl.TRIANGLES, vertices=3)
                results[chunk] = np.frombuffer(frame.read(components=4, dtype="f4"), np.float32).reshape(-1, 4)
        finally:
            frame.release()
            target.release()
            for texture in textures:
                texture.release()
        per_pixel = results.transpose(1, 0, 2).reshape(rows * self.COLUMNS, -1)[:n, :self.stride]
        return _unpack_results(np.ascontiguousarray(per_pixel), n, self.bands)

    def release(self) -> None:
        self.triangle.release()
        self.program.release()
        if self.owns:
            self.ctx.release()
