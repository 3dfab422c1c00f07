"""Numba kernels of the 2D soft-sphere engine: linked cells, contact forces, velocity Verlet.

Data layout (structure of arrays, float64): one C-contiguous array ``P`` of shape (NF, N)
whose rows are the per-particle fields (``P[IX]`` is x, ``P[IVX]`` is v_x, ...), so each field
is contiguous and a spatial re-sort of the particles is one column permutation. Contacts live in
a half neighbour list in CSR form (``nb_start`` (N+1,), ``nb_j`` (M,), j > i) built from linked
cells with a skin, and the tangential history ``H`` (2, M) aligned with it. On every rebuild the
particles are sorted by cell (for memory locality) and the history is carried from the old list
to the new one through the permutation, with its sign flipped where a pair changes orientation.

The contact law is LAMMPS's ``gran/hooke/history`` (see ``granflow.dem.contact``), including its
conventions: forces are evaluated with the half-step velocities of velocity Verlet (as
``fix nve/sphere`` does), the history is incremented by v_t dt and projected on the tangent
plane every step, and the Coulomb cap mu |F_n| uses the total (spring + dashpot) normal force.

Walls are the planes y = 0 and y = Ly moving in x at ``U_lo`` and ``U_hi``, of infinite mass.

A whole batch of steps (with any neighbour rebuilds) runs inside one compiled call, so no
Python runs in the step loop. ``run_steps`` is the serial kernel (the fastest on one core);
``run_steps_threaded`` spreads each step over numba threads in two race-free passes. Kernels take the law and geometry as small float64 arrays rather
than closing over them, so one cached compilation serves every case.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# particle fields (rows of P)
IX, IY, IVX, IVY, IOM, IFX, IFY, ITQ, IR, IM, II, IWLO, IWHI, IX0, IY0 = range(15)
NF = 15
FIELDS = ("x", "y", "vx", "vy", "omega", "fx", "fy", "torque", "radius", "mass", "inertia",
          "wall_hist_lo", "wall_hist_hi", "x_ref", "y_ref")

# law array entries
LAW_FIELDS = ("k_n", "k_t", "gamma_n", "gamma_t", "mu", "k_n_w", "k_t_w", "gamma_n_w",
              "gamma_t_w", "mu_w")

# geometry array entries
G_L, G_LY, G_PERY, G_WALLS, G_SKIN, G_CELL, G_ULO, G_UHI, G_GX, G_GY, G_DT = range(11)
GEOM_FIELDS = ("L", "Ly", "periodic_y", "walls", "skin", "cell", "U_lo", "U_hi", "g_x", "g_y",
               "dt")

# accumulator entries (sums over steps, reset by the caller)
A_STEPS, A_FX_LO, A_FY_LO, A_FX_HI, A_FY_HI, A_REBUILDS, A_MAXOVL = range(7)
NACC = 7


@njit(cache=True)
def _cell_index(cx, cy, ncx, ncy):
    """Cell number with the shorter side varying fastest, so that cells adjacent in either
    direction are close in the sorted particle order (locality in long boxes)."""
    if ncx <= ncy:
        return cy * ncx + cx
    return cx * ncy + cy


@njit(cache=True)
def _neighbour_cells(cx, cy, ncx, ncy, periodic_y, out):
    """Distinct cells of the 3x3 stencil around (cx, cy); returns how many were written."""
    n = 0
    for oy in range(-1, 2):
        cy2 = cy + oy
        if periodic_y:
            cy2 = cy2 % ncy
        elif cy2 < 0 or cy2 >= ncy:
            continue
        for ox in range(-1, 2):
            cx2 = (cx + ox) % ncx
            c = _cell_index(cx2, cy2, ncx, ncy)
            dup = False
            for q in range(n):
                if out[q] == c:
                    dup = True
            if not dup:
                out[n] = c
                n += 1
    return n


@njit(cache=True)
def rebuild(P, pid, nb_start, nb_j, H, geom):
    """Sort particles by cell, build the half neighbour list, carry the history over.

    Parameters
    ----------
    P : ndarray (NF, N)
        Particle fields; positions are wrapped into the periodic box here.
    pid : ndarray (N,) int64
        Original particle ids, permuted along with ``P``.
    nb_start, nb_j, H : ndarray
        The old list (CSR, old particle order) and its history (2, M_old).
    geom : ndarray
        Geometry (``GEOM_FIELDS``).

    Returns
    -------
    P, pid, nb_start, nb_j, H : the permuted particles and the new list with carried history.
    """
    N = P.shape[1]
    L = geom[G_L]
    Ly = geom[G_LY]
    periodic_y = geom[G_PERY] != 0.0
    skin = geom[G_SKIN]
    cs = geom[G_CELL]
    ncx = max(1, int(L / cs))
    ncy = max(1, int(Ly / cs))
    wx = L / ncx
    wy = Ly / ncy
    ncell = ncx * ncy
    x = P[IX]
    y = P[IY]
    cell = np.empty(N, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(N):
        # wrap only here (at rebuilds) as LAMMPS does; minimum image handles the drift between
        xi = x[i] - L * math.floor(x[i] / L)
        if xi >= L:  # floor rounding can leave exactly L
            xi = 0.0
        x[i] = xi
        if periodic_y:
            yi = y[i] - Ly * math.floor(y[i] / Ly)
            if yi >= Ly:
                yi = 0.0
            y[i] = yi
        cx = min(int(x[i] / wx), ncx - 1)
        cy = int(y[i] / wy)
        # particles pressed slightly into a wall still belong to the edge cell
        cy = min(max(cy, 0), ncy - 1)
        c = _cell_index(cx, cy, ncx, ncy)
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    cell_start = count.copy()
    perm = np.empty(N, np.int64)  # new index k holds old particle perm[k]
    fill = count[:-1].copy()
    for i in range(N):  # stable counting sort: deterministic for a given state
        c = cell[i]
        perm[fill[c]] = i
        fill[c] += 1
    Pn = np.empty_like(P)
    for f in range(P.shape[0]):
        src = P[f]
        dst = Pn[f]
        for k in range(N):
            dst[k] = src[perm[k]]
    pidn = np.empty_like(pid)
    celln = np.empty(N, np.int64)
    for k in range(N):
        pidn[k] = pid[perm[k]]
        celln[k] = cell[perm[k]]
    xn = Pn[IX]
    yn = Pn[IY]
    rn = Pn[IR]
    rmax = 0.0
    for k in range(N):
        rmax = max(rmax, rn[k])
    stencil = np.empty(9, np.int64)
    # two passes: count then fill, so the list is allocated exactly once
    new_start = np.zeros(N + 1, np.int64)
    for pas in range(2):
        if pas == 1:
            for i in range(N):
                new_start[i + 1] += new_start[i]
            M = new_start[N]
            new_j = np.empty(M, np.int64)
            pos = new_start[:-1].copy()
        else:
            new_j = np.empty(0, np.int64)
            pos = np.empty(0, np.int64)
        for i in range(N):
            c = celln[i]
            if ncx <= ncy:
                cx = c % ncx
                cy = c // ncx
            else:
                cx = c // ncy
                cy = c % ncy
            ns = _neighbour_cells(cx, cy, ncx, ncy, periodic_y, stencil)
            xi = xn[i]
            yi = yn[i]
            ri = rn[i]
            for q in range(ns):
                c2 = stencil[q]
                for j in range(cell_start[c2], cell_start[c2 + 1]):
                    if j <= i:
                        continue
                    dx = xi - xn[j]
                    if dx > 0.5 * L:
                        dx -= L
                    elif dx < -0.5 * L:
                        dx += L
                    dy = yi - yn[j]
                    if periodic_y:
                        if dy > 0.5 * Ly:
                            dy -= Ly
                        elif dy < -0.5 * Ly:
                            dy += Ly
                    rc = ri + rn[j] + skin
                    if dx * dx + dy * dy < rc * rc:
                        if pas == 0:
                            new_start[i + 1] += 1
                        else:
                            new_j[pos[i]] = j
                            pos[i] += 1
    # sort each row so the pair order (and so every float sum) depends only on the state
    for i in range(N):
        for q in range(new_start[i] + 1, new_start[i + 1]):
            v = new_j[q]
            w = q - 1
            while w >= new_start[i] and new_j[w] > v:
                new_j[w + 1] = new_j[w]
                w -= 1
            new_j[w + 1] = v
    M = new_start[N]
    Hn = np.zeros((2, M), np.float64)
    for a in range(N):
        oa = perm[a]
        for k in range(new_start[a], new_start[a + 1]):
            ob = perm[new_j[k]]
            if oa < ob:
                lo = oa
                hi = ob
                sign = 1.0
            else:
                lo = ob
                hi = oa
                sign = -1.0  # stored for the opposite orientation: the displacement flips
            for ko in range(nb_start[lo], nb_start[lo + 1]):
                if nb_j[ko] == hi:
                    Hn[0, k] = sign * H[0, ko]
                    Hn[1, k] = sign * H[1, ko]
                    break
    Pn[IX0, :] = Pn[IX]
    Pn[IY0, :] = Pn[IY]
    return Pn, pidn, new_start, new_j, Hn


@njit(cache=True, inline="always")
def _pair_force(dx, dy, rsq, radsum, ri, rj, mi, mj, vr1, vr2, omi, omj, s1, s2,
                kn, kt, gamman, gammat, xmu, dt, update):
    """Hookean contact with history between two overlapping disks (LAMMPS gran/hooke/history).

    dx, dy = x_i - x_j (minimum image), rsq = dx^2 + dy^2 < radsum^2; vr = v_i - v_j;
    (s1, s2) the tangential history. Returns the force on i (fpx, fpy), tor3 (the torque on i
    is -r_i tor3, on j -r_j tor3; the force on j is minus that on i) and the new history.
    """
    r = math.sqrt(rsq)
    rinv = 1.0 / r
    rsqinv = 1.0 / rsq
    # normal and tangential parts of the relative velocity
    vnnr = vr1 * dx + vr2 * dy
    vn1 = dx * vnnr * rsqinv
    vn2 = dy * vnnr * rsqinv
    vt1 = vr1 - vn1
    vt2 = vr2 - vn2
    # rotation (z only in 2D): contact-point velocity from both spins
    wr3 = (ri * omi + rj * omj) * rinv
    meff = mi * mj / (mi + mj)
    damp = meff * gamman * vnnr * rsqinv
    ccel = kn * (radsum - r) * rinv - damp
    vtr1 = vt1 + dy * wr3
    vtr2 = vt2 - dx * wr3
    if update:
        s1 += vtr1 * dt
        s2 += vtr2 * dt
    shrmag = math.sqrt(s1 * s1 + s2 * s2)
    if update:
        # keep the history in the current tangent plane
        rsht = (s1 * dx + s2 * dy) * rsqinv
        s1 -= rsht * dx
        s2 -= rsht * dy
    fs1 = -(kt * s1 + meff * gammat * vtr1)
    fs2 = -(kt * s2 + meff * gammat * vtr2)
    fs = math.sqrt(fs1 * fs1 + fs2 * fs2)
    fn = xmu * abs(ccel * r)
    if fs > fn:
        if shrmag != 0.0:
            # Coulomb: rescale the spring so spring + dashpot equals mu |F_n|
            c = meff * gammat / kt
            ratio = fn / fs
            s1 = ratio * (s1 + c * vtr1) - c * vtr1
            s2 = ratio * (s2 + c * vtr2) - c * vtr2
            fs1 *= ratio
            fs2 *= ratio
        else:
            fs1 = 0.0
            fs2 = 0.0
    return dx * ccel + fs1, dy * ccel + fs2, rinv * (dx * fs2 - dy * fs1), s1, s2


@njit(cache=True)
def compute_forces(P, nb_start, nb_j, H, geom, law, update, acc):
    """Contact, wall and gravity forces and torques into P[IFX], P[IFY], P[ITQ].

    ``update`` False evaluates without advancing the tangential history (LAMMPS's setup
    call). Wall forces (on the walls, i.e. minus those on the particles) are added to ``acc``.
    """
    N = P.shape[1]
    L = geom[G_L]
    Ly = geom[G_LY]
    halfL = 0.5 * L
    halfLy = 0.5 * Ly
    periodic_y = geom[G_PERY] != 0.0
    dt = geom[G_DT]
    kn = law[0]
    kt = law[1]
    gamman = law[2]
    gammat = law[3]
    xmu = law[4]
    x = P[IX]
    y = P[IY]
    vx = P[IVX]
    vy = P[IVY]
    om = P[IOM]
    fx = P[IFX]
    fy = P[IFY]
    tq = P[ITQ]
    rad = P[IR]
    mass = P[IM]
    gx = geom[G_GX]
    gy = geom[G_GY]
    for i in range(N):
        fx[i] = mass[i] * gx
        fy[i] = mass[i] * gy
        tq[i] = 0.0
    maxovl = acc[A_MAXOVL]
    for i in range(N):
        xi = x[i]
        yi = y[i]
        vxi = vx[i]
        vyi = vy[i]
        omi = om[i]
        ri = rad[i]
        mi = mass[i]
        fxi = 0.0
        fyi = 0.0
        tqi = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = xi - x[j]
            if dx > halfL:
                dx -= L
            elif dx < -halfL:
                dx += L
            dy = yi - y[j]
            if periodic_y:
                if dy > halfLy:
                    dy -= Ly
                elif dy < -halfLy:
                    dy += Ly
            rsq = dx * dx + dy * dy
            radsum = ri + rad[j]
            if rsq >= radsum * radsum:
                # out of contact: the history is forgotten (LAMMPS zeroes it likewise)
                H[0, k] = 0.0
                H[1, k] = 0.0
                continue
            ovl = (radsum - math.sqrt(rsq)) / radsum
            if ovl > maxovl:
                maxovl = ovl
            fpx, fpy, tor3, s1, s2 = _pair_force(
                dx, dy, rsq, radsum, ri, rad[j], mi, mass[j], vxi - vx[j], vyi - vy[j], omi, om[j],
                H[0, k], H[1, k], kn, kt, gamman, gammat, xmu, dt, update)
            H[0, k] = s1
            H[1, k] = s2
            fxi += fpx
            fyi += fpy
            tqi -= ri * tor3
            fx[j] -= fpx
            fy[j] -= fpy
            tq[j] -= rad[j] * tor3
        fx[i] += fxi
        fy[i] += fyi
        tq[i] += tqi
    acc[A_MAXOVL] = maxovl
    if geom[G_WALLS] != 0.0:
        _wall_forces(P, geom, law, update, acc)


@njit(cache=True)
def _wall_contact(P, i, dy, uw, kn, kt, gamman, gammat, xmu, dt, update, hist_row):
    """Force (fx, fy, torque) of one flat wall on particle i; dy = y_i - y_wall (signed).

    The wall is a body of infinite mass (m_eff = m_i) moving at uw along x; its normal is y,
    so the tangential history is the scalar x component (LAMMPS's y component is projected
    away every step for a y-plane).
    """
    rad = P[IR, i]
    rsq = dy * dy
    if rsq > rad * rad:
        P[hist_row, i] = 0.0
        return 0.0, 0.0, 0.0
    r = abs(dy)
    rinv = 1.0 / r
    rsqinv = 1.0 / rsq
    vr1 = P[IVX, i] - uw
    vr2 = P[IVY, i]
    vnnr = vr2 * dy
    vt1 = vr1
    wr3 = rad * P[IOM, i] * rinv
    meff = P[IM, i]
    damp = meff * gamman * vnnr * rsqinv
    ccel = kn * (rad - r) * rinv - damp
    vtr1 = vt1 + dy * wr3
    s1 = P[hist_row, i]
    if update:
        s1 += vtr1 * dt
    shrmag = abs(s1)
    fs1 = -(kt * s1 + meff * gammat * vtr1)
    fs = abs(fs1)
    fn = xmu * abs(ccel * r)
    if fs > fn:
        if shrmag != 0.0:
            c = meff * gammat / kt
            ratio = fn / fs
            s1 = ratio * (s1 + c * vtr1) - c * vtr1
            fs1 *= ratio
        else:
            fs1 = 0.0
    P[hist_row, i] = s1
    tor3 = -dy * fs1 * rinv
    return fs1, dy * ccel, -rad * tor3


@njit(cache=True)
def _wall_forces(P, geom, law, update, acc):
    N = P.shape[1]
    Ly = geom[G_LY]
    dt = geom[G_DT]
    ulo = geom[G_ULO]
    uhi = geom[G_UHI]
    kn = law[5]
    kt = law[6]
    gamman = law[7]
    gammat = law[8]
    xmu = law[9]
    y = P[IY]
    rad = P[IR]
    fxlo = 0.0
    fylo = 0.0
    fxhi = 0.0
    fyhi = 0.0
    for i in range(N):
        dlo = y[i]
        dhi = y[i] - Ly
        if dlo <= rad[i]:
            a, b, c = _wall_contact(P, i, dlo, ulo, kn, kt, gamman, gammat, xmu, dt, update, IWLO)
            P[IFX, i] += a
            P[IFY, i] += b
            P[ITQ, i] += c
            fxlo -= a
            fylo -= b
        else:
            P[IWLO, i] = 0.0
        if -dhi <= rad[i]:
            a, b, c = _wall_contact(P, i, dhi, uhi, kn, kt, gamman, gammat, xmu, dt, update, IWHI)
            P[IFX, i] += a
            P[IFY, i] += b
            P[ITQ, i] += c
            fxhi -= a
            fyhi -= b
        else:
            P[IWHI, i] = 0.0
    acc[A_FX_LO] += fxlo
    acc[A_FY_LO] += fylo
    acc[A_FX_HI] += fxhi
    acc[A_FY_HI] += fyhi


@njit(cache=True)
def run_steps(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc):
    """Advance ``nsteps`` velocity-Verlet steps, rebuilding the neighbour list when needed.

    The list is rebuilt when some particle has moved more than half the skin since the last
    build (then no pair can have come within contact unseen).

    Returns
    -------
    P, pid, nb_start, nb_j, H : the state after the steps (arrays may be new after a rebuild).
    ok : bool
        False if a non-finite position or velocity appeared (the run stops at that step).
    """
    N = P.shape[1]
    dt = geom[G_DT]
    dtf = 0.5 * dt
    half_skin_sq = (0.5 * geom[G_SKIN]) ** 2
    ok = True
    if nsteps <= 0:
        return P, pid, nb_start, nb_j, H, ok
    # the closing half kick of step n and the opening kick + drift of step n+1 share one pass
    # over the particles (same operations in the same order as two passes: same bits)
    closing = False
    for step in range(nsteps):
        x = P[IX]
        y = P[IY]
        vx = P[IVX]
        vy = P[IVY]
        om = P[IOM]
        fx = P[IFX]
        fy = P[IFY]
        tq = P[ITQ]
        m = P[IM]
        inert = P[II]
        x0 = P[IX0]
        y0 = P[IY0]
        maxd = 0.0
        bad = False
        for i in range(N):
            a = dtf / m[i]
            b = dtf / inert[i]
            if closing:
                vx[i] += a * fx[i]
                vy[i] += a * fy[i]
                om[i] += b * tq[i]
            vx[i] += a * fx[i]
            vy[i] += a * fy[i]
            om[i] += b * tq[i]
            x[i] += dt * vx[i]
            y[i] += dt * vy[i]
            ddx = x[i] - x0[i]
            ddy = y[i] - y0[i]
            d2 = ddx * ddx + ddy * ddy
            if d2 > maxd:
                maxd = d2
            if not (d2 < 1e300):  # NaN fails every comparison; catch it and inf here
                bad = True
        if closing:
            acc[A_STEPS] += 1.0
        if bad:
            ok = False
            closing = False
            break
        if maxd > half_skin_sq:
            P, pid, nb_start, nb_j, H = rebuild(P, pid, nb_start, nb_j, H, geom)
            acc[A_REBUILDS] += 1.0
        compute_forces(P, nb_start, nb_j, H, geom, law, True, acc)
        closing = True
    if closing:
        vx = P[IVX]
        vy = P[IVY]
        om = P[IOM]
        fx = P[IFX]
        fy = P[IFY]
        tq = P[ITQ]
        m = P[IM]
        inert = P[II]
        for i in range(N):
            a = dtf / m[i]
            b = dtf / inert[i]
            vx[i] += a * fx[i]
            vy[i] += a * fy[i]
            om[i] += b * tq[i]
        acc[A_STEPS] += 1.0
    return P, pid, nb_start, nb_j, H, ok


# --------------------------------------------------------------------------- threaded variant
# The serial kernel scatters each pair's force to both particles, which threads cannot do
# without races. The threaded kernel works in two race-free passes instead: (1) each pair,
# owned by its row i, computes its force and history into per-pair arrays; (2) each particle
# sums the pairs of its own row and of its transposed row in a fixed order. The sums therefore
# do not depend on the number of threads: results are the same for any thread count (they
# differ from the serial kernel's only by the order of floating-point additions).


@njit(cache=True)
def transpose_list(nb_start, nb_j, N):
    """For each particle j, the pair slots k with nb_j[k] == j (CSR: tr_start, tr_k), k ascending."""
    M = nb_j.size
    tr_start = np.zeros(N + 1, np.int64)
    for k in range(M):
        tr_start[nb_j[k] + 1] += 1
    for j in range(N):
        tr_start[j + 1] += tr_start[j]
    fill = tr_start[:-1].copy()
    tr_k = np.empty(M, np.int64)
    for k in range(M):  # k ascending, so each row of the transpose is sorted
        j = nb_j[k]
        tr_k[fill[j]] = k
        fill[j] += 1
    return tr_start, tr_k


@njit(cache=True, parallel=True)
def _pairs_threaded(P, nb_start, nb_j, H, PF, rowmax, geom, law):
    """Pass 1 of the threaded step: each pair's force (PF[0:2]), tor3 (PF[2]) and history."""
    N = P.shape[1]
    L = geom[G_L]
    Ly = geom[G_LY]
    halfL = 0.5 * L
    halfLy = 0.5 * Ly
    periodic_y = geom[G_PERY] != 0.0
    dt = geom[G_DT]
    kn = law[0]
    kt = law[1]
    gamman = law[2]
    gammat = law[3]
    xmu = law[4]
    x = P[IX]
    y = P[IY]
    vx = P[IVX]
    vy = P[IVY]
    om = P[IOM]
    rad = P[IR]
    mass = P[IM]
    for i in prange(N):
        ri = rad[i]
        rmax = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = x[i] - x[j]
            if dx > halfL:
                dx -= L
            elif dx < -halfL:
                dx += L
            dy = y[i] - y[j]
            if periodic_y:
                if dy > halfLy:
                    dy -= Ly
                elif dy < -halfLy:
                    dy += Ly
            rsq = dx * dx + dy * dy
            radsum = ri + rad[j]
            if rsq >= radsum * radsum:
                H[0, k] = 0.0
                H[1, k] = 0.0
                PF[0, k] = 0.0
                PF[1, k] = 0.0
                PF[2, k] = 0.0
                continue
            ovl = (radsum - math.sqrt(rsq)) / radsum
            if ovl > rmax:
                rmax = ovl
            fpx, fpy, tor3, s1, s2 = _pair_force(
                dx, dy, rsq, radsum, ri, rad[j], mass[i], mass[j], vx[i] - vx[j], vy[i] - vy[j],
                om[i], om[j], H[0, k], H[1, k], kn, kt, gamman, gammat, xmu, dt, True)
            H[0, k] = s1
            H[1, k] = s2
            PF[0, k] = fpx
            PF[1, k] = fpy
            PF[2, k] = tor3
        rowmax[i] = rmax


