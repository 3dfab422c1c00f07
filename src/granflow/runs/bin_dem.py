"""The run of case kind ``bin_dem``: the DEM bin model, its time-series and field writers, the
result Dataset (W(t) from the crossing count and from the slab flux, the plateau found by the
continuum bin's own function, the bulk fraction, overlaps, fields on the continuum grid) and the
figure (docs/physics.md#dem-bin)."""
from __future__ import annotations

import numpy as np

from granflow.dem import engine as E
from granflow.dem.bin_measure import FieldAccumulator
from granflow.dem.bin_model import SERIES, BinDEMModel
from granflow.runs.base import RunPlan, RunSpec, register_run
from granflow.runs.writers import AccumulatorWriter, RecordWriter

__all__ = ["plan", "figure", "to_dataset", "make_model", "plateau_evidence"]

#: W is analysed on this spacing (the continuum bin's series interval) [s]
W_SPACING = 0.01


def make_model(case) -> BinDEMModel:
    from granflow.errors import InputError

    r = case.run
    try:
        return BinDEMModel(case.to_params(), t_discharge=r.t_discharge, recycle=r.recycle, settle_ke=r.settle_ke,
                           settle_min=r.settle_min, settle_max=r.settle_max, record_interval=r.record_interval,
                           field_from=r.field_from, field_interval=r.field_interval, field_dx=r.field_dx,
                           field_dy=r.field_dy, slab_over_d=r.slab_over_d,
                           bulk_window=(r.bulk_y_lo, r.bulk_y_hi, r.bulk_width), v_insert=r.v_insert, insert_gap=r.insert_gap,
                           insert_band=r.insert_band,
                           threads=case.numerics.threads)
    except ValueError as exc:
        raise InputError(f"bin_dem: {exc}") from None


def _sample_fields(acc: FieldAccumulator, model: BinDEMModel) -> None:
    P = model.system.P
    acc.sample(P[E.IX], P[E.IY] - model.params.plate_y, P[E.IVX], P[E.IVY], P[E.IR])


def writers(model: BinDEMModel, case, folder=None) -> list:
    p = model.params
    return [RecordWriter("series", lambda m: m.pending_series, folder=folder, due=lambda m: m.pending_series is not None),
            AccumulatorWriter("fields", field_grid(case, p), _sample_fields, lambda m: m.sample_due)]


def plateau_evidence(t, w, pl, n_blocks=5):
    """Means of W over the plateau's halves and the trend of its block means (slope of a line
    through n_blocks block means, times the plateau's length, relative to the mean)."""
    if not pl.found:
        return {}
    sel = (t >= pl.t_start) & (t <= pl.t_end)
    ts, ws = t[sel], w[sel]
    half = ws.size // 2
    blocks = np.array_split(np.arange(ws.size), n_blocks)
    bt = np.array([ts[b].mean() for b in blocks])
    bw = np.array([ws[b].mean() for b in blocks])
    slope = np.polyfit(bt, bw, 1)[0]
    return {"W_first_half": float(ws[:half].mean()), "W_second_half": float(ws[half:].mean()),
            "W_block_means": bw.tolist(), "W_block_trend": float(slope * (pl.t_end - pl.t_start) / pl.w_mean)}


