"""The run of case kind ``couette``: the steady 1D Couette solve by the case's route, its
profile Dataset and figure."""
from __future__ import annotations

import numpy as np
import xarray as xr

from granflow.continuum.couette1d import (THETA_FLOOR, CouetteProblem, Evaluation, SolveStats, problem_from_case,
                                          solve_march, solve_newton)
from granflow.runs.base import RunPlan, RunSpec, checkpoint_meta, register_run


def to_dataset(problem: CouetteProblem, ev: Evaluation, stats: SolveStats) -> xr.Dataset:
    """Profiles at the nodes with the coordinate y_over_h; face quantities interpolated."""
    pb = problem
    f = ev.faces

    def at_nodes(face_values):
        v = np.empty(pb.n_cells + 1)
        v[1:-1] = 0.5 * (face_values[1:] + face_values[:-1])
        v[0], v[-1] = face_values[0], face_values[-1]
        return v

    kin_n = pb.kin(ev.eps, ev.theta, pb.kinetic_params)
    fr_n = pb.fr(ev.eps, ev.theta, 0.0, 0.5 * at_nodes(f["gdot"]) ** 2, pb.frictional_params)
    coords = {"y_over_h": ("y_over_h", pb.y / pb.h, {"long_name": "y/h", "units": "1"})}
    data = {
        "eps_s": (("y_over_h",), ev.eps, {"long_name": "solids volume fraction", "units": "1"}),
        "u": (("y_over_h",), ev.u, {"long_name": "solids velocity", "units": "m/s"}),
        "theta": (("y_over_h",), ev.theta, {"long_name": "granular temperature", "units": "m^2/s^2"}),
        "p_total": (("y_over_h",), kin_n.p_s + fr_n.p_f, {"long_name": "normal stress p_s + p_f", "units": "Pa"}),
        "p_f": (("y_over_h",), fr_n.p_f, {"long_name": "frictional pressure", "units": "Pa"}),
        "tau": (("y_over_h",), at_nodes(f["tau"]), {"long_name": "shear stress", "units": "Pa"}),
        "mu_s": (("y_over_h",), at_nodes(f["mu_s"]), {"long_name": "kinetic shear viscosity", "units": "Pa s"}),
        "mu_f": (("y_over_h",), at_nodes(f["mu_f"]), {"long_name": "frictional viscosity", "units": "Pa s"}),
    }
    if ev.g is not None:   # the non-local fluidity's unknown and its local value
        data["g"] = (("y_over_h",), ev.g, {"long_name": "granular fluidity gamma_dot/mu", "units": "1/s"})
        data["g_loc"] = (("y_over_h",), ev.nodes["g_loc"], {"long_name": "local fluidity", "units": "1/s"})
    attrs = {"model": pb.frictional, "route": stats.route, "converged": int(stats.converged),
             "residual": stats.residual, "iterations": stats.iterations,
             "residual_evaluations": stats.residual_evaluations, "solve_wall_time_s": stats.wall_time,
             "eps_s_max_reached": float(np.max(ev.eps)), "theta_min": float(np.min(ev.theta)),
             "theta_floor_binds": int(np.min(ev.theta) < THETA_FLOOR or not pb.granular_energy),
             "granular_energy": int(pb.granular_energy), "normal_stress_Pa": ev.p,
             "shear_stress_Pa": float(np.mean(f["tau"])), "mu_f_cap_active_faces": int(np.sum(f["capped"])),
             "mass_error": float(np.dot(pb.vol, ev.eps) / pb.h - pb.eps_mean),
             "continuation_folds": stats.folds, "n_cells": pb.n_cells}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def figure(ds: xr.Dataset, path):
    """eps_s, u/u_w and Theta across the gap, written atomically as a PNG."""
    from granflow.studies.figures import couette_profiles_figure

    return couette_profiles_figure({ds.attrs.get("model", "continuum"): ds}, path)


def plan(case, options) -> RunPlan:
    """Solve by the case's route; both routes are direct from the run layer's view."""

    def solve():
        from granflow.errors import RunAborted
        from granflow.runs.base import resume_line

        pb = problem_from_case(case)
        nm = case.numerics
        saved = None
        if nm.route == "march":
            x, ev, stats = solve_march(pb, nm.rtol, nm.max_steps, progress=not options.quiet,
                                       checkpoint_dir=options.checkpoint_dir, resume=options.resume,
                                       meta=checkpoint_meta(case),
                                       on_resume=lambda ok, model: resume_line(options, ok, model))
            if options.checkpoint_dir is not None:
                from granflow.simulation import CHECKPOINT_NAME

                saved = options.checkpoint_dir / CHECKPOINT_NAME
        else:
            if options.resume:
                resume_line(options, False, note="the newton route keeps no checkpoints")
            try:
                x, ev, stats = solve_newton(pb, nm.rtol, nm.max_steps)
            except RuntimeError as exc:   # a continuation that stalls: a failed run, said in one line
                raise RunAborted(f"Couette solve (newton) failed: {exc}") from None
        if not stats.converged:
            text = f"Couette solve ({nm.route}) did not converge: residual {stats.residual:.2e} > {nm.rtol:.1e}"
            if saved is not None and saved.exists():
                from granflow.simulation import checkpoint_meta_in

                m = checkpoint_meta_in(options.checkpoint_dir)
                raise RunAborted(f"{text} after {m['iteration']} pseudo-time steps", saved, float(m["time"]),
                                 int(m["iteration"]))
            raise RunAborted(text)
        return to_dataset(pb, ev, stats)

    return RunPlan(solve=solve)


register_run(RunSpec("couette", plan, stem="couette", figure=figure,
                     # the steady solve: 0.5-1.3 s per model at 200 cells (benchmarks/couette.py), the march ~10x
                     estimate=lambda case: (0.5, 15.0 if case.numerics.route == "march" else 3.0)))
