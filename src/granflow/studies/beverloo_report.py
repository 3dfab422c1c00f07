"""What the Beverloo study writes: figs 1-2, beverloo.md / beverloo.csv with the cap, fill and
grid checks, and the conventions table beside the DEM bin (``studies.beverloo`` runs the cases
and builds the rows these functions read: one dict per run, keys as in ``beverloo_study``)."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from granflow.studies.beverloo_fits import beverloo_shifted, fit_beverloo, richardson
from granflow.studies.beverloo import GRID_ORIFICE, ORIFICES, PAPER, PRESET_NOTE


def conventions_table(rows, out_dir):
    """``conventions.md``: for every model and the DEM, Beverloo's C on its own bulk density, C
    on the DEM's (one basis for all), the log-log exponent, and C' and k of
    W = C' rho_B g^0.5 (D_o - k d)^1.5, with 95 % intervals; and W itself against the DEM's."""
    from granflow.io.atomic import write_text

    main = [r for r in rows if r["role"] == "main" and r["found"]]
    dem = [r for r in main if r["model"] == "DEM"]
    rho_dem = float(np.mean([r["rho_B"] for r in dem])) if dem else math.nan
    fits = {}
    lines = ["# Beverloo on one convention: the models beside the DEM bin", "",
             "C from W = C rho_B g^0.5 D_o^1.5 on each one's own rho_B and on the DEM bin's mean rho_B; b from "
             "log W against log D_o; C' and k from W = C' rho_B g^0.5 (D_o - k d)^1.5 (own rho_B, d the mean "
             "diameter). 95 % intervals.", "",
             "| model | rho_B | C (own) | C (DEM rho_B) | b | C' | k |", "|---|---|---|---|---|---|---|"]
    for model in dict.fromkeys(r["model"] for r in main):
        rr = [r for r in main if r["model"] == model]
        if len(rr) < 2:
            continue
        d_o, w = [r["D_o"] for r in rr], [r["W"] for r in rr]
        rho = float(np.mean([r["rho_B"] for r in rr]))
        c, c_ci, b, b_ci = fit_beverloo(d_o, w, rho)
        c_dem = fit_beverloo(d_o, w, rho_dem)[0] if math.isfinite(rho_dem) else math.nan
        cp, cp_ci, k, k_ci = beverloo_shifted(d_o, w, rho, rr[0].get("d", 1e-3))
        fits[model] = dict(c=c, c_ci=c_ci, c_dem=c_dem, b=b, b_ci=b_ci, rho=rho)
        lines.append(f"| {model} | {rho:.0f} | {c:.3f} +- {c_ci:.3f} | {c_dem:.3f} | {b:.2f} +- {b_ci:.2f} | "
                     f"{cp:.3f} +- {cp_ci:.3f} | {k:.2f} +- {k_ci:.2f} |")
    rel = {}   # model -> |W - W_DEM| / W_DEM at each orifice the DEM ran
    if dem:
        by = {r["D_o"]: r for r in dem}
        lines += ["", "W against the DEM bin's at the same orifice:", "",
                  "| model | D_o [cm] | W | W_DEM | (W - W_DEM)/W_DEM |", "|---|---|---|---|---|"]
        for r in main:
            if r["model"] != "DEM" and r["D_o"] in by:
                ref = by[r["D_o"]]
                rel.setdefault(r["model"], []).append(abs(r["W"] - ref["W"]) / ref["W"])
                lines.append(f"| {r['model']} | {100 * r['D_o']:.1f} | {r['W']:.2f} | {ref['W']:.2f} +- "
                             f"{ref['W_err']:.2f} | {(r['W'] - ref['W']) / ref['W']:+.3f} |")
    lines += _conventions_reading(rel, fits)
    return write_text(Path(out_dir) / "conventions.md", "\n".join(lines) + "\n")


def _conventions_reading(rel, fits) -> list[str]:
    """The reading of ``conventions.md``, from its numbers: which continuum model's W comes
    closest to the particles' at the same orifice, and whether any density convention makes our
    C the paper's. The exponent b and the ratio of two models' C on one density basis do not
    depend on the density convention (the ratio is that of their W), so where they differ from
    the paper's, W itself differs and no choice of rho_B reconciles the two. ``rel``: each
    model's |W - W_DEM| / W_DEM by orifice; ``fits``: each model's fitted C, b and rho_B."""
    out = ["", "## Reading", ""]
    if rel:
        order = sorted(rel, key=lambda m: max(rel[m]))
        out.append("- W itself (kg/(s m) at the same D_o, no density convention involved): "
                   + "; ".join(f"{m} differs from the DEM by at most {100 * max(rel[m]):.1f} % (mean "
                               f"{100 * float(np.mean(rel[m])):.1f} %)" for m in order)
                   + f". Closest: {order[0]}.")
    paper = [m for m in PAPER if m in fits]
    for m in paper:
        f, (pc, pb) = fits[m], PAPER[m]
        near = min((("its own rho_B", f["c"]), ("the DEM's rho_B", f["c_dem"])),
                   key=lambda t: abs(t[1] - pc) if math.isfinite(t[1]) else math.inf)
        out.append(f"- {m}: the paper's C = {pc} and b = {pb}; ours C = {f['c']:.3f} on its own rho_B, "
                   f"{f['c_dem']:.3f} on the DEM's, nearest the paper's on {near[0]}; b = {f['b']:.2f} +- "
                   f"{f['b_ci']:.2f}, which no density convention changes"
                   + (" and which differs from the paper's." if abs(f["b"] - pb) > f["b_ci"] else "."))
    if len(paper) == 2:
        a, b = paper
        ours, theirs = fits[a]["c"] / fits[b]["c"], PAPER[a][0] / PAPER[b][0]
        # C_a / C_b on one basis for both is the ratio of their W (the same rho_B divides both)
        if math.isclose(fits[a]["rho"], fits[b]["rho"], rel_tol=1e-9):
            out.append(f"- C({a}) / C({b}) on one density basis is the ratio of the two models' W: ours "
                       f"{ours:.2f}, the paper's {theirs:.2f}. "
                       + ("No density convention can close that gap: the two codes' W differ, not only "
                          "their conventions." if abs(ours / theirs - 1.0) > 0.1 else
                          "The ratios agree within 10 %, so a common density convention could reconcile "
                          "the two studies' C."))
    return out


def fig1(rows, path, preset):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(dict.fromkeys(r["model"] for r in rows))
    fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 4), squeeze=False, sharey=True)
    for ax, model in zip(axes[0], models):
        for r in (r for r in rows if r["model"] == model):
            (line,) = ax.plot(r["t"], r["Wt"], lw=1.2, label=f"D_o = {100 * r['D_o']:.1f} cm")
            if r["found"]:
                ax.axvspan(r["t0"], r["t1"], color=line.get_color(), alpha=0.12)
                ax.hlines(r["W"], r["t0"], r["t1"], color=line.get_color(), ls="--", lw=0.8)
        ax.set_title(model)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("W [kg/(s m)]")
    fig.suptitle(f"Fig 1: discharge rate; shaded: detected plateau. {PRESET_NOTE[preset]}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig2(rows, fits, path, preset):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for model, (c, c_ci, b, b_ci) in fits.items():
        rr = [r for r in rows if r["model"] == model and r["found"]]
        x = np.array([r["rho_B"] * math.sqrt(9.81) * r["D_o"] ** 1.5 for r in rr])
        pts = ax.errorbar(x, [r["W"] for r in rr], yerr=[r["W_err"] for r in rr], fmt="o", label=f"{model}: C = {c:.2f}, b = {b:.2f}")
        xx = np.linspace(0, x.max() * 1.1, 10)
        ax.plot(xx, c * xx, color=pts[0].get_color(), lw=1)
        if model in PAPER:
            ax.plot(xx, PAPER[model][0] * xx, color=pts[0].get_color(), lw=0.8, ls=":",
                    label=f"paper {model}: C = {PAPER[model][0]}, b = {PAPER[model][1]}")
    ax.set_xlabel("rho_B g^0.5 D_o^1.5 [kg/(s m)]")
    ax.set_ylabel("plateau W [kg/(s m)]")
    ax.set_title(f"Fig 2: Beverloo.\n{PRESET_NOTE[preset]}", fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def tables(rows, fits, out_dir, preset, cap):
    import io

    from granflow.io.atomic import write_text

    buf = io.StringIO(newline="")
    wr = csv.writer(buf)
    wr.writerow(["model", "role", "dx_m", "dy_m", "dy_orifice_m", "fill_m", "D_o_m", "plateau_found", "W_kg_per_s_m", "W_stderr", "plateau_t0_s", "plateau_t1_s",
                 "C_run", "eps_reached", "cap_active_s", "wall_s"])
    for r in rows:
        wr.writerow([r["model"], r["role"], r["dx"], r["dy"], r["dy_o"], r["fill"], r["D_o"], int(r["found"]), r["W"], r["W_err"], r["t0"], r["t1"], r["C"],
                     r["eps_reached"], r["cap_time"], r["wall"]])
    wr.writerow([])
    wr.writerow(["model", "C_fit", "C_ci95", "exponent", "exponent_ci95", "C_paper", "exponent_paper"])
    for model, (c, c_ci, b, b_ci) in fits.items():
        pc, pb = PAPER.get(model, (math.nan, math.nan))
        wr.writerow([model, c, c_ci, b, b_ci, pc, pb])
    csv_path = write_text(out_dir / "beverloo.csv", buf.getvalue())
    lines = [f"# Beverloo study ({PRESET_NOTE[preset]})", "",
             "W per unit depth; C from W = C rho_B g^0.5 D_o^1.5 (rho_B = fill eps x rho_s); exponent b from",
             "a log-log fit W ~ D_o^b; intervals 95 % (t) from the fit's residuals (the plateau scatter,",
             "per run, is the +- on W). Beverloo's law has exponent 1.5 in this 2D form (2.5 in 3D, where",
             "C is usually 0.55-0.65); for the 2D form the paper calls its S-S value 1.08 close to",
             "experiment. The paper's values sit beside ours. Results as they came out, not tuned.", "",
             "| model | C (ours) | exponent (ours) | C (paper) | exponent (paper) |", "|---|---|---|---|---|"]
    for model, (c, c_ci, b, b_ci) in fits.items():
        pc, pb = PAPER.get(model, ("-", "-"))
        lines.append(f"| {model} | {c:.3f} +- {c_ci:.3f} | {b:.2f} +- {b_ci:.2f} | {pc} | {pb} |")
    lines += ["", "| model | D_o [cm] | plateau | W [kg/(s m)] | window [s] | C | eps reached | wall [s] |",
              "|---|---|---|---|---|---|---|---|"]
    for r in (r for r in rows if r["role"] in ("main", "cap")):
        lines.append(f"| {r['model']} | {100 * r['D_o']:.1f} | {'yes' if r['found'] else 'NO'} | "
                     f"{r['W']:.2f} +- {r['W_err']:.2f} | {r['t0']:.2f}-{r['t1']:.2f} | {r['C']:.3f} | "
                     f"{r['eps_reached']:.4f} | {r['wall']:.0f} |")
    lines += check_lines(rows, cap)
    md_path = write_text(out_dir / "beverloo.md", "\n".join(lines) + "\n")
    return [csv_path, md_path]


def cap_pairs(rows):
    """(D_o, uncapped S-S row, capped S-S row) for every orifice with both, the uncapped one on a
    plateau."""
    out = []
    for d_o in ORIFICES:
        a = [r for r in rows if r["model"] == "S-S" and r["role"] == "main" and r["D_o"] == d_o]
        b = [r for r in rows if r["role"] == "cap" and r["D_o"] == d_o]
        if a and b and a[0]["found"]:
            out.append((d_o, a[0], b[0]))
    return out


def peak_w(row):
    """Largest windowed discharge rate of a run [kg/(s m)]."""
    return float(np.nanmax(row["Wt"]))


def check_lines(rows, cap=None):
    """Markdown lines of the cap ratios, the fill-height check and the grid convergence of the
    plateau W (with the observed order and a Richardson estimate), from the study's rows."""
    lines = []
    if cap is not None:
        lines += ["", f"Viscosity cap mu_f_max = {cap:g} Pa s on S-S (paper: 10 Pa s about doubled W):"]
        for d_o, ref, capped in cap_pairs(rows):
            if capped["found"]:
                lines.append(f"- D_o = {100 * d_o:.1f} cm: W_capped / W = {capped['W'] / ref['W']:.2f}")
            else:
                lines.append(f"- D_o = {100 * d_o:.1f} cm: the capped run has no plateau (W changes as the bed "
                             f"drains); its peak W / W = {peak_w(capped) / ref['W']:.2f}")
    fill_rows = [r for r in rows if r["role"] == "fill"]
    if fill_rows:
        f = fill_rows[0]
        ref = [r for r in rows if r["role"] == "main" and r["model"] == "S-S" and r["D_o"] == f["D_o"]]
        lines += ["", "Fill-height check (S-S, D_o = 1.6 cm):"]
        if ref:
            lines.append(f"- fill {100 * ref[0]['fill']:.0f} cm: W = {ref[0]['W']:.2f} +- {ref[0]['W_err']:.2f}; "
                         f"fill {100 * f['fill']:.0f} cm: W = {f['W']:.2f} +- {f['W_err']:.2f}; ratio {f['W'] / ref[0]['W']:.3f}")
    grid_rows = [r for r in rows if r["role"] == "grid"]
    if grid_rows:
        lines += ["", f"Grid convergence of the plateau W at D_o = {100 * GRID_ORIFICE:.0f} cm:", "",
                  "| model | dx [mm] | dy over the orifice [mm] | dy above [mm] | cells | plateau | W [kg/(s m)] |",
                  "|---|---|---|---|---|---|---|"]
        for r in grid_rows:
            lines.append(f"| {r['model']} | {1000 * r['dx']:g} | {1000 * r['dy_o']:g} | {1000 * r['dy']:g} | "
                         f"{r.get('cells', '')} | {'yes' if r['found'] else 'NO'} | {r['W']:.2f} +- {r['W_err']:.2f} |")
        lines.append("")
        for model in dict.fromkeys(r["model"] for r in grid_rows):
            levels = sorted(((r["dy_o"], r["W"]) for r in grid_rows if r["model"] == model), reverse=True)
            main = [r for r in rows if r["role"] == "main" and r["model"] == model]
            text, factor = _grid_lines(model, levels, main[0]["dy_o"] if main else None)
            lines += text
            found = [r for r in main if r["found"]]
            if factor is not None and len(found) >= 2:
                # an estimate, not a result: it assumes the shipped grid's excess at D_o = 2 cm
                # holds at every orifice (then the exponent is unchanged and C scales with it)
                c = fit_beverloo([r["D_o"] for r in found], [r["W"] for r in found], found[0]["rho_B"])[0]
                lines.append(f"  If that excess held at every orifice, {model}'s C would be {c * factor:.2f} in the "
                             f"grid limit (shipped grid: {c:.2f}; the exponent would not change)")
    return lines


