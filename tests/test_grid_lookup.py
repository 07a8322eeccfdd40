"""The emitted grid lookups (derive.codegen.lookup: C++, GLSL, HLSL) on the flat format
(derive.scene.grid.packed), against the reference semantics: Grid.locate, Grid.interpolate and
Shader.shade.

Grids: a uniform and an adaptive grid of each scheme (the adaptive hermite grid stores its
vertices' twists; the uniform one estimates them per cell) over the default scene at 48x36,
its ball's Phong exponent lowered to 2 so that the lighting has 4 bands, the floor's diffuse
shading 3 and the ball's glossy 4 (each material sums its own bands).  A few probe pixels that
no kept leaf holds (outside the domain, in empty air, NaN) ride along with the shaded ones.

* the packed traversal (packed.locate, in double) finds exactly Grid.locate's leaves;
* C++ in double equals the reference to 1e-12 of the largest value (norm-wise: |a - b|max <=
  1e-12 |b|max), coefficients and shaded RGB; its bytes do not depend on the thread count;
* C++ in float, GLSL and HLSL (float; llvmpipe and lavapipe) agree with the double reference to
  1e-5 norm-wise: the pixels' positions carry float32 rounding (2.4e-7 absolute at |p| ~ 2, in
  cells of 0.06 to 0.25), which moves the lighting by a few 1e-7 of its largest value here (the
  bound leaves room for other scenes; a leaf found in float may differ from double's only within
  rounding of a face, and the leaves are asserted equal);
* glslang accepts every committed lookup file (generated/, L = 1 .. 16) in both languages;
* the Hermite bases printed are interpolation.py's; the op count follows the code's structure.
"""
import dataclasses
import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

import grid_lookup_drivers as drivers
import support as S
from derive.codegen import lookup as emitted
from derive.conventions import MAX_BANDS
from derive.opcount import OpCount, count_cpp_expression, count_expr
from derive.scene.grid import interpolation as I
from derive.scene.grid import lighting, packed as P, strategies
from derive.scene.render import render
from derive.scene.model import schema
from derive.scene.run import simulate
from derive.scene.run.planner import make_plan

KINDS = ("uniform", "adaptive")
CASES = [(scheme, kind) for scheme in P.SCHEMES for kind in KINDS]
IDS = [f"{s}-{k}" for s, k in CASES]
EXACT, FLOAT = 1e-12, 1e-5
UNIFORM_DEPTH, ADAPTIVE_VERTICES = 3, 2500
PROBES = np.array([[2.5, 0.0, 0.5], [1.9, 1.9, 1.1], [np.nan, 0.0, 0.0], [0.0, 0.0, -0.06]])


def _scene(scheme):
    scene = schema.load_scene("default")
    receivers = tuple(dataclasses.replace(r, material=dataclasses.replace(r.material, exponent=2.0))
                      if r.name == "ball" else r for r in scene.receivers)
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=48, height=36),
                               receivers=receivers, grid=dataclasses.replace(scene.grid, interpolation=scheme))


def assert_norm_close(got, want, rel, what):
    err, scale = float(np.abs(got - want).max()), float(np.abs(want).max())
    assert scale > 0 and err <= rel * scale, f"{what}: |a - b|max = {err:.3e} > {rel:g} x |b|max = {rel * scale:.3e}"


@dataclasses.dataclass
class Case:
    grid: object
    packed: P.PackedGrid
    pixels: P.PackedPixels
    located: np.ndarray      # rows of pixels that a leaf holds
    leaves: np.ndarray       # Grid.locate of every row
    coefficients: np.ndarray  # the reference rows, located rows only
    rgb: np.ndarray


# The NumPy kernels: the reference needs no compiled extension.
KERNELS = lighting.KernelCalls("numpy")