@njit(cache=True, parallel=True)
def _gather_kick_drift(P, nb_start, tr_start, tr_k, PF, W, d2, geom, law, opening):
    """Pass 2 of the threaded step, per particle: sum its pairs (own row, then transposed row,
    a fixed order), add gravity and the walls (their forces on the walls into W), the closing
    half kick and, if ``opening``, the next step's opening kick and drift (d2: displacement^2)."""
    N = P.shape[1]
    Ly = geom[G_LY]
    dt = geom[G_DT]
    dtf = 0.5 * dt
    walls = geom[G_WALLS] != 0.0
    ulo = geom[G_ULO]
    uhi = geom[G_UHI]
    gx = geom[G_GX]
    gy = geom[G_GY]
    knw = law[5]
    ktw = law[6]
    gnw = law[7]
    gtw = law[8]
    muw = law[9]
    x = P[IX]
    y = P[IY]
    vx = P[IVX]
    vy = P[IVY]
    om = P[IOM]
    fx = P[IFX]
    fy = P[IFY]
    tq = P[ITQ]
    rad = P[IR]
    m = P[IM]
    inert = P[II]
    x0 = P[IX0]
    y0 = P[IY0]
    for i in prange(N):
        a = m[i] * gx
        b = m[i] * gy
        t = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            a += PF[0, k]
            b += PF[1, k]
            t += PF[2, k]
        for q in range(tr_start[i], tr_start[i + 1]):
            k = tr_k[q]
            a -= PF[0, k]
            b -= PF[1, k]
            t += PF[2, k]
        c = -rad[i] * t
        W[0, i] = 0.0
        W[1, i] = 0.0
        W[2, i] = 0.0
        W[3, i] = 0.0
        if walls:
            dlo = y[i]
            if dlo <= rad[i]:
                wa, wb, wc = _wall_contact(P, i, dlo, ulo, knw, ktw, gnw, gtw, muw, dt, True, IWLO)
                a += wa
                b += wb
                c += wc
                W[0, i] = -wa
                W[1, i] = -wb
            else:
                P[IWLO, i] = 0.0
            dhi = y[i] - Ly
            if -dhi <= rad[i]:
                wa, wb, wc = _wall_contact(P, i, dhi, uhi, knw, ktw, gnw, gtw, muw, dt, True, IWHI)
                a += wa
                b += wb
                c += wc
                W[2, i] = -wa
                W[3, i] = -wb
            else:
                P[IWHI, i] = 0.0
        fx[i] = a
        fy[i] = b
        tq[i] = c
        ka = dtf / m[i]
        kb = dtf / inert[i]
        vx[i] += ka * a
        vy[i] += ka * b
        om[i] += kb * c
        if opening:
            vx[i] += ka * a
            vy[i] += ka * b
            om[i] += kb * c
            x[i] += dt * vx[i]
            y[i] += dt * vy[i]
            ddx = x[i] - x0[i]
            ddy = y[i] - y0[i]
            d2[i] = ddx * ddx + ddy * ddy


