"""The run of case kind ``shear_dem``: the sheared periodic cell, its record series, the
averaged rheology with block errors and the steady-state evidence (docs/physics.md#dem-rheology)."""
from __future__ import annotations

import math

import numpy as np

from granflow.dem.cases import MASS_CONVENTION
from granflow.dem.periodic_run import SERIES, PeriodicShearModel
from granflow.dem.steady import block_means
from granflow.dem.stress import rheology_numbers
from granflow.runs.base import RunPlan, RunSpec, register_run
from granflow.runs.writers import RecordWriter

__all__ = ["plan", "averages", "figure", "OVERLAP_LIMIT"]

#: largest overlap (fraction of r_i + r_j) for which a state is inside the soft-contact model's
#: range, applied to the typical largest overlap (the median over records of each record's
#: largest: rare hard collisions aside); the rheology study leaves states beyond it out of its
#: fits (said in its table)
OVERLAP_LIMIT = 0.03
#: global bond order |<psi6>| above which the cell is taken for a crystal: its stresses are not
#: the disordered material's, so the rheology study leaves it out of its fits (said)
CRYSTAL_PSI6 = 0.4

#: per-record quantities averaged as they are (the stress-derived ones come from the mean tensor)
_PLAIN = ("eps_s", "theta", "contacts_per_particle", "sliding_fraction", "psi6_local", "psi6_global",
          "kinetic_energy", "rotational_energy")


def averages(series: dict, model_or_params, n_blocks: int) -> dict:
    """Means and block standard errors over the averaging phase (records with phase 2).

    P, tau, N1, mu_eff and I are computed from the block-mean stress tensor (ratios of means,
    not means of ratios); the others are block means of the records."""
    p = getattr(model_or_params, "params", model_or_params)
    sel = np.asarray(series["phase"]) == 2
    out = {"n_records": int(sel.sum())}
    if sel.sum() < 2 * n_blocks:
        return out
    sig = {k: block_means(np.asarray(series[k])[sel], n_blocks) for k in ("sigma_xx", "sigma_xy", "sigma_yx", "sigma_yy")}
    per_block = [rheology_numbers(np.array([[sig["sigma_xx"][b], sig["sigma_xy"][b]],
                                            [sig["sigma_yx"][b], sig["sigma_yy"][b]]]), p.shear_rate, p.d, p.rho_p)
                 for b in range(n_blocks)]
    mean_sigma = np.array([[np.mean(sig["sigma_xx"]), np.mean(sig["sigma_xy"])],
                           [np.mean(sig["sigma_yx"]), np.mean(sig["sigma_yy"])]])
    for k, v in rheology_numbers(mean_sigma, p.shear_rate, p.d, p.rho_p).items():
        out[k] = v
        out[f"se_{k}"] = float(np.std([b[k] for b in per_block], ddof=1) / math.sqrt(n_blocks))
    for k in _PLAIN:
        b = block_means(np.asarray(series[k])[sel], n_blocks)
        out[k] = float(b.mean())
        out[f"se_{k}"] = float(b.std(ddof=1) / math.sqrt(n_blocks))
    ovl = np.asarray(series["max_overlap"])[sel]
    out["max_overlap"] = float(ovl.max())
    out["max_overlap_typical"] = float(np.median(ovl))
    k_n = p.law.k_n
    out["kappa"] = float(k_n / out["p_total"]) if out["p_total"] > 0 else math.nan
    out["within_overlap_limit"] = int(out["max_overlap_typical"] <= OVERLAP_LIMIT)
    out["crystal"] = int(out["psi6_global"] > CRYSTAL_PSI6)
    return out


def _dataset(series: dict, model: PeriodicShearModel, case):
    import xarray as xr

    p = model.params
    units = {"strain": "1", "phase": "1", "eps_s": "1", "Ly": "m", "p_total": "N/m", "tau": "N/m", "n1": "N/m",
             "mu_eff": "1", "inertial_number": "1", "theta": "m^2/s^2", "kinetic_energy": "J",
             "rotational_energy": "J", "contacts_per_particle": "1", "sliding_fraction": "1", "psi6_local": "1",
             "psi6_global": "1", "max_overlap": "1"}
    data = {k: ("time", np.asarray(series[k]), {"units": units.get(k, "N/m")}) for k in SERIES}
    attrs = {f"param_{k}": v for k, v in p.describe().items() if isinstance(v, (int, float, str))}
    avg = averages(series, model, case.run.n_blocks)
    attrs.update(avg)
    for d in model.trend.values():
        attrs.update(d)
    steady = model.steady_reached
    attrs.update({
        "steady_reached": int(steady), "settle_extended": model.settle_extended,
        "averaged_over_drifting_state": int(not steady),
        "average_from_strain": model.phase_start * p.dt * p.shear_rate,
        "mass_convention": MASS_CONVENTION, "control": case.cell.control, "preset": case.run.preset,
        "contact_law": "hooke_history (LAMMPS gran/hooke/history)",
        "stress_convention": "pressure tensor, positive in compression; tau = -(s_xy + s_yx)/2; "
                             "I = gamma_dot d / sqrt(P / rho_p), rho_p = mean disk mass / its area",
        "theta_definition": "(<c_x^2> + <c_y^2>)/2 mass-weighted, c = v - gamma_dot y e_x less its mean",
    })
    if case.cell.control == "pressure":
        attrs.update({"p_target": case.cell.p_target, "tau_p": case.cell.tau_p,
                      "barostat": "Berendsen-type relaxation of L_y on the record-averaged sigma_yy"})
    return xr.Dataset(data, coords={"time": ("time", np.asarray(series["time"]), {"units": "s"})}, attrs=attrs)


