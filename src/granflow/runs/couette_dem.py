"""The run of case kind ``couette_dem``: the DEM shear cell model, its profile Dataset (also
built from LAMMPS dumps by ``granflow dem import-lammps``), the steady-state evidence and the
profile figure."""
from __future__ import annotations

import numpy as np

from granflow.dem import engine as E
from granflow.dem.cases import MASS_CONVENTION
from granflow.dem.cg_profiles import PROFILE_NAMES as CG_NAMES
from granflow.dem.cg_profiles import CGProfileAccumulator
from granflow.dem.contact_snapshot import contact_snapshot
from granflow.dem.measure import ProfileAccumulator
from granflow.dem.run import SERIES, THETA_DEFINITION, ShearCellModel
from granflow.runs.base import RunPlan, RunSpec, register_run
from granflow.runs.writers import AccumulatorWriter, RecordWriter

__all__ = ["plan", "figure", "profiles_dataset", "writers", "series_of"]


def _sample_profiles(acc: ProfileAccumulator, model: ShearCellModel) -> None:
    P = model.system.P
    acc.sample(P[E.IY], P[E.IVX], P[E.IVY], P[E.IR])


def _sample_cg(acc: CGProfileAccumulator, model: ShearCellModel) -> None:
    # a measurement only: contact_snapshot evaluates the law without touching the state
    s = model.system
    P = s.P
    acc.sample(P[E.IY], P[E.IVX], P[E.IVY], P[E.IM], contact_snapshot(P, s.nb_start, s.nb_j, s.H, s._geom, s._law))


def writers(model: ShearCellModel, folder=None) -> list:
    """The time-series writer (rows on the model's record steps, files in ``folder``), the
    profile accumulator and the coarse-grained stress accumulator (both sampling on the model's
    sample steps) of a shear-cell run."""
    p = model.params
    return [RecordWriter("series", lambda m: m.pending_series, folder=folder, due=lambda m: m.pending_series is not None),
            AccumulatorWriter("profiles", ProfileAccumulator(p.L, p.h, model.n_bins, model.samples_per_block),
                              _sample_profiles, lambda m: m.sample_due),
            AccumulatorWriter("cg", CGProfileAccumulator(p.L, p.h, model.n_bins, model.samples_per_block, p.d, p.mass),
                              _sample_cg, lambda m: m.sample_due)]


def series_of(writer: RecordWriter) -> dict:
    """The series writer's rows as a dict of arrays by name (``("time",) + SERIES``)."""
    rows = writer.array(1 + len(SERIES))
    return {k: rows[:, c] for c, k in enumerate(("time",) + SERIES)}


def profiles_dataset(res, u_w, h, series=None, attrs=None, system=None, cg=None):
    """The profile Dataset (coordinate ``y_over_h``) from ``ProfileAccumulator.result()``-like
    data: ``eps_s`` (the solids fraction: area fraction of the disks), ``u``, ``v``, ``theta``,
    their block standard errors ``se_<name>``, ``u_over_u_w`` and ``theta_over_u_w2``; with
    optional time series, a final particle snapshot (``particle_x`` ...,
    dimension ``particle``, by particle id) of ``system`` and the coarse-grained stress profiles
    of ``cg`` (``CGProfileAccumulator.result()``, ``cg_variables``); shared by the runner and
    ``import-lammps``."""
    import xarray as xr

    y = np.asarray(res["y"]) / h
    data = {}
    units = {"eps_s": "1", "u": "m/s", "theta": "m^2/s^2", "v": "m/s"}
    long_names = {"eps_s": "solids fraction: area fraction of the disks (2D)",
                  "u": "solids velocity along x", "v": "solids velocity across the gap",
                  "theta": "granular temperature"}
    for k in ("eps_s", "u", "theta", "v"):
        if k not in res:
            continue
        data[k] = ("y_over_h", np.asarray(res[k]), {"units": units[k], "long_name": long_names[k]})
        data[f"se_{k}"] = ("y_over_h", np.asarray(res[f"se_{k}"]),
                           {"units": units[k], "long_name": f"block standard error of {k}"})
    data["u_over_u_w"] = ("y_over_h", np.asarray(res["u"]) / u_w, {"units": "1", "long_name": "u / u_w"})
    data["theta_over_u_w2"] = ("y_over_h", np.asarray(res["theta"]) / u_w**2,
                               {"units": "1", "long_name": "theta / u_w^2"})
    data["theta"][2]["definition"] = THETA_DEFINITION
    coords = {"y_over_h": ("y_over_h", y, {"units": "1", "long_name": "bin centre / gap h"})}
    if series and len(series.get("time", [])):
        coords["time"] = ("time", np.asarray(series["time"]), {"units": "s"})
        su = {"strain": "1", "kinetic_energy": "J", "rotational_energy": "J", "max_overlap": "1",
              "rebuilds": "1"}
        for k in SERIES:
            if k in series:
                data[k] = ("time", np.asarray(series[k]),
                           {"units": su.get(k, "N/m (2D: force on the wall per unit length)")})
    if system is not None:
        L = system.box.L
        snap = {"particle_x": (system.field("x") % L, "m"), "particle_y": (system.field("y"), "m"),
                "particle_vx": (system.field("vx"), "m/s"), "particle_vy": (system.field("vy"), "m/s"),
                "particle_omega": (system.field("omega"), "rad/s"), "particle_r": (system.field("radius"), "m")}
        for k, (v, unit) in snap.items():
            data[k] = ("particle", v, {"units": unit, "long_name": f"{k[9:]} at the end of the run"})
    attrs = dict(attrs or {})
    if cg is not None:
        data.update(cg_variables(cg))
        attrs.update(cg_attrs(cg))
    return xr.Dataset(data, coords=coords, attrs=attrs)


