"""The layering is a checked contract: import-linter's contracts in pyproject.toml
([tool.importlinter]) hold, imports inside function bodies included."""
import pathlib
import subprocess
import sys
import tomllib

import support as S


def test_every_import_contract_is_kept():
    lint = pathlib.Path(sys.executable).with_name("lint-imports")
    r = subprocess.run([str(lint), "--no-cache"], cwd=S.ROOT, capture_output=True, text=True)
    contracts = tomllib.loads((S.ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert f"Contracts: {len(contracts)} kept, 0 broken." in r.stdout, r.stdout[-4000:]


def test_the_runtime_is_forbidden_the_generator():
    """The contract users rely on is among those checked, not only implied."""
    contracts = tomllib.loads((S.ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    assert any(c["type"] == "forbidden" and c["source_modules"] == ["shh_kernels"] and c["forbidden_modules"] == ["derive"]
               for c in contracts)


def test_the_scene_and_codegen_packages_name_every_module():
    """A newcomer reads the package docstring first: it names every module of the package (the
    scene's: every subpackage and every module in each)."""
    import derive.codegen
    import derive.scene

    def children(folder):
        modules = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
        return modules, sorted(p.name for p in folder.iterdir() if (p / "__init__.py").is_file())

    folder = pathlib.Path(derive.codegen.__file__).parent
    modules, packages = children(folder)
    missing = [n for n in modules + packages if f"``{n}``" not in derive.codegen.__doc__]
    assert not missing, f"derive.codegen's docstring does not name {missing}"
    folder = pathlib.Path(derive.scene.__file__).parent
    modules, packages = children(folder)
    assert not modules and len(packages) == 6, (modules, packages)
    for sub in packages:
        assert f":mod:`.{sub}`" in derive.scene.__doc__, sub
        inner, _ = children(folder / sub)
        missing = [n for n in inner if f":mod:`.{sub}.{n}`" not in derive.scene.__doc__]
        assert not missing, f"derive.scene's docstring does not name {sub}.{missing}"
