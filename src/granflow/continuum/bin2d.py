"""2D bin discharge: solids in vacuum on a staggered (MAC) grid, paper eqs 1-21.

Finite volumes with scalars (eps_s, Theta, pressures, viscosities) at cell centres and
velocities on faces. Each time step is implicit Euler, solved by SIMPLE-type outer iterations
as MFIX does for solids in vacuum (docs/numerics.md#outer-iteration):

1. closures at cell centres from the current iterate (div v and S:S of the *current*
   velocities, so eq 20 is implicit in div v once the iterations converge, docs/numerics.md#failure-modes);
2. solids momentum (both components, gravity) with implicit viscous and convective terms,
   the pressure P_s + P_f and the cross-derivative viscous terms from the iterate;
3. a solids-fraction correction eps' with P' = K_cp eps', K_cp = dP_f/d eps (MFIX's SOLVE_EPP):
   a diffusion-like term div(eps_up e grad(K_cp eps')) carries the stiff frictional pressure,
   which removes the acoustic time-step limit;
4. velocities corrected with the same face coefficients, then eps from an implicit upwind
   transport with the corrected face velocities: every face flux leaves one cell and enters its
   neighbour, so mass changes only through the boundary faces, to round-off. With
   ``numerics.eps_scheme`` (and ``momentum_scheme`` for the convection of momentum) set to a
   TVD limiter, the face values are second-order upwind reconstructions, the part beyond
   upwind taken from the iterate (deferred correction);
5. granular energy (eq 3): production by the kinetic stress only, dissipation linearised
   implicitly, Johnson-Jackson wall fluxes (eq 16).

A frictional closure with a ``fluidity`` (the non-local law, docs/physics.md#non-local-fluidity)
adds the fluidity g at the cell centres to the state: step 1 updates it once per pass
(``bin_fluidity``: the lagged stress ratio, one Helmholtz solve) and its viscosity p_f / g
replaces the closure's local mu_f; the accepted step keeps the g its last pass used.

The step is rejected and retried with half the time step when the iterations do not converge.
With ``numerics.anderson_depth > 0`` the iterate (eps, u, v) passed from one outer iteration to
the next is Anderson-mixed (``continuum/anderson.py``); the accepted step is always the image of
a plain pass, so mixing changes how fast the iterations converge, not what they converge to.
Every linear system is a 5-point one, assembled by ``continuum/bin_kernels.py`` (numba) and
solved by ``continuum/stencil.py``.

The parts, one job each, over the frozen ``BinSetup`` (``bin_setup``: grid, masks, closures):
``bin_properties`` (step 1), ``bin_momentum`` (2), ``bin_continuity`` (3-4), ``bin_energy``
(5), ``bin_limiters`` (the face values), ``bin_dt`` (the time-step controller). This module
holds the model: the outer iteration of one step, its acceptance, and the bookkeeping.

Geometry (docs/physics.md#bin-case): the bin 0 <= x <= width, 0 <= y <= height, side walls and a
bottom plate at y = 0 with Johnson-Jackson conditions (eq 15, or no-slip), a centred orifice,
an open top, and a free-fall chamber of depth ``extension`` below the plate whose bottom is an
outflow boundary (zero normal stress, no re-entry). The empty region is the dilute limit: faces
whose solids fraction is below ``eps_dilute`` carry no momentum, cells keep their (tiny) mass,
and cells below ``eps_theta`` (mean free path longer than a cell) hold Theta at its initial value.
"""
from __future__ import annotations

import time as _time

import numpy as np

from granflow.continuum.anderson import Anderson
from granflow.continuum.bin_continuity import eps_correction, outflow_rule, transport
from granflow.continuum.bin_dt import TimeStepController
from granflow.continuum.bin_energy import solve_theta
from granflow.continuum.bin_momentum import solve_u, solve_v
from granflow.continuum.bin_properties import properties
from granflow.continuum.bin_setup import BinGrid, BinSetup, row_heights  # noqa: F401  (re-exported)


