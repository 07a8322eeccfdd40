"""The package as a user gets it: build the wheel (`pip wheel .`), install it into a fresh virtual
environment, and from a folder outside the checkout run `shh generate`, `shh audit`, a small
`shh scene`, and a Hessian through `import shh_kernels`; the C++ headers it carries compile.

The fresh environment installs the wheel's dependencies from the package index (pip's cache
makes a second run quick); nothing of the checkout is on its path."""
import json
import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

import support as S
from test_scene_planner import DIFFUSE, ONE_LIGHT, TINY

# the planner tests' small scene (24 x 18 pixels, one light), with an adaptive grid
SCENE = TINY.format(mode="adaptive", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE)

HESSIAN = textwrap.dedent("""
    import json, pathlib
    import numpy as np
    import derive, shh_kernels, shh_kernels.scd, shh_native
    xyz = np.array([[0.36, 0.48, 0.8], [0.0, 0.0, 1.0]])
    ylm, grad, hess = shh_kernels.sh_hessian(xyz, 4, backend="native")
    numpy_path = shh_kernels.sh_hessian(xyz, 4, backend="numpy")
    l = np.floor(np.sqrt(np.arange(16)))
    laplacian = np.trace(hess, axis1=-2, axis2=-1)
    print(json.dumps({"shapes": [ylm.shape, grad.shape, hess.shape],
                      "trace_error": float(np.abs(laplacian + l * (l + 1) * ylm).max()),
                      "kernels": shh_kernels.__file__, "derive": derive.__file__,
                      "include": shh_kernels.get_include(), "extension": shh_native.__file__,
                      "native_vs_numpy": float(max(np.abs(a - b).max() for a, b in zip((ylm, grad, hess), numpy_path))),
                      "sources": shh_kernels.native.source_dir(),
                      "glsl": shh_kernels.get_glsl_dir(), "hlsl": shh_kernels.get_hlsl_dir(),
                      "scd": float(np.abs(shh_kernels.scd.sh(xyz[:1], 3) - shh_kernels.sh(xyz[:1], 3)).max())}))
""")


def run(cmd, cwd, env, timeout=900):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """(the fresh environment's bin folder, a work folder outside the checkout, its environment)."""
    base = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    # the build requirements of this environment (as the Makefile's install): the binding and the
    # kernel libraries come from the compile cache that the checkout's install filled (the same
    # sources, headers, flags and compiler), so nothing is compiled again
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(base / "dist"),
         str(S.ROOT)], base, env)
    wheels = sorted((base / "dist").glob("shh-*.whl"))
    assert len(wheels) == 1, wheels
    run([sys.executable, "-m", "venv", str(base / "venv")], base, env)
    bin_ = base / "venv" / "bin"
    run([str(bin_ / "pip"), "install", "-q", str(wheels[0])], base, env)
    work = base / "work"
    work.mkdir()
    env = dict(env, PATH=f"{bin_}{os.pathsep}{env.get('PATH', '')}")
    return bin_, work, env


