"""The bin's solids momentum: both components implicit in the viscous and convective terms,
with the pressure P_s + P_f (and the lagged part of the frictional bulk viscosity) from the
iterate, the Johnson-Jackson (or no-slip) traction on the walls, the outflow rule of the
boundary rows, and Patankar's implicit under-relaxation (docs/numerics.md#outer-iteration)."""
from __future__ import annotations

import numpy as np

from granflow.continuum import bin_kernels
from granflow.continuum.bin_limiters import convection_correction
from granflow.continuum.bin_properties import wall_coefficient
from granflow.continuum.stencil import INNER_RTOL
from granflow.continuum.stencil import solve as _solve_5pt


def solve_u(s, pr, eps, eps_mask, theta, u, v, u_old, dt):
    """x-momentum (``bin_kernels.assemble_u``) plus the Johnson-Jackson (or no-slip) traction
    on the u-faces touching the plate, above it and under it."""
    gr, num = s.grid, s.num
    ny, nx = gr.ny, gr.nx
    a_p, a_w, a_e, a_s, a_n, b, active, eps_f = bin_kernels.assemble_u(
        eps, eps_mask, u, v, u_old, pr["mu_normal"], pr["lam"] * pr["dvdy"], pr["mc"], s.corner_plate,
        s.u_wall, pr["p_mom"], s.rho_s, gr.dx, gr.hy, gr.hv, dt, num.eps_dilute)
    # the plate's wall corners; the faces of the rows above and under the plate touch them
    on = s.corner_plate[gr.j_plate].copy()
    on[0] = on[-1] = False
    rows = [j for j in (gr.j_plate, gr.j_plate - 1) if 0 <= j < ny]
    if rows and on.any():               # both rows at once: arrays (len(rows), nx+1)
        th_w = np.zeros((len(rows), nx + 1))
        th_w[:, 1:-1] = 0.5 * (theta[rows, 1:] + theta[rows, :-1])
        if s.no_slip:
            mu_w = np.zeros((len(rows), nx + 1))
            mu_w[:, 1:-1] = 0.5 * (pr["mu"][rows, 1:] + pr["mu"][rows, :-1])
            coeff = mu_w * 2.0 / gr.hy[rows][:, None]     # the face sits half a row off the plate
        else:
            pf_w = np.zeros((len(rows), nx + 1))
            pf_w[:, 1:-1] = 0.5 * (pr["p_f"][rows, 1:] + pr["p_f"][rows, :-1])
            coeff = wall_coefficient(s, np.minimum(eps_f[rows], num.eps_cap), np.maximum(th_w, num.theta_floor),
                                     u[rows], pf_w)
        for k, j in enumerate(rows):
            a_p[j] += np.where(on & active[j], coeff[k] * gr.dx, 0.0)
    lim = num.momentum_scheme
    if lim != "upwind":
        vol = gr.dx * gr.dy
        v_at_u = np.zeros((ny, nx + 1))
        v_at_u[:, 1:-1] = 0.25 * (v[:-1, 1:] + v[:-1, :-1] + v[1:, 1:] + v[1:, :-1])
        cu, cv = s.rho_s * eps_f * vol / gr.dx, s.rho_s * eps_f * vol / gr.dy
        b -= cu * convection_correction(u, u, 1, lim) + cv * convection_correction(u, v_at_u, 0, lim)
    zero = np.zeros_like(b)
    return finish(s, a_p, a_w, a_e, a_s, a_n, b, active, zero, zero, zero, x_prev=u)


def solve_v(s, pr, eps, eps_mask, theta, u, v, v_old, dt):
    """y-momentum (``bin_kernels.assemble_v``) plus the Johnson-Jackson (or no-slip) traction
    of the side walls inside the bin (the chamber below the plate has free-slip walls) and
    the outflow rule of the boundary face rows."""
    gr, num = s.grid, s.num
    ny, nx = gr.ny, gr.nx
    a_p, a_w, a_e, a_s, a_n, b, active, eps_f = bin_kernels.assemble_v(
        eps, eps_mask, u, v, v_old, pr["mu_normal"], pr["lam"] * pr["dudx"], pr["mc"], s.v_wall,
        pr["p_mom"], s.rho_s, s.g, gr.dx, gr.hy, gr.hv, dt, num.eps_dilute)
    rows = s.bin_vrows.copy()
    rows[-1] = False
    cols = [0, nx - 1]                  # both side walls at once: arrays (2, ny+1)
    th_w = np.zeros((2, ny + 1))
    th_w[:, 1:-1] = 0.5 * (theta[1:, cols] + theta[:-1, cols]).T
    th_w[:, 0], th_w[:, -1] = theta[0, cols], theta[-1, cols]
    if s.no_slip:
        mu_w = np.zeros((2, ny + 1))
        mu_w[:, 1:-1] = 0.5 * (pr["mu"][1:, cols] + pr["mu"][:-1, cols]).T
        coeff = mu_w * 2.0 / gr.dx
    else:
        pf_w = np.zeros((2, ny + 1))
        pf_w[:, 1:-1] = 0.5 * (pr["p_f"][1:, cols] + pr["p_f"][:-1, cols]).T
        coeff = wall_coefficient(s, np.minimum(eps_f[:, cols].T, num.eps_cap), np.maximum(th_w, num.theta_floor),
                                 v[:, cols].T, pf_w)
    for k, col in enumerate(cols):
        a_p[:, col] += np.where(rows & active[:, col], coeff[k] * gr.hv, 0.0)
    lim = num.momentum_scheme
    if lim != "upwind":
        vol = gr.dx * gr.dy
        u_at_v = np.zeros((ny + 1, nx))
        u_at_v[1:-1] = 0.25 * (u[1:, 1:] + u[1:, :-1] + u[:-1, 1:] + u[:-1, :-1])
        cu, cv = s.rho_s * eps_f * vol / gr.dx, s.rho_s * eps_f * vol / gr.dy
        b -= cv * convection_correction(v, v, 0, lim) + cu * convection_correction(v, u_at_v, 1, lim)
    # boundary faces: the outflow (bottom) and the open top copy their inner neighbour
    # while it leaves the domain (zero normal stress), and close otherwise (no re-entry)
    zero = np.zeros_like(b)
    link_n = np.zeros_like(b)
    link_s = np.zeros_like(b)
    link_n[0] = (v[1] < 0.0) & ~s.v_wall[0]
    link_s[-1] = v[-2] > 0.0
    return finish(s, a_p, a_w, a_e, a_s, a_n, b, active, zero, link_s, link_n, x_prev=v)


def finish(s, a_p, a_w, a_e, a_s, a_n, b, active, fixed_val, link_s, link_n, x_prev):
    """Under-relax, replace inactive rows by x = fixed (or x = neighbour, for the outflow
    rows), solve.

    Implicit under-relaxation (Patankar): a_P -> a_P/alpha, b -> b + (1-alpha) a_P/alpha x*,
    with alpha = MFIX's UR_FAC for U/V (0.5). It damps the period-2 cycles of the lagged
    terms (Coulomb wall friction ~ 1/|u_slip|, the kink of eq 20 at div v = 0) and leaves
    the converged solution unchanged.
    """
    bin_kernels.finish(a_p, a_w, a_e, a_s, a_n, b, active, fixed_val, link_s, link_n, x_prev, s.num.ur_vel)
    x = _solve_5pt(a_p, a_w, a_e, a_s, a_n, b, x0=x_prev, rtol=INNER_RTOL)
    d = np.where(active, 1.0 / a_p, 0.0)   # e_f / A_f of MFIX's calc_e: velocity per unit force
    return x, d
