"""granflow and LAMMPS integrate the same shear cell from the same state to the same state.

The exported input (``granflow dem export-lammps``) uses pair gran/hooke/history and fix
wall/gran hooke/history; if the contact law, walls, integrator and mass convention are the same,
the two trajectories agree to round-off amplified by the (chaotic) dynamics over a short run.
Skipped where LAMMPS (``lmp``) is not installed: tests never need LAMMPS.
"""
import shutil
import subprocess

import numpy as np
import pytest

from granflow.dem import engine as E
from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell
from granflow.dem.lammps import data_file, input_script, parse_dump

LMP = shutil.which("lmp")


@pytest.mark.skipif(LMP is None, reason="LAMMPS (lmp) not installed")
@pytest.mark.parametrize("preset, inertia", [("quick", "sphere"), ("paper", "sphere"),
                                             ("paper", "disk")])
def test_dem_same_trajectory_as_lammps(tmp_path, preset, inertia):
    """inertia "disk" is granflow's I = m r^2 / 2 against LAMMPS's ``fix nve/sphere disc``."""
    p = ShearCellParams(v0_over_u_w=0.3, seed=4, inertia=inertia)
    if preset == "quick":
        p = quick_preset(p)
    steps = 1500
    s = shear_cell(p)
    (tmp_path / "data.cell").write_text(data_file(s, p))
    script = input_script(p, "data.cell", steps, dump_every=steps, dump_name="dump.cell")
    (tmp_path / "in.cell").write_text(script)
    subprocess.run([LMP, "-in", "in.cell", "-log", "none", "-screen", "none"], cwd=tmp_path,
                   check=True, timeout=120)
    snaps = parse_dump((tmp_path / "dump.cell").read_text())
    last = snaps[-1]
    assert last.timestep == steps
    s.run(steps)
    ids = last["id"].astype(int) - 1
    x = s.field("x")[ids] % p.L
    y = s.field("y")[ids]
    vx = s.field("vx")[ids]
    vy = s.field("vy")[ids]
    dx = (x - last["x"] + 0.5 * p.L) % p.L - 0.5 * p.L
    # contacts did happen (else the comparison says nothing about the law)
    assert s.acc[E.A_MAXOVL] > 1e-4
    assert np.max(np.abs(dx)) < 1e-9 * p.d
    assert np.max(np.abs(y - last["y"])) < 1e-9 * p.d
    assert np.max(np.abs(vx - last["vx"])) < 1e-7 * p.u_w
    assert np.max(np.abs(vy - last["vy"])) < 1e-7 * p.u_w
    assert np.max(np.abs(s.field("omega")[ids] - last["omegaz"])) < 1e-7 * p.u_w / p.d