def to_dataset(model: BinDEMModel, case, rows: np.ndarray, fields: dict, wall_time=float("nan")):
    import xarray as xr

    from granflow.continuum.bin_analysis import beverloo_c, detect_plateau, windowed_rate

    p = model.params
    r = case.run
    rows = rows.reshape(-1, len(SERIES))
    ser = {k: rows[:, c] for c, k in enumerate(SERIES)}
    t = ser["time"]
    t_open = model.t_open
    dis = ser["phase"] == 1.0
    m_out = p.rho_s * (ser["area_down"] - ser["area_up"])
    # W on the continuum's spacing, time since the opening (the continuum bin opens at t = 0)
    tau = t[dis] - t_open
    grid = np.arange(W_SPACING, tau.max() + 1e-12, W_SPACING) if tau.size else np.zeros(0)
    tt = np.concatenate([[0.0], tau])
    mm = np.concatenate([[0.0], m_out[dis]])
    m_grid = np.interp(grid, tt, mm)
    w = windowed_rate(np.concatenate([[0.0], grid]), np.concatenate([[0.0], m_grid]), r.w_window)[1:]
    # the slab estimate over the same windows: its running mean over w_window
    ws_rows = ser["W_slab"][dis]
    cs = np.concatenate([[0.0], np.cumsum(ws_rows)])
    k = np.searchsorted(tau, grid, side="right")
    k0 = np.searchsorted(tau, grid - r.w_window, side="right")
    with np.errstate(invalid="ignore", divide="ignore"):
        w_slab = np.where((grid >= r.w_window - 1e-12) & (k > k0), (cs[k] - cs[k0]) / np.maximum(k - k0, 1), np.nan)
    pl = detect_plateau(grid, w, r.plateau_min, r.plateau_tol, r.w_window)
    ev = plateau_evidence(grid, w, pl)
    if pl.found:
        # the plateau's W samples average the mass through the orifice from a window before its
        # start to its end: the count, slab and bulk fraction are taken over the same span
        t0 = pl.t_start - r.w_window
        on = dis & (t - t_open > t0) & (t - t_open <= pl.t_end)
        eps_b = float(np.mean(ser["eps_bulk"][on]))
        w_slab_pl = float(np.mean(ser["W_slab"][on]))
        w_count_pl = float((np.interp(pl.t_end, tt, mm) - np.interp(t0, tt, mm)) / (pl.t_end - t0))
    else:
        eps_b = float(np.mean(ser["eps_bulk"][dis])) if dis.any() else np.nan
        w_slab_pl = w_count_pl = np.nan
    rho_b = eps_b * p.rho_s
    held = bool(np.all(ser["n_total"] + ser["n_removed"] == model.n0))
    # the fill height over the discharge (recycling holds it): at the opening, over the last
    # tenth of the discharge, and the most disks left waiting below the recycle line
    bed = ser["bed_height"][dis]
    bed_open = float(bed[0]) if bed.size else np.nan
    bed_end = float(np.mean(bed[-max(1, bed.size // 10):])) if bed.size else np.nan
    waiting = ser["n_waiting"][dis]
    ov = ser["overlap_max_now"]
    kmax = int(np.nanargmax(ov)) if np.isfinite(ov).any() else 0
    units = {"time": "s", "phase": "1", "n_bin": "1", "n_total": "1", "area_down": "m^2", "area_up": "m^2",
             "W_slab": "kg/(s m)", "eps_bulk": "1", "kinetic_energy": "J/m", "potential_scale": "J/m",
             "bed_height": "m", "plate_force_y": "N", "side_force_y": "N", "n_recycled": "1", "n_removed": "1",
             "max_overlap": "1", "overlap_max_now": "1", "overlap_p999_now": "1", "overlap_x": "m", "overlap_y": "m",
             "n_waiting": "1"}
    data = {k: ("time", v, {"units": units[k]}) for k, v in ser.items() if k != "time"}
    data["mass_orifice"] = ("time", m_out, {"units": "kg/m", "long_name": "rho_s x disk area through the orifice (net)"})
    data["W"] = ("t_w", w, {"units": "kg/(s m)", "long_name": f"discharge rate per unit depth from the crossing count, "
                                                              f"{r.w_window} s window"})
    data["W_slab_mean"] = ("t_w", w_slab, {"units": "kg/(s m)", "long_name": f"slab-flux estimate of W, {r.w_window} s "
                                                                             "running mean"})
    for name, arr in fields.items():
        data[name] = (("y", "x"), arr, {"units": {"eps_s": "1", "u_s": "m/s", "v_s": "m/s", "theta": "m^2/s^2"}[name]})
    s = model.system
    snap = {"particle_x": s.field("x"), "particle_y": s.field("y") - p.plate_y, "particle_r": s.field("radius"),
            "particle_vx": s.field("vx"), "particle_vy": s.field("vy")}
    for k2, v in snap.items():
        data[k2] = ("particle", v, {"long_name": f"{k2[9:]} at the end of the run (y above the plate)"})
    acc = field_grid(case, p)
    coords = {"time": ("time", t, {"units": "s"}),
              "t_w": ("t_w", grid, {"units": "s", "long_name": "time since the orifice opened"}),
              "x": ("x", acc.xc, {"units": "m"}), "y": ("y", acc.yc, {"units": "m", "long_name": "height above the plate"})}
    attrs = {
        "preset": r.preset, "recycle": int(r.recycle), "settled": int(model.settled), "t_open": t_open,
        "n_particles": model.n0, "count_held": int(held), "dt": p.dt, "t_c": p.t_c, "d": p.d, "spread": p.spread,
        "width": p.width, "orifice_width": p.orifice, "chamber": p.chamber, "y_insert": model.y_insert - p.plate_y, "rho_s": p.rho_s, "g": p.g, "k_n_over_m": p.k_n_over_m,
        "plateau_found": int(pl.found), "plateau_t_start": pl.t_start, "plateau_t_end": pl.t_end,
        "W_plateau": pl.w_mean, "W_plateau_err": pl.w_err, "plateau_drift": pl.drift, "plateau_scatter": pl.scatter,
        "W_count_plateau": w_count_pl, "W_slab_plateau": w_slab_pl, "eps_bulk": eps_b, "rho_B": rho_b,
        "C_beverloo": float(beverloo_c(pl.w_mean, rho_b, p.orifice, p.g)) if pl.found else np.nan,
        "overlap_max": float(np.nanmax(ser["max_overlap"])) if rows.size else np.nan,
        # the fill's lattice collapse hits harder than the discharge: the discharge's own figure
        "overlap_max_discharge": float(np.nanmax(ser["max_overlap"][dis])) if dis.any() else np.nan,
        "overlap_p999_max": float(np.nanmax(ser["overlap_p999_now"])) if rows.size else np.nan,
        "overlap_p999_mean": float(np.nanmean(ser["overlap_p999_now"][dis])) if dis.any() else np.nan,
        "overlap_max_at": f"x = {ser['overlap_x'][kmax]:.4g} m, y = {ser['overlap_y'][kmax]:.4g} m above the plate, "
                          f"t = {t[kmax]:.4g} s" if rows.size else "",
        "bed_height_open": bed_open, "bed_height_end": bed_end,
        "n_waiting_max": float(np.max(waiting)) if waiting.size else 0.0,
        "wall_time": wall_time, "sim_time": model.time, "steps": model.iteration,
        "fields_from": r.field_from, "theta_definition": "Theta = (<u'u'> + <v'v'>)/2 about the cell's time-mean velocity",
    }
    attrs.update({k2: (v if not isinstance(v, list) else np.array(v)) for k2, v in ev.items()})
    return xr.Dataset(data, coords=coords, attrs=attrs)


def field_grid(case, p) -> FieldAccumulator:
    """The field cells: the continuum bin's dx x dy from the plate to 1.25 fill heights."""
    return FieldAccumulator(p.width, 1.25 * p.fill_height, case.run.field_dx, case.run.field_dy)


def figure(ds, path):
    """W(t) (crossing count and slab flux, plateau shaded), the eps_s field and the final disks."""
    from matplotlib.collections import EllipseCollection

    from granflow.studies.figures import plt, save_figure, shade_plateau

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5), gridspec_kw={"width_ratios": [2, 1, 1]})
    ax = axes[0]
    ax.plot(ds["t_w"], ds["W"], lw=1.2, label="crossing count")
    ax.plot(ds["t_w"], ds["W_slab_mean"], lw=1.0, ls="--", label="slab flux")
    shade_plateau(ax, ds.attrs, with_error=True)
    ax.set_xlabel("t since opening [s]")
    ax.set_ylabel("W [kg/(s m)]")
    ax.set_title(f"DEM bin, D_o = {100 * ds.attrs['orifice_width']:.1f} cm ({ds.attrs.get('preset', '')})")
    ax.legend(loc="lower right", fontsize=8)
    x, y = ds["x"].values, ds["y"].values
    ext = [0, x[-1] + 0.5 * (x[1] - x[0]) if x.size > 1 else 1, 0, y[-1] + 0.5 * (y[1] - y[0]) if y.size > 1 else 1]
    im = axes[1].imshow(ds["eps_s"].values, origin="lower", extent=ext, vmin=0, vmax=0.9, aspect="equal")
    fig.colorbar(im, ax=axes[1], label=r"$\epsilon_s$ (area fraction)")
    axes[1].set_title("time-mean field")
    px, py, pr = ds["particle_x"].values, ds["particle_y"].values, ds["particle_r"].values
    sp = np.hypot(ds["particle_vx"].values, ds["particle_vy"].values)
    ec = EllipseCollection(2 * pr, 2 * pr, np.zeros_like(pr), units="x", offsets=np.column_stack([px, py]),
                           offset_transform=axes[2].transData, array=sp, cmap="viridis")
    axes[2].add_collection(ec)
    axes[2].set_xlim(ext[0], ext[1])
    axes[2].set_ylim(-float(ds.attrs.get("chamber", 0.0)), ext[3])
    axes[2].set_aspect("equal")
    axes[2].set_title("disks at the end (colour: speed)")
    fig.tight_layout()
    return save_figure(fig, path)


def _cost_line(model: BinDEMModel):
    p = model.params
    n_steps = model.settle_max_steps + model.discharge_steps
    return (f"DEM bin: {model.n0} disks, dt = {p.dt:.4g} s (t_c/{p.dt_over_tc:g}), settle "
            f"{model.settle_min_steps * p.dt:g}..{model.settle_max_steps * p.dt:g} s then {model.t_discharge:g} s of "
            f"discharge: at most {n_steps} steps, {n_steps * model.n0:.3g} particle-steps")


#: the share of the disks that may wait below the bin for room in the insertion band before the
#: run warns that recycling did not hold the fill (a few wait a record or two when the rain is dense)
WAITING_WARN = 0.01


def warnings(ds) -> list[str]:
    from granflow.runs.couette_dem import OVERLAP_WARN

    out = []
    if not ds.attrs.get("settled", 1):
        out.append("the bed had not settled (KE above run.settle_ke of the potential scale) when the orifice opened "
                   "at run.settle_max")
    for key, when in (("overlap_max_discharge", "in the discharge"), ("overlap_max", "in the fill's collapse")):
        if ds.attrs.get(key, 0.0) > OVERLAP_WARN:
            out.append(f"the largest DEM overlap {when} reached {ds.attrs[key]:.3g} of r_i + r_j (valid range: up to "
                       f"about {OVERLAP_WARN:g}); raise contact.k_n_over_m")
            break
    if not ds.attrs.get("count_held", 1):
        out.append("the disk count was not held (disks lost or created): a bug")
    waiting = ds.attrs.get("n_waiting_max", 0.0)
    if ds.attrs.get("recycle", 0) and waiting > WAITING_WARN * ds.attrs.get("n_particles", 0):
        out.append(f"recycling did not keep up: up to {waiting:.0f} disks waited below the bin for room in the insertion "
                   f"band, and the bed went from {100 * ds.attrs['bed_height_open']:.3g} to "
                   f"{100 * ds.attrs['bed_height_end']:.3g} cm: raise run.insert_band or run.v_insert")
    if not ds.attrs.get("plateau_found", 0) and ds.attrs.get("orifice_width", 0.0) > 0:
        out.append("no plateau of W(t) found: run longer (run.t_discharge) or loosen run.plateau_tol")
    return out


def plan(case, options) -> RunPlan:
    import time as _time

    from granflow.simulation import WallTimeInterval

    model = make_model(case)
    ws = writers(model, case, options.checkpoint_dir)
    t0 = _time.perf_counter()

    def result(sim):
        return to_dataset(model, case, ws[0].array(len(SERIES)), ws[1].accumulator.result(),
                          _time.perf_counter() - t0)

    return RunPlan(model=model, stop={"stop_when": lambda m: m.finished, "stop_time": model.stop_time_bound},
                   writers=ws, result=result, cost_line=lambda: _cost_line(model),
                   checkpoint_schedule=WallTimeInterval(case.run.checkpoint_wall_s), description="DEM bin",
                   notes=((f"QUICK PRESET: {case.name}",) if case.run.preset == "quick" else ()), warnings=warnings)


#: particle-steps per wall second of the serial kernel in the bin, busy to idle core: its disks
#: sit in enduring contacts (1.4 per disk in the 8 cm bed), each costing a force, so it runs far
#: below the collisional shear cell; measured 3.4-4.9 M in study runs beside other jobs and 8.2 M
#: in benchmarks/dem_bin_vs_lammps.py (docs/validation.md#run-times)
_SPEED = (3.0e6, 1.0e7)


def estimate(case) -> tuple[float, float]:
    model = make_model(case)
    work = (model.settle_max_steps + model.discharge_steps) * model.n0
    return work / _SPEED[1], work / _SPEED[0]


register_run(RunSpec("bin_dem", plan, stem="bin_dem", figure=figure, estimate=estimate))
