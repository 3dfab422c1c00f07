"""Benchmark: the steady Couette solve of both shipped cases, beside scipy's solve_bvp on the
same case, in the same run. Records one row per model in benchmarks/results.jsonl (RESULTS.md).

    .venv/bin/python benchmarks/couette.py [--repeat 3] [--no-append]

granflow's figure is the wall time of the default route (Newton with continuation, from a
uniform start) at the case's default grid, best of ``--repeat`` after one warm-up run; the
best CPU time of the process goes in the note (on a shared machine the wall time also counts
the waits for a core). Beside
it the script prints the solve's work (continuation stages, march steps, Newton iterations,
residual evaluations) and where one more solve's time goes under cProfile (closures, the eps
inversion, the solver's own array code, linear algebra, the rest); cProfile's per-call cost
inflates the parts made of many small calls, so read the split as shares, not as timings. The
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _profile import profile_split  # noqa: E402

HERE = Path(__file__).resolve().parent
CASES = {"S-S": "cases/couette_ss.toml", "S-R-O": "cases/couette_sro.toml"}


def time_ours(case, repeat):
    """Best wall time and best CPU time (of this process: on a shared machine the wall time also
    counts the waits for a core) of ``repeat`` solves after a warm-up."""
    pb = c.problem_from_case(case)
    c.solve(pb, case.numerics.route, case.numerics.rtol)  # warm-up
    best, best_cpu = np.inf, np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        _, ev, stats = c.solve(pb, case.numerics.route, case.numerics.rtol)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
    assert stats.converged
    return best, best_cpu, pb, ev


#: where a function's own time goes in the profile split, by the file it lives in
_PARTS = (("closures", ("granflow/closures/",)), ("eps inversion", ("granflow/continuum/eos.py",)),
          ("residual + Jacobian assembly", ("granflow/continuum/couette1d.py",)),
          ("Newton + continuation", ("granflow/continuum/couette_solve.py",)),
          ("linear algebra", ("scipy/sparse", "scipy/linalg", "_superlu", "gstrf", "gstrs", "gbtr", "lapack")))


def profile_ours(case):
    """(SolveStats, {part: share of the profiled time}, profiled seconds) of one solve."""
    pb = c.problem_from_case(case)
    (_, _, stats), shares, total = profile_split(lambda: c.solve(pb, case.numerics.route, case.numerics.rtol), _PARTS)
    return stats, shares, total


def work_line(label, stats, shares, total):
    split = ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items())
    if hasattr(stats, "march_steps"):
        steps = (f"{stats.stages} Newton stages ({stats.failed_stages} retried), {stats.march_steps} march steps + "
                 f"{stats.iterations - stats.march_steps} Newton iterations = ")
    else:   # a granflow before SolveStats counted its parts
        steps = ""
    return (f"  {label} work: {steps}{stats.iterations} Jacobians, {stats.residual_evaluations} iterates evaluated; "
            f"profiled {total:.3f} s: {split}")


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
    ap.add_argument("--note", default="", help="text added to each row's note (e.g. the machine's load)")
    args = ap.parse_args(argv)
    rows = []
    lines = []
    total = 0.0
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, nproc {os.cpu_count()}"
    for label, path in CASES.items():
        case = granflow.load_case(path)
        ours, ours_cpu, pb, ev = time_ours(case, args.repeat)
        work = work_line(label, *profile_ours(case))
        theirs, res = time_bvp(case, pb, args.repeat)
        total += ours
        dp = abs(np.exp(res.p[1]) / ev.p - 1.0)
        ok = "converged" if res.status == 0 else f"status {res.status}"
        line = (f"Couette steady solve {label}, {case.numerics.n_cells} cells: granflow {ours:.3f} s "
                f"(CPU {ours_cpu:.3f} s), "
                f"solve_bvp {theirs:.3f} s ({ok}, {res.x.size} nodes, P differs {dp:.1e}), "
                f"ratio {theirs / ours:.2f} | {stamp} | {machine} | `.venv/bin/python benchmarks/couette.py`")
        print(line)
        print(work)
        lines.append(line)
        rows.append(dict(benchmark="couette_steady", case=f"{label}, {case.numerics.n_cells} cells", figure=ours,
                         unit="s", peer="scipy solve_bvp", peer_figure=theirs,
                         note=f"solve_bvp {ok}, {res.x.size} nodes, P differs {dp:.1e}; best of {args.repeat}; "
                              f"best CPU time {ours_cpu:.3f} s; "
                              f"{work.strip()}" + (f"; {args.note}" if args.note else "")))
    lines.append(f"Couette steady solve, both models together: granflow {total:.3f} s | {stamp} | {machine}")
    print(lines[-1])
    rows.append(dict(benchmark="couette_steady", case="both models together, 200 cells", figure=total, unit="s",
                     note=f"best of {args.repeat} each" + (f"; {args.note}" if args.note else "")))
    if not args.no_append:
        from _record import commit, record

        # the commit of the granflow measured (another checkout's, when PYTHONPATH points there)
        measured = commit(Path(granflow.__file__).resolve().parent)
        given = argv if argv is not None else sys.argv[1:]
        kept = [a for i, a in enumerate(given)
                if not (a == "--note" or a.startswith("--note=") or (i > 0 and given[i - 1] == "--note"))]
        command = ".venv/bin/python benchmarks/couette.py " + " ".join(kept)
        for row in rows:
            record(command=command.strip(), measured_commit=measured, **row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
