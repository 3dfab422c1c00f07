"""granflow's DEM is statistically LAMMPS's on a small soft shear cell (issue 19).

The cell: 12 x 12 d, area fraction 0.7 (128 disks), quick stiffness k/m = 1e3 (u_w/d)^2, disk
inertia, walls at -/+ u_w, started from ``shear_cell``'s lattice with 0.3 u_w velocities (a pure
numpy construction, so granflow and LAMMPS start from the same state whatever the engine's
round-off). Per seed the measured means are over strain 2-20 (85 200 steps; the trajectories
of the two codes separate well before the end, as chaotic dynamics do): translational and
rotational kinetic energy (snapshots at each strain unit) and the walls' shear and normal
stresses (every step).

Expected values: tests/validation/data/dem_small_cell_lammps.json, LAMMPS runs of the same 24
seeds (seeds 1..24) made by ``python benchmarks/dem_small_cell_reference.py --seeds 24`` (the
file records the commit, machine and date). The test runs granflow on seeds 1..4 and asks
each quantity's granflow mean over those seeds to lie within 3.5 standard errors of LAMMPS's
24-seed mean, the error taken from LAMMPS's seed-to-seed spread s: s sqrt(1/4 + 1/24).

Power: the seed-to-seed spread of this small cell is large (long-lived flow states), so the
error is 11-18 % of each mean and the check only catches shifts of roughly 25 % or more (e.g.
the wall friction 0.5 -> 0.3 of the negative control, z about 5-8; a restitution 0.8 -> 0.6 is
*not* caught, z -2.3 at most). The sharp guard of the contact bookkeeping is
tests/verification/test_dem_history_bookkeeping.py; this one guards the whole pipeline
(export, walls, measurement) against a gross statistical difference.
"""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from granflow.dem import engine as E
from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell

REF = Path(__file__).parent / "data" / "dem_small_cell_lammps.json"
SEEDS = (1, 2, 3, 4)
KEYS = ("ke_trans", "ke_rot", "tau_top", "tau_bottom", "sigma_top", "sigma_bottom")


def cell(seed, **change):
    """The cell of benchmarks/dem_small_cell_reference.py (``cell``), optionally changed."""
    p = quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, inertia="disk",
                                     v0_over_u_w=0.3, seed=seed))
    return replace(p, **change)


def granflow_means(p, strain, from_strain):
    """Per-quantity means over strain units from_strain+1 .. strain (as the reference)."""
    s = shear_cell(p)
    spu = int(round(1.0 / p.strain_rate / p.dt))
    unit = p.mass * p.u_w**2
    series = {k: [] for k in KEYS}
    for _ in range(strain):
        s.acc[:] = 0.0
        s.run(spu)
        n = s.acc[E.A_STEPS]
        et, er = s.kinetic_energy()
        series["ke_trans"].append(et / unit)
        series["ke_rot"].append(er / unit)
        series["tau_top"].append(s.acc[E.A_FX_HI] / n / p.L)
        series["tau_bottom"].append(s.acc[E.A_FX_LO] / n / p.L)
        series["sigma_top"].append(s.acc[E.A_FY_HI] / n / p.L)
        series["sigma_bottom"].append(-s.acc[E.A_FY_LO] / n / p.L)
    return {k: float(np.mean(v[from_strain:strain])) for k, v in series.items()}


def z_scores(change):
    ref = json.loads(REF.read_text())
    runs = [granflow_means(cell(seed, **change), ref["strain"], ref["from_strain"]) for seed in SEEDS]
    out = {}
    for k in KEYS:
        lam = np.asarray(ref["per_seed"][k])
        g = np.mean([r[k] for r in runs])
        se = np.std(lam, ddof=1) * np.sqrt(1.0 / len(SEEDS) + 1.0 / lam.size)
        out[k] = ((g - lam.mean()) / se, g, lam.mean(), se)
    return out


def test_dem_small_cell_statistics_equal_lammps():
    z = z_scores({})
    bad = {k: v for k, v in z.items() if abs(v[0]) > 3.5}
    assert not bad, "granflow vs LAMMPS (z, granflow, LAMMPS, error): " + repr(bad)


def test_dem_small_cell_statistics_check_can_fail():
    """Negative control: wall friction 0.3 instead of 0.5 (the walls drag less) is rejected."""
    z = z_scores({"mu_w": 0.3})
    assert max(abs(v[0]) for v in z.values()) > 3.5, repr(z)
