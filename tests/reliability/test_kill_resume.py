"""No run is lost: a run killed (kill -9) or interrupted (SIGINT) at a random point and then
continued with ``--resume`` ends with the result of an uninterrupted run, bit for bit; a run
that fails exits 3 with its last good state where ``--resume`` finds it; a checkpoint is never
overwritten by a run started without ``--resume``.

The runs are started through the CLI as subprocesses; the points are drawn from a seeded
generator, counted from the moment the run is stepping (its checkpoint folder exists).
"""
from __future__ import annotations

import hashlib
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from granflow.cli import main
from granflow.io.netcdf import read_dataset

from .conftest import CASES_DIR, record_run, try_refusal

TINY_BIN = ["--set", "numerics.dy=0.02", "--set", "numerics.dy_fine=0.02", "--set", "geometry.height=0.2",
            "--set", "geometry.fill_height=0.14", "--set", "geometry.extension=0.04", "--set", "output.t_end=0.1",
            "--set", "output.checkpoint_wall_s=0.05"]
BIN = [CASES_DIR / "bin_ss.toml", *TINY_BIN]
SMALL_DEM = ['run.preset="quick"', "geometry.h=0.1", "geometry.L=0.1", "geometry.eps_mean=0.65",
             "run.settle_strain=2", "run.average_strain=8", "run.n_bins=5", "run.n_blocks=2",
             "run.samples_per_block=3", "run.series_strain=0.5", "run.checkpoint_wall_s=0.05"]


def dem(batch_steps):
    return [CASES_DIR / "couette_dem.toml", *[a for s in SMALL_DEM + [f"numerics.batch_steps={batch_steps}"]
                                              for a in ("--set", s)]]


NOT_CONVERGING = [*BIN, "--set", "numerics.max_outer=2", "--set", "numerics.tol_eps=1e-300",
                  "--set", "numerics.tol_vel=1e-300"]
RNG = random.Random(14)


def _start(case_argv, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "granflow.cli", "run", *map(str, case_argv), "--quiet",
                             "-o", str(out), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stepping(proc, out, timeout=240):
    """Wait until the run is in its steps (its checkpoint folder exists); False if it ended first."""
    t0 = time.monotonic()
    while not (out / "checkpoints").exists():
        if proc.poll() is not None:
            return False
        assert time.monotonic() - t0 < timeout, "the run never started stepping"
        time.sleep(0.01)
    return True


def _reference(case_argv, out, capsys):
    """An uninterrupted run (in-process); its wall time."""
    t0 = time.perf_counter()
    assert main(["run", *map(str, case_argv), "--quiet", "-o", str(out)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    return time.perf_counter() - t0


def _differences(a: Path, b: Path) -> list[str]:
    """Names of the variables (and coordinates) of two result files that are not bit-identical."""
    da, db = read_dataset(a), read_dataset(b)
    names = sorted(set(da.variables) | set(db.variables))
    return [k for k in names if k not in da.variables or k not in db.variables
            or da[k].values.dtype != db[k].values.dtype
            or da[k].values.tobytes() != db[k].values.tobytes()]


def _resume_to_end(case_argv, out):
    proc = _start(case_argv, out, "--resume")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    # one line each: the resume, and after a kill -9 the lock of the dead run taken over
    lines = err.strip().splitlines()
    assert "Traceback" not in err and all(line.startswith("granflow: ") for line in lines), err
    assert "resumed from" in lines[-1] or "starting from the beginning" in lines[-1], err
    return err


def _interrupted_then_resumed(what, case_argv, ref_file, out, wall, how):
    """Start a run, stop it (``how``: signal.SIGKILL or SIGINT) at a seeded random point, resume
    it to the end; record whether the result is the reference's bit for bit."""
    delay = RNG.uniform(0.0, 0.7 * wall)
    proc = _start(case_argv, out)
    stepping = _stepping(proc, out)
    time.sleep(delay)
    sent = proc.poll() is None
    if sent:
        proc.send_signal(how)
    _, err = proc.communicate(timeout=300)
    if how == signal.SIGINT and sent:
        # one line, exit 130, no traceback: the checkpoint (or the finished results) named
        assert proc.returncode == 130, (proc.returncode, err)
        assert "Traceback" not in err and "SystemError" not in err, err
        assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
        if "is saved in" in err:
            assert "--resume continues from t = " in err and (out / "checkpoints" / "checkpoint.npz").exists(), err
    elif how == signal.SIGKILL and sent:
        assert proc.returncode == -signal.SIGKILL, (proc.returncode, err)
    assert not (out / f"{ref_file.stem}.png").exists() or (out / f"{ref_file.stem}.nc").exists()
    _resume_to_end(case_argv, out)
    diff = _differences(ref_file, out / ref_file.name)
    when = f"{delay:.2f} s into the steps" if stepping and sent else "after the run ended (nothing to stop)"
    record_run(f"{what} ({how.name} {when})", not diff, f"differs in {diff}")
    assert not diff, diff
    assert sorted(p.name for p in out.iterdir()) == sorted([ref_file.name, ref_file.stem + ".png"])


def test_bin_killed_or_interrupted_then_resumed(tmp_path, capsys):
    ref = tmp_path / "ref"
    wall = _reference(BIN, ref, capsys)
    _interrupted_then_resumed("bin", BIN, ref / "bin.nc", tmp_path / "kill", wall, signal.SIGKILL)
    _interrupted_then_resumed("bin", BIN, ref / "bin.nc", tmp_path / "int", wall, signal.SIGINT)


def test_dem_killed_or_interrupted_then_resumed(tmp_path, capsys):
    # a SIGINT lands inside a compiled batch of 3000 steps: the run answers at the batch's end
    ref = tmp_path / "ref"
    wall = _reference(dem(3000), ref, capsys)
    _interrupted_then_resumed("DEM", dem(3000), ref / "couette_dem.nc", tmp_path / "int", wall, signal.SIGINT)
    ref300 = tmp_path / "ref300"   # batches end elsewhere: another (equally deterministic) run
    wall = _reference(dem(300), ref300, capsys)
    _interrupted_then_resumed("DEM", dem(300), ref300 / "couette_dem.nc", tmp_path / "kill", wall, signal.SIGKILL)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_failing_bin_exits_3_resumes_and_its_checkpoint_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "fail"
    argv = ["run", *map(str, NOT_CONVERGING), "--quiet", "-o", str(out)]
    ckpt = out / "checkpoints" / "checkpoint.npz"
    out.mkdir()   # what a run killed while writing its result leaves: removed by the next run
    stale = out / ".bin.nc.k9abc.tmp"
    stale.write_bytes(b"half a NetCDF file")
    for resume in ([], ["--resume"]):   # the resumed run fails the same way: exit 3 again
        rc = main(argv + resume)
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        ok = (rc == 3 and "Traceback" not in err and lines[-1].startswith("granflow: run stopped: time step fell")
              and "--resume continues from t = " in lines[-1] and ckpt.exists()
              and not any(p.suffix in (".nc", ".png", ".tmp") for p in out.iterdir()))
        ok = ok and len(lines) == (2 if resume else 1) and (not resume or "resumed from" in lines[0])
        record_run(f"bin that cannot converge{' (resumed)' if resume else ''}", ok, repr(err))
        assert ok, (rc, err)
    before = _digest(ckpt)
    outcome, err = try_refusal(capsys, argv, ["--resume", "checkpoint", "remov"])
    assert outcome == "refused", err
    assert _digest(ckpt) == before