def _grid_lines(model, levels, shipped_dy):
    """Observed order and Richardson limit of each three successive grids, coarse to fine; the
    shipped grid (that of the main runs) and the finest against the finest three's limit.
    Returns the lines and W_limit / W_shipped (None without a limit or the shipped grid)."""
    dys, ws = [lv[0] for lv in levels], [lv[1] for lv in levels]
    if len(ws) < 3:
        return [], None
    parts, limit = [], None
    for k in range(len(ws) - 2):
        est = richardson(*ws[k:k + 3])
        span = "/".join(f"{1000 * h:g}" for h in dys[k:k + 3])
        parts.append(f"dy over the orifice {span} mm: " + ("no monotone convergence" if est is None else
                                        f"order {est[0]:.2f}, limit {est[1]:.2f}"))
        limit = est[1] if est is not None else None
    text = f"- {model}: " + "; ".join(parts)
    if limit is None:
        return [text + f" (W = {', '.join(f'{w:.2f}' for w in ws)})"], None
    text += f". Against the finest three's limit W = {limit:.2f} kg/(s m):"
    factor = None
    if shipped_dy is not None and any(abs(h - shipped_dy) < 1e-12 for h in dys):
        w_s = ws[[abs(h - shipped_dy) < 1e-12 for h in dys].index(True)]
        text += f" the shipped grid ({1000 * shipped_dy:g} mm over the orifice) is {100 * (w_s / limit - 1):.1f} % above it,"
        factor = limit / w_s
    return [text + f" the finest {100 * (ws[-1] / limit - 1):.1f} %"], factor
