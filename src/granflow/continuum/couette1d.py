"""Steady 1D granular Couette flow between plates at y = 0 (moving at -U_w) and y = h (+U_w).

Gravity-free, solids in vacuum, fully developed in x (paper figs 3-4, docs/physics.md#couette-case).
With no mean normal velocity the steady equations are (docs/numerics.md#couette-solver)

* y-momentum:  p_s(eps, Theta) + p_f(eps) = P, uniform across the gap          (eqs 2, 4, 5, 7)
* x-momentum:  d/dy [(mu_s + mu_f) du/dy] = 0                                    (eqs 2, 4, 5, 9)
* energy:      d/dy [kappa_s dTheta/dy] + mu_s (du/dy)^2 - rho_s J_s = 0         (eqs 3, 11-14)
* mass:        (1/h) int_0^h eps dy = eps_mean
* walls:       Johnson-Jackson (eqs 15-16), slip against each wall's own velocity.

Discretisation: vertex-centred finite volumes. Nodes y_j = j h/N (j = 0..N) carry u, Theta
and eps; control volumes [y_{j-1/2}, y_{j+1/2}] are halved at the walls, so the wall fluxes
enter the wall nodes' balances directly. Face fluxes use closures evaluated at the face state
(mean of the two nodes) with the face's own shear rate (u_{j+1} - u_j)/dy, so every flux is
continuous by construction. The mass integral is the trapezoidal rule on the nodes. All of it
is second order (tests/verification/test_couette_mms.py shows the observed order).

Unknowns: u_j, ln Theta_j (Theta spans many decades) and ln P; eps_j follows from P and
Theta_j by inverting the normal-stress law (``NormalStress.invert``), so the stiff packing law
never enters Newton directly.

Two routes reach the same discrete solution:

* ``"march"``: implicit pseudo-time march from a uniform start with the physical inertia
  rho eps V and heat capacity 3/2 rho eps V (backward Euler, one linearised solve per step,
  the step grown as the residual falls: switched evolution relaxation);
* ``"newton"`` (default): damped Newton on the steady equations with continuation in the
  mean solids fraction from a dilute state (and, for S-R-O, in its regularisation gdot0).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from granflow.closures import entry, get
from granflow.continuum.eos import NormalStress

#: MFIX's lower bound on Theta (adjust_theta.f: smallTheta = 1e-12 m^2/s^2 in SI, applied
#: wherever Theta falls below it). Here Theta = exp(ln Theta) stays positive by construction;
#: the steady solution reports its smallest Theta so one can see the floor never binds.
THETA_FLOOR = 1.0e-12


# --------------------------------------------------------------------------- the problem
@dataclass
class CouetteProblem:
    """Everything the discrete equations need, in SI.

    ``source_u`` and ``source_theta`` (per node, integrated over the control volume, [N/m^2]
    and [W/m^2]) and ``source_wall_u`` / ``source_wall_theta`` (at the two wall nodes) are
    zero for physical runs; the manufactured-solution test sets them.
    """

    n_cells: int
    h: float
    u_w: float
    eps_mean: float
    kinetic_params: object
    frictional: str
    frictional_params: object
    wall_params: object
    kinetic_model: str
    wall_model: str
    source_u: np.ndarray | None = None
    source_theta: np.ndarray | None = None

    def __post_init__(self):
        if self.n_cells < 8:
            raise ValueError(f"n_cells = {self.n_cells}: allowed >= 8")
        n = self.n_cells
        self.dy = self.h / n
        self.y = np.linspace(0.0, self.h, n + 1)
        self.vol = np.full(n + 1, self.dy)
        self.vol[[0, -1]] = 0.5 * self.dy
        self.rho_s = self.kinetic_params.rho_s
        self.eos = NormalStress(self.kinetic_model, self.kinetic_params, self.frictional, self.frictional_params)
        self.kin = get("kinetic", self.kinetic_model)
        self.fr = get("frictional", self.frictional)
        self.wall = get("wall", self.wall_model)
        #: the frictional closure's strain-rate regularisation field, continued down by the
        #: solvers (None: the closure needs none)
        self.regularisation = entry("frictional", self.frictional).regularisation
        self.eps_max = self.frictional_params.eps_max

    @property
    def n_unknowns(self) -> int:
        return 2 * (self.n_cells + 1) + 1

    def with_(self, **changes) -> "CouetteProblem":
        return replace(self, **changes)


@dataclass
class Evaluation:
    """Fields and residuals at one iterate."""

    u: np.ndarray
    theta: np.ndarray
    p: float
    eps: np.ndarray
    residual: np.ndarray
    faces: dict = field(default_factory=dict)
    walls: tuple = ()


def split(problem: CouetteProblem, x: np.ndarray):
    m = problem.n_cells + 1
    return x[:m], x[m:2 * m], x[2 * m]


def evaluate(problem: CouetteProblem, x: np.ndarray, eps_guess=None, eps_known=None) -> Evaluation:
    """Residuals R(x) of the discrete steady equations (so that M dx/dt = R in pseudo time).

    Rows: x-momentum at each node [N/m^2 per unit area], energy at each node [W/m^2], and the
    mass constraint [m]. ``eps_known`` skips the inversion when Theta and P are those it was
    computed for (a velocity-only perturbation).
    """
    pb = problem
    u, ln_theta, ln_p = split(pb, x)
    theta = np.exp(ln_theta)
    p = math.exp(ln_p)
    eps = pb.eos.invert(p, theta, eps_guess) if eps_known is None else eps_known

    # faces j+1/2: state = mean of the two nodes; shear rate from the two nodal velocities
    eps_f = 0.5 * (eps[1:] + eps[:-1])
    theta_f = 0.5 * (theta[1:] + theta[:-1])
    gdot = np.diff(u) / pb.dy
    strain_sq = 0.5 * gdot**2
    kin_f = pb.kin(eps_f, theta_f, pb.kinetic_params)
    fr_f = pb.fr(eps_f, theta_f, 0.0, strain_sq, pb.frictional_params)
    tau = (kin_f.mu_s + fr_f.mu_f) * gdot
    q = -kin_f.kappa_s * np.diff(theta) / pb.dy
    production = kin_f.mu_s * gdot**2 * pb.dy  # tau_k : grad v over the interval (mu_s only)

    kin_n = pb.kin(eps, theta, pb.kinetic_params)
    fr_n = pb.fr(eps, theta, 0.0, 0.0, pb.frictional_params)
    w0 = pb.wall(eps[0], theta[0], u[0] + pb.u_w, fr_n.p_f[0], pb.wall_params)
    wn = pb.wall(eps[-1], theta[-1], u[-1] - pb.u_w, fr_n.p_f[-1], pb.wall_params)

    r_u = np.empty_like(u)
    r_u[1:-1] = tau[1:] - tau[:-1]
    r_u[0] = tau[0] - float(w0.shear_stress)
    r_u[-1] = -tau[-1] - float(wn.shear_stress)

    r_t = np.zeros_like(theta)
    r_t[:-1] -= q
    r_t[1:] += q
    r_t[:-1] += 0.5 * production
    r_t[1:] += 0.5 * production
    r_t -= kin_n.dissipation * pb.vol
    r_t[0] += float(w0.energy_flux)
    r_t[-1] += float(wn.energy_flux)

    if pb.source_u is not None:
        r_u = r_u + pb.source_u
    if pb.source_theta is not None:
        r_t = r_t + pb.source_theta

    r_m = float(np.dot(pb.vol, eps)) - pb.eps_mean * pb.h
    res = np.concatenate([r_u, r_t, [r_m]])
    return Evaluation(u, theta, p, eps, res,
                      faces=dict(eps=eps_f, theta=theta_f, gdot=gdot, tau=tau, q=q, mu_s=kin_f.mu_s,
                                 mu_f=fr_f.mu_f, production=production, capped=fr_f.capped),
                      walls=(w0, wn))


def residual_scales(problem: CouetteProblem, ev: Evaluation) -> np.ndarray:
    """Per-row scales that make the residual norm relative: stress, energy flux, mass."""
    m = problem.n_cells + 1
    f = ev.faces
    tau_scale = max(float(np.max(np.abs(f["tau"]))), 1e-300)
    energy_scale = max(float(np.sum(f["production"])) + abs(float(ev.walls[0].production))
                       + abs(float(ev.walls[1].production)), 1e-300)
    return np.concatenate([np.full(m, tau_scale), np.full(m, energy_scale), [problem.eps_mean * problem.h]])


def residual_norm(problem: CouetteProblem, ev: Evaluation) -> float:
    """Largest scaled residual component (0 at the exact discrete solution)."""
    return float(np.max(np.abs(ev.residual / residual_scales(problem, ev))))


def jacobian(problem: CouetteProblem, x: np.ndarray, base: Evaluation) -> sp.csc_matrix:
    """dR/dx by finite differences with a 3-colouring of the tridiagonal node coupling.

    Node j's rows depend on u and Theta at j-1, j, j+1 and on ln P; perturbing every third
    node at once recovers three columns per residual evaluation. The velocity step is tiny
    and absolute (plug regions have du ~ 1e-7 m/s per cell, docs/numerics.md#couette-solver); ln Theta
    and ln P steps are relative by construction (1e-11 U_w still changes a plug face stress
    by some 1e-2 Pa against a round-off of 1e-13 Pa). The mass row is exact: it depends on node
    j only through eps_j.
    """
    pb = problem
    m = pb.n_cells + 1
    n = pb.n_unknowns
    rows, cols, vals = [], [], []
    h_u = 1e-11 * max(pb.u_w, 1.0)
    h_log = 1e-7
    nodes = np.arange(m)
    for block, h in ((0, h_u), (1, h_log)):
        for colour in range(3):
            sel = nodes[colour::3]
            xp = x.copy()
            xp[block * m + sel] += h
            ev = evaluate(pb, xp, base.eps, eps_known=base.eps if block == 0 else None)
            d = (ev.residual - base.residual) / h
            for off in (-1, 0, 1):
                rj = sel + off
                ok = (rj >= 0) & (rj < m)
                for rblock in (0, 1):
                    rows.append(rblock * m + rj[ok])
                    cols.append(block * m + sel[ok])
                    vals.append(d[rblock * m + rj[ok]])
            if block == 1:
                rows.append(np.full(sel.size, n - 1))
                cols.append(m + sel)
                vals.append(pb.vol[sel] * (ev.eps[sel] - base.eps[sel]) / h)
    xp = x.copy()
    xp[-1] += h_log
    ev = evaluate(pb, xp, base.eps)
    rows.append(np.arange(n))
    cols.append(np.full(n, n - 1))
    vals.append((ev.residual - base.residual) / h_log)
    return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def masses(problem: CouetteProblem, ev: Evaluation) -> np.ndarray:
    """Pseudo-time masses: rho eps V for u, 3/2 rho eps V Theta for ln Theta, 0 for ln P."""
    rv = problem.rho_s * ev.eps * problem.vol
    return np.concatenate([rv, 1.5 * rv * ev.theta, [0.0]])


def initial_guess(problem: CouetteProblem, theta0: float | None = None) -> np.ndarray:
    """Uniform eps = eps_mean and Theta, linear u between +-U_w/2."""
    pb = problem
    theta0 = (0.1 * pb.u_w) ** 2 if theta0 is None else theta0
    m = pb.n_cells + 1
    p0, _, _ = pb.eos.total(np.array([pb.eps_mean]), np.array([theta0]))
    u = np.linspace(-0.5 * pb.u_w, 0.5 * pb.u_w, m)
    return np.concatenate([u, np.full(m, math.log(theta0)), [math.log(float(p0[0]))]])


def _limit_step(problem, dx, max_dlog=1.0):
    """Scale a step so no ln Theta or ln P changes by more than ``max_dlog`` and no u by more
    than U_w (keeps the iterate in the basin while far from the solution)."""
    m = problem.n_cells + 1
    big = max(np.max(np.abs(dx[m:])) / max_dlog, np.max(np.abs(dx[:m])) / problem.u_w, 1.0)
    return dx / big


# --------------------------------------------------------------------------- the solvers
@dataclass
class SolveStats:
    route: str
    iterations: int = 0
    residual_evaluations: int = 0
    residual: float = float("inf")
    converged: bool = False
    wall_time: float = 0.0


class CouetteMarch:
    """Implicit pseudo-time march (Simulation model protocol): one linearised backward-Euler
    step per ``step()``, with the physical masses; the step grows as the residual falls."""

    def __init__(self, problem: CouetteProblem, x0: np.ndarray | None = None, dt0: float = 1e-4,
                 dt_max: float = 1e6):
        self.problem = problem
        self.x = initial_guess(problem) if x0 is None else x0.copy()
        self.ev = evaluate(problem, self.x)
        self.res = residual_norm(problem, self.ev)
        self.dt = dt0
        self.dt_max = dt_max
        self.time = 0.0
        self.iteration = 0
        self.evaluations = 1

    def step(self):
        pb = self.problem
        while True:
            jac = jacobian(pb, self.x, self.ev)
            self.evaluations += 7
            a = sp.diags(masses(pb, self.ev) / self.dt) - jac
            dx = _limit_step(pb, spla.spsolve(a.tocsc(), self.ev.residual))
            x_new = self.x + dx
            try:
                ev = evaluate(pb, x_new, self.ev.eps)
                res = residual_norm(pb, ev)
                ok = np.all(np.isfinite(ev.residual))
            except (RuntimeError, FloatingPointError, OverflowError):
                ok = False
            self.evaluations += 1
            if ok and res < 10.0 * self.res + 1e-300:
                break
            self.dt *= 0.25  # rejected: shorter step, same state
            if self.dt < 1e-14:
                raise RuntimeError("pseudo-time march failed: step size underflow")
        ratio = self.res / max(res, 1e-300)
        self.time += self.dt
        # switched evolution relaxation, with a floor on the growth: the slow modes of the
        # physical transient (momentum diffusion across the gap takes minutes) would otherwise
        # hold the step at its transient size while the residual creeps down
        self.dt = min(self.dt * min(max(ratio, 1.25), 4.0), self.dt_max)
        self.x, self.ev, self.res = x_new, ev, res
        self.iteration += 1

    # Simulation protocol
    def state(self):
        return {"x": self.x.copy(), "dt": self.dt, "time": self.time, "iteration": self.iteration}

    def load_state(self, s):
        self.x = np.asarray(s["x"]).copy()
        self.dt, self.time, self.iteration = float(s["dt"]), float(s["time"]), int(s["iteration"])
        self.ev = evaluate(self.problem, self.x)
        self.res = residual_norm(self.problem, self.ev)

    def check(self):
        if not np.all(np.isfinite(self.x)):
            return "non-finite u, Theta or P"
        if np.any(self.ev.eps <= 0.0) or not np.all(np.isfinite(self.ev.eps)):
            return "non-positive or non-finite solids fraction"
        return None

    def progress_text(self):
        return f"residual {self.res:.2e}, dt {self.dt:.1e} s"


def newton(problem: CouetteProblem, x0: np.ndarray, rtol: float, max_iter: int, stats: SolveStats,
           eps_guess=None):
    """Damped Newton with backtracking on the scaled residual; returns (x, Evaluation, ok)."""
    x = x0.copy()
    ev = evaluate(problem, x, eps_guess)
    res = residual_norm(problem, ev)
    stats.residual_evaluations += 1
    for _ in range(max_iter):
        if res < rtol:
            return x, ev, True
        jac = jacobian(problem, x, ev)
        stats.residual_evaluations += 7
        stats.iterations += 1
        try:
            dx = _limit_step(problem, spla.spsolve(jac, -ev.residual), max_dlog=2.0)
        except RuntimeError:
            return x, ev, False
        lam = 1.0
        while lam > 1e-4:
            try:
                ev_new = evaluate(problem, x + lam * dx, ev.eps)
                res_new = residual_norm(problem, ev_new)
            except RuntimeError:
                res_new = np.inf
            stats.residual_evaluations += 1
            if np.isfinite(res_new) and res_new < (1.0 - 1e-4 * lam) * res:
                break
            lam *= 0.5
        else:
            return x, ev, False
        x, ev, res = x + lam * dx, ev_new, res_new
    return x, ev, res < rtol


def _regularised(problem: CouetteProblem, rate: float) -> CouetteProblem:
    """``problem`` with the frictional closure's regularisation set to ``rate`` [1/s]."""
    return problem.with_(frictional_params=replace(problem.frictional_params, **{problem.regularisation: rate}))


def _target_regularisation(problem: CouetteProblem):
    return None if problem.regularisation is None else getattr(problem.frictional_params, problem.regularisation)


def solve_newton(problem: CouetteProblem, rtol: float = 1e-10, max_iter: int = 2000) -> tuple[np.ndarray, Evaluation, SolveStats]:
    """Newton with continuation: from a dilute mean fraction up to eps_mean and, for S-R-O,
    from a strong regularisation gdot0 = 100 1/s down to the case's own.

    Each stage starts from the previous stage's solution; a stage that fails is retried with
    half the continuation step.
    """
    t0 = _time.perf_counter()
    stats = SolveStats("newton")
    target_eps = problem.eps_mean
    sro = problem.regularisation is not None   # a closure whose viscosity needs its regularisation continued
    target_g0 = _target_regularisation(problem)

    def stage_problem(eps_mean, g0):
        pb = problem.with_(eps_mean=eps_mean)
        return _regularised(pb, g0) if sro else pb

    eps_now = min(0.3, target_eps)
    g0_now = 100.0 if sro else None
    # intermediate stages only need to land in the next stage's basin
    loose = max(rtol, 1e-6)

    def stage_tol(eps_mean, g0):
        return rtol if eps_mean >= target_eps and (not sro or g0 <= target_g0) else loose

    pb = stage_problem(eps_now, g0_now)
    # the dilute start: a short pseudo-time relaxation from a uniform state gets into
    # Newton's basin (plain Newton from a uniform guess stalls: docs/numerics.md#couette-solver); if
    # Newton still fails, relax further and try again
    march = CouetteMarch(pb)
    march_tol = 3e-2
    while True:
        while march.res > march_tol and march.iteration < 400:
            march.step()
        x, ev, ok = newton(pb, march.x, stage_tol(eps_now, g0_now), 60, stats)
        if ok or march.iteration >= 400:
            break
        march_tol *= 0.1
    stats.iterations += march.iteration
    stats.residual_evaluations += march.evaluations
    if not ok:
        raise RuntimeError(f"Couette Newton: dilute start did not converge (residual {residual_norm(pb, ev):.2e})")

    d_eps = 0.1
    while eps_now < target_eps:
        trial = min(target_eps, eps_now + d_eps)
        x_try, ev_try, ok = newton(stage_problem(trial, g0_now), x, stage_tol(trial, g0_now), 40, stats, ev.eps)
        if ok:
            eps_now, x, ev = trial, x_try, ev_try
            d_eps = min(2 * d_eps, 0.2)
        else:
            d_eps *= 0.5
            if d_eps < 1e-4:
                raise RuntimeError(f"Couette Newton: continuation in eps_mean stalled at {eps_now:.4f}")
    if sro:
        factor = 10.0
        while g0_now > target_g0:
            trial = max(target_g0, g0_now / factor)
            x_try, ev_try, ok = newton(stage_problem(target_eps, trial), x, stage_tol(target_eps, trial), 40,
                                       stats, ev.eps)
            if ok:
                g0_now, x, ev = trial, x_try, ev_try
                factor = min(factor * 2, 100.0)
            else:
                factor = math.sqrt(factor)
                if factor < 1.01:
                    raise RuntimeError(f"Couette Newton: continuation in gdot0 stalled at {g0_now:.3g} 1/s")
    stats.residual = residual_norm(problem, ev)
    stats.converged = stats.residual < rtol
    stats.wall_time = _time.perf_counter() - t0
    return x, ev, stats


def solve_march(problem: CouetteProblem, rtol: float = 1e-10, max_steps: int = 2000, progress: bool = False,
                checkpoint_dir=None, resume: bool = False, meta=None, on_resume=None):
    """The implicit pseudo-time march from a uniform start, driven by the shared Simulation.

    S-R-O starts from a strong regularisation gdot0 = 100 1/s, marched to convergence, and
    is continued down to the case's gdot0 (each stage marched from the previous one). Every
    stage checkpoints into ``checkpoint_dir`` (its number in the metadata), so a resumed march
    continues in the stage it was stopped in; ``on_resume(resumed, model)`` is called after the
    attempt.
    """
    from granflow.simulation import IterationInterval, Simulation, checkpoint_meta_in

    t0 = _time.perf_counter()
    stats = SolveStats("march")
    sro = problem.regularisation is not None
    stages = [problem]
    if sro:
        g = 100.0
        target = _target_regularisation(problem)
        stages = []
        while g > target:
            stages.append(_regularised(problem, g))
            g /= 10.0
        stages.append(problem)
    first = 0
    found = checkpoint_meta_in(checkpoint_dir) if resume else None
    if found is not None:
        # a checkpoint without a stage number was written in the last stage
        first = min(max(int(found.get("stage", len(stages) - 1)), 0), len(stages) - 1)
    x = None
    for k, pb in enumerate(stages[first:], start=first):
        model = CouetteMarch(pb, x)
        last = k == len(stages) - 1
        stage_meta = {**(meta or {}), "stage": k} if checkpoint_dir is not None else {}
        sim = Simulation(model, stop_iteration=max_steps, stop_when=lambda mdl: mdl.res < rtol,
                         progress=progress and last, description="Couette pseudo-time march",
                         checkpoint_dir=checkpoint_dir, meta=stage_meta,
                         checkpoint_schedule=IterationInterval(50))
        if resume and k == first:
            resumed = sim.resume()
            if on_resume is not None:
                on_resume(resumed, model)
        sim.run()
        stats.iterations += model.iteration
        stats.residual_evaluations += model.evaluations
        x = model.x
    stats.residual = model.res
    stats.converged = model.res < rtol
    stats.wall_time = _time.perf_counter() - t0
    return model.x, model.ev, stats


# --------------------------------------------------------------------------- case -> problem
def problem_from_case(case) -> CouetteProblem:
    """The discrete problem of a validated ``CouetteCase``."""
    kp = case.kinetic.to_params(case.particles)
    fp = case.frictional.to_params(case.particles)
    wp = case.wall.to_params(case.particles, case.frictional.eps_max, case.kinetic.radial)
    g = case.geometry
    return CouetteProblem(case.numerics.n_cells, g.h, g.u_w, g.eps_mean, kp, case.frictional.model, fp, wp,
                          case.kinetic.model, case.wall.model)


def solve(problem: CouetteProblem, route: str = "newton", rtol: float = 1e-10, max_steps: int = 2000, **kw):
    """Solve by ``route`` ("newton" or "march"); returns (x, Evaluation, SolveStats)."""
    if route == "newton":
        return solve_newton(problem, rtol, max_steps)
    if route == "march":
        return solve_march(problem, rtol, max_steps, **kw)
    raise ValueError(f"route = {route!r}: allowed 'newton' or 'march'")