@pytest.fixture(scope="module")
def cases():
    built = {}
    for scheme in P.SCHEMES:
        scene = _scene(scheme)
        plan = make_plan(scene, compare=True)
        bands = {(m.diffuse_bands, m.glossy_bands) for m in plan.materials.values()}
        assert plan.bands == 4 and bands == {(3, 0), (3, 4)}
        builder = simulate._builder(scene, plan, KERNELS, None)
        hits = render.trace(scene)
        shader = render.Shader(scene, plan, KERNELS)
        shaded = P.pack_pixels(hits, scene, plan)
        n = len(PROBES)
        pixels = P.PackedPixels(
            np.concatenate([shaded.geometry, np.hstack([PROBES, np.tile([0.0, 0.0, 1.0], (n, 2))])]),
            np.concatenate([shaded.material, np.zeros(n, np.int32)]), shaded.materials)
        for kind, grid in (("uniform", builder.uniform(UNIFORM_DEPTH)),
                           ("adaptive", builder.adaptive(scene.grid.tolerance, ADAPTIVE_VERTICES))):
            leaves = grid.locate(pixels.geometry[:, :3])
            located = np.flatnonzero(leaves >= 0)
            assert np.array_equal(located, np.arange(len(hits.shaded)))   # every shaded pixel, no probe
            coefficients = grid.interpolate(hits.position, leaves[located])
            built[(scheme, kind)] = Case(grid, P.pack(grid), pixels, located, leaves, coefficients,
                                         shader.shade(hits, coefficients))
    return built


@pytest.fixture(params=CASES, ids=IDS)
def case(request, cases):
    return cases[request.param]


def test_the_cases_are_what_they_claim(cases):
    for (scheme, kind), c in cases.items():
        assert c.packed.scheme_name == scheme
        assert c.packed.stored_twists == (scheme == "hermite" and kind == "adaptive")
        assert (len(np.unique(c.grid.leaf_level)) > 1) == (kind == "adaptive")
    assert P.SCHEMES == tuple(strategies.SCHEMES)


# --- the flat format ----------------------------------------------------------------

def test_the_node_table_holds_every_leaf_once(case):
    nodes, n_leaves = case.packed.nodes, len(case.grid.leaf_level)
    leaf_entries = nodes[nodes <= -2]
    assert np.array_equal(np.sort(P.leaf_entry(leaf_entries)), np.arange(n_leaves))
    internal = nodes[nodes >= 0]
    roots = int(np.prod(case.packed.root))
    assert len(np.unique(internal)) == len(internal) and np.all((internal - roots) % 8 == 0)
    assert len(nodes) == roots + 8 * len(internal)


def _hard_points(case) -> np.ndarray:
    """The pixels, points in and around the domain, and the ties: the finest lattice's points
    (every cell's faces, edges and corners), one ulp above them, and the domain's faces."""
    dom = case.grid.domain
    rng = np.random.default_rng(5)
    finest = dom.cell_size(dom.max_depth)
    lattice = dom.lo + rng.integers(0, np.array(dom.root) << dom.max_depth, (3000, 3), endpoint=True) * finest
    faces = rng.uniform(dom.lo, dom.hi, (300, 3))
    axis = rng.integers(0, 3, 300)
    faces[np.arange(300), axis] = np.where(rng.random(300) < 0.5, dom.lo[axis], dom.hi[axis])
    return np.concatenate([case.pixels.geometry[:, :3], rng.uniform(dom.lo - 0.1, dom.hi + 0.1, (20000, 3)),
                           lattice, faces, np.nextafter(lattice, lattice + 1)])


def test_packed_traversal_finds_grid_locates_leaves(case):
    grid, dom = case.grid, case.grid.domain
    points = _hard_points(case)
    want = grid.locate(points)
    leaf, level, ijk = P.locate(case.packed, points)
    assert np.array_equal(leaf, want)
    hit = leaf >= 0
    assert hit.sum() > 1000 and (~hit).sum() > 1000
    assert np.array_equal(level[hit], grid.leaf_level[leaf[hit]]) and np.array_equal(ijk[hit], grid.leaf_ijk[leaf[hit]])
    t, h = P.local_coordinates(case.packed, points[hit], level[hit], ijk[hit])
    assert np.array_equal(h, dom.cell_size(grid.leaf_level[leaf[hit]]))
    assert np.all((t >= 0) & (t <= 1))


# --- C++ ----------------------------------------------------------------------------

