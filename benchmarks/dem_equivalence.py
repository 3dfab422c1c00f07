"""Is granflow's DEM statistically the same as LAMMPS's over a long run? (issue 19)

    python benchmarks/dem_equivalence.py [--strain 100] [--seeds 1] [--inertia sphere,disk]
                                         [--develop-strain 150] [--settle-strain 10] [--quick]
                                         [--no-append]

Smoke run (a minute): ``--strain 0.2 --samples 20 --blocks 4 --develop-strain 1
--settle-strain 0.1 --no-append --inertia disk`` (the two codes then still share one trajectory,
so every difference is ~0). ``--quick`` compares at the quick stiffness 1e3 (u_w/d)^2 instead
(9x fewer steps per strain unit, the same code paths).

For each inertia: the paper's shear cell (1528 disks, k/m = 8e10 1/s^2, dt = t_c/50) is
developed once (``--develop-strain`` units at the quick stiffness, then ``--settle-strain``
at the paper's; cached under benchmarks/_work/). From that one state (seed 0), or that state
with a velocity noise of 1e-6 u_w per component (seed k > 0), granflow and LAMMPS (the input
``granflow.dem.lammps`` exports, ``lmp`` serial) each run ``--strain`` strain units
(strain = 2 u_w t / h) side by side, one core each. Both start with a zero contact history
(the data file carries none) and a setup force call without history update.

Both are measured the same way, by the same code, from snapshots at the same steps (full-step
velocities; LAMMPS's from ``dump custom``): translational and rotational kinetic energy
(0.5 m v^2 and 0.5 I omega^2 with the run's own I = 2/5 or 1/2 m r^2, in m u_w^2), the area
fraction, u and Theta profiles (``ProfileAccumulator``: Theta translational, about the bin's
time-averaged mean), and the wall shear and normal stresses (force on each wall per unit
length averaged over every step; LAMMPS's from the walls' ``contacts`` output through
``fix ave/time``). Errors are block standard errors (``--blocks`` blocks, pooled over seeds).

Verdict: a quantity is "equal within errors" when |difference| < 3 combined standard errors;
the profiles by their number of bins outside 3 errors. Appends one row per inertia to
benchmarks/results.jsonl (RESULTS.md).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import platform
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
from granflow.dem.lammps import data_file, input_script, parse_dump  # noqa: E402
from granflow.dem.measure import ProfileAccumulator, block_standard_error  # noqa: E402
from granflow.dem.system import INERTIA_FACTORS, Box, DEMSystem  # noqa: E402

WORK = ROOT / "benchmarks" / "_work"
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
SCALARS = ("ke_trans", "ke_rot", "tau_top", "tau_bottom", "sigma_top", "sigma_bottom")
N_BINS = 40


def fresh(p: ShearCellParams, x, y, vx, vy, om) -> DEMSystem:
    """A system at ``p`` from positions and velocities, zero history (as a LAMMPS read_data)."""
    box = Box(L=p.L, Ly=p.h, walls=True, periodic_y=False, U_lo=-p.u_w, U_hi=p.u_w)
    return DEMSystem(x, y, vx, vy, om, 0.5 * p.d, p.mass, box, p.law, p.dt, p.skin_over_d * p.d,
                     inertia=p.inertia)


def developed(p: ShearCellParams, develop_strain: float, settle_strain: float) -> dict:
    """Fields (by id) of the cell after the development; cached."""
    cache = WORK / (f"equiv_developed_{p.inertia}_{develop_strain:g}_{settle_strain:g}"
                    f"{'' if p.k_n_over_m == ShearCellParams().k_n_over_m else '_quick'}.npz")
    if cache.exists():
        with np.load(cache) as f:
            return {k: f[k] for k in f.files}
    q = quick_preset(p)
    s = shear_cell(q)
    t0 = time.perf_counter()
    s.run(int(round(develop_strain / q.strain_rate / q.dt)))
    f = {k: s.field(k) for k in ("x", "y", "vx", "vy", "omega")}
    stiff = fresh(p, f["x"], f["y"], f["vx"], f["vy"], f["omega"])
    stiff.run(int(round(settle_strain / p.strain_rate / p.dt)))
    f = {k: stiff.field(k) for k in ("x", "y", "vx", "vy", "omega")}
    print(f"[{p.inertia}] developed {develop_strain:g} (quick) + {settle_strain:g} (run stiffness) strain "
          f"units in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    WORK.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **f)
    return f


class Measure:
    """Snapshots into kinetic energies, profiles and wall stresses, the same for both codes."""

    def __init__(self, p: ShearCellParams, samples_per_block: int):
        self.p = p
        self.prof = ProfileAccumulator(p.L, p.h, N_BINS, samples_per_block)
        self.series = {k: [] for k in SCALARS}
        self.k_rot = INERTIA_FACTORS[p.inertia]

    def snapshot(self, y, vx, vy, om, r, m, wall_mean):
        """wall_mean: mean forces of the walls on the particles (fx_lo, fy_lo, fx_hi, fy_hi)
        over the steps since the last snapshot."""
        p = self.p
        unit = p.mass * p.u_w**2
        self.series["ke_trans"].append(0.5 * np.sum(m * (vx**2 + vy**2)) / unit)
        self.series["ke_rot"].append(0.5 * np.sum(self.k_rot * m * r**2 * om**2) / unit)
        fxlo, fylo, fxhi, fyhi = wall_mean
        # on the walls, per unit length: shear = x force on the wall, normal = outward push
        self.series["tau_top"].append(-fxhi / p.L)
        self.series["tau_bottom"].append(-fxlo / p.L)
        self.series["sigma_top"].append(-fyhi / p.L)
        self.series["sigma_bottom"].append(fylo / p.L)
        self.prof.sample(y, vx, vy, r)


def run_granflow(state, p, steps, every, meas: Measure):
    fresh(p, state["x"], state["y"], state["vx"], state["vy"], state["omega"]).run(1)  # compile
    s = fresh(p, state["x"], state["y"], state["vx"], state["vy"], state["omega"])
    done = 0
    t0 = time.perf_counter()
    while done < steps:
        n = min(every - done % every, steps - done)
        s.run(n)
        done += n
        if done % every == 0:
            k = max(s.acc[E.A_STEPS], 1.0)
            # the accumulator has forces on the walls; minus is on the particles
            wall = (-s.acc[E.A_FX_LO] / k, -s.acc[E.A_FY_LO] / k,
                    -s.acc[E.A_FX_HI] / k, -s.acc[E.A_FY_HI] / k)
            s.acc[:] = 0.0
            meas.snapshot(s.P[E.IY], s.P[E.IVX], s.P[E.IVY], s.P[E.IOM], s.P[E.IR], s.P[E.IM], wall)
    return time.perf_counter() - t0


def start_lammps(state, p, steps, every, d: Path):
    d.mkdir(parents=True, exist_ok=True)
    for f in d.glob("*"):
        f.unlink()
    s = fresh(p, state["x"], state["y"], state["vx"], state["vy"], state["omega"])
    (d / "data.cell").write_text(data_file(s, p))
    script = input_script(p, "data.cell", steps, dump_every=every, dump_name="dump.cell",
                          thermo_every=max(1, steps // 20), wall_force_every=every,
                          wall_force_name="walls.txt")
    (d / "in.cell").write_text(script)
    t0 = time.perf_counter()
    proc = subprocess.Popen(["lmp", "-in", "in.cell", "-log", "log.lammps", "-screen", "none"],
                            cwd=d)
    return proc, t0


def read_lammps(d: Path, p, every, meas: Measure):
    walls = np.loadtxt(d / "walls.txt", comments="#", ndmin=2)  # step fxlo fylo fxhi fyhi
    wall_at = {int(r[0]): r[1:] for r in walls}
    text = (d / "dump.cell").read_text()
    for snap in parse_dump(text):
        if snap.timestep == 0:
            continue
        ylo = snap.bounds[1][0]
        r = snap["radius"]
        meas.snapshot(snap["y"] - ylo, snap["vx"], snap["vy"], snap["omegaz"], r,
                      np.full(r.size, p.mass), wall_at[snap.timestep])


def _block_means(v, nb):
    v = np.asarray(v)
    n = v.size // nb
    return np.array([v[i * n:(i + 1) * n].mean() for i in range(nb)])


def summary(series_list, block_list, acc, h, blocks):
    """Means and errors from runs (series dicts, profile block arrays), pooled over runs.

    The error is the larger of the block standard errors with ``blocks`` blocks per run and
    with a quarter as many (4 times longer blocks): the flow has slow, long-lived states and
    the short-block error alone underestimates (it grows with the block length)."""
    out = {}
    coarse = blocks // 4 if blocks // 4 >= 2 else blocks
    for k in SCALARS:
        fine = np.concatenate([_block_means(s[k], blocks) for s in series_list])
        big = np.concatenate([_block_means(s[k], coarse) for s in series_list])
        out[k] = (fine.mean(), max(block_standard_error(fine), block_standard_error(big)))
    B = np.concatenate([np.asarray(b) for b in block_list])
    full = acc._profiles(B.sum(axis=0))
    # the same pooling for the profile blocks (each run's blocks merged by fours)
    merged = np.concatenate([np.asarray(b)[: (len(b) // (blocks // coarse)) * (blocks // coarse)]
                             .reshape(coarse, blocks // coarse, *np.asarray(b).shape[1:]).sum(axis=1)
                             for b in block_list])
    per = np.array([acc._profiles(b) for b in B])
    per_big = np.array([acc._profiles(b) for b in merged])
    se = np.maximum(block_standard_error(per), block_standard_error(per_big))
    for c, k in ((0, "nu"), (1, "u"), (3, "theta")):
        out[f"prof_{k}"] = (full[c], se[c])
    y = acc.y_centres / h
    core = np.abs(y - 0.5) < 0.25
    for c, k in ((0, "core_nu"), (3, "core_theta")):
        vals = per[:, c, :][:, core].mean(axis=1)
        vals_big = per_big[:, c, :][:, core].mean(axis=1)
        out[k] = (full[c][core].mean(), max(block_standard_error(vals), block_standard_error(vals_big)))
    return out


def halves(series_list, block_list, acc, h, blocks):
    """Summaries of the first and second half of each run (the control: a code against itself)."""
    hb = blocks // 2
    first = summary([{k: np.asarray(s[k])[: len(s[k]) // 2] for k in SCALARS} for s in series_list],
                    [np.asarray(b)[:hb] for b in block_list], acc, h, hb)
    second = summary([{k: np.asarray(s[k])[len(s[k]) // 2:] for k in SCALARS} for s in series_list],
                     [np.asarray(b)[hb:2 * hb] for b in block_list], acc, h, hb)
    return first, second


def _z_profiles(a_sum, b_sum, k):
    (a, sa), (b, sb) = a_sum[f"prof_{k}"], b_sum[f"prof_{k}"]
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (a - b) / np.hypot(sa, sb)
    z = z[np.isfinite(z)]
    return int(np.count_nonzero(np.abs(z) > 3.0)), (float(np.mean(z**2)) if z.size else float("nan")), z.size


def compare(g, lm, p, controls=None):
    """Lines of the comparison and the verdict. ``controls``: {"granflow": (first, second),
    "LAMMPS": (first, second)} half-run summaries: a profile that differs between the codes
    by no more than each code's own halves differ from each other is not a code difference."""
    lines = []
    ok = True
    U2 = p.u_w**2
    names = {"ke_trans": "KE_trans/(m u_w^2)", "ke_rot": "KE_rot/(m u_w^2)",
             "tau_top": "tau_top [N/m]", "tau_bottom": "tau_bottom [N/m]",
             "sigma_top": "sigma_top [N/m]", "sigma_bottom": "sigma_bottom [N/m]",
             "core_nu": "core nu", "core_theta": "core Theta/u_w^2"}
    for k in SCALARS + ("core_nu", "core_theta"):
        (a, sa), (b, sb) = g[k], lm[k]
        if k == "core_theta":
            a, sa, b, sb = a / U2, sa / U2, b / U2, sb / U2
        z = (a - b) / math.hypot(sa, sb) if (sa > 0 or sb > 0) else 0.0
        ok &= abs(z) < 3.0
        lines.append(f"{names[k]}: granflow {a:.5g} +- {sa:.2g}, LAMMPS {b:.5g} +- {sb:.2g}, "
                     f"diff {100 * (a - b) / b:+.2f} %, z {z:+.2f}")
    for k in ("nu", "u", "theta"):
        n3, chi, nz = _z_profiles(g, lm, k)
        text = f"{k} profile: {n3} of {nz} bins outside 3 errors, mean z^2 {chi:.2f}"
        # 40 bins: P(any |z| > 3) ~ 10 % by chance; more than 2 is a difference ...
        this_ok = n3 <= 2
        if controls:
            own = {c: _z_profiles(h1, h2, k) for c, (h1, h2) in controls.items()}
            text += " (control, each code's first against second half: " + ", ".join(
                f"{c} {v[0]} bins, mean z^2 {v[1]:.2f}" for c, v in own.items()) + ")"
            # ... unless each code differs from itself at least as much
            this_ok |= chi <= min(v[1] for v in own.values())
        ok &= this_ok
        lines.append(text)
    return ok, lines


