"""The DEM engine's step: contact, wall and gravity forces over the neighbour list, and velocity
Verlet, serial or on numba threads (docs/numerics.md#dem).

A whole batch of steps (with any neighbour rebuilds) runs inside one compiled call, so no
Python runs in the step loop. ``run_steps`` is the serial kernel (the fastest on one core);
``run_steps_threaded`` spreads each step over numba threads in two race-free passes. Both are
built from the same pieces: ``pair_contact`` (one pair of the list, ``contact_kernels.pair_force`` with
the box's ``minimum_image``), ``boundaries.flat_walls``, ``half_kick`` and ``drift``.

The list is rebuilt when some particle has moved more than half the skin since the last build
(then no pair can have come within contact unseen).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from granflow.dem.boundaries import flat_walls, minimum_image
from granflow.dem.contact_kernels import pair_force
from granflow.dem.layout import (A_FX_HI, A_FX_LO, A_FY_HI, A_FY_LO, A_MAXOVL, A_REBUILDS, A_STEPS, G_DT, G_GX,
                                 G_GY, G_L, G_LY, G_PERY, G_SKIN, G_WALLS, IFX, IFY, II, IM, IOM, IR, ITQ,
                                 IVX, IVY, IWHI, IWLO, IX, IX0, IY, IY0)
from granflow.dem.neighbours import rebuild


# --------------------------------------------------------------------------- shared pieces
@njit(cache=True, inline="always")
def pair_contact(P, H, k, i, j, geom, law, update):
    """Pair slot k = (i, j) of the list: ``touch, fpx, fpy, tor3, overlap``.

    (fpx, fpy) is the force on i (minus that on j), tor3 the torque factor (the torque on i is
    -r_i tor3, on j -r_j tor3), overlap = (r_i + r_j - |r_ij|)/(r_i + r_j). Out of contact the
    history is forgotten (LAMMPS zeroes it likewise); in contact it is advanced if ``update``.
    """
    dx, dy = minimum_image(P[IX, i] - P[IX, j], P[IY, i] - P[IY, j], geom[G_L], geom[G_LY], geom[G_PERY] != 0.0)
    rsq = dx * dx + dy * dy
    radsum = P[IR, i] + P[IR, j]
    if rsq >= radsum * radsum:
        H[0, k] = 0.0
        H[1, k] = 0.0
        return False, 0.0, 0.0, 0.0, 0.0
    ovl = (radsum - math.sqrt(rsq)) / radsum
    fpx, fpy, tor3, s1, s2 = pair_force(
        dx, dy, rsq, radsum, P[IR, i], P[IR, j], P[IM, i], P[IM, j], P[IVX, i] - P[IVX, j], P[IVY, i] - P[IVY, j],
        P[IOM, i], P[IOM, j], H[0, k], H[1, k], law[0], law[1], law[2], law[3], law[4], geom[G_DT], update)
    H[0, k] = s1
    H[1, k] = s2
    return True, fpx, fpy, tor3, ovl


@njit(cache=True, inline="always")
def half_kick(P, i, fx, fy, tq, a, b):
    """v += a F, omega += b T for particle i (a = dt/(2 m), b = dt/(2 I))."""
    P[IVX, i] += a * fx
    P[IVY, i] += a * fy
    P[IOM, i] += b * tq


@njit(cache=True, inline="always")
def drift(P, i, dt):
    """x += dt v for particle i; returns its squared displacement since the last rebuild."""
    P[IX, i] += dt * P[IVX, i]
    P[IY, i] += dt * P[IVY, i]
    ddx = P[IX, i] - P[IX0, i]
    ddy = P[IY, i] - P[IY0, i]
    return ddx * ddx + ddy * ddy


# --------------------------------------------------------------------------- serial
@njit(cache=True, inline="always")
def _wall_on(P, i, fx, fy, tq, sum_x, sum_y):
    """Add a wall's force and torque to particle i; return the sums of the forces on the wall."""
    P[IFX, i] += fx
    P[IFY, i] += fy
    P[ITQ, i] += tq
    return sum_x - fx, sum_y - fy


@njit(cache=True)
def compute_forces(P, nb_start, nb_j, H, geom, law, update, acc):
    """Contact, wall and gravity forces and torques into P[IFX], P[IFY], P[ITQ].

    ``update`` False evaluates without advancing the tangential history (LAMMPS's setup
    call). Wall forces (on the walls, i.e. minus those on the particles) are added to ``acc``.
    """
    N = P.shape[1]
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
        ri = rad[i]
        fxi = 0.0
        fyi = 0.0
        tqi = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            touch, fpx, fpy, tor3, ovl = pair_contact(P, H, k, i, j, geom, law, update)
            if not touch:
                continue
            if ovl > maxovl:
                maxovl = ovl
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
        fxlo = 0.0
        fylo = 0.0
        fxhi = 0.0
        fyhi = 0.0
        for i in range(N):
            t_lo, a, b, c, t_hi, a2, b2, c2 = flat_walls(P, i, geom, law, update)
            if t_lo:
                fxlo, fylo = _wall_on(P, i, a, b, c, fxlo, fylo)
            if t_hi:
                fxhi, fyhi = _wall_on(P, i, a2, b2, c2, fxhi, fyhi)
        acc[A_FX_LO] += fxlo
        acc[A_FY_LO] += fylo
        acc[A_FX_HI] += fxhi
        acc[A_FY_HI] += fyhi


