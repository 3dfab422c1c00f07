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


@pytest.mark.parametrize("inertia, k_rot", [("disk", 0.5), ("sphere", 0.4)])
def test_disk_pressed_on_a_moving_wall_slides_then_rolls(tmp_path, inertia, k_rot):
    """One disk pushed onto the bottom wall (moving at -u_w) by a body force of 2e4 m/s^2: Coulomb
    friction accelerates and spins it until it rolls without slipping: the rigid-body limit has
    no slip at the contact point below the centre, whose velocity is v + omega r = -u_w, and the
    one friction impulse J gives m v = J and I omega = J r, so v = -u_w k/(1 + k) and
    omega r = -u_w/(1 + k) with k = I/(m r^2). With LAMMPS installed, its run of the exported law is the same to
    1e-9 of u_w at every 4000 steps (the wall's sliding, its history rescaling and the rolling
    contact over 20 000 steps; the short trajectory test has few such wall contacts)."""
    from granflow.dem.lammps import atoms_data
    from granflow.dem.system import Box, DEMSystem

    p = ShearCellParams(inertia=inertia)
    r, g = 0.5 * p.d, 2.0e4
    box = Box(L=p.L, Ly=p.h, walls=True, periodic_y=False, U_lo=-p.u_w, U_hi=p.u_w, g_y=-g)
    s = DEMSystem(np.array([0.2]), np.array([r * (1 - 1e-4)]), np.zeros(1), np.zeros(1), np.zeros(1), r, p.mass,
                  box, p.law, p.dt, p.skin_over_d * p.d, inertia=inertia)
    steps, every = 20000, 4000
    lammps = None
    if LMP is not None:
        (tmp_path / "data.cell").write_text(atoms_data(s, p.L, p.h, p.d, p.rho_s, "spin"))
        script = input_script(p, "data.cell", steps, dump_every=every, dump_name="dump.cell")
        script = script.replace("fix integrate", f"fix grav all gravity {g!r} vector 0 -1 0\nfix integrate")
        (tmp_path / "in.cell").write_text(script)
        subprocess.run([LMP, "-in", "in.cell", "-log", "none", "-screen", "none"], cwd=tmp_path, check=True,
                       timeout=120)
        lammps = {sn.timestep: sn for sn in parse_dump((tmp_path / "dump.cell").read_text())}
    for step in range(every, steps + 1, every):
        s.run(every)
        if lammps is not None:
            sn = lammps[step]
            assert abs(s.P[E.IVX, 0] - sn["vx"][0]) < 1e-9 * p.u_w
            assert abs(s.P[E.IOM, 0] - sn["omegaz"][0]) * r < 1e-9 * p.u_w
    k = k_rot
    assert s.P[E.IVX, 0] == pytest.approx(-p.u_w * k / (1 + k), rel=1e-6)
    assert s.P[E.IOM, 0] * r == pytest.approx(-p.u_w / (1 + k), rel=1e-6)
