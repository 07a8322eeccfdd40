"""The README's examples run as printed."""
import os
import re
import subprocess
import sys

import support as S

README = (S.ROOT / "README.md").read_text()


def block(lang):
    blocks = re.findall(rf"```{lang}\n(.*?)```", README, re.S)
    assert blocks, f"no {lang} example in the README"
    return blocks[0]


def test_readme_starts_with_the_two_commands():
    first = block("sh").strip().splitlines()
    assert [line.split("#")[0].strip() for line in first] == ["make reproduce", "make test"]


def test_cpp_example():
    # A fixed path, as the cache key names the source; written atomically, as another run may read it.
    src = S.BUILD / "readme_example.cpp"
    src.parent.mkdir(parents=True, exist_ok=True)
    tmp = src.with_name(f".readme_example.{os.getpid()}.cpp")
    tmp.write_text(block("cpp"))
    os.replace(tmp, src)
    exe = S.build_program(src)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert out.startswith("Y_2^1 = ")


def test_python_example(tmp_path):
    # as a user runs it: shh_kernels is installed with the package, nothing is put on the path
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", block("python")], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0 and not r.stderr, r.stderr
    ratios = r.stdout.split("] [")[1].strip(" []\n").split()
    assert [round(float(v), 12) for v in ratios] == [-6.0, -6.0]


def test_glsl_example(tmp_path):
    shader = ("#version 450\n" + (S.GENERATED / "glsl" / "shh_l04.glsl").read_text()
              + "\nlayout(local_size_x = 1) in;\nlayout(std430, binding = 0) buffer B { float o[]; };\n"
              + "uniform vec3 direction;\nvoid main() {\n" + block("glsl") + "o[0] = lap + 6.0 * ylm[7];\n}\n")
    path = tmp_path / "example.comp"
    path.write_text(shader)
    r = subprocess.run(["glslangValidator", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout


def python_block(first_line):
    """The README's Python example that starts with ``first_line``."""
    found = [b for b in re.findall(r"```python\n(.*?)```", README, re.S) if b.startswith(first_line)]
    assert len(found) == 1, f"no single Python example starting with {first_line!r} in the README"
    return found[0]


def _run_as_a_user(code, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_torch_example(tmp_path):
    out = _run_as_a_user(python_block("import torch\n"), tmp_path)
    assert out.split() == ["torch.Size([2,", "81])", "torch.Size([2,", "3])", "torch.Size([2,", "3])"]


def test_jax_example(tmp_path):
    out = _run_as_a_user(python_block("import jax\n"), tmp_path)
    assert out.split() == ["(2,", "3)", "(2,", "3,", "3)"]
