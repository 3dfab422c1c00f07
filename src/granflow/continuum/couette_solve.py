"""The two routes to the steady Couette solution (docs/numerics.md#couette-solver).

* ``solve_march``: the implicit pseudo-time march (``CouetteMarch``) from a uniform start with
  the physical inertia and heat capacity, driven by the shared ``Simulation``;
* ``solve_newton``: damped Newton (``newton``) with continuation in the mean solids fraction
  from a dilute state and, for a frictional closure that declares a strain-rate
  regularisation, in that regularisation down to the case's own.

Both work on the discrete equations of ``granflow.continuum.couette1d``.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from granflow.continuum.couette1d import (CouetteProblem, Evaluation, evaluate, evaluate_rows, initial_guess,
                                          masses, residual_norm, residual_scales)
from granflow.continuum.couette_jacobian import eps_rate, factored_jacobian, jacobian, jacobian_iterates


def _limit_step(problem, dx, max_dlog=1.0, x=None):
    """Scale a step so no ln Theta or ln P changes by more than ``max_dlog`` and no u by more
    than u_w (keeps the iterate in the basin while far from the solution); with a fluidity,
    no g by more than ``max_dlog`` times the larger of max |g| of ``x`` and u_w/h."""
    m = problem.n_cells + 1
    if problem.fluidity is None:
        big = max(np.max(np.abs(dx[m:])) / max_dlog, np.max(np.abs(dx[:m])) / problem.u_w, 1.0)
        return dx / big
    g, dg = x[2 * m:3 * m], dx[2 * m:3 * m]
    g_ref = max(float(np.max(np.abs(g))), problem.u_w / problem.h)
    # positivity: no node's g falls by more than half of its value in one step (a solution has
    # g >= 0; an iterate that overshoots below zero starts a runaway of the stress, measured)
    falling = (dg < 0.0) & (g > 0.0)
    halving = float(np.max(-2.0 * dg[falling] / g[falling])) if np.any(falling) else 0.0
    big = max(np.max(np.abs(dx[m:2 * m])) / max_dlog, abs(float(dx[-1])) / max_dlog,
              np.max(np.abs(dg)) / (max_dlog * g_ref), halving, np.max(np.abs(dx[:m])) / problem.u_w, 1.0)
    return dx / big


# --------------------------------------------------------------------------- the solvers
@dataclass
class SolveStats:
    """The work of a solve: ``iterations`` (Newton iterations and march steps: one Jacobian
    each), of them ``march_steps``; ``residual_evaluations`` (iterates evaluated: a Jacobian
    counts its perturbed iterates, evaluated in one batched call); ``stages`` (Newton solves
    of the continuation, ``failed_stages`` of them retried with a shorter step); ``folds``: 1
    where the continuation in eps_mean met the end of its branch of steady states and the
    solve started again at the target itself (``_start``: Newton from the uniform state, else
    the march then Newton; ``solve_newton``)."""

    route: str
    iterations: int = 0
    residual_evaluations: int = 0
    residual: float = float("inf")
    converged: bool = False
    wall_time: float = 0.0
    march_steps: int = 0
    stages: int = 0
    failed_stages: int = 0
    folds: int = 0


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
            self.evaluations += jacobian_iterates(pb)
            a = sp.diags(masses(pb, self.ev) / self.dt) - jac
            dx = _limit_step(pb, spla.spsolve(a.tocsc(), self.ev.residual), x=self.x)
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
    """Damped Newton with backtracking on the scaled residual (``_newton``); returns
    (x, Evaluation, ok)."""
    x, ev, ok, _ = _newton(problem, x0, rtol, max_iter, stats, eps_guess)
    return x, ev, ok


#: the continuation (``solve_newton``): the march's residual where Newton takes over (where
#: Newton from the uniform start failed); the tolerance of the intermediate stages; the first
#: and largest step in eps_mean; the start of the regularisation [1/s], its first and largest
#: factor down per stage
MARCH_TOL = 1e-1
STAGE_TOL = 1e-3
EPS_STEP, EPS_STEP_MAX = 0.1, 0.2
G0_START, G0_FACTOR, G0_FACTOR_MAX = 100.0, 10.0, 100.0

#: step lengths after the first evaluated together in the line search (``_line_search``)
LINE_SEARCH_BATCH = 4

#: full Newton steps after convergence in the last stage (``_newton``'s ``polish``)
POLISH_STEPS = 3


def _merit(problem: CouetteProblem, ev: Evaluation) -> float:
    """Sum of squares of the scaled residual: the Newton step is a descent direction for it
    (not always for the largest component, which the convergence test uses)."""
    r = ev.residual / residual_scales(problem, ev)
    return float(np.dot(r, r))


def _newton(problem: CouetteProblem, x0: np.ndarray, rtol: float, max_iter: int, stats: SolveStats,
            eps_guess=None, polish: bool = False):
    """``newton``, also returning the factored last Jacobian (``BorderedBandLU``; None if
    none was formed; the continuation's tangent reuses it). Convergence: the largest scaled
    residual below ``rtol``; the step is limited (``_limit_step``) and the line search
    (``_line_search``) halves it until the sum of squares of the scaled residual falls. ``polish``: once converged, up to ``POLISH_STEPS`` more full,
    unlimited Newton steps while the residual is above 1e-3 rtol, each kept only if it lowers
    the residual (the solution then sits at the discrete one to round-off, not just within
    ``rtol`` of it)."""
    x = x0.copy()
    ev = evaluate(problem, x, eps_guess)
    res = residual_norm(problem, ev)
    stats.residual_evaluations += 1
    stats.stages += 1
    lu = None
    k = jacobian_iterates(problem)
    polishing = 0
    for _ in range(max_iter):
        if res < rtol and (not polish or res < 1e-3 * rtol or polishing >= POLISH_STEPS):
            return x, ev, True, lu
        lu = factored_jacobian(problem, x, ev)
        stats.residual_evaluations += k
        stats.iterations += 1
        try:
            step = lu.solve(-ev.residual)
        except RuntimeError:
            return x, ev, res < rtol, None
        if res < rtol:
            # polishing: the whole step, unlimited (the limits keep a far iterate in the basin;
            # here, g's positivity limit would halve every step at nodes where g is ~0), kept
            # only if it lowers the residual
            dx = step
            polishing += 1
            try:
                ev_new = evaluate(problem, x + dx, ev.eps)
                res_new = residual_norm(problem, ev_new)
            except RuntimeError:
                res_new = np.inf
            stats.residual_evaluations += 1
            if not res_new < res:
                return x, ev, True, lu
            x, ev, res = x + dx, ev_new, res_new
            continue
        dx = _limit_step(problem, step, max_dlog=2.0, x=x)
        found = _line_search(problem, x, ev, dx, stats)
        if found is None:
            return x, ev, False, lu
        x, ev = found
        res = residual_norm(problem, ev)
    return x, ev, res < rtol, lu


def _line_search(problem: CouetteProblem, x, ev: Evaluation, dx, stats: SolveStats):
    """(x + lam dx, its Evaluation) for the largest lam in 1, 1/2, 1/4, ... (down to 1e-4)
    with merit(x + lam dx) < (1 - 1e-4 lam) merit(x) (Armijo; ``_merit``); None if none.
    lam = 1 is tried alone; after it the halvings go LINE_SEARCH_BATCH at a time into one
    batched evaluation (a call costs about the same for one iterate or four). The eps
    inversion starts from eps's linearised change along dx (``eps_rate``)."""
    f0 = _merit(problem, ev)
    deps = eps_rate(problem, x, ev, dx)
    lams = [1.0]
    while lams:
        steps = np.array(lams)[:, None]
        xs = x[None, :] + steps * dx[None, :]
        guess = ev.eps[None, :] + steps * deps[None, :]
        try:
            batch = evaluate_rows(problem, xs, guess)
        except (RuntimeError, FloatingPointError, OverflowError):
            # one bad iterate spoils the batch: evaluate them one by one
            batch = []
            for xi, g in zip(xs, guess):
                try:
                    batch.append(evaluate(problem, xi, g))
                except (RuntimeError, FloatingPointError, OverflowError):
                    batch.append(None)
        stats.residual_evaluations += len(lams)
        for lam, xi, ev_new in zip(lams, xs, batch):
            if ev_new is None:
                continue
            with np.errstate(all="ignore"):
                f_new = _merit(problem, ev_new)
            if np.isfinite(f_new) and f_new < (1.0 - 1e-4 * lam) * f0:
                return xi.copy(), ev_new
        nxt = lams[-1] * 0.5
        lams = [nxt * 0.5**i for i in range(LINE_SEARCH_BATCH) if nxt * 0.5**i > 1e-4]
    return None


def _regularised(problem: CouetteProblem, rate: float) -> CouetteProblem:
    """``problem`` with the frictional closure's regularisation set to ``rate`` [1/s]."""
    return problem.with_(frictional_params=replace(problem.frictional_params, **{problem.regularisation: rate}))


def _target_regularisation(problem: CouetteProblem):
    return None if problem.regularisation is None else getattr(problem.frictional_params, problem.regularisation)


def _start(pb: CouetteProblem, tol: float, polish: bool, stats: SolveStats):
    """A first solution of ``pb`` with no earlier one to start from: Newton from the uniform
    state (``initial_guess``) first; where it fails, a pseudo-time relaxation from that state
    into Newton's basin, to a residual of MARCH_TOL, then a tenth of that, ... up to 400 march
    steps (docs/numerics.md#couette-solver). Returns ``_newton``'s (x, ev, ok, lu)."""
    x, ev, ok, lu = _newton(pb, initial_guess(pb), tol, 60, stats, polish=polish)
    if ok:
        return x, ev, ok, lu
    stats.failed_stages += 1
    march = CouetteMarch(pb)
    march_tol = MARCH_TOL
    while True:
        while march.res > march_tol and march.iteration < 400:
            march.step()
        x, ev, ok, lu = _newton(pb, march.x, tol, 60, stats, polish=polish)
        if ok or march.iteration >= 400:
            break
        stats.failed_stages += 1
        march_tol *= 0.1
    stats.iterations += march.iteration
    stats.march_steps += march.iteration
    stats.residual_evaluations += march.evaluations
    return x, ev, ok, lu


def solve_newton(problem: CouetteProblem, rtol: float = 1e-10, max_iter: int = 2000) -> tuple[np.ndarray, Evaluation, SolveStats]:
    """Newton with continuation: from a dilute mean fraction up to eps_mean and, for S-R-O,
    from a strong regularisation gdot0 = 100 1/s down to the case's own.

    Each stage starts from the previous stage's solution, moved along the tangent of the
    solution path in eps_mean (one more solve with the last Jacobian's factors); a stage that
    fails is retried with half the continuation step. The last stage is polished by up to
    POLISH_STEPS more Newton steps (docs/numerics.md#couette-solver).
    """
    t0 = _time.perf_counter()
    stats = SolveStats("newton")
    target_eps = problem.eps_mean
    sro = problem.regularisation is not None   # a closure whose viscosity needs its regularisation continued
    target_g0 = _target_regularisation(problem)

    def stage_problem(eps_mean, g0):
        pb = problem.with_(eps_mean=eps_mean)
        return _regularised(pb, g0) if sro else pb

    # the dilute start is the kinetic theory's: without it (no granular energy) the pressure is
    # the frictional one alone, zero below its onset, so the solve starts at eps_mean itself
    eps_now = min(0.3, target_eps) if problem.granular_energy else target_eps
    g0_now = G0_START if sro else None
    # intermediate stages only need to land in the next stage's basin
    loose = max(rtol, STAGE_TOL)

    def final(eps_mean, g0):
        return eps_mean >= target_eps and (not sro or g0 <= target_g0)

    def stage_tol(eps_mean, g0):
        return rtol if final(eps_mean, g0) else loose

    pb = stage_problem(eps_now, g0_now)
    x, ev, ok, lu = _start(pb, stage_tol(eps_now, g0_now), final(eps_now, g0_now), stats)
    if not ok:
        raise RuntimeError(f"Couette Newton: dilute start did not converge (residual {residual_norm(pb, ev):.2e})")

    # the tangent of the path in eps_mean: R(x; eps_mean) = 0 with eps_mean only in the mass
    # row, R_m = int eps dy - eps_mean h, so J dx/d(eps_mean) = h e_last
    e_last = np.zeros(problem.n_unknowns)
    e_last[-1] = problem.h
    d_eps = EPS_STEP
    while eps_now < target_eps:
        trial = min(target_eps, eps_now + d_eps)
        x0 = x
        if lu is not None:
            try:
                x0 = x + _limit_step(pb, (trial - eps_now) * lu.solve(e_last), max_dlog=2.0, x=x)
            except RuntimeError:   # a singular last Jacobian: start from the solution itself
                x0 = x
        trial_pb = stage_problem(trial, g0_now)
        x_try, ev_try, ok, lu_try = _newton(trial_pb, x0, stage_tol(trial, g0_now), 40, stats, ev.eps,
                                            polish=final(trial, g0_now))
        if ok:
            eps_now, x, ev, lu, pb = trial, x_try, ev_try, lu_try, trial_pb
            d_eps = min(2 * d_eps, EPS_STEP_MAX)
        else:
            stats.failed_stages += 1
            d_eps *= 0.5
            if d_eps < 1e-4:
                if stats.folds:
                    raise RuntimeError(f"Couette Newton: continuation in eps_mean stalled at {eps_now:.4f}")
                # the end of this branch of steady states (a fold; mu(I)-phi(I) over
                # Jenkins-Richman has a nearly uniform branch that ends at eps_mean 0.713 beside
                # the banded one that reaches 0.75): start again at the target problem itself
                # (the case's own regularisation too), where the march picks the state its
                # dynamics reach (docs/numerics.md#couette-solver)
                stats.folds += 1
                g0_now = target_g0
                eps_now, pb = target_eps, stage_problem(target_eps, g0_now)
                x, ev, ok, lu = _start(pb, stage_tol(eps_now, g0_now), final(eps_now, g0_now), stats)
                if not ok:
                    raise RuntimeError(f"Couette Newton: continuation in eps_mean stalled at a fold and the "
                                       f"march at eps_mean {target_eps:.4f} did not converge "
                                       f"(residual {residual_norm(pb, ev):.2e})")
    if sro:
        factor = G0_FACTOR
        while g0_now > target_g0:
            trial = max(target_g0, g0_now / factor)
            x_try, ev_try, ok, _ = _newton(stage_problem(target_eps, trial), x, stage_tol(target_eps, trial), 40,
                                           stats, ev.eps, polish=final(target_eps, trial))
            if ok:
                g0_now, x, ev = trial, x_try, ev_try
                factor = min(factor * 2, G0_FACTOR_MAX)
            else:
                stats.failed_stages += 1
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

    A closure that declares a strain-rate regularisation (S-R-O's gdot0) starts from a strong
    one, 100 1/s, marched to convergence, and is continued down to the case's (each stage
    marched from the previous one). Every stage checkpoints into ``checkpoint_dir`` (its number
    in the metadata), so a resumed march continues in the stage it was stopped in;
    ``on_resume(resumed, model)`` is called after the attempt.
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
        stats.march_steps += model.iteration
        stats.residual_evaluations += model.evaluations
        x = model.x
    stats.residual = model.res
    stats.converged = model.res < rtol
    stats.wall_time = _time.perf_counter() - t0
    return model.x, model.ev, stats


def solve(problem: CouetteProblem, route: str = "newton", rtol: float = 1e-10, max_steps: int = 2000, **kw):
    """Solve by ``route`` ("newton" or "march"); returns (x, Evaluation, SolveStats)."""
    if route == "newton":
        return solve_newton(problem, rtol, max_steps)
    if route == "march":
        return solve_march(problem, rtol, max_steps, **kw)
    raise ValueError(f"route = {route!r}: allowed 'newton' or 'march'")
