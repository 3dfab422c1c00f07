"""Issue 14, items 1, 6 and 10: a bad output path is refused before any work (every command
that writes), two runs cannot share an output folder, and files get the umask's mode."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from granflow.cli import main
from granflow.io.atomic import write_text
from granflow.io.paths import LOCK_NAME, OutputLock
from tests.cli_checks import refused

COUETTE = ["cases/couette_ss.toml", "--quiet", "--set", "numerics.n_cells=40"]
TINY = ["--set", "numerics.dy=0.02", "--set", "numerics.dy_fine=0.02", "--set", "geometry.height=0.2",
        "--set", "geometry.fill_height=0.14", "--set", "geometry.extension=0.04", "--set", "output.t_end=0.1"]


_refused = refused


def _commands(out):
    """Every command that writes, with its output at ``out``."""
    return {
        "run": ["run", *COUETTE, "-o", out],
        "run-bin": ["run", "cases/bin_ss.toml", *TINY, "-o", out],
        "study couette": ["study", "couette", "--preset", "tiny", "--quiet", "-o", out],
        "study beverloo": ["study", "beverloo", "--preset", "tiny", "--quiet", "-o", out],
        "study paper": ["study", "paper", "--preset", "tiny", "--quiet", "-o", out],
        "closures plot": ["closures", "plot", "-o", out],
        "dem export-lammps": ["dem", "export-lammps", "cases/couette_dem.toml", out],
    }


@pytest.mark.parametrize("command", list(_commands("X")))
@pytest.mark.parametrize("where", ["a file", "inside a file", "unwritable"])
def test_bad_output_folder_refused_before_work(tmp_path, capsys, monkeypatch, command, where):
    monkeypatch.chdir(tmp_path)
    os.symlink(Path(__file__).resolve().parents[2] / "cases", tmp_path / "cases")
    (tmp_path / "x").write_text("")
    out = {"a file": "x", "inside a file": "x/sub/out", "unwritable": "/proc/granflow-test/out"}[where]
    before = sorted(p.name for p in tmp_path.iterdir())
    _refused(capsys, _commands(out)[command], "-o" if command != "dem export-lammps" else "directory", repr(out))
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert (tmp_path / "x").read_text() == ""


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _refused(capsys, ["run", *COUETTE, "-o", str(ro)], "not writable")
        _refused(capsys, ["run", *COUETTE, "-o", str(ro / "sub")], "not writable")
    finally:
        ro.chmod(0o755)


def test_import_lammps_output_checked_first(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    (tmp_path / "d").mkdir()
    dump = tmp_path / "dump"
    dump.write_text("hello\n")
    _refused(capsys, ["dem", "import-lammps", str(dump), "-o", str(tmp_path / "d")], "is a folder, expected a file")
    _refused(capsys, ["dem", "import-lammps", str(dump), "-o", str(tmp_path / "f" / "p.nc")], "is a file")
    _refused(capsys, ["dem", "import-lammps", str(dump), "-o", "/proc/granflow-test/p.nc"], "not writable")


def test_checkpoints_name_taken_by_a_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "checkpoints").write_text("")
    _refused(capsys, ["run", *COUETTE, "-o", str(out)], "checkpoints", "is a file")


# --------------------------------------------------------------------------- the lock
def test_second_run_into_a_held_folder_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    with OutputLock(out):
        err = _refused(capsys, ["run", *COUETTE, "-o", str(out)], repr(str(out)), f"pid {os.getpid()}", "in use")
        assert LOCK_NAME in err
        _refused(capsys, ["study", "couette", "--preset", "tiny", "--quiet", "-o", str(out)], "in use")
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    assert not out.exists()  # the lock made the folder and leaves it as it found it


def test_stale_lock_of_a_dead_pid_is_taken_over(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{dead.pid} somehost")
    assert main(["run", *COUETTE, "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"lock left by pid {dead.pid}" in err
    assert sorted(p.name for p in out.iterdir()) == ["couette.nc", "couette.png"]


def test_refusal_after_the_lock_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "new" / "out"
    _refused(capsys, ["study", "beverloo", "--preset", "tiny", "-o", str(out), "--quiet", "--grid-dy", "10,5"],
             "at least three")
    assert not (tmp_path / "new").exists()


# --------------------------------------------------------------------------- file modes
def test_written_files_follow_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        assert (write_text(tmp_path / "a.txt", "x").stat().st_mode & 0o777) == 0o640
        assert main(["run", *COUETTE, "-o", str(tmp_path / "out")]) == 0
        for p in (tmp_path / "out").iterdir():
            assert (p.stat().st_mode & 0o777) == 0o640, p
    finally:
        os.umask(old)
    os.umask(0o022)
    try:
        assert (write_text(tmp_path / "b.txt", "x").stat().st_mode & 0o777) == 0o644
    finally:
        os.umask(old)
