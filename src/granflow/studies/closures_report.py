"""The outputs of ``granflow study closures``: tables, figures and ``report.md`` with the
ranking and a reading written from the numbers (``granflow.studies.closures``)."""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from granflow.io.atomic import write_text
from granflow.studies.closures_metrics import (GOAL_CORE_EPS, GOAL_CORE_U, GOAL_GRID_DISTANCE, GOAL_ORDER, GOAL_W_MARGIN)

__all__ = ["write_report"]


def _csv(path, rows, fields):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return write_text(path, buf.getvalue())


def _f(x, spec=".4g"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _yes(flag):
    return "yes" if flag else "no"


RANK_FIELDS = ["label", "goals", "goal_a", "goal_b", "goal_c", "couette_S", "couette_S_phi_fit", "core_u_rms",
               "core_eps_rms", "bin_max_rel_W", "grid_order", "grid_distance", "not_run"]


def write_report(out, preset, combos, couette_out, bins_out, dem_ds, dem_bin, ranking, calibration, judged_w=True):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [_csv(out / "ranking.csv", ranking, RANK_FIELDS)]
    crow, srow = [], []
    for m in couette_out.values():
        for mm in (m, m.get("phi_fit")):
            if mm and "rows" in mm:
                crow += mm["rows"]
                srow += mm["stress_rows"]
    fields = ["model", "field", "region", "rms", "max_abs", "rms_in_se", "max_abs_in_se"]
    files += [_csv(out / "couette.csv", crow, fields), _csv(out / "couette_stress.csv", srow, fields)]
    brow, grow = [], []
    for label, b in bins_out.items():
        brow += [dict(model=label, **r) for r in b["rows"]]
        grow += [dict(model=label, **lv) for lv in b["grid"]["levels"]]
    brow += [dict(model="DEM", **r) for r in dem_bin]
    files += [_csv(out / "bin.csv", brow, ["model", "D_o", "found", "W", "W_err", "W_dem_rel", "rho_B", "C", "wall",
                                           "failed"]),
              _csv(out / "grid.csv", grow, ["model", "dy_o", "W", "wall", "failed"])]
    figs = [_fig_couette(couette_out, dem_ds, out / "fig_couette.png"),
            _fig_bin(bins_out, dem_bin, out / "fig_bin.png"),
            _fig_grid(bins_out, out / "fig_grid.png")]
    files += figs
    md = _report_lines(preset, combos, couette_out, bins_out, dem_ds, dem_bin, ranking, calibration, judged_w)
    files.append(write_text(out / "report.md", "\n".join(md) + "\n"))
    return files


def _yes_or_unjudged(flag):
    return "not judged" if flag is None else _yes(flag)


def _report_lines(preset, combos, couette_out, bins_out, dem_ds, dem_bin, ranking, calibration, judged_w=True):
    md = [f"# Closures in both flows ({preset} preset)", "",
          *([] if judged_w else ["**Without the DEM bin** (`--no-dem-bin`): the bin's W is compared among the models "
                                 "only, and goal (b) is not judged.", ""]),
          "Every registered kinetic x frictional pair in the Couette cell (against the Couette DEM) and the bin "
          "(against the DEM bin), by `granflow study closures` (docs/validation.md#closures-study).",
          f"DEM Couette: {dem_ds.attrs.get('preset_note', '')}.", "",
          "## Ranking", "",
          f"Goals (measurements, not tuning targets): (a) the bin's W converges under refinement, observed order >= "
          f"{GOAL_ORDER:g} and the preset grid within {100 * GOAL_GRID_DISTANCE:g} % of its Richardson limit; (b) W within "
          f"the DEM bin's 95 % interval plus {100 * GOAL_W_MARGIN:g} % at every orifice; (c) the Couette core sheared as "
          f"the DEM's: core u/u_w RMS < {GOAL_CORE_U:g} and core eps_s RMS < {GOAL_CORE_EPS:g} (at the case's "
          "specularity; the phi fit is shown beside). Kinetic theory `own`: the pair's cases keep their own "
          "(non-local fluidity: the kinetic part off in the Couette cell, the Lun theory on in the bin, with the "
          "amplitude A fitted on the Couette DEM held).", "",
          "| rank | pair | goals | (a) | (b) | (c) | Couette S | S, phi fit | core u RMS | core eps RMS | core shear / DEM "
          "| bin max |W - W_DEM|/W_DEM | grid order | grid distance | not run |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(ranking, 1):
        c = couette_out.get(r["label"], {})
        md.append(f"| {i} | {r['label']} | {r['goals']} | {_yes(r['goal_a'])} | {_yes_or_unjudged(r['goal_b'])} | "
                  f"{_yes(r['goal_c'])} | "
                  f"{_f(r['couette_S'])} | {_f(r['couette_S_phi_fit'])} | {_f(r['core_u_rms'])} | {_f(r['core_eps_rms'])} | "
                  f"{_f(c.get('core_shear_ratio', math.nan), '.3g')} | {_f(r['bin_max_rel_W'], '.3g')} | "
                  f"{_f(r['grid_order'], '.3g')} | {_f(r['grid_distance'], '.3g')} | {r['not_run'] or ''} |")
    md += ["", "## Bin: W against the DEM bin", "",
           "Plateau W [kg/(s m)] at each orifice (the continuum's plateau found again from W(t); the DEM's with its "
           "standard error), Beverloo's C on each model's own bulk density rho_B and on the DEM bin's (C_DEM rho: one "
           "basis for all), the log-log exponent b, and C' and k of W = C' rho_B g^0.5 (D_o - k d)^1.5 (95 % "
           "intervals; d the mean particle diameter).", ""]
    ds = sorted({r["D_o"] for b in bins_out.values() for r in b["rows"]} | {r["D_o"] for r in dem_bin})
    md += ["| model | " + " | ".join(f"W at {1000 * d:g} mm" for d in ds) + " | rho_B | C | C_DEM rho | b | C' | k "
           "| s per run |", "|---|" + "---|" * (len(ds) + 7)]
    dem_by = {r["D_o"]: r for r in dem_bin}
    if judged_w:
        cells = [f"{dem_by[d]['W']:.3f} +- {dem_by[d]['W_err']:.3f}" if d in dem_by and dem_by[d]["found"]
                 else "no plateau" for d in ds]
        wall = _f(float(np.nanmean([r["wall"] for r in dem_bin])) if dem_bin else math.nan, ".0f")
        md.append("| DEM | " + " | ".join([*cells, _dem_rho(dem_bin), *_dem_fit(dem_bin), wall]) + " |")
    else:
        md.append("| DEM | " + " | ".join(["not run"] * len(ds) + ["n/a"] * 7) + " |")
    for label, b in bins_out.items():
        by = {r["D_o"]: r for r in b["rows"]}
        cells = []
        for d in ds:
            r = by.get(d)
            cells.append("-" if r is None else (f"failed ({r['failed'][:60]})" if r.get("failed") else
                                               (f"{r['W']:.3f}" if r["found"] else "no plateau")))
        f = b["fit"]
        walls = [r["wall"] for r in b["rows"] if math.isfinite(r["wall"])]
        rho = [r["rho_B"] for r in b["rows"] if math.isfinite(r["rho_B"])]
        md.append(f"| {label} | " + " | ".join(cells) + f" | {_f(rho[0] if rho else math.nan, '.0f')} | "
                  f"{_f(f['C'], '.3f')} +- {_f(f['C_ci'], '.2g')} | {_f(f['C_dem_rho'], '.3f')} | "
                  f"{_f(f['b'], '.3f')} +- {_f(f['b_ci'], '.2g')} | {_f(f['C_prime'], '.3f')} +- {_f(f['C_prime_ci'], '.2g')} | "
                  f"{_f(f['k'], '.2f')} +- {_f(f['k_ci'], '.2g')} | {_f(float(np.mean(walls)) if walls else math.nan, '.0f')} |")
    md += ["", "## Bin: grid convergence of W", "",
           "W at the largest orifice on three grids, each row height over the orifice half the one before; observed "
           "order p = log2((W_1 - W_2)/(W_2 - W_3)), the Richardson limit W_3 + (W_3 - W_2)/(2^p - 1), and the preset "
           "grid's distance from it (n/a where the differences do not shrink monotonically: no asymptotic range).", ""]
    for label, b in bins_out.items():
        g = b["grid"]
        lv = ", ".join(f"{1000 * x['dy_o']:g} mm: {_f(x['W'], '.4g')}" + (" (failed)" if x["failed"] else "")
                       for x in g["levels"])
        note = (" The order is below 1: these grids are not in the asymptotic range, and the limit is an "
                "extrapolation far outside them, not a converged value." if math.isfinite(g["order"]) and g["order"] < 1
                else "")
        md.append(f"- {label}: {lv}; order {_f(g['order'], '.3g')}, limit {_f(g['limit'], '.4g')}, preset grid "
                  f"({1000 * g['preset_dy']:g} mm) {_f(100 * g['distance'], '.3g')} % from it.{note}")
    md += ["", "## Couette: profiles and stresses against the DEM", "",
           "Misfits per field and region (continuum minus DEM over the DEM bins) are in `couette.csv`, the stresses "
           "(P, tau, mu_eff, I; kinetic + collisional + frictional against the DEM's coarse-grained tensor) in "
           "`couette_stress.csv`. Gap RMS of the stresses:", "",
           "| pair | P/(rho u_w^2) | tau/(rho u_w^2) | mu_eff | I |", "|---|---|---|---|---|"]
    for label, m in couette_out.items():
        for mm in (m, m.get("phi_fit")):
            if mm and mm.get("stress_rows"):
                g = {r["field"]: r["rms"] for r in mm["stress_rows"] if r["region"] == "gap"}
                md.append(f"| {mm['label']} | {_f(g.get('p_over_rho_u_w2'))} | {_f(g.get('tau_over_rho_u_w2'))} | "
                          f"{_f(g.get('mu_eff'))} | {_f(g.get('inertial_number'))} |")
    md += ["", "## Calibrated values", ""]
    cards = sorted({getattr(c.couette.frictional, "material", None) for c in combos if c.couette is not None} - {None})
    for card in cards:
        md.append(f"- mu(I) coefficients (mu_static, mu_2, I_0, phi(I)) read from the material card `{card}` "
                  "(the Couette DEM's disks in the sheared periodic cell, `granflow study rheology`).")
    for cal in calibration:
        md.append(f"- {cal['what']}: {cal['value']:.4g}, fitted on {cal['fitted_on']} ({cal['solves']} solves).")
    md += ["", "## Reading", "", *reading(ranking, couette_out, bins_out, dem_bin), "",
           "Figures: `fig_couette.png` (u/u_w and eps_s across the gap, every pair and the DEM), `fig_bin.png` "
           "(W against D_o), `fig_grid.png` (W against the row height over the orifice)."]
    return md


def _dem_rho(dem_bin):
    rho = [r["rho_B"] for r in dem_bin if r["found"] and math.isfinite(r["rho_B"])]
    return _f(float(np.mean(rho)) if rho else math.nan, ".0f")


def _dem_fit(dem_bin):
    from granflow.studies.beverloo_fits import beverloo_shifted, fit_beverloo

    ok = [r for r in dem_bin if r["found"]]
    if len(ok) < 2:
        return ["n/a"] * 5
    # one bulk density for the DEM bin: the mean over its orifices (each run measures its own)
    rho = float(np.mean([r["rho_B"] for r in ok]))
    c, c_ci, b, b_ci = fit_beverloo([r["D_o"] for r in ok], [r["W"] for r in ok], rho)
    cp, cp_ci, k, k_ci = beverloo_shifted([r["D_o"] for r in ok], [r["W"] for r in ok], rho, ok[0]["d"])
    return [f"{_f(c, '.3f')} +- {_f(c_ci, '.2g')}", f"{_f(c, '.3f')}", f"{_f(b, '.3f')} +- {_f(b_ci, '.2g')}",
            f"{_f(cp, '.3f')} +- {_f(cp_ci, '.2g')}", f"{_f(k, '.2f')} +- {_f(k_ci, '.2g')}"]


def reading(ranking, couette_out, bins_out, dem_bin):
    """Sentences computed from the numbers: who reaches which goal, with the values."""
    lines = []
    for goal, name in (("goal_a", "(a) grid convergence"), ("goal_b", "(b) W of the DEM bin"),
                       ("goal_c", "(c) the Couette core")):
        if ranking and all(r[goal] is None for r in ranking):
            lines.append(f"- {name}: not judged in this run.")
            continue
        yes = [r["label"] for r in ranking if r[goal]]
        lines.append(f"- {name}: reached by {', '.join(yes) if yes else 'no pair'}.")
    ran_c = [r for r in ranking if math.isfinite(r["core_u_rms"])]
    if ran_c:
        best = min(ran_c, key=lambda r: r["core_u_rms"])
        frozen = [r["label"] for r in ran_c
                  if math.isfinite(couette_out[r["label"]].get("core_shear_ratio", math.nan))
                  and abs(couette_out[r["label"]]["core_shear_ratio"]) < 0.2]
        lines.append(f"- Couette: the closest core is {best['label']} (core u/u_w RMS {best['core_u_rms']:.3g}, core eps_s "
                     f"RMS {best['core_eps_rms']:.3g}, core shear {couette_out[best['label']]['core_shear_ratio']:.3g} x "
                     "the DEM's)." + (f" The core is nearly frozen (core shear below 0.2 x the DEM's) with "
                                      f"{', '.join(frozen)}." if frozen else ""))
    off = [r["label"] for r in ran_c if r["kinetic"] == "own"]
    if off:
        lines.append(f"- {', '.join(off)} runs the Couette cell with the kinetic part off: its Theta is held at the "
                     "floor, so the score S (Theta compared in log10) measures that absence more than its profiles.")
    ran_b = [r for r in ranking if math.isfinite(r["bin_max_rel_W"])]
    if ran_b:
        best = min(ran_b, key=lambda r: r["bin_max_rel_W"])
        lines.append(f"- Bin: the W closest to the DEM's is {best['label']}'s (largest relative difference over the "
                     f"orifices {100 * best['bin_max_rel_W']:.3g} %).")
        conv = [f"{r['label']} (order {r['grid_order']:.2g}, {100 * r['grid_distance']:.2g} %)" for r in ranking
                if math.isfinite(r["grid_order"])]
        nconv = [r["label"] for r in ranking if r["label"] in bins_out and not math.isfinite(r["grid_order"])]
        if conv:
            low = [r["label"] for r in ranking if math.isfinite(r["grid_order"]) and r["grid_order"] < 1.0]
            lines.append(f"- Grid: W changes monotonically under refinement, so an observed order and a Richardson "
                         f"limit exist (order, the preset grid's distance from that limit), for {', '.join(conv)}"
                         + (f"; not for {', '.join(nconv)}" if nconv else "")
                         + (f". Below order 1 ({', '.join(low)}) the grids are not yet in the asymptotic range "
                            "and the limit is an extrapolation, not a converged value." if low else "."))
    failed = [(label, r["failed"]) for label, b in bins_out.items() for r in b["rows"] if r.get("failed")]
    for label, msg in failed[:5]:
        lines.append(f"- {label} could not run a bin case: {msg}")
    if ranking and ranking[0]["goals"] < 3:
        top = ranking[0]
        missing = [name for goal, name in (("goal_a", "grid convergence"), ("goal_b", "the DEM bin's W"),
                                           ("goal_c", "the Couette core")) if top[goal] is False]
        lines.append(f"- No pair reaches all three goals. The best-ranked, {top['label']}, misses {', '.join(missing)}.")
    return lines


def _fig_couette(couette_out, dem_ds, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granflow.studies.figures import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True)
    y = dem_ds["y_over_h"].values
    u_w = float(dem_ds.attrs["u_w"])
    axes[0].errorbar(dem_ds["u"].values / u_w, y, xerr=dem_ds["se_u"].values / u_w, fmt="ko", ms=3, label="DEM")
    axes[1].errorbar(dem_ds["eps_s"].values, y, xerr=dem_ds["se_eps_s"].values, fmt="ko", ms=3, label="DEM")
    for label, m in couette_out.items():
        if "dataset" not in m:
            continue
        ds = m["dataset"]
        import json

        case = json.loads(ds.attrs["case"])
        axes[0].plot(ds["u"].values / case["geometry"]["u_w"], ds["y_over_h"].values, lw=1, label=label)
        axes[1].plot(ds["eps_s"].values, ds["y_over_h"].values, lw=1, label=label)
    axes[0].set_xlabel("u / u_w")
    axes[1].set_xlabel("eps_s")
    axes[0].set_ylabel("y / h")
    axes[1].legend(fontsize=6, loc="best")
    fig.suptitle("Couette: every pair against the DEM (case specularity)")
    return save_figure(fig, path)


def _fig_bin(bins_out, dem_bin, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granflow.studies.figures import save_figure

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ok = [r for r in dem_bin if r["found"]]
    if ok:
        ax.errorbar([1000 * r["D_o"] for r in ok], [r["W"] for r in ok], yerr=[1.96 * r["W_err"] for r in ok],
                    fmt="ks", label="DEM")
    for label, b in bins_out.items():
        rr = [r for r in b["rows"] if r["found"]]
        if rr:
            ax.plot([1000 * r["D_o"] for r in rr], [r["W"] for r in rr], "o-", ms=4, label=label)
    ax.set_xlabel("D_o [mm]")
    ax.set_ylabel("W [kg/(s m)]")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def _fig_grid(bins_out, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granflow.studies.figures import save_figure

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for label, b in bins_out.items():
        lv = [x for x in b["grid"]["levels"] if math.isfinite(x["W"])]
        if lv:
            ax.plot([1000 * x["dy_o"] for x in lv], [x["W"] for x in lv], "o-", ms=4, label=label)
    ax.set_xscale("log")
    ax.set_xlabel("row height over the orifice [mm]")
    ax.set_ylabel("W at the largest orifice [kg/(s m)]")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return save_figure(fig, path)
