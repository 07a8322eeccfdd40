"""`shh generate --out DIR` leaves either the old tree or the complete new one: an interrupted run
leaves the old tree, a finished run leaves no stale files from earlier options, and concurrent
runs into the same folder do not interleave.  A folder shh generate did not write is not replaced."""
import os
import signal
import subprocess
import sys
import time

import pytest

import support as S
from derive.codegen import emit
from derive.codegen.emit import OutputFolderError, render_all, write_all
from derive.codegen.options import GenerateOptions


def tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def as_bytes(files):
    return {k: v.encode() for k, v in files.items()}


SMALL = GenerateOptions(bands=(1, 2), backends=("cpp", "python"))
OTHER = GenerateOptions(bands=(1, 2, 3), backends=("glsl",), precisions=("float",))


@pytest.fixture(scope="module")
def renders():
    return render_all(SMALL, workers=1), render_all(OTHER, workers=1)


def test_a_second_run_with_other_options_leaves_no_stale_files(tmp_path, renders):
    small, other = renders
    out = tmp_path / "gen"
    write_all(small, out)
    assert tree(out) == as_bytes(small)
    write_all(other, out)
    assert tree(out) == as_bytes(other)  # no cpp/ or python/ left from the first run
    assert sorted(p.name for p in tmp_path.iterdir()) == [".gen.lock", "gen"]  # no staging folders left


class Interrupt(Exception):
    pass


class InterruptedFiles(dict):
    """The files of a generation whose iteration stops halfway, as a Ctrl-C would."""

    def items(self):
        for n, item in enumerate(super().items()):
            if n == len(self) // 2:
                raise Interrupt
            yield item


def test_an_interrupted_run_leaves_the_old_tree(tmp_path, renders):
    small, other = renders
    out = tmp_path / "gen"
    write_all(small, out)
    with pytest.raises(Interrupt):
        write_all(InterruptedFiles(other), out)
    assert tree(out) == as_bytes(small)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".gen.lock", "gen"]


def test_a_crash_between_the_two_renames_is_undone_by_the_next_run(tmp_path, renders, monkeypatch):
    """Where renameat2(RENAME_EXCHANGE) is missing, the swap takes two renames; a crash between
    them leaves the old tree aside, and the next run puts it back before anything else."""
    small, other = renders
    out = tmp_path / "gen"
    write_all(small, out)
    os.rename(out, tmp_path / ".gen.old")  # as the first rename of the fallback swap leaves it
    assert not out.exists()
    with pytest.raises(Interrupt):
        write_all(InterruptedFiles(other), out)  # the next run is interrupted too: the old tree is back
    assert tree(out) == as_bytes(small)


def test_a_killed_run_leaves_the_old_tree_or_the_new_one(tmp_path, renders):
    """SIGKILL a real `shh generate` as soon as it starts writing: the folder holds one whole tree,
    the old one (killed before the swap) or the new one (killed after it), never a mix."""
    small, _ = renders
    new = as_bytes(render_all(GenerateOptions(bands=(1, 2, 3), methods=("ssh", "scd")), workers=1))
    out = tmp_path / "gen"
    write_all(small, out)
    seen_staging = False
    proc = subprocess.Popen([sys.executable, "-m", "derive.cli", "generate", "--bands", "1-3", "--methods", "ssh,scd",
                             "--out", str(out)], cwd=S.ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name.startswith(".gen.new-") for p in tmp_path.iterdir()):
            seen_staging = True
            os.kill(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.002)
    proc.wait()
    assert seen_staging, "the run ended before it could be killed while writing"
    assert tree(out) in (as_bytes(small), new)
    write_all(small, out)  # the next run clears the killed run's staging folder
    assert sorted(p.name for p in tmp_path.iterdir()) == [".gen.lock", "gen"]


def test_concurrent_runs_into_one_folder_do_not_interleave(tmp_path, renders):
    small, other = renders
    out = tmp_path / "gen"
    runs = [subprocess.Popen([sys.executable, "-m", "derive.cli", "generate", *args, "--out", str(out)], cwd=S.ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for args in (["--bands", "1-2", "--backends", "cpp,python"],
                         ["--bands", "1-3", "--backends", "glsl", "--precision", "float"])]
    for run in runs:
        assert run.wait(timeout=600) == 0, run.stderr.read()
    assert tree(out) in (as_bytes(small), as_bytes(other))


def test_a_folder_not_written_by_shh_generate_is_not_replaced(tmp_path, renders):
    small, _ = renders
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(OutputFolderError, match="has no MANIFEST"):
        write_all(small, tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    r = subprocess.run([sys.executable, "-m", "derive.cli", "generate", "--bands", "1", "--out", str(tmp_path / "mine")],
                       cwd=S.ROOT, capture_output=True, text=True)
    assert r.returncode != 0 and "has no MANIFEST" in r.stderr


def test_the_swap_uses_one_atomic_exchange_on_linux(tmp_path, renders, monkeypatch):
    """renameat2(RENAME_EXCHANGE) is available here, so the fallback path is not taken."""
    small, other = renders
    out = tmp_path / "gen"
    write_all(small, out)
    monkeypatch.setattr(emit, "_aside", lambda out: pytest.fail("the two-rename fallback was used"))
    monkeypatch.setattr(emit, "_recover", lambda out: None)
    write_all(other, out)
    assert tree(out) == as_bytes(other)