def figure(ds, path):
    """The record series: P, tau/P, eps_s and psi6 against strain, the averaging window shaded."""
    from granflow.studies.figures import plt, save_figure

    g = ds["strain"].values
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    for ax, (k, label) in zip(axes.ravel(), [("p_total", "P [N/m]"), ("mu_eff", r"$\mu_{eff} = \tau/P$"),
                                             ("eps_s", r"$\epsilon_s$"), ("psi6_global", r"$|\langle\psi_6\rangle|$")]):
        ax.plot(g, ds[k].values, lw=0.8)
        ax.axvspan(ds.attrs.get("average_from_strain", g[-1]), g[-1], color="0.9", zorder=0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel(r"strain $\dot\gamma t$")
    fig.suptitle(f"sheared periodic cell, eps_s = {ds.attrs.get('eps_s', math.nan):.3f}, "
                 f"I = {ds.attrs.get('inertial_number', math.nan):.3g}; shaded: averaged", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def _make_model(case) -> PeriodicShearModel:
    from granflow.errors import InputError

    r, c = case.run, case.cell
    try:
        return PeriodicShearModel(case.to_params(), settle_strain=r.settle_strain, settle_strain_max=r.settle_strain_max,
                                  test_strain=r.test_strain, average_strain=r.average_strain,
                                  series_strain=r.series_strain, batch_steps=case.numerics.batch_steps,
                                  control=c.control, p_target=c.p_target, tau_p=c.tau_p, rel_tol=r.rel_tol,
                                  test_blocks=r.test_blocks, threads=case.numerics.threads)
    except ValueError as exc:
        raise InputError(f"case: {exc}") from None


def _cost_line(model: PeriodicShearModel) -> str:
    p = model.params
    return (f"DEM periodic shear cell: {p.n_particles} disks, eps_s = {p.eps_s:g}, dt = {p.dt:.4g} s "
            f"(t_c/{p.dt_over_tc:g}), at most {model.max_steps} steps, {model.max_steps * p.n_particles:.3g} particle-steps")


def plan(case, options) -> RunPlan:
    """The cell to the end of its averaging phase; its result is the record series Dataset."""
    from granflow.simulation import WallTimeInterval

    model = _make_model(case)
    series = RecordWriter("series", lambda m: m.pending_series, folder=options.checkpoint_dir,
                          due=lambda m: m.pending_series is not None)

    def result(sim):
        rows = series.array(1 + len(SERIES))
        return _dataset({k: rows[:, c] for c, k in enumerate(("time",) + SERIES)}, model, case)

    def warnings(ds):
        out = []
        if not ds.attrs.get("steady_reached", 1):
            out.append(f"the steady-state test still failed after {ds.attrs.get('settle_extended')} extensions "
                       f"(run.settle_strain_max = {case.run.settle_strain_max:g}); averaged over a drifting state")
        if ds.attrs.get("max_overlap_typical", 0.0) > OVERLAP_LIMIT:
            out.append(f"the typical largest overlap reached {ds.attrs['max_overlap_typical']:.3g} of r_i + r_j (valid "
                       f"range: up to about {OVERLAP_LIMIT:g}); raise contact.k_n_over_m or lower cell.eps_s")
        if ds.attrs.get("crystal", 0):
            out.append(f"the cell crystallised (global |<psi6>| = {ds.attrs['psi6_global']:.3g} > {CRYSTAL_PSI6:g}); "
                       "its stresses are a crystal's: use particles.d_spread > 0 for a disordered packing")
        return out

    notes = (f"QUICK PRESET: k/m lowered to {case.run.quick_k_n_over_m:.4g} 1/s^2",) if case.run.preset == "quick" else ()
    return RunPlan(model=model, stop={"stop_iteration": model.max_steps, "stop_when": lambda m: m.finished},
                   writers=[series], result=result, cost_line=lambda: _cost_line(model),
                   checkpoint_schedule=WallTimeInterval(case.run.checkpoint_wall_s),
                   description="DEM periodic shear cell", notes=notes, warnings=warnings)


#: particle-steps per wall second of the serial kernel, busy to idle core: 15-27 M measured on
#: dense cells (eps_s 0.78-0.80) beside other jobs (RESULTS.md, docs/validation.md#run-times)
_SPEED = (1.2e7, 4.0e7)


def estimate(case) -> tuple[float, float]:
    model = _make_model(case)
    work = model.max_steps * model.params.n_particles
    return work / _SPEED[1], work / _SPEED[0]


register_run(RunSpec("shear_dem", plan, stem="shear_dem", figure=figure, estimate=estimate))
