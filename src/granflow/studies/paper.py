"""The paper's whole study in one call: the Beverloo study (figs 1-2, with the viscosity-cap
comparison) and the Couette study (figs 3-4, with the specularity fit), then ``report.md``.

Every run of both studies goes out at once (dask.distributed), the DEM run first, so both
cores stay busy; finished runs are cached by a hash of their resolved case. Every number in
the report is formatted by this module from the studies' results; none is typed in.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from granflow.studies import beverloo as bv
from granflow.studies import beverloo_report as bvr
from granflow.studies import couette as cs

#: the paper's own figures (its text), shown beside ours
PAPER_BEVERLOO = bv.PAPER
PAPER_COUETTE = ("S-R-O packs the centre near the maximum packing (0.9); S-S, with friction from "
                 "0.6, is less dense there and closer to DEM; both are more dilute than DEM at the "
                 "walls; phi = 0.052 was set by hand against the near-wall DEM velocity")
BEVERLOO_USUAL_C = "0.55-0.65 (3D orifices; the 2D slot form here has no settled value)"


def paper_study(out_dir="results", preset="quick", scheduler=None, progress=True, cap=10.0, grids=None,
                dem=False):
    """Run both studies into ``out_dir`` and write ``out_dir/report.md``; returns its path.
    ``grids``: the Beverloo grid check's levels (``beverloo.grid_levels``), default its own.
    ``dem``: the DEM bin at the four orifices beside both models in the Beverloo section, with
    the conventions table (hours of DEM; cached with the closures study's yardstick). The quick
    and tiny presets also run the small DEM bin (``dem_bin_yardstick.small_dem_bin_case``: minutes,
    so ``make run`` has particles in the bin too), reported in a section of its own."""
    from granflow.studies.dem_bin_yardstick import small_dem_bin_case
    from granflow.studies.runs import run_many

    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    # send every run of both studies out together, the longest (the DEM runs) first
    dem_case, cont_cases = cs.study_cases(preset)
    bin_entries = bv.study_cases(preset, cap, grids=grids)
    dem_bins = []
    if dem:
        from granflow.studies.dem_bin_yardstick import dem_bin_cases

        dem_bins = [case for _, case in dem_bin_cases(preset, bv.ORIFICES)]
    small = small_dem_bin_case(preset)
    small_bins = [small] if small is not None else []
    couette_runs = out_dir / "couette" / "runs"
    beverloo_runs = out_dir / "beverloo" / "runs"
    cases = [*dem_bins, dem_case, *small_bins, *cont_cases.values(), *(e[2] for e in bin_entries)]
    dirs = ([out_dir / "closures" / "runs"] * len(dem_bins) + [couette_runs] + [beverloo_runs] * len(small_bins)
            + [couette_runs] * len(cont_cases) + [beverloo_runs] * len(bin_entries))
    paths = run_many(cases, dirs, scheduler=scheduler, progress=progress, description="paper runs")
    small_run = None
    if small is not None:
        from granflow.io.netcdf import read_dataset

        small_run = (small, read_dataset(paths[len(dem_bins) + 1]))
    t_runs = time.perf_counter() - t0
    couette = cs.couette_study(out_dir, preset, fit_phi=True, scheduler=scheduler, progress=progress)
    beverloo = bv.beverloo_study(out_dir, preset, cap=cap, scheduler=scheduler, progress=progress, grids=grids,
                                 dem=dem)
    total = time.perf_counter() - t0
    resolved = {f"{c.kind}/{c.name}": c.model_dump(mode="json") for c in cases}
    from granflow.io.atomic import write_text

    write_text(out_dir / "cases_resolved.json", json.dumps(resolved, indent=1, sort_keys=True))
    text = render_report(couette, beverloo, preset, cap, {"all runs": t_runs, "whole study": total},
                         out_dir, small_run)
    return write_text(out_dir / "report.md", text)


# --------------------------------------------------------------------------- the report
def _fmt(x, spec=".3g"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _machine_line():
    from granflow import __version__
    from granflow.io.netcdf import git_commit

    return (f"granflow {__version__} (git {git_commit()[:10] or 'n/a'}), Python {platform.python_version()}, "
            f"{platform.machine()} with {os.cpu_count()} cores, "
            f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")


def beverloo_section(study, cap):
    lines = ["## Bin discharge and Beverloo's law (paper figs 1-2)", "",
             f"{bv.PRESET_NOTE.get(study.preset, study.preset)}.", "",
             "![fig 1: discharge rate against time](beverloo/fig1_discharge.png)", "",
             "![fig 2: plateau rate against Beverloo](beverloo/fig2_beverloo.png)", "",
             "| model | C (ours, 95 % interval) | C (paper) | exponent of D_o (ours) | exponent (paper) |",
             "|---|---|---|---|---|"]
    nan4 = (math.nan,) * 4
    for model in dict.fromkeys([*PAPER_BEVERLOO, *study.fits]):
        c, c_ci, b, b_ci = study.fits.get(model, nan4)  # n/a: no run of this model found a plateau
        paper_c, paper_b = PAPER_BEVERLOO.get(model, (None, None))
        lines.append(f"| {model} | {_fmt(c)} +- {_fmt(c_ci, '.2g')} | {_fmt(paper_c)} | "
                     f"{_fmt(b)} +- {_fmt(b_ci, '.2g')} | {_fmt(paper_b)} |")
    lines += ["", f"Beverloo's usual C: {BEVERLOO_USUAL_C}.", ""]
    main = [r for r in study.rows if r["role"] == "main"]
    lines += ["| model | D_o [cm] | plateau found | W [kg/(s m)] | C of the run | largest eps | wall time [s] |",
              "|---|---|---|---|---|---|---|"]
    for r in main:
        lines.append(f"| {r['model']} | {r['D_o'] * 100:.1f} | {'yes' if r['found'] else 'NO'} | {_fmt(r['W'])} | "
                     f"{_fmt(r['C'])} | {_fmt(r['eps_reached'], '.4f')} | {_fmt(float(r['wall']), '.0f')} |")
    lines += bvr.check_lines(study.rows)    # the fill-height and grid checks, where the preset has them
    reading = []
    ss, sro = study.fits.get("S-S"), study.fits.get("S-R-O")
    if ss and sro:
        lower = all(rs["W"] < rq["W"] for rs in main if rs["model"] == "S-R-O"
                    for rq in main if rq["model"] == "S-S" and rq["D_o"] == rs["D_o"] and rq["found"] and rs["found"])
        reading.append(f"S-R-O discharges {'more slowly than' if lower else 'NOT always more slowly than'} S-S at "
                       f"every orifice (the paper: slower); C = {_fmt(ss[0])} (S-S) and {_fmt(sro[0])} (S-R-O) "
                       f"against the paper's 1.08 and 0.61; exponents {_fmt(ss[2])} and {_fmt(sro[2])} against "
                       f"1.4 and 1.9.")
    pairs = bvr.cap_pairs(study.rows)
    ratios = [c["W"] / r["W"] for _, r, c in pairs if c["found"]]
    if ratios:
        reading.append(f"Capping mu_f at {cap:g} Pa s (100 poise) multiplies the S-S plateau rate by "
                       f"{_fmt(min(ratios))} to {_fmt(max(ratios))} (mean {_fmt(float(np.mean(ratios)))}) over "
                       f"the orifices; the paper reports about 2.")
    peaks = [bvr.peak_w(c) / r["W"] for _, r, c in pairs if not c["found"]]
    if peaks:
        reading.append(f"{len(peaks)} of the {len(pairs)} capped runs reach no plateau: their rate keeps changing as "
                       f"the bed drains, like a liquid's; their peak rate is {_fmt(min(peaks))} to {_fmt(max(peaks))} "
                       f"times the uncapped plateau.")
    if any(r["model"] == "DEM" for r in main):
        lines += ["", "Beverloo on one convention, DEM beside both models: [conventions.md](beverloo/conventions.md).", ""]
    dem = {r["D_o"]: r for r in main if r["model"] == "DEM" and r["found"]}
    if dem:
        # which continuum model's W itself is nearer the particles', orifice by orifice
        for model in ("S-S", "S-R-O"):
            rel = [(r["W"] - dem[r["D_o"]]["W"]) / dem[r["D_o"]]["W"] for r in main
                   if r["model"] == model and r["found"] and r["D_o"] in dem]
            if rel:
                reading.append(f"{model}'s W is {_fmt(100 * min(rel), '+.0f')} to {_fmt(100 * max(rel), '+.0f')} % "
                               f"off the DEM bin's at the {len(rel)} orifice(s) the DEM has.")
    missing = [r for r in main if not r["found"]]
    if missing:
        reading.append(f"{len(missing)} of {len(main)} runs found no plateau: their W does not enter the fits.")
    lines += ["", "Reading: " + " ".join(reading) if reading else "", ""]
    return lines


def small_bin_section(case, ds, beverloo):
    """The small DEM bin of the quick presets: its plateau W with the evidence that it is one
    (the detector's window, the two halves, the trend of the block means, the crossing count
    against the slab flux), its bulk density and C on it, the overlaps; C of the continuum
    models beside it, labelled, since their bins are other bins."""
    a = ds.attrs
    g = case.geometry
    found = bool(a.get("plateau_found", 0))
    lines = ["## The bin with particles: a small DEM bin", "",
             f"QUICK PRESET: the DEM bin `{case.name}`, {g.width * 100:g} cm wide, a {g.fill_height * 100:g} cm bed "
             f"held by recycling, D_o = {g.orifice * 100:g} cm, {int(a.get('n_particles', 0))} disks of "
             f"{case.particles.d * 1000:g} mm +-{case.particles.spread * 100:g} %, dt = t_c/{case.numerics.dt_over_tc:g}: "
             "small enough for `make run`, not the Beverloo study's bin or orifices (`--dem` adds those).", "",
             "| quantity | value |", "|---|---|",
             f"| plateau found | {'yes' if found else 'NO'} |",
             f"| W [kg/(s m)] | {_fmt(float(a.get('W_plateau', math.nan)))} +- "
             f"{_fmt(float(a.get('W_plateau_err', math.nan)), '.2g')} |",
             f"| plateau window [s] | {_fmt(float(a.get('plateau_t_start', math.nan)))} - "
             f"{_fmt(float(a.get('plateau_t_end', math.nan)))} |",
             f"| W of the halves [kg/(s m)] | {_fmt(float(a.get('W_first_half', math.nan)))} / "
             f"{_fmt(float(a.get('W_second_half', math.nan)))} |",
             f"| trend of the block means [relative] | {_fmt(float(a.get('W_block_trend', math.nan)), '+.2g')} |",
             f"| W from the crossing count / the slab flux | {_fmt(float(a.get('W_count_plateau', math.nan)))} / "
             f"{_fmt(float(a.get('W_slab_plateau', math.nan)))} |",
             f"| rho_B [kg/m^3] (area fraction {_fmt(float(a.get('eps_bulk', math.nan)), '.3f')}) | "
             f"{_fmt(float(a.get('rho_B', math.nan)), '.4g')} |",
             f"| C on its own rho_B | {_fmt(float(a.get('C_beverloo', math.nan)))} |",
             f"| largest overlap / d (fill; discharge) | {_fmt(float(a.get('overlap_max', math.nan)), '.3f')}; "
             f"{_fmt(float(a.get('overlap_max_discharge', math.nan)), '.3f')} |",
             f"| wall time [s] | {_fmt(float(a.get('run_wall_time_s', math.nan)), '.0f')} |", ""]
    fits = "; ".join(f"{m} {_fmt(beverloo.fits[m][0])}" for m in ("S-S", "S-R-O") if m in beverloo.fits)
    if fits:
        lines += [f"C of the continuum models on their own rho_B, from their bins above (other bins, other "
                  f"orifices): {fits}.", ""]
    return lines


def couette_section(study):
    lines = ["## Couette cell: DEM against both continuum models (paper figs 3-4)", "",
             f"DEM: {study.dem.attrs.get('preset_note', '')}.", "",
             "![fig 3: DEM snapshot](couette/fig3_dem_snapshot.png)", "",
             "![fig 4: profiles](couette/fig4_profiles.png)", "",
             "| model | field | region | RMS difference | max difference | RMS in DEM standard errors |",
             "|---|---|---|---|---|---|"]
    for r in study.rows:
        lines.append(f"| {r['model']} | {r['field']} | {r['region']} | {_fmt(r['rms'], '.3g')} | "
                     f"{_fmt(r['max_abs'], '.3g')} | {_fmt(r['rms_in_se'], '.3g')} |")
    lines += ["", f"The paper: {PAPER_COUETTE}.", ""]
    dem_eps = study.dem["eps_s"].values
    y = study.dem["y_over_h"].values
    core = np.abs(y - 0.5) < cs.CORE
    reading = [f"DEM core solids (area) fraction {_fmt(float(np.mean(dem_eps[core])), '.3f')}, "
               f"wall-bin {_fmt(float(dem_eps[0]), '.3f')} / {_fmt(float(dem_eps[-1]), '.3f')}."]
    for model, ds in study.continuum.items():
        eps = ds["eps_s"].values
        eps_max = json.loads(ds.attrs["case"])["frictional"]["eps_max"]
        packed = float(np.mean(eps >= eps_max - 0.005))
        reading.append(f"{cs.LABEL[model]}: largest eps_s {_fmt(float(eps.max()), '.3f')}, "
                       f"{_fmt(100 * packed, '.0f')} % of the gap within 0.005 of eps_max = {eps_max}; "
                       f"misfit score S = {_fmt(study.scores[model], '.3f')}.")
    better = min(study.scores, key=study.scores.get)
    reading.append(f"Closer to DEM by the score: {cs.LABEL[better]} (the paper: S-S).")
    for model, f in study.fits.items():
        core_rows = {r["field"]: r for r in study.rows if r["model"] == cs.LABEL[model] and r["region"] == "core"}
        fit_rows = {r["field"]: r for r in study.rows if r["model"] == f"{cs.LABEL[model]} (phi fit)" and r["region"] == "core"}
        txt = (f"Specularity fit, {cs.LABEL[model]}: phi = {_fmt(f['phi'], '.3g')} (from {f['phi_before']:g}) "
               f"takes S from {_fmt(f['score_before'], '.3f')} to {_fmt(f['score'], '.3f')}")
        if "eps_s" in core_rows and "eps_s" in fit_rows:
            before, after = core_rows["eps_s"]["rms"], fit_rows["eps_s"]["rms"]
            txt += f"; the core eps_s RMS goes from {_fmt(before, '.3f')} to {_fmt(after, '.3f')}"
            if after > 0.5 * before:
                eps_core = float(np.max(study.continuum[model]["eps_s"].values))
                txt += (", so most of the core density misfit is no wall effect and no phi removes it"
                        + (f" (S-R-O has no friction below eps_max and packs its core to {eps_core:.3f})"
                           if model == "schaeffer" else ""))
            else:
                txt += ", so the wall condition explains most of it"
        reading.append(txt + ".")
    lines += ["Reading: " + " ".join(reading), ""]
    return lines


def render_report(couette, beverloo, preset, cap, wall, out_dir, small_run=None):
    runs = []
    for folder in ("couette/runs", "beverloo/runs", "closures/runs"):
        for p in sorted((Path(out_dir) / folder).glob("*.nc")):
            from granflow.io.netcdf import read_dataset

            a = read_dataset(p).attrs
            runs.append(f"| {a.get('case_kind', '')} | {a.get('case_name', '')} | `{p.name}` | "
                        f"{_fmt(float(a.get('run_wall_time_s', math.nan)), '.1f')} |")
    lines = ["# granflow: the paper's study, regenerated", "",
             f"Preset **{preset}**. {_machine_line()}.",
             f"Wall time: {_fmt(wall['all runs'], '.0f')} s for all runs (parallel), "
             f"{_fmt(wall['whole study'], '.0f')} s for the whole study. Command: `{' '.join(sys.argv) or 'paper_study()'}`.",
             "", "Resolved cases: `cases_resolved.json` beside this report.", "",
             "| kind | case | result file | wall time of the run [s] |", "|---|---|---|---|", *runs, ""]
    lines += beverloo_section(beverloo, cap)
    if small_run is not None:
        lines += small_bin_section(*small_run, beverloo)
    lines += couette_section(couette)
    return "\n".join(lines) + "\n"
