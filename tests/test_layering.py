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
    """A newcomer reads the package docstring first: it names every module of the package."""
    import derive.codegen
    import derive.scene
    for package, pattern in ((derive.scene, ":mod:`.{}`"), (derive.codegen, "``{}``")):
        folder = pathlib.Path(package.__file__).parent
        names = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
        names += sorted(p.name for p in folder.iterdir() if (p / "__init__.py").is_file())
        missing = [n for n in names if pattern.format(n) not in package.__doc__]
        assert not missing, f"{package.__name__}'s docstring does not name {missing}"