class BinModel:
    """The bin discharge as a model for ``granflow.simulation.Simulation``.

    Parameters
    ----------
    case : granflow.io.case_bin.BinCase

    Attributes
    ----------
    eps, theta : (ny, nx) solids fraction [-] and granular temperature [m^2/s^2]
    u, v : (ny, nx+1) and (ny+1, nx) face velocities [m/s]
    g_fluidity : (ny, nx) granular fluidity g [1/s] with a fluidity closure, else None
    time [s], iteration, dt [s]
    mass_orifice, mass_bottom, mass_top : cumulative solids mass through the orifice plane,
        the outflow boundary and the open top, per unit depth [kg/m]
    """

    def __init__(self, case):
        self.case = case
        self.setup = setup = BinSetup.from_case(case)
        self.grid = grid = setup.grid
        self.rho_s = setup.rho_s
        self.num = setup.num
        self.dt_control = TimeStepController(self.num)

        ny, nx = grid.ny, grid.nx
        yc = grid.yc
        self.eps = np.zeros((ny, nx))
        self.eps[(yc > 0.0) & (yc < case.geometry.fill_height), :] = case.geometry.fill_eps
        self.theta = np.full((ny, nx), self.num.theta_initial)
        self.u = np.zeros((ny, nx + 1))
        self.v = np.zeros((ny + 1, nx))
        # (not ``g``: that is gravity, read through the setup) a bed at rest: mu = 0 < mu_static, so g_loc = 0 and g = 0 solves the fluidity equation
        self.g_fluidity = None if setup.fluidity is None else np.zeros((ny, nx))
        self.time = 0.0
        self.iteration = 0
        self.mass_orifice = 0.0
        self.mass_bottom = 0.0
        self.mass_top = 0.0
        self.last_outer = 0
        self.eps_reached = float(self.eps.max())
        self.cap_cell_seconds = 0.0   # sum over steps of (cells with mu_f capped) * dt
        self.cap_time = 0.0           # simulated time with any cell capped
        self.n_capped = 0
        self.fail_reason = ""         # why the last rejected step was rejected (diagnostics)
        self._corr = None             # limited face-eps corrections of the last transport (or None)
        self._wall0 = _time.perf_counter()
        self.w_now = 0.0              # orifice mass flux of the last step [kg/(s m)]
        self.last_dt = 0.0            # the last accepted time step [s]
        self.mass_initial = self.mass("bin")

    def __getattr__(self, name):
        # the frozen configuration's fields (g, eps_max, no_slip, the masks...) read through the model
        if name != "setup" and "setup" in self.__dict__ and hasattr(self.setup, name):
            return getattr(self.setup, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # the controller's state is part of the model's (checkpoints, diagnostics)
    dt = property(lambda self: self.dt_control.dt, lambda self, v: setattr(self.dt_control, "dt", v))
    dt_fail = property(lambda self: self.dt_control.dt_fail, lambda self, v: setattr(self.dt_control, "dt_fail", v))
    rejections = property(lambda self: self.dt_control.rejections,
                          lambda self, v: setattr(self.dt_control, "rejections", v))

    # ----------------------------------------------------------------- one step
    def _try_step(self, dt):
        """Outer iterations for one implicit step; returns the new fields or None."""
        s, num = self.setup, self.num
        eps_old, theta_old, u_old, v_old = self.eps, self.theta, self.u, self.v
        eps, theta, u, v = eps_old.copy(), theta_old.copy(), u_old.copy(), v_old.copy()
        g = self.g_fluidity   # the fluidity of the last pass (None without one); replaced, never changed in place
        v_hist = [v]
        self._eps_mask = eps_old   # the cells that carried solids at the start of the step (diagnostics, tests)
        accel = Anderson(num.anderson_depth) if num.anderson_depth > 0 else None
        vref = max(float(np.max(np.abs(v_old))), float(np.max(np.abs(u_old))), s.v_scale)
        for k in range(1, num.max_outer + 1):
            pr = properties(s, eps, theta, u, v, g)
            g = pr.get("g")
            u_s, du = solve_u(s, pr, eps, eps_old, theta, u, v, u_old, dt)
            v_s, dv = solve_v(s, pr, eps, eps_old, theta, u, v, v_old, dt)
            u_c, v_c, _ = eps_correction(s, pr, eps, eps_old, u_s, v_s, du, dv, dt)
            u_new, v_new = u_s + u_c, v_s + v_c
            outflow_rule(s, u_new, v_new, eps_old)
            eps_new, self._corr = transport(s, u_new, v_new, eps_old, dt, x0=eps)  # iterate as start
            if not (np.all(np.isfinite(eps_new)) and np.all(np.isfinite(v_new)) and np.all(np.isfinite(u_new))):
                self.fail_reason = "non-finite"
                return None
            if eps_new.max() >= num.eps_cap:
                self.fail_reason = "eps cap"
                return None
            # theta (the iterate) is the lagged Theta of the linearisations
            theta_new = solve_theta(s, pr, eps_new, eps_old, theta_old, theta, u_new, v_new, dt, eps_old, self._corr)
            d_eps = float(np.max(np.abs(eps_new - eps)))
            # velocity scale: the largest velocity, but not below sqrt(g dy), the speed a free
            # fall reaches over one cell, so a bed at rest does not demand absolute zero changes
            vmax = max(float(np.max(np.abs(v_new))), float(np.max(np.abs(u_new))), s.v_scale)
            d_vel = max(float(np.max(np.abs(v_new - v))), float(np.max(np.abs(u_new - u)))) / vmax
            v_hist.append(v_new)
            if k >= 2 and d_eps < num.tol_eps and d_vel < num.tol_vel:
                # the images of the last pass: eps_new is the transport of (u_new, v_new), so
                # the step conserves mass exactly whatever mixing led here
                return eps_new, theta_new, u_new, v_new, k, pr
            if accel is None:
                eps, theta, u, v = eps_new, theta_new, u_new, v_new
            else:
                eps, u, v = self._mix(accel, (eps, u, v), (eps_new, u_new, v_new), vref, eps_old)
                theta = theta_new
        dvv = np.abs(v_hist[-1] - v_hist[-2]) if len(v_hist) > 1 else np.zeros(1)
        loc = np.unravel_index(int(np.argmax(dvv)), dvv.shape)
        j, i = (int(n) for n in loc)
        gr = self.grid
        where = "the orifice" if j == gr.j_plate and gr.orifice[i] else f"y = {gr.yf[j]:.4g} m"
        self.fail_reason = (f"outer passes not converged in {num.max_outer}: d_eps = {d_eps:.2e} (tol {num.tol_eps:g}), "
                            f"d_vel = {d_vel:.2e} (tol {num.tol_vel:g}); largest v change at x = {gr.xc[i]:.4g} m, "
                            f"{where}, v of the last passes {', '.join(f'{float(x[loc]):.5g}' for x in v_hist[-4:])} m/s")
        return None

    def _mix(self, accel, fields, images, vref, eps_mask):
        """Anderson-mixed next iterate of (eps, u, v); each field scaled by its convergence
        tolerance so the least-squares problem weighs them as the convergence test does."""
        num = self.num
        scales = (1.0 / num.tol_eps, 1.0 / (num.tol_vel * vref), 1.0 / (num.tol_vel * vref))
        x = np.concatenate([f.ravel() * s for f, s in zip(fields, scales)])
        g = np.concatenate([f.ravel() * s for f, s in zip(images, scales)])
        y = accel.mix(x, g)
        out, k = [], 0
        for f, s in zip(images, scales):
            out.append(y[k:k + f.size].reshape(f.shape) / s)
            k += f.size
        eps, u, v = out
        # a mix is a trial iterate: keep it admissible (eps in [0, eps_cap), the outflow rule)
        np.clip(eps, 0.0, np.nextafter(num.eps_cap, 0.0), out=eps)
        u[self.setup.u_wall] = 0.0    # the side walls and the channel's solid cells
        outflow_rule(self.setup, u, v, eps_mask)
        return eps, u, v

    def _cfl_dt(self):
        return self.dt_control.cfl_dt(self.grid, self.eps, self.u, self.v)

    def step(self):
        """Advance one accepted time step (halving dt and retrying on failure)."""
        num = self.num
        dt = self.dt_control.first_try(self._cfl_dt())
        while True:
            with np.errstate(all="ignore"):
                try:
                    res = self._try_step(dt)
                except (FloatingPointError, RuntimeError, ValueError) as exc:
                    self.fail_reason = repr(exc)
                    res = None
            if res is not None:
                break
            try:
                dt = self.dt_control.rejected(dt, self.time)
            except RuntimeError as exc:
                # say why the steps failed, not only that they became too short
                raise RuntimeError(f"{exc} (the last rejected step: {self.fail_reason})") from None
        eps, theta, u, v, k, pr = res
        gr = self.grid
        # boundary fluxes of this step, with the face eps the last transport used: upwind (new
        # level) plus its limited correction
        fo = -v[gr.j_plate, gr.orifice] * gr.dx
        e_up = np.where(v[gr.j_plate, gr.orifice] < 0.0, eps[gr.j_plate, gr.orifice], eps[gr.j_plate - 1, gr.orifice]) \
            if gr.j_plate > 0 else eps[0, gr.orifice]
        if self._corr is not None:
            e_up = e_up + self._corr[1][gr.j_plate, gr.orifice]
        w_orif = self.rho_s * float(np.sum(e_up * fo))
        w_bot = self.rho_s * float(np.sum(-np.minimum(v[0], 0.0) * eps[0] * gr.dx))
        w_top = self.rho_s * float(np.sum(np.maximum(v[-1], 0.0) * eps[-1] * gr.dx))
        self.mass_orifice += w_orif * dt
        self.mass_bottom += w_bot * dt
        self.mass_top += w_top * dt
        self.w_now = w_orif
        n_cap = int(np.count_nonzero(pr["capped"] & (eps > num.eps_dilute)))
        if n_cap:
            self.cap_cell_seconds += n_cap * dt
            self.cap_time += dt
        self.eps, self.theta, self.u, self.v = eps, theta, u, v
        if self.g_fluidity is not None:
            self.g_fluidity = pr["g"]   # the fluidity the accepted velocities were solved with
        self.eps_reached = max(self.eps_reached, float(eps.max()))
        self.time += dt
        self.iteration += 1
        self.last_outer = k
        self.n_capped = n_cap
        self.last_dt = dt
        self.dt_control.accepted(dt, k)

    def centre_velocity(self):
        """Face velocities averaged to the cell centres [m/s], shapes (ny, nx)."""
        return 0.5 * (self.u[:, 1:] + self.u[:, :-1]), 0.5 * (self.v[1:] + self.v[:-1])

    # ----------------------------------------------------------------- bookkeeping
    def mass(self, region: str = "all") -> float:
        """Solids mass per unit depth [kg/m] in the whole domain, or in the bin (above the plate)."""
        gr = self.grid
        rows = slice(None) if region == "all" else slice(gr.j_plate, None)
        return self.rho_s * float(np.sum(np.sum(self.eps[rows], axis=1) * gr.hy[rows])) * gr.dx

    def pressure(self) -> np.ndarray:
        """P_s + P_f at cell centres [Pa] for the current state."""
        return properties(self.setup, self.eps, self.theta, self.u, self.v, self.g_fluidity)["p"]

    _STATE_KEYS = ("eps", "theta", "u", "v", "time", "iteration", "dt", "mass_orifice", "mass_bottom",
                   "mass_top", "rejections", "dt_fail", "eps_reached", "cap_cell_seconds", "cap_time", "w_now",
                   "mass_initial")

    @property
    def _state_keys(self) -> tuple:
        """The state's keys: with a fluidity its field g too (the next step's lagged g_prev), so a
        resumed run repeats the steps bit for bit; without one the checkpoint is as before."""
        return self._STATE_KEYS + (() if self.g_fluidity is None else ("g_fluidity",))

    def state(self) -> dict:
        return {k: (np.array(getattr(self, k)) if isinstance(getattr(self, k), np.ndarray) else getattr(self, k))
                for k in self._state_keys}

    def load_state(self, state: dict) -> None:
        for k in self._state_keys:
            # a checkpoint written before dt_fail existed resumes with no failure remembered
            val = state.get(k, np.inf) if k == "dt_fail" else state[k]
            if isinstance(getattr(self, k), np.ndarray):
                setattr(self, k, np.array(val, dtype=float))
            elif k in ("iteration", "rejections"):
                setattr(self, k, int(val))
            else:
                setattr(self, k, float(val))

    def check(self) -> str | None:
        for name in ("eps", "theta", "u", "v") + (() if self.g_fluidity is None else ("g_fluidity",)):
            if not np.all(np.isfinite(getattr(self, name))):
                return f"non-finite {name}"
        if self.eps.min() < 0.0:
            return f"negative eps_s ({self.eps.min():.3g})"
        if self.theta.min() < 0.0:
            return f"negative Theta ({self.theta.min():.3g})"
        return None

    def diagnostics(self) -> dict:
        return {"W": self.w_now, "mass_bin": self.mass("bin"), "eps_max_now": float(self.eps.max()),
                "dt": self.dt, "outer": self.last_outer}

    def progress_text(self) -> str:
        wall = _time.perf_counter() - self._wall0
        rate = self.time / wall if wall > 0 else 0.0
        return (f"t={self.time:.3f} s ({rate:.2e} simulated s per wall s) dt={self.dt:.1e} "
                f"W={self.w_now:.2f} kg/(s m) outer={self.last_outer}")