#: (units, long name) of the coarse-grained profiles; the names are the continuum Couette
#: Dataset's where it has the quantity (``p_total``, ``tau``), docs/numerics.md#dem-coarse-graining
CG_META = {
    "p_total": ("N/m", "CG pressure P = (sigma_xx + sigma_yy)/2, kinetic + contact (2D: per unit length)"),
    "tau": ("N/m", "CG shear stress tau = -(sigma_xy + sigma_yx)/2, kinetic + contact (2D: per unit length)"),
    "n1": ("N/m", "CG first normal stress difference sigma_xx - sigma_yy"),
    "mu_eff": ("1", "effective friction tau / P"),
    "inertial_number": ("1", "inertial number |du/dy| d / sqrt(P / rho_p), rho_p = m / (pi d^2/4)"),
    "p_kinetic": ("N/m", "kinetic (streaming) part of P"),
    "tau_kinetic": ("N/m", "kinetic (streaming) part of tau"),
    "rho_cg": ("kg/m^2", "CG mass density (per unit area)"),
    "u_cg": ("m/s", "CG velocity along x, <p_x>/<rho>"),
    "tau_minus_mean": ("N/m", "tau less its mean over the gap (its error cancels the gap-wide fluctuation)"),
}


def cg_variables(cg) -> dict:
    """The Dataset variables (dimension ``y_over_h``) of ``CGProfileAccumulator.result()``."""
    out = {}
    for k in CG_NAMES + ("tau_minus_mean",):
        unit, long = CG_META[k]
        out[k] = ("y_over_h", np.asarray(cg[k]), {"units": unit, "long_name": long, "method": "coarse-grained"})
        out[f"se_{k}"] = ("y_over_h", np.asarray(cg[f"se_{k}"]), {"units": unit, "long_name": f"block standard error of {k}"})
    return out


def cg_attrs(cg) -> dict:
    """The CG run's scalars: kernel, width and the wall tractions on the bed (signed as tau) from the sampled snapshots."""
    out = {"cg_kernel": str(cg["kernel"]), "cg_width": float(cg["width"]), "rho_p": float(cg["rho_p"]),
           "cg_n_blocks": int(cg["n_blocks"]), "cg_n_samples": int(cg["n_samples"]),
           "cg_definition": ("sigma = <sum m v v phi> - <p><p>/<rho> + <sum_c r f line-integral of phi>, "
                             "pressure tensor (positive in compression), cell averages over the profile bins, "
                             "kernel renormalised inside the gap (docs/numerics.md#dem-coarse-graining)")}
    for k in ("tau_wall_sampled", "tau_wall_sampled_top", "tau_wall_sampled_bottom"):
        out[k] = float(cg[k])
        out[f"se_{k}"] = float(cg[f"se_{k}"])
    return out