@njit(cache=True, parallel=True)
def _kick_drift(P, dt):
    """First half of velocity Verlet; returns the largest squared displacement since the build."""
    N = P.shape[1]
    dtf = 0.5 * dt
    x = P[IX]
    y = P[IY]
    vx = P[IVX]
    vy = P[IVY]
    om = P[IOM]
    fx = P[IFX]
    fy = P[IFY]
    tq = P[ITQ]
    m = P[IM]
    inert = P[II]
    x0 = P[IX0]
    y0 = P[IY0]
    d2 = np.empty(N)
    for i in prange(N):
        a = dtf / m[i]
        vx[i] += a * fx[i]
        vy[i] += a * fy[i]
        om[i] += dtf * tq[i] / inert[i]
        x[i] += dt * vx[i]
        y[i] += dt * vy[i]
        ddx = x[i] - x0[i]
        ddy = y[i] - y0[i]
        d2[i] = ddx * ddx + ddy * ddy
    return d2.max() if not np.any(np.isnan(d2)) else np.inf


@njit(cache=True)
def run_steps_threaded(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc):
    """``run_steps`` on numba threads: two parallel passes per step (pairs; then per particle
    gather, walls, kicks and drift); rebuilds, the skin check and the sums stay serial."""
    N = P.shape[1]
    dt = geom[G_DT]
    half_skin_sq = (0.5 * geom[G_SKIN]) ** 2
    ok = True
    if nsteps <= 0:
        return P, pid, nb_start, nb_j, H, ok
    tr_start, tr_k = transpose_list(nb_start, nb_j, N)
    PF = np.empty((3, nb_j.size))
    rowmax = np.zeros(N)
    W = np.zeros((4, N))
    d2 = np.empty(N)
    maxd = _kick_drift(P, dt)
    for step in range(nsteps):
        if not (maxd <= 1e300):
            ok = False
            break
        if maxd > half_skin_sq:
            P, pid, nb_start, nb_j, H = rebuild(P, pid, nb_start, nb_j, H, geom)
            tr_start, tr_k = transpose_list(nb_start, nb_j, N)
            PF = np.empty((3, nb_j.size))
            acc[A_REBUILDS] += 1.0
        _pairs_threaded(P, nb_start, nb_j, H, PF, rowmax, geom, law)
        opening = step < nsteps - 1
        _gather_kick_drift(P, nb_start, tr_start, tr_k, PF, W, d2, geom, law, opening)
        # serial sums in a fixed order: the diagnostics do not depend on the thread count
        mo = acc[A_MAXOVL]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        maxd = 0.0
        for i in range(N):
            if rowmax[i] > mo:
                mo = rowmax[i]
            s0 += W[0, i]
            s1 += W[1, i]
            s2 += W[2, i]
            s3 += W[3, i]
            if opening:
                v = d2[i]
                if not (v < 1e300):
                    maxd = np.inf
                elif v > maxd:
                    maxd = v
        acc[A_MAXOVL] = mo
        acc[A_FX_LO] += s0
        acc[A_FY_LO] += s1
        acc[A_FX_HI] += s2
        acc[A_FY_HI] += s3
        acc[A_STEPS] += 1.0
    return P, pid, nb_start, nb_j, H, ok


