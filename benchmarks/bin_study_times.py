"""Whole-run cost of the bin discharges of a finished Beverloo (or paper) study: wall seconds per
simulated second for every run in its cache folder, beside OpenFOAM's figure for this bin on this
machine class. Records rows in study_times.jsonl (STUDY_TIMES.md).

    .venv/bin/python benchmarks/bin_study_times.py results/full/beverloo/runs

Unlike ``benchmarks/bin.py`` (a short window, the machine otherwise idle) this reads the wall time
each run recorded over its whole discharge, start-up and late phase included, while the study ran
its runs side by side on the machine's cores: the figure a user of ``granflow study`` gets.

The peer's figure, 440-1700 s of wall time per simulated second for OpenFOAM v1912
twoPhaseEulerFoam on this bin (4000-8000 cells, serial, and it never reached a steady
discharge), is QUOTED (docs/validation.md#openfoam-on-this-bin), not re-run: OpenFOAM is not installed here.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
from pathlib import Path

from granflow.io.netcdf import read_dataset

HERE = Path(__file__).resolve().parent
OPENFOAM = (440.0, 1700.0)  # [s wall per s simulated], quoted: docs/validation.md#openfoam-on-this-bin


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="a study's bin cache folder (e.g. results/full/beverloo/runs)")
    ap.add_argument("--no-append", action="store_true")
    args = ap.parse_args(argv)
    files = sorted(args.runs.glob("bin-*.nc"))
    if not files:
        print(f"bin_study_times: error: runs: no bin-*.nc in {args.runs}", file=sys.stderr)
        return 2
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, nproc {os.cpu_count()}"
    cmd = "`.venv/bin/python benchmarks/bin_study_times.py " + " ".join(argv if argv is not None else sys.argv[1:]) + "`"
    lines, rows, total = [], [], 0.0
    lo, hi = OPENFOAM
    for f in files:
        a = read_dataset(f).attrs
        wall = float(a.get("run_wall_time_s", a["wall_time"]))
        rate = wall / float(a["sim_time"])
        total += wall
        lines.append(f"- Bin run {a['case_name']} (whole run, {int(a['cells'])} cells, {float(a['sim_time']):.2f} s simulated, "
                     f"{int(a['steps'])} steps, {int(a['rejected_steps'])} rejected): granflow {wall:.0f} s wall = {rate:.0f} s per "
                     f"simulated s ({rate / float(a['cells']):.4f} per cell), OpenFOAM {lo:.0f}-{hi:.0f} s per simulated s "
                     f"(QUOTED, docs/validation.md#openfoam-on-this-bin), ratio {lo / rate:.2f}-{hi / rate:.2f} | {stamp} | {machine} | "
                     f"run side by side with the study's other runs | {cmd}")
        rows.append(dict(benchmark="bin_study_run", case=f"{a['case_name']}, whole run, {int(a['cells'])} cells, "
                         f"{float(a['sim_time']):.2f} s simulated", figure=round(rate, 1), unit="s wall per simulated s",
                         peer="OpenFOAM twoPhaseEulerFoam (quoted, not re-run)", peer_figure=list(OPENFOAM),
                         note=f"{wall:.0f} s wall; {int(a['steps'])} steps, {int(a['rejected_steps'])} rejected; "
                              "run side by side with the study's other runs"))
    lines.append(f"- Bin runs of {args.runs}: {len(files)} runs, {total:.0f} s of wall time summed "
                 f"({total / 3600:.2f} core-hours) | {stamp} | {machine} | {cmd}")
    rows.append(dict(benchmark="bin_study_total", case=f"{len(files)} bin runs of {args.runs}", figure=round(total),
                     unit="s wall summed", note=f"{total / 3600:.2f} core-hours"))
    print("\n".join(lines))
    if not args.no_append:
        from _record import STUDY_TIMES, record

        for row in rows:
            record(command=cmd.strip("`"), path=STUDY_TIMES, **row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