def _check_against_reference(got, c, rel, what):
    assert np.array_equal(got.leaves, c.leaves), f"{what}: leaves differ"
    rows = c.located
    assert_norm_close(got.coefficients[rows], c.coefficients, rel, f"{what} coefficients")
    assert_norm_close(got.rgb[rows], c.rgb, rel, f"{what} rgb")
    others = np.setdiff1d(np.arange(len(c.leaves)), rows)
    assert not np.any(got.rgb[others]) and not np.any(got.coefficients[others]), f"{what}: unlocated pixels not 0"


def test_cpp_double_lookup_equals_python(case):
    got = drivers.cpp_shade(case.packed, case.pixels, "double", threads=3, cache_dir=S.BUILD)
    _check_against_reference(got, case, EXACT, "C++ double")
    one = drivers.cpp_shade(case.packed, case.pixels, "double", threads=1, cache_dir=S.BUILD)
    for a, b in ((got.rgb, one.rgb), (got.coefficients, one.coefficients), (got.leaves, one.leaves)):
        assert a.tobytes() == b.tobytes()


def test_cpp_traversal_finds_grid_locates_leaves(case):
    points = _hard_points(case)
    up = np.tile([0.0, 0.0, 1.0], (len(points), 2))
    pixels = P.PackedPixels(np.hstack([points, up]), np.zeros(len(points), np.int32), case.pixels.materials)
    got = drivers.cpp_shade(case.packed, pixels, "double", threads=2, cache_dir=S.BUILD)
    assert np.array_equal(got.leaves, case.grid.locate(points))


def test_cpp_refuses_a_material_out_of_range(cases):
    c = cases[("trilinear", "uniform")]
    bad = dataclasses.replace(c.pixels, material=np.full(len(c.pixels), len(c.pixels.materials), np.int32))
    with pytest.raises(RuntimeError, match="material out of range"):
        drivers.cpp_shade(c.packed, bad, "double", cache_dir=S.BUILD)


# --- float: C++, GLSL, HLSL ---------------------------------------------------------

@pytest.fixture(scope="module")
def glsl():
    pytest.importorskip("moderngl")
    runner = drivers.GlslLookup(4)
    yield runner
    runner.release()


@pytest.fixture(scope="module")
def glsl_es():
    pytest.importorskip("moderngl")
    runner = drivers.EsLookup(4)
    yield runner
    runner.release()


@pytest.mark.parametrize("backend", ["cpp", "glsl", "glsl_es", "hlsl"])
def test_float_lookups_agree_with_the_double_reference(backend, case, request):
    if backend == "cpp":
        got = drivers.cpp_shade(case.packed, case.pixels, "float", threads=2, cache_dir=S.BUILD)
    elif backend in ("glsl", "glsl_es"):
        got = request.getfixturevalue(backend)(case.packed, case.pixels)
    else:
        got = drivers.hlsl_shade(case.packed, case.pixels, cache_dir=S.BUILD)
    _check_against_reference(got, case, FLOAT, f"{backend} float")


# The lookup needs only shh_sh_L's signature: a stub keeps glslang from parsing the SH kernels 32
# times (most of the time); the real kernel files are pasted for a few band counts, to check the two compose.
WITH_KERNELS = (1, 4, MAX_BANDS)
STUB = {"glsl": "void shh_sh_{L}(vec3 d, out float ylm[{K}]) {{ for (int i = 0; i < {K}; ++i) ylm[i] = d.x; }}\n",
        "hlsl": "void shh_sh_{L}(float3 d, out float ylm[{K}]) {{ for (int i = 0; i < {K}; ++i) ylm[i] = d.x; }}\n"}


def test_glslang_validates_every_lookup_file(tmp_path):
    assert shutil.which("glslangValidator"), "glslang-tools missing: `make test` installs it"
    for bands in range(1, MAX_BANDS + 1):
        for backend, flags in (("glsl", []), ("hlsl", ["-D", "-V", "-S", "comp", "-e", "main"])):
            stub = None if bands in WITH_KERNELS else STUB[backend].format(L=bands, K=bands * bands)
            path = tmp_path / f"grid_{bands}.{'comp' if backend == 'glsl' else 'hlsl'}"
            committed = (S.GENERATED / emitted.shader_path(backend, bands)).read_text()
            path.write_text(emitted.compute_shader(backend, bands, S.GENERATED, lookup=committed, kernel=stub))
            out = ["-o", str(tmp_path / "grid.spv")] if backend == "hlsl" else []
            r = subprocess.run(["glslangValidator", *flags, str(path), *out], capture_output=True, text=True)
            assert r.returncode == 0, f"{backend} L={bands}: {r.stdout}{r.stderr}"


