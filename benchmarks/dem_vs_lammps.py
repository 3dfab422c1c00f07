"""granflow's DEM against LAMMPS on the paper's shear cell, in the same run, from the same state.

    python benchmarks/dem_vs_lammps.py [--steps N] [--develop-strain S] [--no-append]

Develops the shear cell (1528 disks; paper stiffness k/m = 8e10 1/s^2, dt = t_c/50) once
(cached under benchmarks/_work/), tiles it 4x along x for the larger cell (6112 disks), then
times the same number of steps from the same state in granflow (one compiled call) and in
LAMMPS (``lmp``, Debian package; pair gran/hooke/history + fix wall/gran, the input
``granflow dem export-lammps`` writes), on 1 core each, and on all cores where the machine has
more than one (LAMMPS: ``mpirun -np N``; granflow: numba threads where its kernel has them).
Records one row per cell and core count in benchmarks/results.jsonl (RESULTS.md).

LAMMPS's figure is its "Loop time" (setup and file reading excluded); granflow's is the wall
time of ``DEMSystem.run`` after a warm-up call (compilation excluded; it is cached on disk).
Before the timings, each cell's line says where granflow's serial step goes (``where_time_goes``:
the kernel's own counters per loop, and what drives each loop's cost).
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from granflow.dem import engine as E  # noqa: E402
from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell  # noqa: E402
from granflow.dem.lammps import data_file, input_script  # noqa: E402
from granflow.dem.system import DEMSystem  # noqa: E402

WORK = ROOT / "benchmarks" / "_work"
RESULTS = ROOT / "benchmarks" / "RESULTS.md"


def developed_state(p: ShearCellParams, strain: float) -> DEMSystem:
    """The cell sheared for ``strain`` units: mostly at the quick stiffness (cheap), then at the
    paper stiffness for the last 2 units so the overlaps relax to the stiff contacts."""
    cache = WORK / f"developed_{strain:g}.npz"
    if cache.exists():
        with np.load(cache) as f:
            return DEMSystem.from_state_dict({k: f[k] for k in f.files})
    q = quick_preset(p)
    s = shear_cell(q)
    t0 = time.perf_counter()
    s.run(int((strain - 2.0) / q.strain_rate / q.dt))
    stiff = DEMSystem(s.field("x"), s.field("y"), s.field("vx"), s.field("vy"), s.field("omega"),
                      0.5 * p.d, p.mass, s.box, p.law, p.dt, p.skin_over_d * p.d, inertia=p.inertia)
    stiff.run(int(2.0 / p.strain_rate / p.dt))
    print(f"developed {strain:g} strain units in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    WORK.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **stiff.state_dict())
    return stiff


def tiled(s: DEMSystem, p: ShearCellParams, nx: int) -> tuple[DEMSystem, ShearCellParams]:
    """The state repeated nx times along x (a cell nx times longer, same developed flow)."""
    from dataclasses import replace

    from granflow.dem.system import Box

    fields = {k: s.field(k) for k in ("x", "y", "vx", "vy", "omega")}
    L = s.box.L
    x = np.concatenate([fields["x"] % L + k * L for k in range(nx)])
    rep = {k: np.tile(v, nx) for k, v in fields.items() if k != "x"}
    box = Box(L=nx * L, Ly=s.box.Ly, walls=True, U_lo=s.box.U_lo, U_hi=s.box.U_hi)
    big = DEMSystem(x, rep["y"], rep["vx"], rep["vy"], rep["omega"], 0.5 * p.d, p.mass, box, p.law,
                    p.dt, p.skin_over_d * p.d, inertia=p.inertia)
    return big, replace(p, L=nx * L)


def time_granflow(s: DEMSystem, steps: int, threads: int) -> float:
    warm = DEMSystem.from_state_dict(s.state_dict())
    warm.threads = threads
    warm.run(10)  # compile or load the cache
    run = DEMSystem.from_state_dict(s.state_dict())
    run.threads = threads
    t0 = time.perf_counter()
    run.run(steps)
    el = time.perf_counter() - t0
    return run.n * steps / el


def where_time_goes(s: DEMSystem, steps: int) -> str:
    """One line: granflow's serial step split by the kernel's own cycle counters
    (``DEMSystem.profile``: rebuild, pairs, walls, integration, us per step) over ``steps``
    steps from ``s``, with what drives each loop's cost: rebuilds per step and the cost of one,
    listed pairs and contacts per disk, ns per listed pair."""
    run = DEMSystem.from_state_dict(s.state_dict())
    run.threads = 1
    c0 = float(run.acc[E.A_CONTACTS]), float(run.acc[E.A_STEPS])
    prof = run.profile(steps)
    contacts = (float(run.acc[E.A_CONTACTS]) - c0[0]) / max(float(run.acc[E.A_STEPS]) - c0[1], 1.0) / run.n
    listed = int(run.nb_start[-1])
    every = 1.0 / prof["rebuilds_per_step"] if prof["rebuilds_per_step"] else float("inf")
    return (f"where granflow's serial step goes ({steps} steps, {prof['wall']:.1f} us a step of wall): rebuild "
            f"{prof['rebuild']:.1f} us (one every {every:.0f} steps, {prof['rebuild_each']:.0f} us each), pairs "
            f"{prof['pairs']:.1f} us ({listed / run.n:.2f} listed pairs and {contacts:.3f} contacts per disk: "
            f"{1e3 * prof['pairs'] / max(listed, 1):.1f} ns per listed pair), walls {prof['walls']:.1f} us, "
            f"integration {prof['integration']:.1f} us, other {prof['other']:.1f} us")


def time_lammps(s: DEMSystem, p: ShearCellParams, steps: int, ranks: int, tag: str) -> float:
    d = WORK / f"lammps_{tag}"
    d.mkdir(parents=True, exist_ok=True)
    (d / "data.cell").write_text(data_file(s, p))
    (d / "in.cell").write_text(input_script(p, "data.cell", steps, thermo_every=10 * steps))
    cmd = ["lmp", "-in", "in.cell", "-log", "log.lammps", "-screen", "none"]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    subprocess.run(cmd, cwd=d, check=True, timeout=3600)
    log = (d / "log.lammps").read_text()
    m = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", log)
    t, _, n_steps, n_atoms = m[-1]
    return int(n_atoms) * int(n_steps) / float(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100000, help="steps timed on the small cell")
    ap.add_argument("--develop-strain", type=float, default=250.0,
                    help="strain units of development (about 250 to settle, docs/physics.md#couette-case)")
    ap.add_argument("--multi-steps-fraction", type=float, default=0.1,
                    help="fraction of --steps timed on all cores (threads can be slow on a busy machine)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="alternate granflow and LAMMPS this many times; keep each one's best")
    ap.add_argument("--no-append", action="store_true", help="print only, do not append to RESULTS.md")
    args = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        sys.exit("LAMMPS not found: apt-get install -y lammps (binary lmp)")
    p = ShearCellParams()
    small = developed_state(p, args.develop_strain)
    big, pbig = tiled(small, p, 4)
    ncores = os.cpu_count() or 1
    core_counts = [1] + ([ncores] if ncores > 1 else [])
    lines, rows = [], []
    stamp = (f"{dt.datetime.now(dt.timezone.utc).strftime('%Y-%m-%d %H:%M')} UTC | "
             f"{platform.machine()}, nproc {ncores}")
    command = "python benchmarks/dem_vs_lammps.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for s, pp, steps, tag in ((small, p, args.steps, "small"), (big, pbig, args.steps // 4, "big")):
        profile = where_time_goes(s, min(steps, 20000))
        print(f"DEM shear cell {s.n} disks: {profile}", flush=True)
        for c in core_counts:
            n_steps = steps if c == 1 else max(100, int(steps * args.multi_steps_fraction))
            # alternate the two so that a load spike on this shared machine hits both alike
            g = lm = 0.0
            for _ in range(args.repeats):
                g = max(g, time_granflow(s, n_steps, c))
                lm = max(lm, time_lammps(s, pp, n_steps, c, f"{tag}_{c}"))
            line = (f"DEM shear cell {s.n} disks, {c} cores: granflow {g / 1e6:.1f} M particle-steps/s, "
                    f"LAMMPS {lm / 1e6:.1f} M particle-steps/s, ratio {g / lm:.2f}")
            print(line, flush=True)
            how = "numba threads" if c > 1 else "serial kernel"
            lines.append(f"{line} | {stamp} | {n_steps} steps from the same developed state, paper "
                         f"stiffness, best of {args.repeats}; granflow {how}, LAMMPS "
                         f"{'mpirun -np ' + str(c) if c > 1 else 'lmp serial'}; {profile} | `{command.strip()}`")
            rows.append(dict(benchmark="dem_vs_lammps", case=f"{s.n} disks, {c} core{'s' if c > 1 else ''}",
                             figure=round(g / 1e6, 2), unit="M particle-steps/s", peer="LAMMPS", peer_figure=round(lm / 1e6, 2),
                             note=f"{n_steps} steps from the same developed state, paper stiffness, best of "
                                  f"{args.repeats}; granflow {how}, LAMMPS {'mpirun -np ' + str(c) if c > 1 else 'lmp serial'}"
                                  + (f"; {profile}" if c == 1 else "")))
    if not args.no_append:
        import sys as _sys

        _sys.path.insert(0, str(ROOT / "benchmarks"))
        from _record import record

        for row in rows:
            record(command=command.strip(), **row)


if __name__ == "__main__":
    main()
