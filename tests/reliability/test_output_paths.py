"""Unwritable and odd output paths for every command that writes: each refused before any
work (exit 2, one line naming the path), nothing created, nothing changed."""
from __future__ import annotations

import os

import pytest

from .conftest import left_behind, snapshot, try_refusal

TINY_BIN = ["--set", "numerics.dy=0.02", "--set", "numerics.dy_fine=0.02", "--set", "geometry.height=0.2",
            "--set", "geometry.fill_height=0.14", "--set", "geometry.extension=0.04", "--set", "output.t_end=0.1"]

#: every command that writes a folder, with {out} where the folder goes
FOLDER_COMMANDS = {
    "run couette": ["run", "cases/couette_ss.toml", "--quiet", "-o", "{out}"],
    "run couette_dem": ["run", "cases/couette_dem.toml", "--quiet", "-o", "{out}"],
    "run bin": ["run", "cases/bin_sro.toml", "--quiet", *TINY_BIN, "-o", "{out}"],
    "run --resume": ["run", "cases/couette_sro.toml", "--quiet", "--resume", "-o", "{out}"],
    "study couette": ["study", "couette", "--preset", "tiny", "--quiet", "-o", "{out}"],
    "study beverloo": ["study", "beverloo", "--preset", "tiny", "--quiet", "-o", "{out}"],
    "study paper": ["study", "paper", "--preset", "tiny", "--quiet", "-o", "{out}"],
    "closures plot": ["closures", "plot", "-o", "{out}"],
    "dem export-lammps": ["dem", "export-lammps", "cases/couette_dem.toml", "{out}"],
}


def _odd_folders(tmp):
    """name -> a path no folder can be written at (made in ``tmp``)."""
    (tmp / "afile").write_text("keep")
    os.symlink(tmp / "nowhere", tmp / "broken")
    os.symlink(tmp / "afile", tmp / "tofile")
    paths = {
        "a file": "afile",
        "inside a file": "afile/sub",
        "deep inside a file": "afile/a/b/c",
        "a file with a trailing slash": "afile/",
        "a broken link": "broken",
        "inside a broken link": "broken/sub",
        "a link to a file": "tofile",
        "inside a link to a file": "tofile/x",
        "unwritable (/proc)": "/proc/granflow-reliability/out",
        "unwritable (/sys)": "/sys/granflow-reliability",
    }
    if os.geteuid() != 0:
        ro = tmp / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        paths["read-only folder"] = "ro"
        paths["inside a read-only folder"] = "ro/sub"
    return paths


@pytest.mark.parametrize("command", list(FOLDER_COMMANDS))
def test_odd_output_folders(in_tmp, capsys, command):
    failures = []
    for label, out in _odd_folders(in_tmp).items():
        before = snapshot(in_tmp)
        argv = [a.replace("{out}", out) for a in FOLDER_COMMANDS[command]]
        flag = "directory" if command == "dem export-lammps" else "-o"
        outcome, err = try_refusal(capsys, argv, [flag, repr(out)])
        if outcome != "refused":
            failures.append(f"{label} ({out}): {outcome}: {err.strip()[:200]}")
        new = snapshot(in_tmp) - before
        left_behind(f"{command} -o {out}", sorted(new))
        if new:
            failures.append(f"{label}: left {sorted(new)}")
    assert (in_tmp / "afile").read_text() == "keep"
    if (in_tmp / "ro").exists():
        (in_tmp / "ro").chmod(0o755)
    assert not failures, "\n".join(failures)


def test_odd_output_files_of_import_lammps(in_tmp, capsys):
    from .test_schema_values import _dump

    dump = _dump(in_tmp)
    paths = _odd_folders(in_tmp)
    (in_tmp / "adir").mkdir()
    odd = {**{k: f"{v}/p.nc" for k, v in paths.items() if not v.endswith("/")}, "a folder": "adir",
           "a folder with a slash": "adir/", "a file, then a slash": "afile/"}
    failures = []
    for label, out in odd.items():
        before = snapshot(in_tmp)
        outcome, err = try_refusal(capsys, ["dem", "import-lammps", dump, "--blocks", "2", "-o", out], ["-o"])
        if outcome != "refused":
            failures.append(f"{label} ({out}): {outcome}: {err.strip()[:200]}")
        new = snapshot(in_tmp) - before
        left_behind(f"import-lammps -o {out}", sorted(new))
        if new:
            failures.append(f"{label}: left {sorted(new)}")
    if (in_tmp / "ro").exists():
        (in_tmp / "ro").chmod(0o755)
    assert not failures, "\n".join(failures)


def test_default_output_folder_is_checked_too(in_tmp, capsys):
    """``run`` without -o writes results/<name>: a file named results is refused the same way."""
    (in_tmp / "results").write_text("")
    outcome, err = try_refusal(capsys, ["run", "cases/couette_ss.toml", "--quiet"], ["results"])
    assert outcome == "refused", err