def git_commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strain", type=float, default=100.0, help="strain units each code runs")
    ap.add_argument("--seeds", type=int, default=1,
                    help="runs per code: seed 0 the developed state, k > 0 it plus 1e-6 u_w noise")
    ap.add_argument("--inertia", default="sphere,disk", help="comma list of sphere, disk")
    ap.add_argument("--develop-strain", type=float, default=150.0,
                    help="strain units of development at the quick stiffness")
    ap.add_argument("--settle-strain", type=float, default=10.0,
                    help="then strain units at the paper stiffness before the runs")
    ap.add_argument("--quick", action="store_true",
                    help="run the comparison at the quick stiffness k/m = 1e3 (u_w/d)^2 (9x fewer "
                         "steps per strain unit) instead of the paper's")
    ap.add_argument("--samples", type=int, default=400, help="snapshots per run")
    ap.add_argument("--blocks", type=int, default=20, help="blocks per run for the errors")
    ap.add_argument("--no-append", action="store_true", help="print only, record nothing")
    ap.add_argument("--reanalyse", action="store_true",
                    help="no runs: redo the comparison from the series and profile blocks a "
                         "previous run saved (benchmarks/_work/equiv_series_*.npz)")
    args = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        sys.exit("LAMMPS not found: apt-get install -y lammps (binary lmp)")
    if args.samples % args.blocks:
        sys.exit("--samples must be a multiple of --blocks")
    command = "python benchmarks/dem_equivalence.py " + " ".join(argv if argv is not None else sys.argv[1:])
    commit = git_commit()
    all_ok = True
    for inertia in [s.strip() for s in args.inertia.split(",") if s.strip()]:
        p = ShearCellParams(inertia=inertia)
        if args.quick:
            p = quick_preset(p)
        stiff_txt = (f"quick stiffness k/m = {p.k_n_over_m:.3g} 1/s^2" if args.quick else
                     f"paper stiffness k/m = {p.k_n_over_m:.3g} 1/s^2")
        steps_strain = 1.0 / p.strain_rate / p.dt
        every = max(1, int(round(args.strain * steps_strain / args.samples)))
        steps = every * args.samples
        per_block = args.samples // args.blocks
        saved = WORK / f"equiv_series_{inertia}{'_quick' if args.quick else ''}.npz"
        if args.reanalyse:
            with np.load(saved) as f:
                runs = {c: ([{k: f[f"{tag}_{k}_{i}"] for k in SCALARS} for i in range(args.seeds)],
                            [f[f"{tag}_profile_blocks_{i}"] for i in range(args.seeds)])
                        for c, tag in (("granflow", "granflow"), ("LAMMPS", "lammps"))}
            steps = int(len(runs["granflow"][0][0]["ke_trans"])) * every
            tg = tl = float("nan")
        else:
            runs = None
            tg = tl = 0.0
        base = None if args.reanalyse else developed(p, args.develop_strain, args.settle_strain)
        gm, lm = [], []
        for seed in range(0 if args.reanalyse else args.seeds):
            st = dict(base)
            if seed > 0:
                rng = np.random.default_rng(seed)
                st["vx"] = st["vx"] + 1e-6 * p.u_w * rng.standard_normal(st["vx"].size)
                st["vy"] = st["vy"] + 1e-6 * p.u_w * rng.standard_normal(st["vy"].size)
            d = WORK / f"equiv_lammps_{inertia}_{seed}{'_quick' if args.quick else ''}"
            proc, t0 = start_lammps(st, p, steps, every, d)
            g = Measure(p, per_block)
            tg += run_granflow(st, p, steps, every, g)
            if proc.wait() != 0:
                sys.exit(f"LAMMPS failed (see {d / 'log.lammps'})")
            tl += time.perf_counter() - t0
            m = Measure(p, per_block)
            read_lammps(d, p, every, m)
            gm.append(g)
            lm.append(m)
            print(f"[{inertia}] seed {seed}: {steps} steps ({steps / steps_strain:.1f} strain units) each; "
                  f"granflow KE_t {np.mean(g.series['ke_trans']):.4g}, LAMMPS {np.mean(m.series['ke_trans']):.4g}",
                  file=sys.stderr, flush=True)
        if runs is None:
            # the raw series of every run, for a closer look afterwards (and --reanalyse)
            np.savez(saved,
                     **{f"granflow_{k}_{i}": np.asarray(m.series[k]) for i, m in enumerate(gm) for k in SCALARS},
                     **{f"lammps_{k}_{i}": np.asarray(m.series[k]) for i, m in enumerate(lm) for k in SCALARS},
                     **{f"granflow_profile_blocks_{i}": np.array(m.prof.blocks) for i, m in enumerate(gm)},
                     **{f"lammps_profile_blocks_{i}": np.array(m.prof.blocks) for i, m in enumerate(lm)})
            runs = {"granflow": ([m.series for m in gm], [m.prof.blocks for m in gm]),
                    "LAMMPS": ([m.series for m in lm], [m.prof.blocks for m in lm])}
        acc, h = Measure(p, per_block).prof, p.h
        gs = summary(*runs["granflow"], acc, h, args.blocks)
        ls = summary(*runs["LAMMPS"], acc, h, args.blocks)
        controls = {c: halves(*r, acc, h, args.blocks) for c, r in runs.items()}
        ok, lines = compare(gs, ls, p, controls)
        all_ok &= ok
        verdict = "EQUAL within errors" if ok else "NOT equal within errors"
        head = (f"[{inertia} inertia, {stiff_txt}] {args.seeds} seed(s) x {steps / steps_strain:.1f} strain units "
                f"({steps} steps) per code from one developed state: {verdict}")
        print(head)
        for ln in lines:
            print("  " + ln)
        wall = ("reanalysis: see the run's own row" if args.reanalyse else
                f"granflow {tg:.0f} s, LAMMPS {tl:.0f} s side by side")
        print(f"  wall time: {wall}", flush=True)
        stamp = (f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M')} UTC | "
                 f"{platform.machine()}, nproc {os.cpu_count()} | git {commit}")
        row = (f"- DEM equivalence, shear cell 1528 disks, {stiff_txt}, {inertia} inertia: "
                    f"{verdict} ({args.seeds} seed(s) x {steps / steps_strain:.1f} strain units per code "
                    f"after {args.develop_strain:g} quick + {args.settle_strain:g} run-stiffness strain "
                    f"units of development; errors: the larger of {args.blocks} and {max(2, args.blocks // 4)} "
                    f"blocks per run{'; REANALYSIS of the saved series and profile blocks' if args.reanalyse else ''}). "
                    + "; ".join(lines) + f"; wall time: {wall}"
                    f" | {stamp} | `{command.strip()}`")
        if not args.no_append:  # row by row, so a stopped run keeps the finished inertias
            sys.path.insert(0, str(ROOT / "benchmarks"))
            from _record import record

            record(benchmark="dem_equivalence", case=f"shear cell 1528 disks, {stiff_txt}, {inertia} inertia",
                   figure=float(ok), unit="1 = equal within errors (granflow vs LAMMPS)", command=command.strip(),
                   note=row.split(" | ")[0].removeprefix("- "))
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
