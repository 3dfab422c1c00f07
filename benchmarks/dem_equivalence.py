"""Is granflow's DEM statistically the same as LAMMPS's over a long run? (issue 19)

    python benchmarks/dem_equivalence.py [--strain 100] [--seeds 1] [--codes granflow,LAMMPS]
                                         [--inertia sphere,disk] [--develop-strain 150]
                                         [--settle-strain 10] [--quick] [--no-append] [--reanalyse]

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

Each run is kept in benchmarks/_work/equiv_run_<code>_<inertia>_...npz with the settings
it was made with; a later call reuses it (a longer run serves a shorter request: its first
part is the same trajectory), so seeds can be run a few at a time and one code at a time
(``--codes``). granflow's runs checkpoint after every block of snapshots and resume.

Both are measured the same way, by the same code, from snapshots at the same steps (full-step
velocities; LAMMPS's from ``dump custom``): translational and rotational kinetic energy
(0.5 m v^2 and 0.5 I omega^2 with the run's own I = 2/5 or 1/2 m r^2, in m u_w^2), the area
fraction, u and Theta profiles (``ProfileAccumulator``: Theta translational, about the bin's
time-averaged mean), and the wall shear and normal stresses (force on each wall per unit
length averaged over every step; LAMMPS's from the walls' ``contacts`` output through
``fix ave/time``). Errors are block standard errors (``--blocks`` blocks, pooled over seeds).

Verdict. With enough seeds (where an exact permutation test can reach p <= 0.05: 4 runs of
each code, or 4 and 3): the seeds test (``seeds_test``), which takes the runs themselves as the
samples, so the slow flow states that a run's block errors miss enter through the spread
between seeds; equal when p > 0.05. With fewer: the block-error rule, a quantity "equal within
errors" when |difference| < 3 combined standard errors and a profile by its number of bins
outside 3 errors, unless each code's halves differ from each other as much. Appends one row
per inertia to benchmarks/results.jsonl (RESULTS.md).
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


def lammps_loop_time(d: Path) -> float:
    """LAMMPS's own "Loop time of T on 1 procs" [s] from the run's log (nan if absent): its
    run's wall time, not counting the wait for granflow's side of the pair."""
    import re

    log = d / "log.lammps"
    m = re.search(r"Loop time of ([0-9.eE+-]+)", log.read_text()) if log.exists() else None
    return float(m.group(1)) if m else float("nan")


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


def lammps_version() -> str:
    """The version line ``lmp -h`` prints (e.g. "LAMMPS (29 Sep 2021 - Update 2)"), or "unknown"."""
    try:
        out = subprocess.run(["lmp", "-h"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    m = next((ln.strip() for ln in out.splitlines() if ln.strip().startswith("Large-scale")), "")
    return m.split(" - ", 1)[1].strip() if " - " in m else "unknown"


def git_commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


# --------------------------------------------------------------------------- runs on disk
#: what a stored run must share with the one asked for (besides its length) to stand in for it
RUN_KEYS = ("code", "inertia", "k_n_over_m", "dt", "every", "per_block", "develop_strain", "settle_strain",
            "seed", "noise_over_u_w")
NOISE = 1e-6   # seed k > 0: the developed state plus this velocity noise [u_w] per component


def run_file(meta: dict) -> Path:
    """Where one code's run of one seed is kept (the longest made so far with these settings:
    the name carries the development and the snapshot spacing, so a smoke run never takes the
    place of a real one)."""
    quick = "" if meta["k_n_over_m"] == ShearCellParams().k_n_over_m else f"_k{meta['k_n_over_m']:.3g}"
    return WORK / (f"equiv_run_{meta['code'].lower()}_{meta['inertia']}{quick}_dev{meta['develop_strain']:g}"
                   f"+{meta['settle_strain']:g}_every{meta['every']}_seed{meta['seed']}.npz")


def save_run(path: Path, meta: dict, series: dict, blocks, wall: float):
    """One run: its series, profile blocks, wall time and the settings it was made with."""
    from granflow.io.atomic import atomic_path

    WORK.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(repr(sorted(meta.items()))), wall=np.float64(wall),
                     blocks=np.asarray(blocks), **{f"series_{k}": np.asarray(series[k]) for k in SCALARS})


def load_run(path: Path, meta: dict):
    """(series, profile blocks, wall, stored settings) of the stored run at ``path`` cut to ``meta['samples']``
    snapshots, or None if there is none or it is shorter. A run of S strain units from the
    developed state is the first S units of any longer run with the same settings (the same
    trajectory, snapshots at the same steps), so a longer run serves a shorter request. A
    stored run made with other settings stops the script (a cache never serves another case)."""
    if not path.exists():
        return None
    import ast

    with np.load(path) as f:
        stored = dict(ast.literal_eval(str(f["meta"])))
        series = {k: f[f"series_{k}"] for k in SCALARS}
        blocks = f["blocks"]
        wall = float(f["wall"])
    differ = [k for k in RUN_KEYS if stored.get(k) != meta[k]]
    if differ:
        sys.exit(f"{path.name}: made with {', '.join(f'{k} = {stored.get(k)!r}' for k in differ)}, asked for "
                 f"{', '.join(f'{k} = {meta[k]!r}' for k in differ)}: move it away to make the new run")
    n = meta["samples"]
    if stored["samples"] < n:
        return None
    nb = n // meta["per_block"]
    return {k: v[:n] for k, v in series.items()}, blocks[:nb], wall * n / stored["samples"], stored


def legacy_runs(inertia: str, quick: bool, meta_of):
    """Seed 0 of both codes from the combined file of the first version of this script
    (``equiv_series_<inertia>.npz``: 400 snapshots, 20 blocks, 150 + 10 strain units of
    development, one seed) into per-run files, once; ``meta_of(code, seed, samples)`` gives the
    settings that version used (its rows in RESULTS.md say which)."""
    old = WORK / f"equiv_series_{inertia}{'_quick' if quick else ''}.npz"
    if not old.exists():
        return
    with np.load(old) as f:
        for code, tag in (("granflow", "granflow"), ("LAMMPS", "lammps")):
            if f"{tag}_ke_trans_0" not in f.files:
                continue
            series = {k: f[f"{tag}_{k}_0"] for k in SCALARS}
            n_blocks = f[f"{tag}_profile_blocks_0"].shape[0]
            if len(series["ke_trans"]) != 400 or n_blocks != 20:   # not that version's layout
                continue
            meta = meta_of(code, 0, len(series["ke_trans"]))
            if meta is None or run_file(meta).exists():   # other settings than asked for, or done
                continue
            save_run(run_file(meta), meta, series, f[f"{tag}_profile_blocks_0"], float("nan"))


# --------------------------------------------------------------------------- the seeds test
def run_means(series: dict, blocks, acc: ProfileAccumulator):
    """{quantity: (time mean, block standard error)} of one run: ``summary`` of that run alone
    (the scalars and the area fraction, u and Theta profiles, errors the larger of the run's
    blocks and a quarter as many)."""
    return summary([series], [blocks], acc, acc.Ly, len(blocks))


#: the quantities of the seeds test: the six scalars and three profiles
TEST_QUANTITIES = SCALARS + ("prof_nu", "prof_u", "prof_theta")


def seeds_test(runs_a: list, runs_b: list, quantities=TEST_QUANTITIES):
    """Exact permutation test of "the two codes' runs are draws of one distribution".

    ``runs_a``, ``runs_b``: ``run_means`` of each run of code A and B (one per seed). For each
    quantity (a scalar or a profile) z = (mean_A - mean_B) / sqrt(s^2 (1/n_A + 1/n_B)) bin by
    bin, with s^2 the mean over all runs of the squared block error of one run's mean; D_q =
    the mean of z^2 over the bins. The statistic is sum_q D_q. Under "no code difference" the
    runs are exchangeable between the codes (every run starts from the same developed state
    and differs only by its seed), so every split of the n_A + n_B runs into groups of n_A and
    n_B is equally likely: p = the share of splits with a statistic at least the observed one
    (``scipy.stats.permutation_test``, all splits enumerated). The slow flow states that make
    block errors too small (a run's halves share one) enter through the between-run spread
    itself, which is what the permutation measures. Returns (p, {q: (D_q, p_q)}, the smallest
    p the test can give); with a single run of either code there is no test (p nan)."""
    from math import comb

    from scipy.stats import permutation_test

    runs = list(runs_a) + list(runs_b)
    n_a, n_b = len(runs_a), len(runs_b)
    means = {q: np.array([np.atleast_1d(r[q][0]) for r in runs], float) for q in quantities}
    s2 = {q: np.mean(np.array([np.atleast_1d(r[q][1]) for r in runs], float) ** 2, axis=0) for q in quantities}
    scale = 1.0 / n_a + 1.0 / n_b

    def d_q(q, ia, ib):
        with np.errstate(invalid="ignore", divide="ignore"):
            z2 = (means[q][ia].mean(axis=0) - means[q][ib].mean(axis=0)) ** 2 / (s2[q] * scale)
        z2 = z2[np.isfinite(z2)]
        return float(z2.mean()) if z2.size else 0.0

    def test(stat):
        res = permutation_test((np.arange(n_a), np.arange(n_a, n_a + n_b)), stat, permutation_type="independent",
                               vectorized=False, n_resamples=np.inf, alternative="greater")
        return float(res.statistic), float(res.pvalue)

    if min(n_a, n_b) < 2:
        # one run of a code shows nothing of its spread (and scipy needs two per sample)
        nan = float("nan")
        return nan, {q: (d_q(q, np.arange(n_a), np.arange(n_a, n_a + n_b)), nan) for q in quantities}, 1.0
    per = {q: test(lambda ia, ib, q=q: d_q(q, ia, ib)) for q in quantities}
    _, p = test(lambda ia, ib: sum(d_q(q, ia, ib) for q in quantities))
    # equal group sizes: a split and its mirror give the same statistic
    p_min = (2.0 if n_a == n_b else 1.0) / comb(n_a + n_b, n_a)
    return p, per, p_min


def between_seeds(runs: list, q: str) -> list:
    """Mean z^2 over the bins of ``q`` between every pair of one code's runs (their own block
    errors): how far one code differs from itself from one seed to the next."""
    out = []
    for i in range(len(runs)):
        for j in range(i + 1, len(runs)):
            (a, sa), (b, sb) = runs[i][q], runs[j][q]
            with np.errstate(invalid="ignore", divide="ignore"):
                z2 = (np.atleast_1d(a) - np.atleast_1d(b)) ** 2 / (np.atleast_1d(sa) ** 2 + np.atleast_1d(sb) ** 2)
            z2 = z2[np.isfinite(z2)]
            out.append(float(z2.mean()) if z2.size else float("nan"))
    return out


def pair_distances(runs: dict, means: dict):
    """Mean z^2 over the area fraction, u and Theta profiles between each granflow run and each
    LAMMPS run (their own block errors): (pairs of one seed, pairs of two seeds)."""
    twins, others = [], []
    for (sg, _), mg in zip(runs["granflow"], means["granflow"]):
        for (sl, _), ml in zip(runs["LAMMPS"], means["LAMMPS"]):
            d = float(np.mean([between_seeds([mg, ml], q)[0] for q in ("prof_nu", "prof_u", "prof_theta")]))
            (twins if sg == sl else others).append(d)
    return twins, others


def run_granflow(state, p, steps, every, meas: Measure, ckpt: Path, meta: dict | None = None):
    """granflow's run from ``state``: ``steps`` steps, a snapshot into ``meas`` every ``every``
    (the walls' mean force over the steps since the last one); wall seconds of the run. Saves
    the system and the measurement after every block of snapshots to ``ckpt`` and resumes from
    it (a stopped session loses at most one block). ``meta``: the run's settings, kept in the
    checkpoint; one made with other settings (``RUN_KEYS``) or beyond ``steps`` is refused."""
    from granflow.io.atomic import atomic_path

    s = fresh(p, state["x"], state["y"], state["vx"], state["vy"], state["omega"])
    done = 0
    wall0 = 0.0
    if ckpt.exists():
        with np.load(ckpt) as f:
            if meta is not None:
                import ast

                stored = dict(ast.literal_eval(str(f["meta"]))) if "meta" in f.files else {}
                differ = [k for k in RUN_KEYS if stored.get(k) != meta[k]]
                if differ or int(f["done"]) > steps:
                    sys.exit(f"{ckpt.name}: a checkpoint of another run ({', '.join(differ) or 'longer'}): "
                             f"move it away to start this one")
            s = DEMSystem.from_state_dict({k[4:]: f[k] for k in f.files if k.startswith("sys_")})
            meas.prof.load_state_dict({k[5:]: f[k] for k in f.files if k.startswith("prof_")})
            meas.series = {k: list(f[f"series_{k}"]) for k in SCALARS}
            done, wall0 = int(f["done"]), float(f["wall"])
        print(f"  resumed granflow at step {done} of {steps}", file=sys.stderr, flush=True)
    else:
        fresh(p, state["x"], state["y"], state["vx"], state["vy"], state["omega"]).run(1)  # compile
    t0 = time.perf_counter()
    block = every * meas.prof.samples_per_block
    while done < steps:
        n = min(every - done % every, steps - done)
        s.run(n)
        done += n
        if done % every == 0:
            k = max(s.acc[E.A_STEPS], 1.0)
            wall = (-s.acc[E.A_FX_LO] / k, -s.acc[E.A_FY_LO] / k,
                    -s.acc[E.A_FX_HI] / k, -s.acc[E.A_FY_HI] / k)
            s.acc[:] = 0.0
            meas.snapshot(s.P[E.IY], s.P[E.IVX], s.P[E.IVY], s.P[E.IOM], s.P[E.IR], s.P[E.IM], wall)
        if done % block == 0 and done < steps:
            with atomic_path(ckpt) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, done=np.int64(done), wall=np.float64(wall0 + time.perf_counter() - t0),
                             meta=np.array(repr(sorted((meta or {}).items()))),
                             **{f"sys_{k}": v for k, v in s.state_dict().items()},
                             **{f"prof_{k}": v for k, v in meas.prof.state_dict().items()},
                             **{f"series_{k}": np.asarray(meas.series[k]) for k in SCALARS})
    return wall0 + time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strain", type=float, default=100.0, help="strain units each code runs")
    ap.add_argument("--seeds", type=int, default=1,
                    help="runs per code: seed 0 the developed state, k > 0 it plus 1e-6 u_w noise")
    ap.add_argument("--run-seeds", default=None,
                    help="comma list: run only these of the seeds where a run is missing (default all; "
                         "several processes can share the seeds this way)")
    ap.add_argument("--codes", default="granflow,LAMMPS",
                    help="which codes to run where a seed's run is missing (the comparison uses "
                         "every stored run of both)")
    ap.add_argument("--inertia", default="sphere,disk", help="comma list of sphere, disk")
    ap.add_argument("--develop-strain", type=float, default=150.0,
                    help="strain units of development at the quick stiffness")
    ap.add_argument("--settle-strain", type=float, default=10.0,
                    help="then strain units at the paper stiffness before the runs")
    ap.add_argument("--quick", action="store_true",
                    help="run the comparison at the quick stiffness k/m = 1e3 (u_w/d)^2 (9x fewer "
                         "steps per strain unit) instead of the paper's")
    ap.add_argument("--samples", type=int, default=None,
                    help="snapshots per run (default 4 per strain unit: 400 for 100)")
    ap.add_argument("--blocks", type=int, default=None,
                    help="blocks per run for the errors (default one per 5 strain units: 20 for 100)")
    ap.add_argument("--warmup-blocks", type=int, default=1,
                    help="blocks at the start of each run left out of the seeds test (default 1: "
                         "a run and its LAMMPS twin of one seed start from one state and part "
                         "within about a strain unit; 5 strain units of a 50-unit run)")
    ap.add_argument("--no-append", action="store_true", help="print only, record nothing")
    ap.add_argument("--reanalyse", action="store_true",
                    help="no runs: redo the comparison from the stored runs (benchmarks/_work/equiv_run_*.npz)")
    args = ap.parse_args(argv)
    samples = args.samples if args.samples is not None else max(1, int(round(4 * args.strain)))
    blocks = args.blocks if args.blocks is not None else max(2, int(round(args.strain / 5)))
    codes = {c.strip().lower() for c in args.codes.split(",") if c.strip()}
    try:
        run_seeds = None if args.run_seeds is None else {int(k) for k in args.run_seeds.split(",") if k.strip()}
    except ValueError:
        sys.exit(f"--run-seeds {args.run_seeds!r}: a comma list of seed numbers")
    if not codes <= {"granflow", "lammps"}:
        sys.exit(f"--codes {args.codes!r}: allowed granflow, LAMMPS")
    if "lammps" in codes and not args.reanalyse and shutil.which("lmp") is None:
        sys.exit("LAMMPS not found: apt-get install -y lammps (binary lmp), or --codes granflow")
    if samples % blocks:
        sys.exit(f"--samples {samples} must be a multiple of --blocks {blocks}")
    command = "python benchmarks/dem_equivalence.py " + " ".join(argv if argv is not None else sys.argv[1:])
    commit = git_commit()
    lmp_version = lammps_version() if shutil.which("lmp") else "unknown"
    all_ok = True
    for inertia in [s.strip() for s in args.inertia.split(",") if s.strip()]:
        p = ShearCellParams(inertia=inertia)
        if args.quick:
            p = quick_preset(p)
        stiff_txt = (f"quick stiffness k/m = {p.k_n_over_m:.3g} 1/s^2" if args.quick else
                     f"paper stiffness k/m = {p.k_n_over_m:.3g} 1/s^2")
        steps_strain = 1.0 / p.strain_rate / p.dt
        every = max(1, int(round(args.strain * steps_strain / samples)))
        steps = every * samples
        per_block = samples // blocks

        def meta_of(code, seed, n_samples, every=every, per_block=per_block, p=p, inertia=inertia):
            return {"code": code, "inertia": inertia, "k_n_over_m": float(p.k_n_over_m), "dt": float(p.dt),
                    "every": int(every), "per_block": int(per_block), "develop_strain": float(args.develop_strain),
                    "settle_strain": float(args.settle_strain), "seed": int(seed),
                    "noise_over_u_w": 0.0 if seed == 0 else NOISE, "samples": int(n_samples),
                    "version": commit if code == "granflow" else lmp_version}

        # the first version kept seed 0 of both codes in one file, made at 400 snapshots over
        # 100 strain units in 20 blocks after 150 + 10 units of development
        old_every = max(1, int(round(100.0 * steps_strain / 400)))
        legacy_runs(inertia, args.quick,
                    lambda code, seed, n: (meta_of(code, seed, n) if (old_every, 20) == (every, per_block)
                                           and (args.develop_strain, args.settle_strain) == (150.0, 10.0) else None))
        base = None
        runs = {"granflow": [], "LAMMPS": []}
        walls = {"granflow": [], "LAMMPS": []}
        for seed in range(args.seeds):
            found = {c: load_run(run_file(meta_of(c, seed, samples)), meta_of(c, seed, samples)) for c in runs}
            todo = [c for c in runs if found[c] is None and c.lower() in codes and not args.reanalyse
                    and (run_seeds is None or seed in run_seeds)]
            if todo:
                if base is None:
                    base = developed(p, args.develop_strain, args.settle_strain)
                st = dict(base)
                if seed > 0:
                    rng = np.random.default_rng(seed)
                    st["vx"] = st["vx"] + NOISE * p.u_w * rng.standard_normal(st["vx"].size)
                    st["vy"] = st["vy"] + NOISE * p.u_w * rng.standard_normal(st["vy"].size)
                proc = None
                if "LAMMPS" in todo:
                    d = WORK / run_file(meta_of("LAMMPS", seed, samples)).stem.replace("equiv_run_lammps", "equiv_lammps")
                    proc, t0 = start_lammps(st, p, steps, every, d)
                if "granflow" in todo:
                    g = Measure(p, per_block)
                    meta = meta_of("granflow", seed, samples)
                    ckpt = run_file(meta).with_suffix(".ckpt.npz")
                    tg = run_granflow(st, p, steps, every, g, ckpt, meta)
                    save_run(run_file(meta), meta, g.series, g.prof.blocks, tg)
                    ckpt.unlink(missing_ok=True)
                if proc is not None:
                    if proc.wait() != 0:
                        sys.exit(f"LAMMPS failed (see {d / 'log.lammps'})")
                    tl = lammps_loop_time(d)
                    m = Measure(p, per_block)
                    read_lammps(d, p, every, m)
                    meta = meta_of("LAMMPS", seed, samples)
                    save_run(run_file(meta), meta, m.series, m.prof.blocks, tl)
                found = {c: load_run(run_file(meta_of(c, seed, samples)), meta_of(c, seed, samples))
                         for c in runs}
            for c in runs:
                if found[c] is not None:
                    runs[c].append((seed, found[c]))
                    walls[c].append(found[c][2])
            print(f"[{inertia}] seed {seed}: " + ", ".join(
                f"{c} {'KE_t %.4g' % np.mean(found[c][0]['ke_trans']) if found[c] else 'no run'}" for c in runs),
                file=sys.stderr, flush=True)
        if not runs["granflow"] or not runs["LAMMPS"]:
            print(f"[{inertia}] no comparison: runs of seeds {[s for s, _ in runs['granflow']]} (granflow), "
                  f"{[s for s, _ in runs['LAMMPS']]} (LAMMPS)")
            continue
        acc, h = Measure(p, per_block).prof, p.h
        lines = []
        seeds_g = [s for s, _ in runs["granflow"]]
        seeds_l = [s for s, _ in runs["LAMMPS"]]
        # the block-error comparison of the pooled runs, with each code's halves as the control
        gs = summary([r[0] for _, r in runs["granflow"]], [r[1] for _, r in runs["granflow"]], acc, h, blocks)
        ls = summary([r[0] for _, r in runs["LAMMPS"]], [r[1] for _, r in runs["LAMMPS"]], acc, h, blocks)
        controls = {c: halves([r[0] for _, r in rr], [r[1] for _, r in rr], acc, h, blocks) for c, rr in runs.items()}
        ok_blocks, block_lines = compare(gs, ls, p, controls)
        lines += block_lines
        # the seeds test: runs as the samples (needs several seeds of both codes)
        w = max(0, args.warmup_blocks)
        if w >= blocks - 1:
            sys.exit(f"--warmup-blocks {w}: leaves fewer than 2 of the {blocks} blocks")
        means = {c: [run_means({k: np.asarray(v)[w * per_block:] for k, v in r[0].items()}, r[1][w:], acc)
                     for _, r in rr] for c, rr in runs.items()}
        p_all, per, p_min = seeds_test(means["granflow"], means["LAMMPS"])
        seeds_txt = (f"seeds test ({len(seeds_g)} granflow runs, seeds {seeds_g}; {len(seeds_l)} LAMMPS runs, "
                     f"seeds {seeds_l}; each run without its first {w} block(s)): p = {p_all:.3g} (smallest "
                     f"possible {p_min:.3g}); per quantity mean z^2 (p): "
                     + ", ".join(f"{q} {d:.2f} ({pq:.2g})" for q, (d, pq) in per.items()))
        ctrl = {c: {q: between_seeds(means[c], q) for q in ("prof_nu", "prof_u", "prof_theta")}
                for c in means if len(means[c]) > 1}
        if ctrl:
            seeds_txt += "; between seeds of one code, mean z^2 (block errors): " + "; ".join(
                f"{c} " + ", ".join(f"{q} {min(v):.2f}-{max(v):.2f}" for q, v in d.items()) for c, d in ctrl.items())
        # a pair of one seed starts from one state: were such twins closer than other pairs?
        twins, others = pair_distances(runs, means)
        if twins:
            seeds_txt += (f"; granflow-LAMMPS mean z^2 over the three profiles, twins of one seed "
                          f"{np.mean(twins):.2f} ({len(twins)} pairs), runs of other seeds {np.mean(others):.2f} "
                          f"({len(others)} pairs)")
        versions = {c: sorted({str(r[3].get("version", "not recorded")) for _, r in rr}) for c, rr in runs.items()}
        seeds_txt += f"; made with granflow {', '.join(versions['granflow'])}, LAMMPS {', '.join(versions['LAMMPS'])}"
        lines.append(seeds_txt)
        complete = (seeds_g == seeds_l == list(range(args.seeds)))
        if p_min <= 0.05:
            ok = p_all > 0.05
            rule = ("seeds test at 5 % (no difference found" if ok else "seeds test at 5 % (a difference found") + \
                f" with {len(seeds_g)} + {len(seeds_l)} runs)"
        else:
            ok = ok_blocks
            rule = (f"block errors with the halves as control (the seeds test needs more seeds: its smallest "
                    f"possible p is {p_min:.2g})")
        all_ok &= ok
        verdict = "EQUAL within errors" if ok else "NOT equal within errors"
        n_seeds = f"{len(seeds_g)} + {len(seeds_l)} seeds"
        head = (f"[{inertia} inertia, {stiff_txt}] {n_seeds} x {steps / steps_strain:.1f} strain units "
                f"({steps} steps) per run from one developed state: {verdict} by the {rule}")
        print(head)
        for ln in lines:
            print("  " + ln)
        def total(c):
            known = [w for w in walls[c] if math.isfinite(w)]
            unknown = len(walls[c]) - len(known)
            return f"{sum(known):.0f} s" + (f" (+ {unknown} run(s) of an earlier version, not recorded)" if unknown else "")

        wall = f"granflow {total('granflow')}, LAMMPS {total('LAMMPS')} of wall over the runs (side by side)"
        print(f"  wall time: {wall}", flush=True)
        stamp = (f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M')} UTC | "
                 f"{platform.machine()}, nproc {os.cpu_count()} | git {commit}")
        row = (f"- DEM equivalence, shear cell 1528 disks, {stiff_txt}, {inertia} inertia: "
               f"{verdict} by the {rule} ({n_seeds} x {steps / steps_strain:.1f} strain units per run "
               f"after {args.develop_strain:g} quick + {args.settle_strain:g} run-stiffness strain "
               f"units of development; block errors: the larger of {blocks} and {max(2, blocks // 4)} "
               f"blocks per run{'; REANALYSIS of the stored runs' if args.reanalyse else ''}). "
               + "; ".join(lines) + f"; wall time: {wall}"
               f" | {stamp} | `{command.strip()}`")
        if not complete:
            print(f"  partial: seeds {seeds_g} (granflow) and {seeds_l} (LAMMPS) of 0-{args.seeds - 1}; no row recorded")
        if not args.no_append and complete:  # row by row, so a stopped run keeps the finished inertias
            sys.path.insert(0, str(ROOT / "benchmarks"))
            from _record import record

            record(benchmark="dem_equivalence", case=f"shear cell 1528 disks, {stiff_txt}, {inertia} inertia",
                   figure=float(ok), unit="1 = equal within errors (granflow vs LAMMPS)", command=command.strip(),
                   note=row.split(" | ")[0].removeprefix("- "))
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
