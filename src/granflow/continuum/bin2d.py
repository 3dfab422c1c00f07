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

The step is rejected and retried with half the time step when the iterations do not converge.
With ``numerics.anderson_depth > 0`` the iterate (eps, u, v) passed from one outer iteration to
the next is Anderson-mixed (``continuum/anderson.py``); the accepted step is always the image of
a plain pass, so mixing changes how fast the iterations converge, not what they converge to.
Every linear system is a 5-point one, assembled by ``continuum/bin_kernels.py`` (numba) and
solved by ``continuum/stencil.py``.

Geometry (docs/physics.md#bin-case): the bin 0 <= x <= width, 0 <= y <= height, side walls and a
bottom plate at y = 0 with Johnson-Jackson conditions (eq 15, or no-slip), a centred orifice,
an open top, and a free-fall chamber of depth ``extension`` below the plate whose bottom is an
outflow boundary (zero normal stress, no re-entry). The empty region is the dilute limit: faces
whose solids fraction is below ``eps_dilute`` carry no momentum, cells keep their (tiny) mass,
and cells below ``eps_theta`` (mean free path longer than a cell) hold Theta at its initial value.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from granflow import closures
from granflow.continuum import bin_kernels
from granflow.continuum.anderson import Anderson
from granflow.continuum.stencil import INNER_RTOL
from granflow.continuum.stencil import solve as _solve_5pt


# --------------------------------------------------------------------------- grid
@dataclass(frozen=True)
class BinGrid:
    """MAC grid, uniform in x, with row heights ``hy`` (uniform, or a fine zone over the
    orifice). Cells (j, i): x_c = (i + 1/2) dx, y_c = the middle of row j, whose bottom is
    y0 + sum(hy[:j]).

    u[j, i] sits at x = i dx, y = y_c[j] (shape (ny, nx+1)); v[j, i] on the bottom face of row j
    (shape (ny+1, nx)). The plate is the v-face row ``j_plate`` (y = 0); ``orifice[i]`` is True
    for its open faces. ``dy`` is the cell height above the fine zone (everywhere if uniform).
    """

    nx: int
    ny: int
    dx: float
    dy: float
    y0: float
    j_plate: int
    orifice: np.ndarray  # (nx,) bool
    hy: np.ndarray       # (ny,) row heights [m]

    @classmethod
    def from_case(cls, case) -> "BinGrid":
        g, n = case.geometry, case.numerics
        nx = int(round(g.width / n.dx))
        hy = row_heights(g.height, g.extension, n.dy, n.dy_fine, n.fine_height)
        n_ext = int(round(g.extension / hy[0]))
        n_o = int(round(g.orifice / n.dx))
        # centred; if nx - n_o is odd the orifice sits dx/2 off centre (its width stays exact)
        i0 = (nx - n_o) // 2
        orifice = np.zeros(nx, dtype=bool)
        orifice[i0:i0 + n_o] = True
        return cls(nx, hy.size, n.dx, n.dy, -float(np.sum(hy[:n_ext])), n_ext, orifice, hy)

    @property
    def xc(self):
        return (np.arange(self.nx) + 0.5) * self.dx

    @property
    def yf(self):
        """Heights of the v-face rows (ny+1)."""
        return self.y0 + np.concatenate([[0.0], np.cumsum(self.hy)])

    @property
    def yc(self):
        return self.y0 + np.cumsum(self.hy) - 0.5 * self.hy

    @property
    def hv(self):
        """Height of the v-faces' control volumes (ny+1): the distance between the centres on
        either side; a boundary face row takes its one cell's height."""
        return np.concatenate([self.hy[:1], 0.5 * (self.hy[1:] + self.hy[:-1]), self.hy[-1:]])

    @property
    def vol(self):
        """Cell areas (ny, 1) [m^2], per unit depth."""
        return (self.dx * self.hy)[:, None]

    @property
    def orifice_offset(self) -> float:
        """Distance of the orifice centre from the bin centre [m] (0 or dx/2)."""
        idx = np.flatnonzero(self.orifice)
        if idx.size == 0:
            return 0.0
        return abs(0.5 * (idx[0] + idx[-1] + 1) * self.dx - 0.5 * self.nx * self.dx)


def row_heights(height, extension, dy, dy_fine=None, fine_height=0.0):
    """Row heights from the chamber's bottom up [m]: ``dy`` everywhere, or ``dy_fine`` through
    the chamber and up to ``fine_height`` above the plate, whose top rows double in height
    (2, 4, ... dy_fine up to dy/2, one row each) so no row is more than twice its neighbour."""
    if dy_fine is None or dy_fine >= dy * (1.0 - 1e-9):
        return np.full(int(round((height + extension) / dy)), float(dy))
    graded = []
    h = 2.0 * dy_fine
    while h < dy * (1.0 - 1e-9):
        graded.append(h)
        h *= 2.0
    n_fine = int(round((fine_height - sum(graded)) / dy_fine))
    n_ext = int(round(extension / dy_fine))
    n_top = int(round((height - fine_height) / dy))
    return np.concatenate([np.full(n_ext + n_fine, float(dy_fine)), graded, np.full(n_top, float(dy))])


def _upwind(a_minus, a_plus, vel):
    """Upwind value on faces: a_minus where vel > 0 (flow from the minus side), else a_plus."""
    return np.where(vel > 0.0, a_minus, a_plus)


def _upwind_faces(eps, u, v):
    """Upwind eps on the u- and v-faces; at the bottom and top boundary faces only outflow
    carries solids (nothing re-enters)."""
    ex = np.zeros_like(u)
    ex[:, 1:-1] = _upwind(eps[:, :-1], eps[:, 1:], u[:, 1:-1])
    ey = np.zeros_like(v)
    ey[1:-1] = _upwind(eps[:-1], eps[1:], v[1:-1])
    ey[0] = np.where(v[0] < 0.0, eps[0], 0.0)
    ey[-1] = np.where(v[-1] > 0.0, eps[-1], 0.0)
    return ex, ey


def _limited_slope(a, b, limiter):
    """psi(r) b with r = a/b: the TVD-limited half-slope of a face value (Sweby's form).

    a = eps_C - eps_U (upwind side), b = eps_D - eps_C (downwind side). Zero at an extremum
    (a b <= 0), so the face value stays between eps_C and eps_D and the scheme adds no new
    extrema: what keeps eps >= 0 at the bed surface and the orifice jet's edges.
    """
    same = a * b > 0.0
    if limiter == "minmod":
        out = np.where(np.abs(a) < np.abs(b), a, b)
    elif limiter == "van_leer":
        out = 2.0 * a * b / np.where(same, a + b, 1.0)
    elif limiter == "superbee":
        sgn = np.sign(b)
        aa, bb = np.abs(a), np.abs(b)
        out = sgn * np.maximum(np.minimum(2.0 * aa, bb), np.minimum(aa, 2.0 * bb))
    else:
        raise ValueError(f"unknown limiter {limiter!r}: allowed minmod, van_leer, superbee")
    return np.where(same, out, 0.0)


def _tvd_corrections(eps, u, v, limiter, solid):
    """Second-order corrections to the upwind face values of eps on the u- and v-faces.

    face value = eps_C + psi(r)/2 (eps_D - eps_C) (C the upwind cell, D the downwind one, U the
    cell upwind of C; ``_limited_slope``). Returns only the part beyond eps_C, so the transport
    keeps its implicit upwind matrix and takes the correction from the iterate (deferred
    correction): at convergence of the outer iterations the fluxes are the limited ones. Faces
    on the domain boundary, or whose U cell is missing or solid, keep the upwind value.
    """
    cx = _tvd_along_rows(eps.T, u.T, solid.T, limiter).T
    cy = _tvd_along_rows(eps, v, solid, limiter)
    return cx, cy


def _tvd_along_rows(eps, w, solid, limiter):
    """``_tvd_corrections`` along axis 0: eps (n, m) cells, w (n+1, m) the face velocities
    between them; returns the corrections on those faces (zero on the two boundary rows)."""
    n, m = eps.shape
    corr = np.zeros((n + 1, m))
    if n < 3:
        return corr
    e = np.where(solid, 0.0, eps)
    lo, hi = e[:-1], e[1:]                       # the cells below and above inner face k
    pad = np.zeros((1, m))
    below2 = np.concatenate([pad, e[:-2]])       # cell k-2: U for flow in +axis
    above2 = np.concatenate([e[2:], pad])        # cell k+1: U for flow in -axis
    ok_up = np.concatenate([pad.astype(bool), ~solid[:-2]])
    ok_dn = np.concatenate([~solid[2:], pad.astype(bool)])
    plus = np.where(ok_up, 0.5 * _limited_slope(lo - below2, hi - lo, limiter), 0.0)
    minus = np.where(ok_dn, 0.5 * _limited_slope(hi - above2, lo - hi, limiter), 0.0)
    corr[1:-1] = np.where(w[1:-1] > 0.0, plus, minus)
    return corr


def _convection_correction(q, w, axis, limiter):
    """Limited second-order part of the upwind derivative of q along ``axis`` (times the
    spacing), signed by the advecting velocity w: the deferred correction of w dq/dn.

    With M_k = psi-limited slope of q at point k (``_limited_slope`` of its two one-sided
    differences, 0 at the ends), the MUSCL face values give
    dq*dn = (q_P - q_upwind) + (M_P - M_upwind)/2 for w > 0 and mirrored for w < 0.
    Returns w * (that extra part), to go to the right side with a minus sign.
    """
    q = np.moveaxis(q, axis, 0)
    wq = np.moveaxis(w, axis, 0)
    d = np.diff(q, axis=0)
    m = np.zeros_like(q)
    if q.shape[0] >= 3:
        m[1:-1] = _limited_slope(d[:-1], d[1:], limiter)
    m_prev = np.zeros_like(m)
    m_prev[1:] = m[:-1]
    m_next = np.zeros_like(m)
    m_next[:-1] = m[1:]
    extra = np.maximum(wq, 0.0) * 0.5 * (m - m_prev) - np.maximum(-wq, 0.0) * 0.5 * (m - m_next)
    return np.moveaxis(extra, 0, axis)


# --------------------------------------------------------------------------- the model
class BinModel:
    """The bin discharge as a model for ``granflow.simulation.Simulation``.

    Parameters
    ----------
    case : granflow.io.case_bin.BinCase

    Attributes
    ----------
    eps, theta : (ny, nx) solids fraction [-] and granular temperature [m^2/s^2]
    u, v : (ny, nx+1) and (ny+1, nx) face velocities [m/s]
    time [s], iteration, dt [s]
    mass_orifice, mass_bottom, mass_top : cumulative solids mass through the orifice plane,
        the outflow boundary and the open top, per unit depth [kg/m]
    """

    def __init__(self, case):
        self.case = case
        self.grid = grid = BinGrid.from_case(case)
        p = case.particles
        self.rho_s = p.rho_s
        self.g = case.geometry.g
        self.kin_params = case.kinetic.to_params(p)
        self.kinetic = closures.get("kinetic", case.kinetic.model)
        self.fr_params = case.frictional.to_params(p)
        self.frictional = closures.get("frictional", case.frictional.model)
        self.eps_max = case.frictional.eps_max
        self.wall_params = case.wall.to_params(p, self.eps_max, case.kinetic.radial, slip_reg=case.numerics.slip_reg)
        self.wall = closures.get("wall", case.wall.model)
        self.no_slip = case.wall.no_slip
        self.num = case.numerics
        self.eta = self.kin_params.eta
        self.theta_floor_above_packing = closures.entry("frictional", case.frictional.model).theta_floor_above_packing

        ny, nx = grid.ny, grid.nx
        yc = grid.yc
        self.eps = np.zeros((ny, nx))
        self.eps[(yc > 0.0) & (yc < case.geometry.fill_height), :] = case.geometry.fill_eps
        self.theta = np.full((ny, nx), self.num.theta_initial)
        self.u = np.zeros((ny, nx + 1))
        self.v = np.zeros((ny + 1, nx))
        self.time = 0.0
        self.iteration = 0
        self.dt = self.num.dt_initial
        self.mass_orifice = 0.0
        self.mass_bottom = 0.0
        self.mass_top = 0.0
        self.last_outer = 0
        self.rejections = 0
        self.dt_fail = np.inf         # the last time step whose outer iterations failed [s]
        self.eps_reached = float(self.eps.max())
        self.cap_cell_seconds = 0.0   # sum over steps of (cells with mu_f capped) * dt
        self.cap_time = 0.0           # simulated time with any cell capped
        self.n_capped = 0
        self.fail_reason = ""         # why the last rejected step was rejected (diagnostics)
        self._corr = None             # limited face-eps corrections of the last transport (or None)
        self._wall0 = _time.perf_counter()
        self.w_now = 0.0              # orifice mass flux of the last step [kg/(s m)]
        self.v_scale = float(np.sqrt(max(self.g, 1e-3) * grid.hy.min()))
        self.last_dt = 0.0            # the last accepted time step [s]
        self.mass_initial = self.mass("bin")
        self._masks()

    # ----------------------------------------------------------------- fixed masks
    def _masks(self):
        gr = self.grid
        ny, nx = gr.ny, gr.nx
        jp = gr.j_plate
        # below the plate only the columns of the orifice are open: a free-fall channel with
        # frictionless walls; the cells beside it are solid (never hold solids)
        self.blocked = np.zeros((ny, nx), dtype=bool)
        self.blocked[:jp, ~gr.orifice] = True
        # v-faces that are walls: the plate outside the orifice, and faces of solid cells
        self.v_wall = np.zeros((ny + 1, nx), dtype=bool)
        self.v_wall[jp, ~gr.orifice] = True
        self.v_wall[:jp, ~gr.orifice] = True
        self.u_wall = np.zeros((ny, nx + 1), dtype=bool)
        self.u_wall[:, 0] = self.u_wall[:, -1] = True
        self.u_wall[:, 1:-1] |= self.blocked[:, 1:] | self.blocked[:, :-1]
        # corners (ny+1, nx+1) lying on the plate: wall if either neighbouring v-face is wall
        cw = np.zeros((ny + 1, nx + 1), dtype=bool)
        pw = self.v_wall[jp]
        cw[jp, 1:] |= pw
        cw[jp, :-1] |= pw
        self.corner_plate = cw
        # rows of cells inside the bin (above the plate): Johnson-Jackson side walls there
        self.bin_rows = np.arange(ny) >= jp
        self.bin_vrows = np.arange(ny + 1) > jp    # v-faces strictly above the plate

    # ----------------------------------------------------------------- closures
    def _strain(self, u, v):
        gr = self.grid
        dudx = (u[:, 1:] - u[:, :-1]) / gr.dx
        dvdy = (v[1:, :] - v[:-1, :]) / gr.hy[:, None]
        # shear rate at interior corners; boundary corners copy the nearest interior one
        gxy = np.zeros((gr.ny + 1, gr.nx + 1))
        gxy[1:-1, 1:-1] = (u[1:, 1:-1] - u[:-1, 1:-1]) / gr.hv[1:-1, None] + (v[1:-1, 1:] - v[1:-1, :-1]) / gr.dx
        if gr.ny > 1:
            gxy[0, :], gxy[-1, :] = gxy[1, :], gxy[-2, :]
        if gr.nx > 1:
            gxy[:, 0], gxy[:, -1] = gxy[:, 1], gxy[:, -2]
        gxy_c = 0.25 * (gxy[:-1, :-1] + gxy[1:, :-1] + gxy[:-1, 1:] + gxy[1:, 1:])
        div = dudx + dvdy
        # S:S = D:D - (tr D)^2/3 with D_xy = gxy/2 (docs/physics.md#strain-invariants, 1/3 also in 2D)
        ss = np.maximum(dudx**2 + dvdy**2 + 0.5 * gxy_c**2 - div**2 / 3.0, 0.0)
        return dudx, dvdy, div, ss

    def _properties(self, eps, theta, u, v):
        eps_c = np.minimum(eps, self.num.eps_cap)
        dudx, dvdy, div, ss = self._strain(u, v)
        kin = self.kinetic(eps_c, theta, self.kin_params)
        fr = self.frictional(eps_c, theta, div, ss, self.fr_params)
        k_cp = np.asarray(fr.dp_f_deps)
        if np.any(k_cp < 0.0):  # an anti-diffusive eps' equation is the flutter of docs/numerics.md#failure-modes
            raise FloatingPointError("dP_f/deps < 0: the frictional closure is not monotone here")
        mu_f = np.asarray(fr.mu_f)
        # solid cells beside the channel carry no stress: with the harmonic corner mean this
        # makes the channel walls frictionless
        mu = np.where(self.blocked, 0.0, kin.mu_s + mu_f)
        lam = self.eta * kin.mu_b - 2.0 / 3.0 * mu
        p = kin.p_s + fr.p_f
        # A P_f that depends on div v (S-S, eq 20), taken at the iterate alone, makes the outer
        # iterations flip between dilation (P_f = 0) and compaction (P_f = P_c) at a free
        # surface. The closure's slope lambda_f = -dP_f/d(div v) at div v = 0 turns the
        # linearisation P_f ~ P_f* - lambda_f (div v - div v*) into an implicit frictional bulk
        # viscosity in the momentum matrix; the lagged part lambda_f div v* goes with the
        # pressure, so at convergence both cancel and the stress is the closure's exactly
        # (docs/numerics.md#outer-iteration).
        lam_f = np.asarray(fr.lambda_f)
        lam = np.where(self.blocked, 0.0, lam)
        return dict(kin=kin, p=p, p_mom=p + lam_f * div, p_f=np.asarray(fr.p_f), k_cp=k_cp, mu=mu, mc=self._corner_mu(mu),
                    lam=lam + lam_f, mu_s=kin.mu_s, mu_normal=2.0 * mu + lam + lam_f,
                    capped=np.asarray(fr.capped), dudx=dudx, dvdy=dvdy, div=div, ss=ss)

    def _corner_mu(self, mu):
        return bin_kernels.corner_mu(np.ascontiguousarray(mu), self.num.corner_mean == "harmonic")

    def _wall_coeff(self, eps, theta, slip, p_f):
        """Implicit coefficient of the wall traction, tau_w = coeff * u_slip (eq 15) [Pa s/m]."""
        if self.no_slip:
            return None
        return self.wall(eps, theta, slip, p_f, self.wall_params).implicit_coefficient

    # ----------------------------------------------------------------- momentum
    def _solve_u(self, pr, eps, theta, u, v, u_old, dt):
        """x-momentum (``bin_kernels.assemble_u``) plus the Johnson-Jackson (or no-slip) traction
        on the u-faces touching the plate, above it and under it."""
        gr, num = self.grid, self.num
        ny, nx = gr.ny, gr.nx
        a_p, a_w, a_e, a_s, a_n, b, active, eps_f = bin_kernels.assemble_u(
            eps, self._eps_mask, u, v, u_old, pr["mu_normal"], pr["lam"] * pr["dvdy"], pr["mc"], self.corner_plate,
            self.u_wall, pr["p_mom"], self.rho_s, gr.dx, gr.hy, gr.hv, dt, num.eps_dilute)
        # the plate's wall corners; the faces of the rows above and under the plate touch them
        on = self.corner_plate[gr.j_plate].copy()
        on[0] = on[-1] = False
        rows = [j for j in (gr.j_plate, gr.j_plate - 1) if 0 <= j < ny]
        if rows and on.any():               # both rows at once: arrays (len(rows), nx+1)
            th_w = np.zeros((len(rows), nx + 1))
            th_w[:, 1:-1] = 0.5 * (theta[rows, 1:] + theta[rows, :-1])
            if self.no_slip:
                mu_w = np.zeros((len(rows), nx + 1))
                mu_w[:, 1:-1] = 0.5 * (pr["mu"][rows, 1:] + pr["mu"][rows, :-1])
                coeff = mu_w * 2.0 / gr.hy[rows][:, None]     # the face sits half a row off the plate
            else:
                pf_w = np.zeros((len(rows), nx + 1))
                pf_w[:, 1:-1] = 0.5 * (pr["p_f"][rows, 1:] + pr["p_f"][rows, :-1])
                coeff = self._wall_coeff(np.minimum(eps_f[rows], num.eps_cap), np.maximum(th_w, num.theta_floor),
                                         u[rows], pf_w)
            for k, j in enumerate(rows):
                a_p[j] += np.where(on & active[j], coeff[k] * gr.dx, 0.0)
        lim = num.momentum_scheme
        if lim != "upwind":
            vol = gr.dx * gr.dy
            v_at_u = np.zeros((ny, nx + 1))
            v_at_u[:, 1:-1] = 0.25 * (v[:-1, 1:] + v[:-1, :-1] + v[1:, 1:] + v[1:, :-1])
            cu, cv = self.rho_s * eps_f * vol / gr.dx, self.rho_s * eps_f * vol / gr.dy
            b -= cu * _convection_correction(u, u, 1, lim) + cv * _convection_correction(u, v_at_u, 0, lim)
        zero = np.zeros_like(b)
        return self._finish(a_p, a_w, a_e, a_s, a_n, b, active, zero, zero, zero, x_prev=u)

    def _solve_v(self, pr, eps, theta, u, v, v_old, dt):
        """y-momentum (``bin_kernels.assemble_v``) plus the Johnson-Jackson (or no-slip) traction
        of the side walls inside the bin (the chamber below the plate has free-slip walls) and
        the outflow rule of the boundary face rows."""
        gr, num = self.grid, self.num
        ny, nx = gr.ny, gr.nx
        a_p, a_w, a_e, a_s, a_n, b, active, eps_f = bin_kernels.assemble_v(
            eps, self._eps_mask, u, v, v_old, pr["mu_normal"], pr["lam"] * pr["dudx"], pr["mc"], self.v_wall,
            pr["p_mom"], self.rho_s, self.g, gr.dx, gr.hy, gr.hv, dt, num.eps_dilute)
        rows = self.bin_vrows.copy()
        rows[-1] = False
        cols = [0, nx - 1]                  # both side walls at once: arrays (2, ny+1)
        th_w = np.zeros((2, ny + 1))
        th_w[:, 1:-1] = 0.5 * (theta[1:, cols] + theta[:-1, cols]).T
        th_w[:, 0], th_w[:, -1] = theta[0, cols], theta[-1, cols]
        if self.no_slip:
            mu_w = np.zeros((2, ny + 1))
            mu_w[:, 1:-1] = 0.5 * (pr["mu"][1:, cols] + pr["mu"][:-1, cols]).T
            coeff = mu_w * 2.0 / gr.dx
        else:
            pf_w = np.zeros((2, ny + 1))
            pf_w[:, 1:-1] = 0.5 * (pr["p_f"][1:, cols] + pr["p_f"][:-1, cols]).T
            coeff = self._wall_coeff(np.minimum(eps_f[:, cols].T, num.eps_cap), np.maximum(th_w, num.theta_floor),
                                     v[:, cols].T, pf_w)
        for k, col in enumerate(cols):
            a_p[:, col] += np.where(rows & active[:, col], coeff[k] * gr.hv, 0.0)
        lim = num.momentum_scheme
        if lim != "upwind":
            vol = gr.dx * gr.dy
            u_at_v = np.zeros((ny + 1, nx))
            u_at_v[1:-1] = 0.25 * (u[1:, 1:] + u[1:, :-1] + u[:-1, 1:] + u[:-1, :-1])
            cu, cv = self.rho_s * eps_f * vol / gr.dx, self.rho_s * eps_f * vol / gr.dy
            b -= cv * _convection_correction(v, v, 0, lim) + cu * _convection_correction(v, u_at_v, 1, lim)
        # boundary faces: the outflow (bottom) and the open top copy their inner neighbour
        # while it leaves the domain (zero normal stress), and close otherwise (no re-entry)
        zero = np.zeros_like(b)
        link_n = np.zeros_like(b)
        link_s = np.zeros_like(b)
        link_n[0] = (v[1] < 0.0) & ~self.v_wall[0]
        link_s[-1] = v[-2] > 0.0
        return self._finish(a_p, a_w, a_e, a_s, a_n, b, active, zero, link_s, link_n, x_prev=v)

    def _finish(self, a_p, a_w, a_e, a_s, a_n, b, active, fixed_val, link_s, link_n, x_prev):
        """Under-relax, replace inactive rows by x = fixed (or x = neighbour, for the outflow
        rows), solve.

        Implicit under-relaxation (Patankar): a_P -> a_P/alpha, b -> b + (1-alpha) a_P/alpha x*,
        with alpha = MFIX's UR_FAC for U/V (0.5). It damps the period-2 cycles of the lagged
        terms (Coulomb wall friction ~ 1/|u_slip|, the kink of eq 20 at div v = 0) and leaves
        the converged solution unchanged.
        """
        bin_kernels.finish(a_p, a_w, a_e, a_s, a_n, b, active, fixed_val, link_s, link_n, x_prev, self.num.ur_vel)
        x = _solve_5pt(a_p, a_w, a_e, a_s, a_n, b, x0=x_prev, rtol=INNER_RTOL)
        d = np.where(active, 1.0 / a_p, 0.0)   # e_f / A_f of MFIX's calc_e: velocity per unit force
        return x, d

    # ----------------------------------------------------------------- continuity
    def _face_fluxes(self, u, v):
        """Volume fluxes per unit depth through the faces [m^2/s]: (Fx (ny, nx+1), Fy (ny+1, nx))."""
        return u * self.grid.hy[:, None], v * self.grid.dx

    def _transport_matrix(self, u, v, dt):
        """Implicit upwind continuity: V/dt eps + sum_out F eps_P - sum_in F eps_nb."""
        return bin_kernels.transport_matrix(u, v, self.grid.dx, self.grid.hy, dt)

    def _corrections(self, eps, u, v):
        """The limited corrections to the upwind face eps (``numerics.eps_scheme``); None for
        plain upwind."""
        if self.num.eps_scheme == "upwind":
            return None
        return _tvd_corrections(eps, u, v, self.num.eps_scheme, self.blocked)

    def _face_eps(self, eps, u, v, corr):
        """eps on the faces as the continuity fluxes carry it: upwind plus the corrections."""
        ex, ey = _upwind_faces(eps, u, v)
        return (ex, ey) if corr is None else (ex + corr[0], ey + corr[1])

    def _transport(self, u, v, eps_old, dt, x0=None):
        """Implicit upwind transport of eps with the limited corrections taken from ``x0`` (the
        iterate): stores them in ``self._corr`` for the fluxes of Theta and of the boundaries."""
        gr = self.grid
        mats = self._transport_matrix(u, v, dt)
        rhs0 = eps_old * (gr.vol / dt)
        self._corr = self._corrections(eps_old if x0 is None else x0, u, v)
        if self._corr is None:
            eps = _solve_5pt(*mats, rhs0, x0=x0)
        else:
            eps, self._corr = self._corrected_transport(mats, rhs0, x0, u, v, *self._corr)
        return np.maximum(eps, 0.0) if np.any(eps < 0.0) and np.min(eps) > -1e-14 else eps

    def _corrected_transport(self, mats, rhs0, x0, u, v, cx, cy):
        """The transport with the limited corrections (cx, cy) as fluxes on the right side.

        A correction taken from the iterate can draw more out of a nearly empty cell than the
        new level holds (deferred correction is not positive by itself): the corrections on
        every face of such a cell are dropped and the system solved again (three corrected
        solves at most); the last resort is plain upwind, whose M-matrix keeps eps >= 0. The
        fluxes stay face fluxes, so mass stays exact. Returns eps and the corrections used."""
        fx, fy = self._face_fluxes(u, v)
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

    def _eps_correction(self, pr, eps, eps_old, u, v, du, dv, dt):
        """MFIX's solids-fraction correction (conv_source_epp.f), docs/numerics.md#eps-correction.

        Row P: V/dt e_P + sum_f eps_up A_f d_f A_f (K_P e_P - K_N e_N) + upwind convection of e
        = -(mass residual of the starred field), with d_f = 1/a_f of the momentum row.
        Returns the velocity corrections u' = -d_f A_f (K_N e_N - K_P e_P).
        """
        gr = self.grid
        k = pr["k_cp"]
        # residual of the starred field with eps* on the faces as the transport will carry it
        ex, ey = self._face_eps(eps, u, v, self._corrections(eps, u, v))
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

    # ----------------------------------------------------------------- granular energy
    def _solve_theta(self, pr, eps, eps_old, theta_old, u, v, dt):
        """Eq 3 in the mass-flux form matching the transport step, implicit in Theta
        (``bin_kernels.assemble_theta``), with the Johnson-Jackson wall fluxes (eq 16).

        Conduction (eq 11) uses harmonic face conductivities and only joins cells that carry
        granular energy: fixed per step, like the momentum faces. Below eps_theta the mean free
        path exceeds a cell (Knudsen regime) and a conduction law means nothing; conducting
        there anyway made the Theta system a near-singular Laplacian over the spray above the
        bed surface (about 60 % of a pass's solve time, measured). Those cells hold Theta at
        theta_initial. Production is by the kinetic stress only; the outflow of the mass-flux
        form minus its inflow equals the accumulation change only for the exact continuity
        solution, so the form is kept positive and consistent with the transport's own fluxes.
        """
        gr, num = self.grid, self.num
        kin = self.kinetic(np.minimum(eps, num.eps_cap), np.maximum(self.theta, num.theta_floor), self.kin_params)
        ex, ey = self._face_eps(eps, u, v, self._corr)   # the mass fluxes of the transport just solved
        dense = self._eps_mask >= max(num.eps_dilute, num.eps_theta)
        th_star = np.maximum(self.theta, num.theta_floor)
        f = np.asarray
        a_p, a_w, a_e, a_s, a_n, b = bin_kernels.assemble_theta(
            eps, eps_old, theta_old, th_star, u, v, ex, ey, f(kin.kappa_s), f(kin.mu_s), f(kin.mu_b), f(kin.p_s),
            f(kin.dp_s_dtheta), f(kin.dissipation), pr["div"], pr["ss"], dense, self.rho_s, self.eta,
            gr.dx, gr.hy, gr.hv, dt, num.eps_dilute)
        if not self.no_slip:
            self._theta_walls(a_p, b, eps, th_star, u, v, dense)
        bin_kernels.hold_cells(a_p, a_w, a_e, a_s, a_n, b, ~dense, num.theta_initial)
        if self.theta_floor_above_packing:   # e.g. MFIX's Schaeffer law (docs/physics.md#schaeffer-sro)
            bin_kernels.hold_cells(a_p, a_w, a_e, a_s, a_n, b, eps > self.eps_max, num.theta_floor)
        theta = _solve_5pt(a_p, a_w, a_e, a_s, a_n, b, x0=self.theta, rtol=INNER_RTOL)  # start: the iterate
        return np.maximum(theta, num.theta_floor)

    def _theta_walls(self, a_p, b, eps, th_star, u, v, dense):
        """Johnson-Jackson wall fluxes (eq 16) into the cells that carry granular energy (``dense``):
        the side walls inside the bin and both faces of the plate, in one closure call."""
        gr, num = self.grid, self.num
        jj, ii, slip, area = [], [], [], []
        for col in (0, gr.nx - 1):
            rows = np.flatnonzero(self.bin_rows & dense[:, col])
            jj.append(rows)
            ii.append(np.full(rows.size, col))
            slip.append(0.5 * (v[rows + 1, col] + v[rows, col]))
            area.append(gr.hy[rows])
        for j in (gr.j_plate, gr.j_plate - 1):
            if not 0 <= j < gr.ny:
                continue
            cols = np.flatnonzero(~gr.orifice & dense[j])
            jj.append(np.full(cols.size, j))
            ii.append(cols)
            slip.append(0.5 * (u[j, cols + 1] + u[j, cols]))
            area.append(np.full(cols.size, gr.dx))
        jj, ii, slip, area = (np.concatenate(x) for x in (jj, ii, slip, area))
        th = th_star[jj, ii]
        w = self.wall(np.minimum(eps[jj, ii], num.eps_cap), th, slip, 0.0, self.wall_params)
        np.add.at(b, (jj, ii), (w.production + 0.5 * w.dissipation) * area)
        np.add.at(a_p, (jj, ii), 1.5 * w.dissipation / th * area)

    # ----------------------------------------------------------------- one step
    def _try_step(self, dt):
        """Outer iterations for one implicit step; returns the new fields or None."""
        num = self.num
        eps_old, theta_old, u_old, v_old = self.eps, self.theta, self.u, self.v
        eps, theta, u, v = eps_old.copy(), theta_old.copy(), u_old.copy(), v_old.copy()
        v_hist = [v]
        self._eps_mask = eps_old
        accel = Anderson(num.anderson_depth) if num.anderson_depth > 0 else None
        vref = max(float(np.max(np.abs(v_old))), float(np.max(np.abs(u_old))), self.v_scale)
        for k in range(1, num.max_outer + 1):
            pr = self._properties(eps, theta, u, v)
            u_s, du = self._solve_u(pr, eps, theta, u, v, u_old, dt)
            v_s, dv = self._solve_v(pr, eps, theta, u, v, v_old, dt)
            u_c, v_c, _ = self._eps_correction(pr, eps, eps_old, u_s, v_s, du, dv, dt)
            u_new, v_new = u_s + u_c, v_s + v_c
            self._outflow_rule(u_new, v_new)
            eps_new = self._transport(u_new, v_new, eps_old, dt, x0=eps)  # iterate as start
            if not (np.all(np.isfinite(eps_new)) and np.all(np.isfinite(v_new)) and np.all(np.isfinite(u_new))):
                self.fail_reason = "non-finite"
                return None
            if eps_new.max() >= num.eps_cap:
                self.fail_reason = "eps cap"
                return None
            self.theta = theta     # the lagged Theta used in the linearisations
            theta_new = self._solve_theta(pr, eps_new, eps_old, theta_old, u_new, v_new, dt)
            self.theta = theta_old
            d_eps = float(np.max(np.abs(eps_new - eps)))
            # velocity scale: the largest velocity, but not below sqrt(g dy), the speed a free
            # fall reaches over one cell, so a bed at rest does not demand absolute zero changes
            vmax = max(float(np.max(np.abs(v_new))), float(np.max(np.abs(u_new))), self.v_scale)
            d_vel = max(float(np.max(np.abs(v_new - v))), float(np.max(np.abs(u_new - u)))) / vmax
            v_hist.append(v_new)
            if k >= 2 and d_eps < num.tol_eps and d_vel < num.tol_vel:
                # the images of the last pass: eps_new is the transport of (u_new, v_new), so
                # the step conserves mass exactly whatever mixing led here
                return eps_new, theta_new, u_new, v_new, k, pr
            if accel is None:
                eps, theta, u, v = eps_new, theta_new, u_new, v_new
            else:
                eps, u, v = self._mix(accel, (eps, u, v), (eps_new, u_new, v_new), vref)
                theta = theta_new
        dvv = np.abs(v_hist[-1] - v_hist[-2]) if len(v_hist) > 1 else np.zeros(1)
        loc = np.unravel_index(int(np.argmax(dvv)), dvv.shape)
        self.fail_reason = f"not converged: d_eps={d_eps:.2e} d_vel={d_vel:.2e} v-face {loc} v={[float(x[loc]) for x in v_hist[-4:]]}"
        return None

    def _mix(self, accel, fields, images, vref):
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
        u[self.u_wall] = 0.0          # the side walls and the channel's solid cells
        self._outflow_rule(u, v)
        return eps, u, v

    def _outflow_rule(self, u, v):
        """No re-entry through the outflow boundary and the open top; a bed surface only rises.

        A v-face under an empty cell carries solids only upward (its donor cell for a downward
        flux is empty). A downward velocity there is the free fall of nothing; read into the
        surface cell's strain rate it is a large spurious compression that heats the surface
        and keeps it boiling. So those faces keep v >= 0: the surface can rise into the empty
        cell (a dilating bed) and falls by the downward flow through the faces below it.
        """
        v[0] = np.minimum(v[0], 0.0)
        v[-1] = np.maximum(v[-1], 0.0)
        v[self.v_wall] = 0.0
        lid = np.zeros(v.shape, dtype=bool)
        lid[1:-1] = self._eps_mask[1:] < self.num.eps_dilute
        v[lid] = np.maximum(v[lid], 0.0)

    def _cfl_dt(self):
        gr = self.grid
        carry_v = np.zeros_like(self.v, dtype=bool)
        carry_v[1:-1] = 0.5 * (self.eps[1:] + self.eps[:-1]) > 1e-3
        carry_u = np.zeros_like(self.u, dtype=bool)
        carry_u[:, 1:-1] = 0.5 * (self.eps[:, 1:] + self.eps[:, :-1]) > 1e-3
        # |v| over the smaller of the two cells a v-face joins
        h_v = np.concatenate([gr.hy[:1], np.minimum(gr.hy[1:], gr.hy[:-1]), gr.hy[-1:]])[:, None]
        vmax = max(float(np.max((np.abs(self.v) / h_v)[carry_v], initial=0.0)),
                   float(np.max(np.abs(self.u[carry_u]), initial=0.0)) / gr.dx, 1e-12)
        return self.num.cfl / vmax

    def step(self):
        """Advance one accepted time step (halving dt and retrying on failure)."""
        num = self.num
        dt = min(self.dt, num.dt_max, self._cfl_dt())
        while True:
            with np.errstate(all="ignore"):
                try:
                    res = self._try_step(dt)
                except (FloatingPointError, RuntimeError, ValueError) as exc:
                    self.fail_reason = repr(exc)
                    res = None
            if res is not None:
                break
            self.rejections += 1
            self.dt_fail = dt
            dt *= 0.5
            if dt < num.dt_min:
                raise RuntimeError(f"time step fell below dt_min = {num.dt_min} s at t = {self.time:.6g} s")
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
        self.eps_reached = max(self.eps_reached, float(eps.max()))
        self.time += dt
        self.iteration += 1
        self.last_outer = k
        self.n_capped = n_cap
        self.last_dt = dt
        # the step grows while the iterations converge easily, but not back to the size that
        # failed last: a rejected step costs max_outer passes, more than several easy steps
        # save. The memory fades by 2 % a step, so dt probes upward again as the flow changes.
        self.dt_fail *= 1.02
        if k <= num.easy_outer:
            dt = max(dt, min(1.25 * dt, 0.8 * self.dt_fail))
        elif k > 0.75 * num.max_outer:
            dt *= 0.8
        self.dt = min(dt, num.dt_max)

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
        return self._properties(self.eps, self.theta, self.u, self.v)["p"]

    _STATE_KEYS = ("eps", "theta", "u", "v", "time", "iteration", "dt", "mass_orifice", "mass_bottom",
                   "mass_top", "rejections", "dt_fail", "eps_reached", "cap_cell_seconds", "cap_time", "w_now",
                   "mass_initial")

    def state(self) -> dict:
        return {k: (np.array(getattr(self, k)) if isinstance(getattr(self, k), np.ndarray) else getattr(self, k))
                for k in self._STATE_KEYS}

    def load_state(self, state: dict) -> None:
        for k in self._STATE_KEYS:
            # a checkpoint written before dt_fail existed resumes with no failure remembered
            val = state.get(k, np.inf) if k == "dt_fail" else state[k]
            if isinstance(getattr(self, k), np.ndarray):
                setattr(self, k, np.array(val, dtype=float))
            elif k in ("iteration", "rejections"):
                setattr(self, k, int(val))
            else:
                setattr(self, k, float(val))

    def check(self) -> str | None:
        for name in ("eps", "theta", "u", "v"):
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
