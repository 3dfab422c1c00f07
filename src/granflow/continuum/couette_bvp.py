"""Independent cross-check of the steady Couette solution: the ODE form with scipy's
collocation solver ``scipy.integrate.solve_bvp``.

Written separately from ``couette1d`` (which is finite volumes with eps eliminated node by
node): here the state is Y = [u, ln Theta, F, m] with F = kappa_s dTheta/dy and
m(y) = int_0^y eps dy, and the unknown parameters are the shear stress tau and ln P:

    du/dy      = gdot,  the root of (mu_s + mu_f(gdot)) gdot = tau
    d lnTheta/dy = F / (kappa_s Theta)
    dF/dy      = -(mu_s gdot^2 - rho_s J_s)
    dm/dy      = eps,   the root of p_s(eps, Theta) + p_f(eps) = P

Boundary conditions (Johnson-Jackson, docs/physics.md#johnson-jackson; n is the bed's outward normal):
y = 0: tau = tau_w(u + u_w), -F = Q_w, m = 0; y = h: tau = -tau_w(u - u_w), F = Q_w,
m = eps_mean h. Both roots are found by bisection on monotone functions (60 halvings: to
the last bit of a double), vectorised over the collocation mesh.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp

from granflow.closures import entry, get


class CouetteODE:
    """Right-hand side and boundary conditions of the steady Couette ODEs for ``problem``
    (a ``couette1d.CouetteProblem``; only its physical parameters are used)."""

    def __init__(self, problem):
        self.pb = problem
        self.kin = get("kinetic", problem.kinetic_model)
        self.fr = get("frictional", problem.frictional)
        self.wall = get("wall", problem.wall_model)
        self.eps_top = entry("frictional", problem.frictional).monotone_limit(problem.frictional_params)

    def eps_of(self, p, theta):
        """eps with p_s + p_f = p, by bisection on (0, eps_top) (P_tot rises with eps)."""
        lo = np.zeros_like(theta)
        hi = np.full_like(theta, self.eps_top)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            ptot = self.kin(mid, theta, self.pb.kinetic_params).p_s + \
                self.fr(mid, theta, 0.0, 0.0, self.pb.frictional_params).p_f
            above = ptot > p
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        return 0.5 * (lo + hi)

    def gdot_of(self, tau, eps, theta, mu_s):
        """gdot with (mu_s + mu_f(gdot)) gdot = tau; (mu_s + mu_f) gdot rises with |gdot|."""
        sign = np.sign(tau) if np.ndim(tau) else math.copysign(1.0, tau)
        target = np.abs(tau)
        lo = np.zeros_like(theta)
        hi = target / mu_s  # mu_f >= 0, so the root is at or below tau/mu_s
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            mu_f = self.fr(eps, theta, 0.0, 0.5 * mid**2, self.pb.frictional_params).mu_f
            above = (mu_s + mu_f) * mid > target
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        return sign * 0.5 * (lo + hi)

    def local(self, y_state, params):
        u, ln_theta, flux, _ = y_state
        tau, ln_p = params
        theta = np.exp(ln_theta)
        eps = self.eps_of(math.exp(ln_p), theta)
        k = self.kin(eps, theta, self.pb.kinetic_params)
        gdot = self.gdot_of(tau, eps, theta, k.mu_s)
        return eps, theta, k, gdot

    def rhs(self, y, y_state, params):
        eps, theta, k, gdot = self.local(y_state, params)
        return np.vstack([gdot, y_state[2] / (k.kappa_s * theta), -(k.mu_s * gdot**2 - k.dissipation), eps])

    def bc(self, ya, yb, params):
        pb = self.pb
        tau, ln_p = params
        out = []
        for state, u_wall, side in ((ya, -pb.u_w, -1.0), (yb, pb.u_w, 1.0)):
            eps, theta, _, _ = self.local(state[:, None], params)
            p_f = self.fr(eps, theta, 0.0, 0.0, pb.frictional_params).p_f
            w = self.wall(eps, theta, state[0] - u_wall, p_f, pb.wall_params)
            # bottom (side -1): tau = tau_w, -F = Q_w; top (side +1): tau = -tau_w, F = Q_w
            out += [tau + side * float(w.shear_stress[0]), side * state[2] - float(w.energy_flux[0])]
        return np.array([out[0], out[1], out[2], out[3], ya[3], yb[3] - pb.eps_mean * pb.h])


def solve_couette_bvp(problem, y_guess, u_guess, theta_guess, eps_guess, tau_guess, p_guess,
                      tol=1e-8, max_nodes=100000):
    """Solve the ODE form from a guess on the mesh ``y_guess``; returns scipy's result.

    ``result.sol(y)`` gives [u, ln Theta, F, m]; ``result.p`` = [tau, ln P].
    """
    ode = CouetteODE(problem)
    k = ode.kin(eps_guess, theta_guess, problem.kinetic_params)
    flux = k.kappa_s * np.gradient(theta_guess, y_guess)
    mass = np.concatenate([[0.0], np.cumsum(0.5 * (eps_guess[1:] + eps_guess[:-1]) * np.diff(y_guess))])
    y0 = np.vstack([u_guess, np.log(theta_guess), flux, mass])
    return solve_bvp(ode.rhs, ode.bc, y_guess, y0, p=[tau_guess, math.log(p_guess)], tol=tol,
                     max_nodes=max_nodes)
