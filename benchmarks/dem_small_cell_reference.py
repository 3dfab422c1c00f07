"""LAMMPS reference numbers for the statistical DEM test (tests/validation/test_dem_statistics_vs_lammps.py).

    python benchmarks/dem_small_cell_reference.py [--seeds 24]

The small soft shear cell of the test (12 x 12 d, area fraction 0.7, 128 disks, quick stiffness
k/m = 1e3 (u_w/d)^2, disk inertia, initial velocities 0.3 u_w) is made by
``granflow.dem.cases.shear_cell`` for each seed (a lattice and Gaussian velocities from numpy's
generator: no engine arithmetic involved), exported with ``granflow.dem.lammps`` and run by
LAMMPS (``lmp``) for ``STRAIN`` strain units. Per seed it stores the means over the window
(strain ``FROM`` to ``STRAIN``) of the translational and rotational kinetic energy (snapshots at
every strain unit, in m u_w^2) and of the top and bottom walls' shear and normal stresses
(every step, N/m), measured by benchmarks/dem_equivalence.py's ``Measure`` from the dumps and
the walls' ``contacts`` output. Writes tests/validation/data/dem_small_cell_lammps.json.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from dem_equivalence import ROOT, WORK, Measure, read_lammps, start_lammps  # noqa: E402

from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell  # noqa: E402

OUT = ROOT / "tests" / "validation" / "data" / "dem_small_cell_lammps.json"
STRAIN = 20
FROM = 2
KEYS = ("ke_trans", "ke_rot", "tau_top", "tau_bottom", "sigma_top", "sigma_bottom")


def cell(seed):
    """The test's cell for one seed (the test builds the same one)."""
    return quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, inertia="disk",
                                        v0_over_u_w=0.3, seed=seed))


def steps_per_strain(p):
    return int(round(1.0 / p.strain_rate / p.dt))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=24, help="seeds 1..N")
    args = ap.parse_args(argv)
    per_seed = {k: [] for k in KEYS}
    for seed in range(1, args.seeds + 1):
        p = cell(seed)
        spu = steps_per_strain(p)
        s = shear_cell(p)
        state = {k: s.field(k) for k in ("x", "y", "vx", "vy", "omega")}
        d = WORK / f"small_cell_lammps_{seed}"
        proc, _ = start_lammps(state, p, STRAIN * spu, spu, d)
        if proc.wait() != 0:
            sys.exit(f"LAMMPS failed (see {d / 'log.lammps'})")
        m = Measure(p, 1)
        read_lammps(d, p, spu, m)
        for k in KEYS:
            v = np.asarray(m.series[k])  # index j: the snapshot at strain j+1 (walls: unit j)
            per_seed[k].append(float(v[FROM:STRAIN].mean()))
        print(f"seed {seed}: " + ", ".join(f"{k} {per_seed[k][-1]:.4g}" for k in KEYS), flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    out = {
        "what": ("LAMMPS (lmp 29Sep2021, serial) runs of the small soft shear cell of "
                 "tests/validation/test_dem_statistics_vs_lammps.py, seeds 1..N; per seed the "
                 f"means over strain {FROM}-{STRAIN} of KE_trans, KE_rot (m u_w^2, snapshots at "
                 "each strain unit) and the wall stresses (N/m, every step)"),
        "made_by": "python benchmarks/dem_small_cell_reference.py " + " ".join(argv or sys.argv[1:]),
        "git_commit": commit, "machine": platform.machine(),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "strain": STRAIN, "from_strain": FROM, "seeds": list(range(1, args.seeds + 1)),
        "per_seed": per_seed,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(OUT)


if __name__ == "__main__":
    main()
