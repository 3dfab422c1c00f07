"""Runner of the ``couette_dem`` case: the shear cell driven by the shared run loop.

``ShearCellModel`` follows the protocol of ``granflow.simulation`` (time, iteration, step,
state/load_state, check, diagnostics, progress_text). Every event (a profile sample, a
time-series record, the end of a compiled batch) falls on a fixed step number, so a run
resumed from any checkpoint takes exactly the same steps as an uninterrupted one.
"""
from __future__ import annotations

import math
import sys
import time as _time

import numpy as np

from granflow.api import register_runner
from granflow.dem import engine as E
from granflow.dem.cases import MASS_CONVENTION, ShearCellParams, shear_cell
from granflow.dem.measure import ProfileAccumulator
from granflow.dem.system import DEMSystem

__all__ = ["ShearCellModel", "run_case", "figure", "profiles_dataset"]

SERIES = ("strain", "kinetic_energy", "rotational_energy", "wall_shear_stress_top",
          "wall_normal_stress_top", "wall_shear_stress_bottom", "wall_normal_stress_bottom",
          "max_overlap", "rebuilds")

THETA_DEFINITION = ("Theta = (<u'u'> + <v'v'>)/2, translational, fluctuations about the bin's "
                    "time-averaged mean velocity (DESIGN.md section 2)")

#: assumed speed for the cost line printed before a run [particle-steps/s]
_ASSUMED_SPEED = 3.0e7