ES_MAIN = """in vec3 position;
in vec3 normal;
in vec3 reflected;
out vec4 color;
void main() {{
    color = vec4(shh_grid_shade_{L}(position, normal, reflected, 0), 1.0);
}}
"""


def test_glslang_validates_every_es_lookup_as_a_webgl2_fragment_shader(tmp_path):
    """The GLSL ES 3.00 dialect compiles as ES (glslang's ES front end, fragment stage) at every
    band count, after its own value kernels (pasted for a few band counts, a stub elsewhere)."""
    for bands in range(1, MAX_BANDS + 1):
        kernel = (S.GENERATED / emitted.es_kernel_file(bands)).read_text() if bands in WITH_KERNELS else \
            STUB["glsl"].format(L=bands, K=bands * bands)
        source = ("#version 300 es\nprecision highp float;\nprecision highp int;\n" + kernel
                  + (S.GENERATED / emitted.es_path(bands)).read_text() + ES_MAIN.format(L=bands))
        path = tmp_path / f"grid_{bands}.frag"
        path.write_text(source)
        r = subprocess.run(["glslangValidator", "-S", "frag", str(path)], capture_output=True, text=True)
        assert r.returncode == 0, f"GLSL ES L={bands}: {r.stdout}{r.stderr}"
    # and glslang does read it as ES: a desktop-only construct in the same place is refused
    path.write_text(source.replace("void main() {", "void main() {\n    double d = 1.0;"))
    r = subprocess.run(["glslangValidator", "-S", "frag", str(path)], capture_output=True, text=True)
    assert r.returncode != 0 and "double" in r.stdout


# --- the emitted files --------------------------------------------------------------

def test_lookup_files_are_registered_per_band_count():
    from derive.codegen.options import GenerateOptions
    files = emitted.FILES
    assert [r.path for r in files["cpp"]] == ["cpp/shh_grid_hermite.hpp", "cpp/shh_grid_lookup.hpp"]
    assert [r.copy for r in files["cpp"]] == [False, True]     # the bases printed, the lookup copied
    es = {"glsl": [emitted.es_path(b) for b in range(1, MAX_BANDS + 1)], "hlsl": []}
    for backend in ("glsl", "hlsl"):
        assert [r.path for r in files[backend]] == \
            [emitted.shader_path(backend, b) for b in range(1, MAX_BANDS + 1)] + es[backend]
        some = GenerateOptions(bands=(3, 5))
        wanted = [r.path for r in files[backend] if r.when(some, None)]
        assert wanted == [emitted.shader_path(backend, b) for b in (3, 5)] + \
            ([emitted.es_path(b) for b in (3, 5)] if backend == "glsl" else [])
        assert not any(r.when(GenerateOptions(precisions=("double",)), None) for r in files[backend])


def test_render_is_what_shh_generate_writes():
    from derive.codegen.emit import render_all
    from derive.codegen.options import GenerateOptions
    options = GenerateOptions(bands=(1, 2), levels=("value",), backends=("cpp", "glsl", "hlsl"))
    files = render_all(options, workers=1)
    rendered = emitted.cpp_files(options)
    # the grid's policy header and settings (derive.codegen.grid) come wherever the lookup does
    policy = {"cpp/shh_grid_enums.hpp", "cpp/shh_grid_settings.hpp"}
    assert policy <= set(files)
    for backend in ("glsl", "hlsl"):
        rendered.update({emitted.shader_path(backend, n): emitted.render(backend, n, options) for n in (1, 2)})
    rendered.update({emitted.es_path(n): emitted.render("glsl", n, options, es=True) for n in (1, 2)})
    assert sorted(p for p in files if "grid" in p and p not in policy) == sorted(rendered)
    assert sorted(p for p in files if p.startswith("glsl/es/")) == \
        sorted([emitted.es_path(n) for n in (1, 2)] + [emitted.es_kernel_file(n) for n in (1, 2)])
    for path, text in rendered.items():
        assert files[path] == text, path
        head = "\n".join(text.splitlines()[:8])
        assert "DO NOT EDIT BY HAND" in head and f"Regenerate with: {options.command()}" in head, path
        assert "Condon-Shortley" in head and "index i = l*(l+1) + m" in head, path
    # no value kernel (shh::sh, shh_sh_L) to shade with: no lookup
    assert not any("grid" in p for p in render_all(GenerateOptions(bands=(2,), levels=("grad",)), workers=1))