@njit(cache=True)
def potential_energy(P, nb_start, nb_j, H, geom, law):
    """Elastic energy stored in the normal and tangential springs [J] (0.5 k delta^2 + 0.5 k_t s^2)."""
    N = P.shape[1]
    L = geom[G_L]
    Ly = geom[G_LY]
    periodic_y = geom[G_PERY] != 0.0
    x = P[IX]
    y = P[IY]
    rad = P[IR]
    e = 0.0
    for i in range(N):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = x[i] - x[j]
            if dx > 0.5 * L:
                dx -= L
            elif dx < -0.5 * L:
                dx += L
            dy = y[i] - y[j]
            if periodic_y:
                if dy > 0.5 * Ly:
                    dy -= Ly
                elif dy < -0.5 * Ly:
                    dy += Ly
            r = math.sqrt(dx * dx + dy * dy)
            d = rad[i] + rad[j] - r
            if d > 0.0:
                e += 0.5 * law[0] * d * d + 0.5 * law[1] * (H[0, k] ** 2 + H[1, k] ** 2)
        if geom[G_WALLS] != 0.0:
            dlo = rad[i] - y[i]
            if dlo > 0.0:
                e += 0.5 * law[5] * dlo * dlo + 0.5 * law[6] * P[IWLO, i] ** 2
            dhi = rad[i] - (Ly - y[i])
            if dhi > 0.0:
                e += 0.5 * law[5] * dhi * dhi + 0.5 * law[6] * P[IWHI, i] ** 2
    return e


@njit(cache=True)
def brute_force_pairs(P, geom, cutoff_extra):
    """All pairs (i < j) closer than r_i + r_j + cutoff_extra, by the O(N^2) double loop (for tests)."""
    N = P.shape[1]
    L = geom[G_L]
    Ly = geom[G_LY]
    periodic_y = geom[G_PERY] != 0.0
    out = []
    for i in range(N):
        for j in range(i + 1, N):
            dx = P[IX, i] - P[IX, j]
            dx -= L * np.round(dx / L)
            dy = P[IY, i] - P[IY, j]
            if periodic_y:
                dy -= Ly * np.round(dy / Ly)
            rc = P[IR, i] + P[IR, j] + cutoff_extra
            if dx * dx + dy * dy < rc * rc:
                out.append((i, j))
    return out
