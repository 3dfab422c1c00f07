"""Benchmark: wall seconds per simulated second of the bin discharge at about 8000 cells, both
models, beside OpenFOAM's figure for this bin on this machine class. Records rows in results.jsonl.

    .venv/bin/python benchmarks/bin.py [--t-sim 0.1] [--orifice 0.014]

Each model runs the shipped case from the initial fill on two grids: "uniform" (dx = 2 mm,
dy = 5 mm everywhere: 40 x 205 = 8200 cells with the 2.5 cm free-fall channel, the grid of the
issue's 8000-cell goal and of the earlier entries) and "shipped" (the case's own: 2.5 mm rows up
to 20 cm above the plate, 40 x 250 = 10000 cells, and half the time step near the orifice). Two figures per model, wall time
/ simulated time: the start-up, t = 0 to ``--warmup`` (the fill compacts and the outflow starts,
with small steps), and the discharge after it, ``--warmup`` to ``--warmup + --t-sim`` (what
most of a 2 s run costs). Each line then says where a step's time goes: the outer passes per
step and a cProfile split of ten more steps by the step's parts (``PARTS``). Earlier entries of RESULTS.md timed only t = 0.02-0.04 s, inside the
start-up, which is not representative of a whole run.

The peer's figure, 440-1700 s of wall time per simulated second for OpenFOAM v1912
twoPhaseEulerFoam on this bin (4000-8000 cells, serial, 41-85 ms per step, and it never
reached a steady discharge), is QUOTED (docs/validation.md#openfoam-on-this-bin), not re-run here: OpenFOAM
is not installed on this machine.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path

from granflow.continuum.bin2d import BinModel
from granflow.io.case import load_case

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _profile import profile_split  # noqa: E402

HERE = Path(__file__).resolve().parent
CASES = {"S-S": "cases/bin_ss.toml", "S-R-O": "cases/bin_sro.toml"}
GRIDS = {"uniform": ["numerics.dy_fine=0.005"], "shipped": []}   # dy_fine = dy: uniform rows
OPENFOAM = (440.0, 1700.0)  # [s wall per s simulated], quoted: docs/validation.md#openfoam-on-this-bin


#: where a bin step's time goes (``profile_split``), by the module of each part of the step
PARTS = (("closures and properties", ("granflow/closures/", "continuum/bin_properties.py")),
         ("momentum assembly", ("continuum/bin_momentum.py",)),
         ("continuity: transport and eps correction", ("continuum/bin_continuity.py", "continuum/bin_limiters.py")),
         ("granular energy", ("continuum/bin_energy.py",)),
         ("fluidity", ("continuum/bin_fluidity.py",)),
         ("linear solves (stencil BiCGSTAB, SuperLU)", ("continuum/stencil.py", "scipy/sparse", "_superlu")),
         ("numba assembly kernels", ("continuum/bin_kernels.py",)),
         ("Anderson mixing (its least squares)", ("continuum/anderson.py", "numpy/linalg")),
         ("outer passes and step control", ("continuum/bin2d.py", "continuum/bin_dt.py")))


def measure(path, orifice, t_sim, warmup, sets=(), profile_steps=10):
    """Time the start-up (t = 0 to ``warmup``) and the discharge after it (``t_sim``), then
    profile ``profile_steps`` more steps (``PARTS``)."""
    case = load_case(HERE.parent / path, [f"geometry.orifice={orifice}", *sets])
    m = BinModel(case)
    t0 = time.perf_counter()
    while m.time < warmup:
        m.step()
    t1, s0, it0, rej0 = time.perf_counter(), m.time, m.iteration, m.rejections
    start_up = (t1 - t0) / max(m.time, 1e-300), m.iteration, m.rejections
    passes = 0
    while m.time < warmup + t_sim:
        m.step()
        passes += m.last_outer
    wall = time.perf_counter() - t1
    sim = m.time - s0
    steps = m.iteration - it0

    def more():
        for _ in range(profile_steps):
            m.step()

    _, shares, prof_s = profile_split(more, PARTS)
    where = (f"{passes / max(steps, 1):.1f} outer passes a step over the discharge; cProfile of {profile_steps} more "
             f"steps ({prof_s:.1f} s): " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items()))
    return m, wall / sim, steps, m.rejections - rej0, sim, start_up, where


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-sim", type=float, default=0.2, help="simulated seconds timed [s]")
    ap.add_argument("--warmup", type=float, default=0.3, help="simulated seconds before timing [s]")
    ap.add_argument("--orifice", type=float, default=0.014, help="orifice width [m]")
    ap.add_argument("--grid", choices=["uniform", "shipped", "both"], default="both")
    ap.add_argument("--no-append", action="store_true")
    args = ap.parse_args(argv)
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, nproc {os.cpu_count()}"
    load0 = os.getloadavg()[0]
    cmd = "`.venv/bin/python benchmarks/bin.py " + " ".join(argv if argv is not None else sys.argv[1:]) + "`"
    lines, rows = [], []
    grids = list(GRIDS) if args.grid == "both" else [args.grid]
    for grid, (label, path) in ((g, c) for g in grids for c in CASES.items()):
        m, rate, steps, rej, sim, (rate0, steps0, rej0), where = measure(path, args.orifice, args.t_sim, args.warmup,
                                                                          GRIDS[grid])
        cells = m.grid.nx * m.grid.ny
        lo, hi = OPENFOAM
        lines.append(
            f"- Bin discharge {label}, {grid} grid, {cells} cells, D_o = {100 * args.orifice:.1f} cm: granflow "
            f"{rate:.0f} s wall per simulated s over the discharge t = {args.warmup}-{args.warmup + args.t_sim} s "
            f"({steps} steps, {rej} rejected, mean dt {sim / max(steps, 1):.1e} s, W = {m.w_now:.2f} kg/(s m) at "
            f"t = {m.time:.3f} s), {rate0:.0f} s per simulated s over the start-up t = 0-{args.warmup} s "
            f"({steps0} steps, {rej0} rejected); OpenFOAM twoPhaseEulerFoam {lo:.0f}-{hi:.0f} s "
            f"(QUOTED, docs/validation.md#openfoam-on-this-bin, not re-run: not installed here; it never reached a plateau), "
            f"ratio {lo / rate:.2f}-{hi / rate:.2f} (discharge) | {stamp} | {machine} | "
            f"numba assembly (bin_kernels), inner solves to 1e-6, line-preconditioned BiCGSTAB, load average {load0:.1f} -> "
            f"{os.getloadavg()[0]:.1f}; {where} | {cmd}")
        print(lines[-1], flush=True)
        where = f"{label}, {'uniform' if grid == 'uniform' else 'fine-zone (shipped)'} {cells} cells, D_o = {100 * args.orifice:.1f} cm"
        note = (f"{steps} steps, {rej} rejected, W = {m.w_now:.2f} kg/(s m) at t = {m.time:.3f} s; load average "
                f"{load0:.1f} -> {os.getloadavg()[0]:.1f}; {where}")
        rows.append(dict(benchmark="bin_discharge", case=f"{where}, discharge t = {args.warmup}-{args.warmup + args.t_sim} s",
                         figure=round(rate, 1), unit="s wall per simulated s",
                         peer="OpenFOAM twoPhaseEulerFoam (quoted, not re-run)", peer_figure=list(OPENFOAM), note=note))
        rows.append(dict(benchmark="bin_discharge", case=f"{where}, start-up t = 0-{args.warmup} s", figure=round(rate0, 1),
                         unit="s wall per simulated s", note=f"{steps0} steps, {rej0} rejected"))
    if not args.no_append:
        from _record import record

        for row in rows:
            record(command=cmd.strip("`"), **row)


if __name__ == "__main__":
    main()
