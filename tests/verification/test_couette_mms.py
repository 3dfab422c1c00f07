"""Manufactured solution for the 1D Couette finite-volume discretisation: observed order.

Exact fields (chosen, smooth, antisymmetric u and symmetric Theta like the real flow):
    u*(y) = -U cos(pi y/h)/2,   Theta*(y) = Theta_0 exp(-a sin(pi y/h)),   P* uniform,
and eps*(y) from P* = p_s(eps*, Theta*) + p_f(eps*). Each control volume's balance gets the
source that makes the exact fields satisfy it *exactly in the continuous sense*: the exact
face stresses and fluxes at the control-volume edges, the exact volume integrals (Gauss-
Legendre, 6 points) of production minus dissipation, and the exact wall terms. The discrete
solution then differs from the exact one only by the discretisation error, whose observed
order over four grids must be 2.
"""
import math

import numpy as np
import pytest

import granflow
from granflow.closures import get
from granflow.continuum import couette1d as c


A_CORE = {"srivastava_sundaresan": 6.0, "schaeffer": 8.0}
GRIDS = {"srivastava_sundaresan": (64, 128, 256, 512), "schaeffer": (128, 256, 512, 1024)}
CASES = {"srivastava_sundaresan": "cases/couette_ss.toml", "schaeffer": "cases/couette_sro.toml"}


class Exact:
    def __init__(self, pb, p_star, theta0=0.5, a=3.0):
        self.pb, self.p, self.theta0, self.a = pb, p_star, theta0, a
        self.U = pb.u_w
        self.kin, self.fr = get("kinetic", "lun"), get("frictional", pb.frictional)

    def u(self, y):
        return -0.5 * self.U * np.cos(np.pi * y / self.pb.h)

    def gdot(self, y):
        return 0.5 * self.U * np.pi / self.pb.h * np.sin(np.pi * y / self.pb.h)

    def theta(self, y):
        return self.theta0 * np.exp(-self.a * np.sin(np.pi * y / self.pb.h))

    def dtheta(self, y):
        return self.theta(y) * (-self.a * np.pi / self.pb.h * np.cos(np.pi * y / self.pb.h))

    def eps(self, y):
        return self.pb.eos.invert(self.p, self.theta(np.asarray(y, float)))

    def tau(self, y):
        e, t, g = self.eps(y), self.theta(y), self.gdot(y)
        k = self.kin(e, t, self.pb.kinetic_params)
        return (k.mu_s + self.fr(e, t, 0.0, 0.5 * g**2, self.pb.frictional_params).mu_f) * g

    def q(self, y):
        e, t = self.eps(y), self.theta(y)
        return -self.kin(e, t, self.pb.kinetic_params).kappa_s * self.dtheta(y)

    def heat(self, y):
        e, t, g = self.eps(y), self.theta(y), self.gdot(y)
        k = self.kin(e, t, self.pb.kinetic_params)
        return k.mu_s * g**2 - k.dissipation

    def integral(self, f, lo, hi, points=6):
        x, w = np.polynomial.legendre.leggauss(points)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        yq = mid[:, None] + half[:, None] * x[None, :]
        return (f(yq.ravel()).reshape(yq.shape) * w).sum(axis=1) * half


def manufactured_problem(pb, ex):
    """The problem with sources that make the exact fields satisfy every continuous balance."""
    y, dy, h = pb.y, pb.dy, pb.h
    lo = np.maximum(y - 0.5 * dy, 0.0)
    hi = np.minimum(y + 0.5 * dy, h)
    wall = get("wall", "johnson_jackson")
    fr = get("frictional", pb.frictional)
    walls = []
    for yw, uw in ((0.0, -pb.u_w), (h, pb.u_w)):
        e, t = ex.eps(np.array([yw])), ex.theta(np.array([yw]))
        walls.append(wall(e, t, ex.u(np.array([yw])) - uw, fr(e, t, 0.0, 0.0, pb.frictional_params).p_f,
                          pb.wall_params))
    tau_lo, tau_hi = ex.tau(lo), ex.tau(hi)
    r_u = tau_hi - tau_lo
    r_u[0] = tau_hi[0] - float(walls[0].shear_stress[0])
    r_u[-1] = -tau_lo[-1] - float(walls[1].shear_stress[0])
    r_t = -(ex.q(hi) - ex.q(lo)) + ex.integral(ex.heat, lo, hi)
    r_t[0] = -ex.q(hi[:1])[0] + ex.integral(ex.heat, lo[:1], hi[:1])[0] + float(walls[0].energy_flux[0])
    r_t[-1] = ex.q(lo[-1:])[0] + ex.integral(ex.heat, lo[-1:], hi[-1:])[0] + float(walls[1].energy_flux[0])
    # mass: the exact mean solids fraction of eps*(y)
    yq = np.linspace(0.0, h, 20001)
    eps_mean = float(np.trapezoid(ex.eps(yq), yq)) / h
    return pb.with_(eps_mean=eps_mean, source_u=-r_u, source_theta=-r_t)


@pytest.mark.parametrize("model", sorted(CASES))
def test_manufactured_solution_second_order(model):
    overrides = ["frictional.gdot0=100.0"] if model == "schaeffer" else []
    errors = []
    for n in GRIDS[model]:
        case = granflow.load_case(CASES[model], [f"numerics.n_cells={n}", *overrides])
        pb = c.problem_from_case(case)
        # a cold core (Theta* down to 0.5 e^-8 m^2/s^2) puts it above each friction onset:
        # eps* reaches about 0.87 for S-S (onset 0.6) and 0.905 for S-R-O (onset 0.9)
        ex = Exact(pb, p_star=3000.0, a=A_CORE[model])
        eps_core = float(ex.eps(np.array([0.5 * pb.h]))[0])
        assert eps_core > pb.frictional_params.eps_min if model != "schaeffer" else eps_core > pb.eps_max
        mpb = manufactured_problem(pb, ex)
        # start from the exact fields: this tests the discretisation, not the continuation
        x0 = np.concatenate([ex.u(pb.y), np.log(ex.theta(pb.y)), [math.log(ex.p)]])
        _, ev, ok = c.newton(mpb, x0, 1e-12, 50, c.SolveStats("mms"))
        assert ok, f"manufactured problem did not converge at n = {n}"
        err_u = np.max(np.abs(ev.u - ex.u(pb.y))) / pb.u_w
        err_t = np.max(np.abs(np.log(ev.theta) - np.log(ex.theta(pb.y))))
        err_p = abs(math.log(ev.p / ex.p))
        errors.append((err_u, err_t, err_p))
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    # observed order of u, ln Theta and ln P on the finest pair of grids; the S-R-O packing
    # layer (P_c = 1e24 Pa (eps - eps_max)^10) leaves its coarser grids pre-asymptotic
    # (orders 1.7 -> 1.9 -> ...), which is why its grids start at 128 cells
    assert np.all(orders[-1] > 1.8) and np.all(orders[-1] < 2.2), (errors, orders)
    assert np.all(np.diff(errors, axis=0) < 0.0), "the error must fall on every refinement"