@njit(cache=True)
def run_steps(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc):
    """Advance ``nsteps`` velocity-Verlet steps, rebuilding the neighbour list when needed.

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
        maxd = 0.0
        bad = False
        for i in range(N):
            a = dtf / P[IM, i]
            b = dtf / P[II, i]
            if closing:
                half_kick(P, i, P[IFX, i], P[IFY, i], P[ITQ, i], a, b)
            half_kick(P, i, P[IFX, i], P[IFY, i], P[ITQ, i], a, b)
            d2 = drift(P, i, dt)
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
        for i in range(N):
            half_kick(P, i, P[IFX, i], P[IFY, i], P[ITQ, i], dtf / P[IM, i], dtf / P[II, i])
        acc[A_STEPS] += 1.0
    return P, pid, nb_start, nb_j, H, ok


# --------------------------------------------------------------------------- threaded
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
    for i in prange(N):
        rmax = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            touch, fpx, fpy, tor3, ovl = pair_contact(P, H, k, i, nb_j[k], geom, law, True)
            PF[0, k] = fpx
            PF[1, k] = fpy
            PF[2, k] = tor3
            if touch and ovl > rmax:
                rmax = ovl
        rowmax[i] = rmax


@njit(cache=True, inline="always")
def _wall_sum(a, b, c, fx, fy, tq, W, row, i):
    """A wall's force and torque added to particle i's sums; the force on the wall into W[row:row+2, i]."""
    W[row, i] = -fx
    W[row + 1, i] = -fy
    return a + fx, b + fy, c + tq


@njit(cache=True, parallel=True)
def _gather_kick_drift(P, nb_start, tr_start, tr_k, PF, W, d2, geom, law, opening):
    """Pass 2 of the threaded step, per particle: sum its pairs (own row, then transposed row,
    a fixed order), add gravity and the walls (their forces on the walls into W), the closing
    half kick and, if ``opening``, the next step's opening kick and drift (d2: displacement^2)."""
    N = P.shape[1]
    dt = geom[G_DT]
    dtf = 0.5 * dt
    walls = geom[G_WALLS] != 0.0
    gx = geom[G_GX]
    gy = geom[G_GY]
    for i in prange(N):
        a = P[IM, i] * gx
        b = P[IM, i] * gy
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
        c = -P[IR, i] * t
        W[0, i] = 0.0
        W[1, i] = 0.0
        W[2, i] = 0.0
        W[3, i] = 0.0
        if walls:
            t_lo, wa, wb, wc, t_hi, wa2, wb2, wc2 = flat_walls(P, i, geom, law, True)
            if t_lo:
                a, b, c = _wall_sum(a, b, c, wa, wb, wc, W, 0, i)
            if t_hi:
                a, b, c = _wall_sum(a, b, c, wa2, wb2, wc2, W, 2, i)
        P[IFX, i] = a
        P[IFY, i] = b
        P[ITQ, i] = c
        ka = dtf / P[IM, i]
        kb = dtf / P[II, i]
        half_kick(P, i, a, b, c, ka, kb)
        if opening:
            half_kick(P, i, a, b, c, ka, kb)
            d2[i] = drift(P, i, dt)


@njit(cache=True, parallel=True)
def _kick_drift(P, dt):
    """First half of velocity Verlet; returns the largest squared displacement since the build."""
    N = P.shape[1]
    dtf = 0.5 * dt
    d2 = np.empty(N)
    for i in prange(N):
        half_kick(P, i, P[IFX, i], P[IFY, i], P[ITQ, i], dtf / P[IM, i], dtf / P[II, i])
        d2[i] = drift(P, i, dt)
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
    e = 0.0
    for i in range(P.shape[1]):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx, dy = minimum_image(P[IX, i] - P[IX, j], P[IY, i] - P[IY, j], geom[G_L], geom[G_LY],
                                   geom[G_PERY] != 0.0)
            d = P[IR, i] + P[IR, j] - math.sqrt(dx * dx + dy * dy)
            if d > 0.0:
                e += 0.5 * law[0] * d * d + 0.5 * law[1] * (H[0, k] ** 2 + H[1, k] ** 2)
        if geom[G_WALLS] != 0.0:
            dlo = P[IR, i] - P[IY, i]
            if dlo > 0.0:
                e += 0.5 * law[5] * dlo * dlo + 0.5 * law[6] * P[IWLO, i] ** 2
            dhi = P[IR, i] - (geom[G_LY] - P[IY, i])
            if dhi > 0.0:
                e += 0.5 * law[5] * dhi * dhi + 0.5 * law[6] * P[IWHI, i] ** 2
    return e