def wall_tractions(series, t_start, n_blocks) -> dict:
    """The walls' shear tractions on the bed over the averaging window, signed as tau [N/m]:
    ``tau_wall_top`` = -wall_shear_stress_top (the series holds the force on the wall),
    ``tau_wall_bottom`` = wall_shear_stress_bottom, ``tau_wall`` their mean; each the mean of the
    every-step wall forces of the series rows after ``t_start``, with ``se_`` from ``n_blocks``
    blocks of consecutive rows (the reference of the CG tau balance)."""
    from granflow.dem.measure import block_standard_error

    t = np.asarray(series["time"])
    sel = t > t_start
    top = -np.asarray(series["wall_shear_stress_top"])[sel]
    bot = np.asarray(series["wall_shear_stress_bottom"])[sel]
    out = {}
    nb = max(2, min(int(n_blocks), top.size // 2))
    if top.size < 4:
        return out
    for k, v in (("tau_wall_top", top), ("tau_wall_bottom", bot), ("tau_wall", 0.5 * (top + bot))):
        blocks = np.array([b.mean() for b in np.array_split(v, nb)])
        out[k] = float(v.mean())
        out[f"se_{k}"] = float(block_standard_error(blocks[:, None])[0])
    return out


def _steady_evidence(series, t_start):
    """Means of KE and top-wall shear stress over the two halves of the averaging window."""
    t = np.asarray(series["time"])
    sel = t > t_start
    out = {}
    for k in ("kinetic_energy", "wall_shear_stress_top"):
        v = np.asarray(series[k])[sel]
        if v.size >= 4:
            a, b = v[: v.size // 2].mean(), v[v.size // 2:].mean()
            out[f"steady_{k}_first_half"] = float(a)
            out[f"steady_{k}_second_half"] = float(b)
            out[f"steady_{k}_rel_change"] = float((b - a) / abs(a)) if a != 0 else float("nan")
    return out


def _cost_line(model: ShearCellModel):
    p = model.params
    return (f"DEM shear cell: {p.n_particles} disks, dt = {p.dt:.4g} s (t_c/{p.dt_over_tc:g}), "
            f"{model.total_steps} steps ({model.average_to_time:.3g} s simulated"
            f"{', the first ' + str(model.develop_steps) + ' softer' if model.develop_steps else ''}), "
            f"{model.total_steps * p.n_particles:.3g} particle-steps"
            + (f"; up to {model.max_total_steps} steps if the steady-state test extends the settling"
               if model.max_total_steps > model.total_steps else ""))


def figure(ds, path):
    """Three profiles across the gap (eps_s, u/u_w, Theta/u_w^2) with block errors."""
    from granflow.studies.figures import plt, save_figure

    U = float(ds.attrs.get("u_w", 1.0))
    y = ds["y_over_h"].values
    fig, axes = plt.subplots(1, 3, figsize=(11, 4), sharey=True)
    panels = [("eps_s", 1.0, r"solids (area) fraction $\epsilon_s$"), ("u", U, r"$u/u_w$"),
              ("theta", U * U, r"$\Theta/u_w^2$")]
    for ax, (k, scale, label) in zip(axes, panels):
        ax.errorbar(ds[k].values / scale, y, xerr=2 * ds[f"se_{k}"].values / scale, fmt="o-", ms=3,
                    capsize=2)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y/h")
    import textwrap

    title = f"DEM shear cell: {ds.attrs.get('preset_note', '')}; bars: 2 block standard errors"
    fig.suptitle("\n".join(textwrap.wrap(title, 120)), fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _run_attrs(case, model: ShearCellModel, series=None):
    p = model.params
    attrs = {}
    quick = case.run.preset == "quick"
    note = (f"QUICK PRESET: k/m lowered to {p.k_n_over_m:.4g} 1/s^2, stiffness number "
            f"k/(m (u_w/d)^2) = {p.stiffness_number:.4g} instead of the case's "
            f"{case.contact.k_n_over_m / (p.u_w / p.d) ** 2:.4g}; Theta is expected higher than "
            f"at the paper's stiffness" if quick else
            f"paper stiffness k/m = {p.k_n_over_m:.4g} 1/s^2 (stiffness number {p.stiffness_number:.4g})")
    attrs.update({
        "mass_convention": MASS_CONVENTION, "preset": case.run.preset, "preset_note": note,
        "stiffness_number": p.stiffness_number, "k_n_over_m": p.k_n_over_m, "u_w": p.u_w, "h": p.h,
        "L": p.L, "eps_mean": p.eps_mean, "d": p.d, "n_particles": p.n_particles, "dt": p.dt, "t_c": p.t_c,
        "mass": p.mass, "inertia": p.inertia, "contact_law": "hooke_history (LAMMPS gran/hooke/history)",
        "theta_definition": THETA_DEFINITION,
        "average_from_time": model.average_from_time, "average_to_time": model.average_to_time,
        "average_from_strain": model.average_from_time * p.strain_rate,
        "average_to_strain": model.average_to_time * p.strain_rate,
        "develop_note": (f"first {case.run.develop_strain:g} strain units at the softer stiffness "
                         f"number {model.develop_params.stiffness_number:.4g} (dt "
                         f"{model.develop_params.dt:.4g} s), then the case's stiffness with the "
                         f"contact history reset; settle and averaging all at the case's stiffness"
                         if model.develop_params is not None else "none"),
        "wall_velocities": "y = 0 wall at -u_w, y = h wall at +u_w (x direction)",
    })
    if series is not None:
        attrs.update(_steady_evidence(series, model.average_from_time))
        attrs.update(wall_tractions(series, model.average_from_time, case.run.n_blocks))
        for d in model.trend.values():
            attrs.update(d)
        attrs.update({"steady_reached": int(model.steady_reached), "settle_extended": model.settle_extended,
                      "averaged_over_drifting_state": int(not model.steady_reached),
                      "steady_test": f"trend of block means over the last {model.test_steps * p.dt * p.strain_rate:.4g} "
                                     f"strain units of settling, rel_tol {model.rel_tol:g} (docs/numerics.md#dem-steady-state)"})
    return attrs


def _make_model(case):
    from granflow.errors import InputError

    r = case.run
    params = case.to_params()
    dev = None
    if r.develop_strain > 0:
        from granflow.dem.cases import quick_preset

        dev = quick_preset(params, r.develop_stiffness)
    model = ShearCellModel(params, settle_strain=r.settle_strain,
                           average_strain=r.average_strain, n_bins=r.n_bins, n_blocks=r.n_blocks,
                           samples_per_block=r.samples_per_block, series_strain=r.series_strain,
                           batch_steps=case.numerics.batch_steps, develop_params=dev,
                           develop_strain=r.develop_strain, settle_strain_max=r.settle_strain_max,
                           test_strain=r.test_strain, rel_tol=r.rel_tol, test_blocks=r.test_blocks)
    try:
        model.system.threads = case.numerics.threads
    except ValueError as exc:
        raise InputError(f"numerics.{exc}") from None
    return model


#: largest overlap, as a fraction of r_i + r_j (d for equal disks), that the soft-contact model
#: is meant for: beyond a few per cent the contacts are no longer a small deformation
OVERLAP_WARN = 0.03


def overlap_warnings(ds) -> list[str]:
    """A warning where the run's largest overlap exceeded ``OVERLAP_WARN`` of d."""
    if "max_overlap" not in ds or ds["max_overlap"].size == 0:
        return []
    worst = float(ds["max_overlap"].max())
    if worst <= OVERLAP_WARN:
        return []
    return [f"the largest DEM overlap reached {worst:.3g} of the disk diameter (valid range: up to about "
            f"{OVERLAP_WARN:g}); the contacts are too soft for this flow (raise contact.k_n_over_m, or lower "
            f"geometry.u_w)"]


def plan(case, options) -> RunPlan:
    """The shear cell to the end of its averaging window; its result is the profile Dataset."""
    from granflow.simulation import WallTimeInterval

    model = _make_model(case)
    ws = writers(model, options.checkpoint_dir)

    def result(sim):
        series = series_of(ws[0])
        return profiles_dataset(ws[1].accumulator.result(), model.params.u_w, model.params.h, series,
                                _run_attrs(case, model, series), system=model.system, cg=ws[2].accumulator.result())

    notes = (_run_attrs(case, model)["preset_note"],) if case.run.preset == "quick" else ()
    return RunPlan(model=model, stop={"stop_iteration": model.max_total_steps, "stop_when": lambda m: m.finished},
                   writers=ws, result=result,
                   cost_line=lambda: _cost_line(model), checkpoint_schedule=WallTimeInterval(case.run.checkpoint_wall_s),
                   description="DEM shear cell", notes=notes, warnings=overlap_warnings)


#: particle-steps per wall second of the serial kernel on this machine class, from a busy to
#: an idle core (benchmarks/dem_vs_lammps.py, RESULTS.md): at the paper's stiffness the disks
#: collide (0.01 contacts per disk at a time), with softer contacts (stiffness number below
#: SOFT_BELOW, the quick preset's 1e3) they stay in contact longer (0.23 per disk), and every
#: contact costs a force: measured 8.5 M (the quick cell in make run, beside a DEM bin) and 10.6 M
#: against 16.7 M for the paper's cell on the same loaded machine (docs/validation.md#run-times)
_SPEED = (1.5e7, 5.0e7)
_SPEED_SOFT = (8.0e6, 2.5e7)
SOFT_BELOW = 1.0e4


def estimate(case) -> tuple[float, float]:
    """(low, high) wall seconds of a shear-cell run: its particle-steps at the measured speeds
    (the development phase, if any, at the soft contacts' speed)."""
    model = _make_model(case)
    n = model.params.n_particles
    busy, idle = _SPEED_SOFT if model.params.stiffness_number < SOFT_BELOW else _SPEED
    dev = model.develop_steps * n
    return (dev / _SPEED_SOFT[1] + (model.total_steps * n - dev) / idle,
            dev / _SPEED_SOFT[0] + (model.max_total_steps * n - dev) / busy)


register_run(RunSpec("couette_dem", plan, stem="couette_dem", figure=figure, estimate=estimate))