def test_the_wheel_carries_templates_kernels_headers_and_scenes(fresh):
    import zipfile
    wheel = next((fresh[1].parent / "dist").glob("shh-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in ("derive/templates/cpp/band.hpp.jinja", "derive/templates/glsl/kernels.glsl.jinja",
                 "shh_kernels/__init__.py", "shh_kernels/l16.py", "shh_kernels/scd/l16.py",
                 "shh_kernels/include/shh.hpp", "shh_kernels/include/shh_l16.hpp",
                 "shh_kernels/include/scd/shh_l16.hpp", "shh_kernels/include/shhConfig.cmake",
                 "derive/scene/model/scenes/default.toml", "derive/scene/model/scenes/schema.md",
                 "shh_kernels/native.py", "shh_kernels/native_sources/kernels_l16.cpp",
                 "shh_kernels/native_sources/shh_native_abi.h", "shh_kernels/glsl/shh_l16.glsl",
                 "shh_kernels/glsl/shh_grid_l04.glsl", "shh_kernels/glsl/es/shh_grid_l04.glsl",
                 "shh_kernels/glsl/es/shh_l04.glsl", "derive/templates/glsl/es/grid_lookup.glsl.jinja",
                 "derive/viewer/static/viewer.js", "derive/viewer/static/shade.frag", "shh_kernels/hlsl/shh_l16.hlsl",
                 "shh_kernels/hlsl/shh_grid_l04.hlsl"):
        assert path in names, path
    assert any(n.startswith("shh_native.") and n.endswith(".so") for n in names), "no compiled extension"
    # every band count and level compiled (shh_kernels._native_build names the libraries)
    from shh_kernels import _native_build
    libraries = {f"shh_kernels/kernels/{part.name}.so" for bands in range(1, 17) for part in _native_build.parts(bands)}
    assert {n for n in names if n.startswith("shh_kernels/kernels/")} == libraries    # all of them, nothing else
    for module in ("shh_kernels/torch.py", "shh_kernels/jax.py", "shh_kernels/_native_build.py"):
        assert module in names, module
    print(f"wheel: {wheel.name}, {wheel.stat().st_size / 2**20:.1f} MiB")


def test_generate_from_the_wheel(fresh):
    bin_, work, env = fresh
    run([str(bin_ / "shh"), "generate", "--bands", "1-3", "--out", "out"], work, env)
    files = {str(p.relative_to(work / "out")) for p in (work / "out").rglob("*") if p.is_file()}
    assert {"cpp/shh.hpp", "cpp/shh_l03.hpp", "glsl/shh_l03.glsl", "python/shh_kernels/l03.py", "MANIFEST"} <= files
    src = work / "use.cpp"
    src.write_text('#include "shh.hpp"\nint main() { double y[9]; shh::sh<3, double>(0.0, 0.0, 1.0, y); '
                   'return y[0] > 0 ? 0 : 1; }\n')
    run(["g++", "-std=c++17", "-I", str(work / "out" / "cpp"), str(src), "-o", str(work / "use")], work, env)
    run([str(work / "use")], work, env)


def test_audit_from_the_wheel(fresh):
    bin_, work, env = fresh
    r = run([str(bin_ / "shh"), "audit", "--lmax", "2", "--format", "json"], work, env)
    verdicts = json.loads(r.stdout)
    assert verdicts and all(v["status"] for v in verdicts) and {v["equation"] for v in verdicts} >= {"12", "21"}


def test_a_small_scene_from_the_wheel(fresh):
    bin_, work, env = fresh
    (work / "tiny.toml").write_text(SCENE)
    r = run([str(bin_ / "shh"), "scene", "tiny.toml", "--images", "", "--quiet", "--format", "json"], work, env)
    result = json.loads(r.stdout)
    assert result["scene"] == "tiny" and result["adaptive"]["vertices"] > 0
    r = run([str(bin_ / "shh"), "scene", "--list"], work, env)
    assert "close_light" in r.stdout.split()


def test_the_viewer_page_from_the_wheel(fresh):
    """shh view --out from the installed wheel: the page's static files, the GLSL ES shaders of the
    runtime and the grid file, outside the checkout."""
    bin_, work, env = fresh
    (work / "tiny.toml").write_text(SCENE)
    run([str(bin_ / "shh"), "view", "tiny.toml", "--grid", "adaptive", "--out", "page", "--quiet", "--threads", "1"],
        work, env)
    page = work / "page"
    for name in ("index.html", "viewer.js", "scene.json", "scene.bin", "shaders/shade.frag", "grids/adaptive.shhgrid",
                 "images/reference.png"):
        assert (page / name).is_file(), name
    scene = json.loads((page / "scene.json").read_text())
    assert (page / scene["shaders"]["lookup"]).read_text().startswith("// shh_grid_l")
    assert "GLSL ES 3.00" in (page / scene["shaders"]["kernel"]).read_text()


def test_shh_kernels_from_the_wheel(fresh):
    bin_, work, env = fresh
    r = run([str(bin_ / "python"), "-c", HESSIAN], work, env)
    got = json.loads(r.stdout)
    assert got["shapes"] == [[2, 16], [2, 16, 3], [2, 16, 3, 3]]
    assert got["trace_error"] < 1e-12 and got["scd"] < 1e-14
    venv = str(bin_.parent)
    assert got["native_vs_numpy"] < 1e-13   # the compiled extension was built by pip and runs
    for key in ("kernels", "derive", "include", "extension", "sources", "glsl", "hlsl"):  # installed, not the checkout's
        assert got[key].startswith(venv) and not got[key].startswith(str(S.ROOT)), (key, got[key])
    assert pathlib.Path(got["include"], "shh.hpp").is_file()
    # the shaders a GLSL or HLSL user includes, every band, with the grid lookups
    for language in ("glsl", "hlsl"):
        for name in ("shh_l01", "shh_l16", "shh_l16_double", "shh_grid_l16"):
            assert pathlib.Path(got[language], f"{name}.{language}").is_file(), (language, name)


NO_COMPILER = textwrap.dedent("""
    import json, os, pathlib, shutil
    import numpy as np
    import shh_kernels
    from shh_kernels import native
    assert shutil.which("g++") is None and shutil.which("c++") is None and "CXX" not in os.environ
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(64, 3))
    errors = {}
    for dtype in (np.float64, np.float32):
        x = xyz.astype(dtype)
        want = shh_kernels.sh_hessian(x, 16, normalize=True, backend="numpy")
        for name, got in (("sh", (shh_kernels.sh(x, 16, normalize=True),)),
                          ("sh_grad", shh_kernels.sh_grad(x, 16, normalize=True)),
                          ("sh_hessian", shh_kernels.sh_hessian(x, 16, normalize=True)),
                          ("sh_hessian_packed", shh_kernels.sh_hessian(x, 16, normalize=True, packed=True)[:2])):
            errors[f"{name} {np.dtype(dtype).name}"] = max(float(np.abs(a - b).max() / np.abs(b).max())
                                                          for a, b in zip(got, want))
    centers, radii, radiance = np.array([[0.0, 0.0, 3.0]]), np.array([0.5]), np.ones((1, 3))
    values, grads, hess = shh_kernels.light_sum(xyz[:4] * 0.1, centers, radii, radiance, 16, level="hessian")
    lit = bool(np.isfinite(hess).all() and np.abs(values).max() > 0)
    print(json.dumps({"errors": errors, "light_sum": lit, "loaded": sorted(pathlib.Path(p).parent.name for p in native._libraries.values()),
                      "cache": sorted(os.listdir(os.environ["SHH_CACHE_DIR"]))}))
""")


def test_every_level_at_l16_runs_from_the_wheel_without_a_compiler(fresh, tmp_path):
    """No compiler on PATH and an empty compile cache: every kernel of L = 16 (each level, float and
    double, and the lighting kernel) runs from the libraries the wheel carries, and nothing is compiled."""
    bin_, work, env = fresh
    bare = dict(env, PATH=str(bin_), SHH_CACHE_DIR=str(tmp_path / "cache"))
    bare.pop("CXX", None)
    (tmp_path / "cache").mkdir()
    r = run([str(bin_ / "python"), "-c", NO_COMPILER], work, bare)
    got = json.loads(r.stdout)
    assert got["cache"] == [], got["cache"]                       # nothing compiled
    assert set(got["loaded"]) == {"kernels"}, got["loaded"]         # every library from shh_kernels/kernels
    assert got["light_sum"]
    assert len(got["errors"]) == 8
    for name, error in got["errors"].items():
        assert error < (1e-4 if "float32" in name else 1e-12), (name, error)
