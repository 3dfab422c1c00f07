"""Benchmark: the steady Couette solve of both shipped cases, beside scipy's solve_bvp on the
same case, in the same run. Records one row per model in benchmarks/results.jsonl (RESULTS.md).

    .venv/bin/python benchmarks/couette.py [--repeat 3]

granflow's figure is the wall time of the default route (Newton with continuation, from a
uniform start) at the case's default grid, best of ``--repeat`` after one warm-up run. The
peer is ``scipy.integrate.solve_bvp`` on the ODE form (granflow.continuum.couette_bvp) to
tol 1e-6, started from the 20-cell finite-volume solution interpolated onto the same mesh:
a warm start that a solve_bvp user would have to build somehow, so the peer's figure is a
lower bound on its cost.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

import granflow
from granflow.continuum import couette1d as c
from granflow.continuum.couette_bvp import solve_couette_bvp

HERE = Path(__file__).resolve().parent
CASES = {"S-S": "cases/couette_ss.toml", "S-R-O": "cases/couette_sro.toml"}


def time_ours(case, repeat):
    pb = c.problem_from_case(case)
    c.solve(pb, case.numerics.route, case.numerics.rtol)  # warm-up
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        _, ev, stats = c.solve(pb, case.numerics.route, case.numerics.rtol)
        best = min(best, time.perf_counter() - t0)
    assert stats.converged
    return best, pb, ev


def time_bvp(case, pb, repeat):
    coarse = c.problem_from_case(granflow.load_case(case, ["numerics.n_cells=20"]))
    _, ev20, _ = c.solve(coarse, "newton", 1e-10)
    y = pb.y
    guess = dict(u_guess=np.interp(y, coarse.y, ev20.u),
                 theta_guess=np.exp(np.interp(y, coarse.y, np.log(ev20.theta))),
                 eps_guess=np.interp(y, coarse.y, ev20.eps),
                 tau_guess=float(np.mean(ev20.faces["tau"])), p_guess=ev20.p)
    best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = solve_couette_bvp(pb, y, tol=1e-6, **guess)
        best = min(best, time.perf_counter() - t0)
    return best, res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-append", action="store_true", help="print only, record nothing")
    args = ap.parse_args(argv)
    rows = []
    lines = []
    total = 0.0
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, nproc {os.cpu_count()}"
    for label, path in CASES.items():
        case = granflow.load_case(path)
        ours, pb, ev = time_ours(case, args.repeat)
        theirs, res = time_bvp(case, pb, args.repeat)
        total += ours
        dp = abs(np.exp(res.p[1]) / ev.p - 1.0)
        ok = "converged" if res.status == 0 else f"status {res.status}"
        line = (f"Couette steady solve {label}, {case.numerics.n_cells} cells: granflow {ours:.3f} s, "
                f"solve_bvp {theirs:.3f} s ({ok}, {res.x.size} nodes, P differs {dp:.1e}), "
                f"ratio {theirs / ours:.2f} | {stamp} | {machine} | `.venv/bin/python benchmarks/couette.py`")
        print(line)
        lines.append(line)
        rows.append(dict(benchmark="couette_steady", case=f"{label}, {case.numerics.n_cells} cells", figure=ours,
                         unit="s", peer="scipy solve_bvp", peer_figure=theirs,
                         note=f"solve_bvp {ok}, {res.x.size} nodes, P differs {dp:.1e}; best of {args.repeat}"))
    lines.append(f"Couette steady solve, both models together: granflow {total:.3f} s | {stamp} | {machine}")
    print(lines[-1])
    rows.append(dict(benchmark="couette_steady", case="both models together, 200 cells", figure=total, unit="s"))
    if not args.no_append:
        from _record import record

        command = ".venv/bin/python benchmarks/couette.py " + " ".join(argv if argv is not None else sys.argv[1:])
        for row in rows:
            record(command=command.strip(), **row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