def test_the_cpp_header_is_the_runtime_header_and_includes_the_derived_parts():
    from derive.codegen import grid
    from derive.codegen.options import GenerateOptions
    from derive.codegen.templates import environment, templates_folder
    text = emitted.render("cpp")
    assert text == emitted.render("cpp")
    runtime = (templates_folder() / emitted.CPP_RUNTIME).read_text()
    first, _, rest = runtime.partition("\n")
    assert text.startswith(first + "\n") and text.endswith(rest)    # copied as it is, after the banner
    for header in ("shh.hpp", "shh_grid_enums.hpp", "shh_grid_hermite.hpp", "shh_threads.hpp"):
        assert f'#include "{header}"' in runtime, header
    bases = emitted.render("cpp", path=emitted.CPP_BASES)
    assert "inline void hermite_bases(double t, double* b)" in bases and "inline void hermite_bases(float t, float* b)" in bases
    options = GenerateOptions()
    enums = environment().get_template(grid.ENUMS_TEMPLATE).render(**options.common_context(),
                                                                   **grid.enums_context(options))
    for scheme, i in zip(P.SCHEMES, range(3)):
        assert f"    {scheme} = {i}," in enums
    shader = emitted.render("glsl", 4)
    assert "#define SHH_GRID_SCHEME_HERMITE 2" in shader and "shh_sh_4(normal, yn)" in shader


def test_the_printed_hermite_bases_are_interpolations():
    bases = emitted.hermite_bases()
    t = np.linspace(0.0, 1.0, 101)
    value, slope = I._value_bases(t[:, None])[:, :, 0], I._slope_bases(t[:, None])[:, :, 0]
    for name, want in zip(emitted.BASES, (value[:, 0], value[:, 1], slope[:, 0], slope[:, 1], slope.sum(axis=1))):
        got = sp.lambdify((emitted.T, emitted.S), emitted.printed_form(bases[name]), "numpy")(t, 1 - t)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    # and each is the cubic of its end conditions: value 1 at one end or slope 1 at one end, all else 0
    for k, name in enumerate(emitted.BASES[:4]):
        p = bases[name]
        ends = [p.subs(emitted.T, 0), p.subs(emitted.T, 1), sp.diff(p, emitted.T).subs(emitted.T, 0),
                sp.diff(p, emitted.T).subs(emitted.T, 1)]
        assert ends == [int(j == k) for j in range(4)]


def test_the_op_count_follows_the_code():
    # the bases: the printed C++ text (derive.opcount's route 2) counts as the SymPy trees (route 1)
    _, codes = emitted.printed_bases("cpp", "double")
    for name, code in zip(emitted.BASES, codes):
        assert count_cpp_expression(code) == count_expr(emitted.printed_form(emitted.hermite_bases()[name]))
    data = {("trilinear", False): 1, ("taylor_blend", False): 4, ("hermite", False): 4, ("hermite", True): 7}
    for (scheme, stored), n in data.items():
        for bands in (1, 4, 16):
            parts = emitted.operations(bands, scheme, stored)
            k = bands * bands
            assert parts["interpolate"].mul == parts["interpolate"].add == 24 * k * n
            assert parts["shade"].mul == 8 * k + 6 and parts["shade"].add == 6 * k + 3
            total = sum(p.mul for name, p in parts.items() if name != "total")
            assert parts["total"].mul == total
    with_sh = emitted.operations(4, "hermite", True, sh_value=OpCount(mul=10, add=7))
    assert with_sh["sh"] == OpCount(mul=20, add=14)
    assert with_sh["total"].mul == emitted.operations(4, "hermite", True)["total"].mul + 20