class ShearCellModel:
    """The shear cell as a steppable model with profile and time-series measurement.

    Parameters
    ----------
    params : ShearCellParams
    settle_strain, average_strain : float
        Strain units (2 U_w t / h) before and during averaging.
    n_bins, n_blocks, samples_per_block : int
        Profile bins across the gap; the averaging window is split into ``n_blocks`` blocks
        of ``samples_per_block`` evenly spaced snapshots.
    series_strain : float
        Strain between time-series records.
    batch_steps : int
        Most steps per compiled call.
    develop_params : ShearCellParams, optional
        A softer version of the cell run first for ``develop_strain`` strain units (cheap: the
        time step grows as k^-1/2); then the particles (positions, velocities, spins) carry on
        at ``params``, with the contact history reset, for settle and averaging. Only the
        transient is shortened: the averaged part is all at ``params``.
    develop_strain : float
        Strain units of the development phase (0: none).
    """

    def __init__(self, params: ShearCellParams, settle_strain=250.0, average_strain=500.0,
                 n_bins=40, n_blocks=20, samples_per_block=50, series_strain=1.0,
                 batch_steps=2000, system: DEMSystem | None = None,
                 develop_params: ShearCellParams | None = None, develop_strain=0.0):
        self.params = params
        dt = params.dt
        t_strain = 1.0 / params.strain_rate
        self.develop_params = develop_params if develop_strain > 0 else None
        if self.develop_params is not None:
            dev = self.develop_params
            self.develop_steps = int(math.ceil(develop_strain * t_strain / dev.dt))
            self.dev_series_every = max(1, int(round(series_strain * t_strain / dev.dt)))
            self.phase = 0
        else:
            self.develop_steps = 0
            self.phase = 1
        self._time_offset = 0.0
        if system is not None:
            self.system = system
        else:
            self.system = shear_cell(self.develop_params if self.phase == 0 else params)
        self.settle_steps = int(math.ceil(settle_strain * t_strain / dt))
        n_samples = n_blocks * samples_per_block
        self.sample_every = max(1, int(round(average_strain * t_strain / dt / n_samples)))
        self.main_steps = self.settle_steps + self.sample_every * n_samples
        self.total_steps = self.develop_steps + self.main_steps
        self.series_every = max(1, int(round(series_strain * t_strain / dt)))
        self.batch_steps = int(batch_steps)
        self.profiles = ProfileAccumulator(params.L, params.h, n_bins, samples_per_block)
        self.series = {k: [] for k in ("time",) + SERIES}
        self._problem = None
        self._wall = 0.0
        self._psteps = 0

    # ---- protocol
    @property
    def time(self):
        return self._time_offset + self.system.time

    @property
    def iteration(self):
        return self.system.step_count + (self.develop_steps if self.phase == 1 else 0)

    @property
    def develop_time(self):
        return self.develop_steps * self.develop_params.dt if self.develop_params else 0.0

    @property
    def average_from_time(self):
        return self.develop_time + self.settle_steps * self.params.dt

    @property
    def average_to_time(self):
        return self.develop_time + self.main_steps * self.params.dt

    def _next_event(self, s):
        nxt = [(s // self.series_every + 1) * self.series_every,
               (s // self.batch_steps + 1) * self.batch_steps, self.main_steps]
        if s < self.settle_steps + self.sample_every:
            nxt.append(self.settle_steps + self.sample_every)
        else:
            nxt.append(self.settle_steps + ((s - self.settle_steps) // self.sample_every + 1) * self.sample_every)
        return min(n for n in nxt if n > s)

    def _advance(self, n_steps) -> bool:
        """Run ``n_steps`` compiled steps, timing them; False (and the problem kept for
        ``check``) if the kernel found a non-finite value."""
        t0 = _time.perf_counter()
        try:
            self.system.run(n_steps)
        except FloatingPointError as exc:
            self._problem = str(exc)
            return False
        self._wall += _time.perf_counter() - t0
        self._psteps += n_steps * self.system.n
        return True

    def _develop_step(self):
        sys_ = self.system
        s = sys_.step_count
        target = min((s // self.dev_series_every + 1) * self.dev_series_every,
                     (s // self.batch_steps + 1) * self.batch_steps, self.develop_steps)
        if not self._advance(target - s):
            return
        s = sys_.step_count
        if s % self.dev_series_every == 0 or s == self.develop_steps:
            self._record_series()
        if s == self.develop_steps:
            self._switch_to_case_stiffness()

    def _switch_to_case_stiffness(self):
        old = self.system
        p = self.params
        f = {k: old.field(k) for k in ("x", "y", "vx", "vy", "omega", "radius", "mass")}
        new = DEMSystem(f["x"], f["y"], f["vx"], f["vy"], f["omega"], f["radius"], f["mass"], old.box,
                        p.law, p.dt, p.skin_over_d * p.d, inertia=p.inertia, threads=old.threads)
        self._time_offset = self.develop_time
        self.system = new
        self.phase = 1

    def step(self):
        if self.phase == 0:
            self._develop_step()
            return
        sys_ = self.system
        s = sys_.step_count
        target = self._next_event(s)
        if not self._advance(target - s):
            return
        s = sys_.step_count
        if s % self.series_every == 0:
            self._record_series()
        if s > self.settle_steps and (s - self.settle_steps) % self.sample_every == 0:
            P = sys_.P
            self.profiles.sample(P[E.IY], P[E.IVX], P[E.IVY], P[E.IR])

    def _record_series(self):
        sys_ = self.system
        acc = sys_.acc
        n = max(acc[E.A_STEPS], 1.0)
        L = self.params.L
        et, er = sys_.kinetic_energy()
        rec = {
            "time": self.time, "strain": self.time * self.params.strain_rate,
            "kinetic_energy": et + er, "rotational_energy": er,
            # forces on the walls from the particles per unit wall length [N/m], averaged over
            # the steps since the last record; normal positive when the bed pushes the wall out
            "wall_shear_stress_top": acc[E.A_FX_HI] / n / L,
            "wall_normal_stress_top": acc[E.A_FY_HI] / n / L,
            "wall_shear_stress_bottom": acc[E.A_FX_LO] / n / L,
            "wall_normal_stress_bottom": -acc[E.A_FY_LO] / n / L,
            "max_overlap": acc[E.A_MAXOVL], "rebuilds": acc[E.A_REBUILDS],
        }
        for k, v in rec.items():
            self.series[k].append(float(v))
        acc[:] = 0.0

    def check(self):
        if self._problem is not None:
            return self._problem
        if not np.all(np.isfinite(self.system.P)):
            return "non-finite particle state"
        return None

    def diagnostics(self):
        return {"particle_steps_per_s": self._psteps / self._wall if self._wall > 0 else 0.0,
                "strain": self.time * self.params.strain_rate}

    def progress_text(self):
        d = self.diagnostics()
        return f"strain {d['strain']:.1f}, {d['particle_steps_per_s'] / 1e6:.1f} M particle-steps/s"

    def state(self):
        st = {f"sys_{k}": v for k, v in self.system.state_dict().items()}
        st.update({f"prof_{k}": v for k, v in self.profiles.state_dict().items()})
        st.update({f"series_{k}": np.array(v, dtype=np.float64) for k, v in self.series.items()})
        st["model_phase"] = np.int64(self.phase)
        st["model_time_offset"] = np.float64(self._time_offset)
        return st

    def load_state(self, st):
        self.system = DEMSystem.from_state_dict({k[4:]: v for k, v in st.items() if k.startswith("sys_")})
        self.profiles.load_state_dict({k[5:]: v for k, v in st.items() if k.startswith("prof_")})
        self.series = {k: [float(x) for x in np.asarray(st[f"series_{k}"])] for k in self.series}
        self.phase = int(st["model_phase"])
        self._time_offset = float(st["model_time_offset"])
        self._problem = None


def profiles_dataset(res, U_w, h, series=None, attrs=None, system=None):
    """The profile Dataset (coordinate ``y_over_h``) from ``ProfileAccumulator.result()``-like
    data, with optional time series and a final particle snapshot (``particle_x`` ...,
    dimension ``particle``, by particle id) of ``system``; shared by the runner and
    ``import-lammps``."""
    import xarray as xr

    y = np.asarray(res["y"]) / h
    data = {}
    units = {"area_fraction": "1", "u": "m/s", "theta": "m^2/s^2", "v": "m/s"}
    for k in ("area_fraction", "u", "theta", "v"):
        if k not in res:
            continue
        data[k] = ("y_over_h", np.asarray(res[k]), {"units": units[k]})
        data[f"se_{k}"] = ("y_over_h", np.asarray(res[f"se_{k}"]),
                           {"units": units[k], "long_name": f"block standard error of {k}"})
    data["u_over_U_w"] = ("y_over_h", np.asarray(res["u"]) / U_w, {"units": "1"})
    data["theta_over_U_w2"] = ("y_over_h", np.asarray(res["theta"]) / U_w**2, {"units": "1"})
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
    return xr.Dataset(data, coords=coords, attrs=dict(attrs or {}))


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
    work = model.total_steps * p.n_particles
    return (f"DEM shear cell: {p.n_particles} disks, dt = {p.dt:.4g} s (t_c/{p.dt_over_tc:g}), "
            f"{model.total_steps} steps ({model.average_to_time:.3g} s simulated"
            f"{', the first ' + str(model.develop_steps) + ' softer' if model.develop_steps else ''}), "
            f"~{work / _ASSUMED_SPEED / 60:.1f} min at {_ASSUMED_SPEED / 1e6:.0f} M particle-steps/s")


def figure(ds, path):
    """Three profiles across the gap (area fraction, u/U_w, Theta/U_w^2) with block errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granflow.io.atomic import atomic_path

    U = float(ds.attrs.get("U_w", 1.0))
    y = ds["y_over_h"].values
    fig, axes = plt.subplots(1, 3, figsize=(11, 4), sharey=True)
    panels = [("area_fraction", 1.0, r"area fraction $\nu$"), ("u", U, r"$u/U_w$"),
              ("theta", U * U, r"$\Theta/U_w^2$")]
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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path


def _run_attrs(case, model: ShearCellModel):
    from granflow.io.netcdf import provenance_attrs

    p = model.params
    attrs = provenance_attrs(case)
    quick = case.run.preset == "quick"
    note = (f"QUICK PRESET: k/m lowered to {p.k_n_over_m:.4g} 1/s^2, stiffness number "
            f"k/(m (U_w/d)^2) = {p.stiffness_number:.4g} instead of the case's "
            f"{case.contact.k_n_over_m / (p.U_w / p.d) ** 2:.4g}; Theta is expected higher than "
            f"at the paper's stiffness" if quick else
            f"paper stiffness k/m = {p.k_n_over_m:.4g} 1/s^2 (stiffness number {p.stiffness_number:.4g})")
    attrs.update({
        "mass_convention": MASS_CONVENTION, "preset": case.run.preset, "preset_note": note,
        "stiffness_number": p.stiffness_number, "k_n_over_m": p.k_n_over_m, "U_w": p.U_w, "h": p.h,
        "L": p.L, "d": p.d, "n_particles": p.n_particles, "dt": p.dt, "t_c": p.t_c,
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
        "wall_velocities": "y = 0 wall at -U_w, y = h wall at +U_w (x direction)",
    })
    attrs.update(_steady_evidence(model.series, model.average_from_time))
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
                           develop_strain=r.develop_strain)
    try:
        model.system.threads = case.numerics.threads
    except ValueError as exc:
        raise InputError(f"numerics.{exc}") from None
    return model


@register_runner("couette_dem", figure=figure, stem="couette_dem")
def run_case(case, options):
    """Run the DEM shear cell to the end of its averaging window; return the profile Dataset."""
    from granflow.api import case_hash
    from granflow.simulation import Simulation, WallTimeInterval

    model = _make_model(case)
    sim = Simulation(model, stop_iteration=model.total_steps, checkpoint_dir=options.checkpoint_dir,
                     checkpoint_schedule=WallTimeInterval(case.run.checkpoint_wall_s),
                     meta={"case_hash": case_hash(case)}, progress=not options.quiet,
                     description="DEM shear cell")
    resumed = sim.resume() if options.resume else False
    if not options.quiet:
        if options.resume:
            print(f"resumed at step {model.iteration}" if resumed else
                  f"no checkpoint in {options.checkpoint_dir}: starting from the beginning", file=sys.stderr)
        print(_cost_line(model), file=sys.stderr)
        if case.run.preset == "quick":
            print(_run_attrs(case, model)["preset_note"], file=sys.stderr)
    sim.run()
    res = model.profiles.result()
    series = {k: np.asarray(v) for k, v in model.series.items()}
    return profiles_dataset(res, model.params.U_w, model.params.h, series, _run_attrs(case, model),
                            system=model.system)
