"""The grid file (derive/scene/grid/gridfile.py): what is written is what is read, byte for byte
and lookup for lookup, and a damaged file is refused with its fault named."""
import dataclasses
import json
import struct

import numpy as np
import pytest

from derive.scene.grid import gridfile as F
from derive.scene.grid import lighting, lookup, packed as P
from derive.scene.model import schema
from derive.scene.render import render
from derive.scene.run import simulate
from derive.scene.run.planner import make_plan
from test_scene_planner import DIFFUSE, ONE_LIGHT, TINY

KERNELS = lighting.KernelCalls("numpy")


@pytest.fixture(scope="module")
def built():
    scene = schema.load_scene("default")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=32, height=24),
                                grid=dataclasses.replace(scene.grid, interpolation="hermite"))
    plan = make_plan(scene, compare=True)
    builder = simulate._builder(scene, plan, KERNELS, None)
    hits = render.trace(scene)
    pixels = P.pack_pixels(hits, scene, plan)
    grids = {"uniform": builder.uniform(2), "adaptive": builder.adaptive(scene.grid.tolerance, 600)}
    return scene, plan, pixels, grids


@pytest.mark.parametrize("kind", F.KINDS)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_file_gives_the_grid_back_exactly(built, tmp_path, kind, dtype):
    scene, plan, pixels, grids = built
    content = F.from_grid(grids[kind], kind, scene, plan, dtype)
    back = F.read_grid(F.write_grid(tmp_path / "g.shhgrid", content))
    want, got = content.grid, back.grid
    assert (got.root, got.max_depth, got.bands, got.scheme, got.stored_twists) == \
        (want.root, want.max_depth, want.bands, want.scheme, want.stored_twists)
    assert got.stored_twists == (kind == "adaptive")   # hermite: twists where estimated per vertex
    for name in ("lo", "hi", "nodes", "leaf_corners", "values", "gradients", "twists"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert np.array_equal(back.leaf_level, grids[kind].leaf_level)
    assert np.array_equal(back.leaf_ijk, grids[kind].leaf_ijk)
    assert back.materials.dtype == np.dtype(dtype) and np.array_equal(back.materials, content.materials)
    assert back.material_names == tuple(r.name for r in scene.receivers)
    assert (back.kind, back.scene) == (kind, scene.name)


@pytest.mark.parametrize("kind", F.KINDS)
def test_the_lookup_from_the_file_equals_the_lookup_in_memory(built, tmp_path, kind):
    scene, plan, pixels, grids = built
    content = F.from_grid(grids[kind], kind, scene, plan, np.float64)
    back = F.read_grid(F.write_grid(tmp_path / "g.shhgrid", content))
    from_file = P.PackedPixels(pixels.geometry, pixels.material, back.materials)
    rgb_file, leaves_file, _ = lookup.native_shade(back.grid, from_file)
    rgb, leaves, _ = lookup.native_shade(P.pack(grids[kind]), pixels)
    assert np.array_equal(leaves_file, leaves) and (leaves >= 0).any()
    assert np.array_equal(rgb_file, rgb) and np.abs(rgb).max() > 0


def test_the_same_grid_gives_the_same_bytes_and_every_array_is_aligned(built, tmp_path):
    scene, plan, pixels, grids = built
    content = F.from_grid(grids["adaptive"], "adaptive", scene, plan)
    first = F.write_grid(tmp_path / "a.shhgrid", content).read_bytes()
    second = F.write_grid(tmp_path / "b.shhgrid", F.from_grid(grids["adaptive"], "adaptive", scene, plan)).read_bytes()
    assert first == second
    magic, version, length = struct.unpack_from("<8sII", first)
    assert (magic, version) == (F.MAGIC, F.VERSION) and (16 + length) % 16 == 0
    header = json.loads(first[16:16 + length])
    assert header["bands"] == grids["adaptive"].bands and header["scheme"] == "hermite" and header["convention"] == F.CONVENTION
    for name, entry in header["arrays"].items():
        assert (16 + length + entry["offset"]) % 16 == 0, name
    end = max(16 + length + e["offset"] + e["bytes"] for e in header["arrays"].values())
    assert end <= len(first) < end + 16


def _damaged(raw: bytes, edit) -> bytes:
    _, version, length = struct.unpack_from("<8sII", raw)
    header = json.loads(raw[16:16 + length])
    edit(header)
    text = json.dumps(header).encode()
    text += b" " * (-(16 + len(text)) % 16)
    # the arrays stay where they were relative to the header's end
    return struct.pack("<8sII", F.MAGIC, version, len(text)) + text + raw[16 + length:]


@pytest.mark.parametrize("edit, fault", [
    (lambda h: h.update(scheme="cubic"), "scheme 'cubic'"),
    (lambda h: h.update(kind="octree"), "kind 'octree'"),
    (lambda h: h["domain"].update(lo=[0, 0, 9]), "lo < hi"),
    (lambda h: h["arrays"].pop("values"), "'values' is missing"),
    (lambda h: h["arrays"]["values"].update(shape=[1, 3, 16]), "array values"),
    (lambda h: h.update(stored_twists=False), "twists must be stored exactly"),
    (lambda h: h["arrays"]["nodes"].update(offset=10 ** 9), "runs past the file's end"),
])
def test_a_damaged_header_is_refused_by_name(built, tmp_path, edit, fault):
    scene, plan, pixels, grids = built
    raw = F.write_grid(tmp_path / "g.shhgrid", F.from_grid(grids["adaptive"], "adaptive", scene, plan)).read_bytes()
    bad = tmp_path / "bad.shhgrid"
    bad.write_bytes(_damaged(raw, edit))
    with pytest.raises(F.GridFileError, match=fault.replace("(", r"\(")):
        F.read_grid(bad)


def test_not_a_grid_file_or_a_newer_one_is_refused(built, tmp_path):
    scene, plan, pixels, grids = built
    raw = F.write_grid(tmp_path / "g.shhgrid", F.from_grid(grids["uniform"], "uniform")).read_bytes()
    for data, fault in ((b"PNG" + raw[3:], "no SHHGRID magic"),
                        (raw[:8] + struct.pack("<I", 2) + raw[12:], "format version 2"),
                        (raw[:40], "runs past the file's end")):
        path = tmp_path / "x.shhgrid"
        path.write_bytes(data)
        with pytest.raises(F.GridFileError, match=fault):
            F.read_grid(path)
    with pytest.raises(F.GridFileError, match="kind must be one of"):
        F.from_grid(grids["uniform"], "dense")




def test_shh_scene_exports_both_grids_of_a_comparison(tmp_path, capsys):
    from derive.cli import main
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(mode="adaptive", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE))
    out = tmp_path / "grids"
    assert main(["scene", str(path), "--compare", "--repeats", "1", "--images", "", "--quiet", "--format", "json",
                 "--export-grid", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["grid_files"] == {kind: str(out / "tiny" / f"{kind}.shhgrid") for kind in F.KINDS}
    for kind in F.KINDS:
        back = F.read_grid(data["grid_files"][kind])
        assert back.kind == kind and back.scene == "tiny" and back.material_names == ("floor",)
        assert back.grid.bands == data["bands"] and back.grid.values.dtype == np.float32
        assert len(back.leaf_level) == data[kind]["leaves"]
