"""Two runs into one output folder: the second is refused (exit 2, naming the folder and the
holder) while the first goes on to a whole result; a lock left by a run that died is taken
over with a message."""
from __future__ import annotations

import subprocess
import sys
import time

from granflow.cli import main
from granflow.io.netcdf import read_dataset
from granflow.io.paths import LOCK_NAME

from .conftest import CASES_DIR, record, try_refusal

TINY_BIN = ["--set", "numerics.dy=0.02", "--set", "numerics.dy_fine=0.02", "--set", "geometry.height=0.2",
            "--set", "geometry.fill_height=0.14", "--set", "geometry.extension=0.04", "--set", "output.t_end=0.1"]


def _granflow(*argv):
    return subprocess.Popen([sys.executable, "-m", "granflow.cli", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_lock(out, proc, timeout=120):
    lock = out / LOCK_NAME
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if lock.exists() and lock.read_text().strip():
            return lock.read_text().split()[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the first run never took the lock")


def test_second_run_refused_while_the_first_runs(tmp_path, capsys):
    out = tmp_path / "out"
    first = _granflow("run", CASES_DIR / "bin_ss.toml", "--quiet", *TINY_BIN, "-o", out)
    pid = _wait_for_lock(out, first)
    assert pid == str(first.pid)
    outcome, err = try_refusal(capsys, ["run", CASES_DIR / "bin_ss.toml", "--quiet", *TINY_BIN, "-o", out],
                               [repr(str(out)), f"pid {first.pid}", "in use"])
    assert outcome == "refused", err
    outcome, err = try_refusal(capsys, ["study", "beverloo", "--preset", "tiny", "--quiet", "-o", out], ["in use"])
    assert outcome == "refused", err
    stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["bin.nc", "bin.png"]   # no lock, no checkpoints left
    assert read_dataset(out / "bin.nc").attrs["case_name"] == "bin_ss"


def test_two_runs_started_together(tmp_path):
    """Exactly one of two runs started at once wins; the other exits 2 at once, naming the winner."""
    out = tmp_path / "out"
    procs = [_granflow("run", CASES_DIR / "bin_sro.toml", "--quiet", *TINY_BIN, "-o", out) for _ in range(2)]
    done = [p.communicate(timeout=300) for p in procs]
    results = [(p.pid, p.returncode, so, se) for p, (so, se) in zip(procs, done)]
    codes = sorted(r[1] for r in results)
    record("two runs started together into one folder", "refused" if codes == [0, 2] else "accepted wrongly",
           f"exit codes {codes}")
    assert codes == [0, 2], results
    (winner,) = [r for r in results if r[1] == 0]
    (loser,) = [r for r in results if r[1] == 2]
    assert f"pid {winner[0]}" in loser[3] and len(loser[3].strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["bin.nc", "bin.png"]


def test_stale_lock_taken_over(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{dead.pid} elsewhere")
    assert main(["run", str(CASES_DIR / "couette_ss.toml"), "--quiet", "--set", "numerics.n_cells=40", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"pid {dead.pid}" in err and "no longer running" in err
    assert sorted(p.name for p in out.iterdir()) == ["couette.nc", "couette.png"]
