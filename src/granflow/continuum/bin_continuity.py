"""The bin's continuity: the solids-fraction correction that carries the stiff frictional
pressure implicitly (MFIX's SOLVE_EPP, docs/numerics.md#eps-correction), the implicit upwind
(or TVD-corrected) transport of eps whose face fluxes conserve mass to round-off
(docs/numerics.md#transport), and the outflow rule of the boundary faces."""
from __future__ import annotations

import numpy as np

from granflow.continuum import bin_kernels
from granflow.continuum.bin_limiters import tvd_corrections, upwind_faces
from granflow.continuum.stencil import INNER_RTOL
from granflow.continuum.stencil import solve as _solve_5pt


def face_fluxes(s, u, v):
    """Volume fluxes per unit depth through the faces [m^2/s]: (Fx (ny, nx+1), Fy (ny+1, nx))."""
    return u * s.grid.hy[:, None], v * s.grid.dx


def transport_matrix(s, u, v, dt):
    """Implicit upwind continuity: V/dt eps + sum_out F eps_P - sum_in F eps_nb."""
    return bin_kernels.transport_matrix(u, v, s.grid.dx, s.grid.hy, dt)


def corrections(s, eps, u, v):
    """The limited corrections to the upwind face eps (``numerics.eps_scheme``); None for
    plain upwind."""
    if s.num.eps_scheme == "upwind":
        return None
    return tvd_corrections(eps, u, v, s.num.eps_scheme, s.blocked)


def face_eps(eps, u, v, corr):
    """eps on the faces as the continuity fluxes carry it: upwind plus the corrections."""
    ex, ey = upwind_faces(eps, u, v)
    return (ex, ey) if corr is None else (ex + corr[0], ey + corr[1])


def transport(s, u, v, eps_old, dt, x0=None):
    """Implicit upwind transport of eps with the limited corrections taken from ``x0`` (the
    iterate). Returns eps and the corrections used (None for upwind), which the fluxes of
    Theta and of the boundaries must use too."""
    gr = s.grid
    mats = transport_matrix(s, u, v, dt)
    rhs0 = eps_old * (gr.vol / dt)
    corr = corrections(s, eps_old if x0 is None else x0, u, v)
    if corr is None:
        eps = _solve_5pt(*mats, rhs0, x0=x0)
    else:
        eps, corr = corrected_transport(s, mats, rhs0, x0, u, v, *corr)
    return (np.maximum(eps, 0.0) if np.any(eps < 0.0) and np.min(eps) > -1e-14 else eps), corr


def corrected_transport(s, mats, rhs0, x0, u, v, cx, cy):
    """The transport with the limited corrections (cx, cy) as fluxes on the right side.

    A correction taken from the iterate can draw more out of a nearly empty cell than the
    new level holds (deferred correction is not positive by itself): the corrections on
    every face of such a cell are dropped and the system solved again (three corrected
    solves at most); the last resort is plain upwind, whose M-matrix keeps eps >= 0. The
    fluxes stay face fluxes, so mass stays exact. Returns eps and the corrections used."""
    fx, fy = face_fluxes(s, u, v)
    for attempt in range(3):
        gx, gy = fx * cx, fy * cy
        eps = _solve_5pt(*mats, rhs0 - (gx[:, 1:] - gx[:, :-1] + gy[1:] - gy[:-1]), x0=x0)
        neg = eps < -1e-14
        if not neg.any() or not (cx.any() or cy.any()):
            return eps, (cx, cy)
        cx[:, 1:] = np.where(neg, 0.0, cx[:, 1:])
        cx[:, :-1] = np.where(neg, 0.0, cx[:, :-1])
        cy[1:] = np.where(neg, 0.0, cy[1:])
        cy[:-1] = np.where(neg, 0.0, cy[:-1])
    zero_x, zero_y = np.zeros_like(cx), np.zeros_like(cy)
    return _solve_5pt(*mats, rhs0, x0=x0), (zero_x, zero_y)


def eps_correction(s, pr, eps, eps_old, u, v, du, dv, dt):
    """MFIX's solids-fraction correction (conv_source_epp.f), docs/numerics.md#eps-correction.

    Row P: V/dt e_P + sum_f eps_up A_f d_f A_f (K_P e_P - K_N e_N) + upwind convection of e
    = -(mass residual of the starred field), with d_f = 1/a_f of the momentum row.
    Returns the velocity corrections u' = -d_f A_f (K_N e_N - K_P e_P).
    """
    gr = s.grid
    k = pr["k_cp"]
    # residual of the starred field with eps* on the faces as the transport will carry it
    ex, ey = face_eps(eps, u, v, corrections(s, eps, u, v))
    # the stiff-pressure term D_f = eps_f A_f^2 d_f (bin_kernels.eps_correction)
    a_p, a_w, a_e, a_s, a_n, rhs, resid_max = bin_kernels.eps_correction(
        eps, eps_old, u, v, ex, ey, du, dv, k, gr.dx, gr.hy, dt)
    e = _solve_5pt(a_p, a_w, a_e, a_s, a_n, rhs, rtol=INNER_RTOL)
    ke = k * e
    u_c = np.zeros_like(u)
    u_c[:, 1:-1] = -du[:, 1:-1] * gr.hy[:, None] * (ke[:, 1:] - ke[:, :-1])
    v_c = np.zeros_like(v)
    v_c[1:-1] = -dv[1:-1] * gr.dx * (ke[1:] - ke[:-1])
    return u_c, v_c, resid_max


def outflow_rule(s, u, v, eps_mask):
    """No re-entry through the outflow boundary and the open top; a bed surface only rises.

    A v-face under an empty cell carries solids only upward (its donor cell for a downward
    flux is empty). A downward velocity there is the free fall of nothing; read into the
    surface cell's strain rate it is a large spurious compression that heats the surface
    and keeps it boiling. So those faces keep v >= 0: the surface can rise into the empty
    cell (a dilating bed) and falls by the downward flow through the faces below it.
    """
    v[0] = np.minimum(v[0], 0.0)
    v[-1] = np.maximum(v[-1], 0.0)
    v[s.v_wall] = 0.0
    lid = np.zeros(v.shape, dtype=bool)
    lid[1:-1] = eps_mask[1:] < s.num.eps_dilute
    v[lid] = np.maximum(v[lid], 0.0)
