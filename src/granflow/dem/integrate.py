"""The DEM engine's step: contact, wall and gravity forces over the neighbour list, and velocity
Verlet, serial here and on numba threads in ``integrate_threaded`` (docs/numerics.md#dem).

A whole batch of steps (with any neighbour rebuilds) runs inside one compiled call, so no
Python runs in the step loop. Each loop of the step is written once, as a function over a range
of rows or particles, and both kernels run the same functions: ``run_steps`` (serial, the
fastest on one core) over the whole range, ``integrate_threaded.run_steps_threaded`` over one
range per thread, in two race-free passes. The loops are

* ``pair_rows``: the pair loop over the half list (``contact_kernels.pair_force``);
* ``walls.walls_range``: the box's walls;
* ``kick_range``: the half kicks and the drift of velocity Verlet;
* ``relist``: the Lees-Edwards offset and the neighbour rebuild when it is due.

Where the serial and the threaded kernels differ (the serial one adds each pair's force to both
particles; threads cannot, so the threaded one stores it per pair and gathers it per particle),
the loop takes an array or None, and numba compiles each of the two into its own specialised
loop (the branches of the other are pruned). Measured: as fast as the loops written out twice.
(An earlier try shared the pair loop through an inlined per-pair function that took the
particle array, and made ``compute_forces`` 2-3x slower: an array handed to a function costs its
reference counting at every call, so the per-pair and per-particle functions take scalars.)

The list is rebuilt when some particle has moved more than half the skin since the last build
(then no pair can have come within contact unseen).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from granflow.dem.bin_walls import bin_wall_energy
from granflow.dem.boundaries import box_of, sheared_image
from granflow.dem.clock import P_KICK, P_PAIRS, P_REBUILD, P_WALLS, lap, mark
from granflow.dem.contact_kernels import contact_force
from granflow.dem.layout import (A_CONTACTS, A_MAXOVL, A_REBUILDS, A_SLIDING, A_STEPS, A_WXX, A_WXY, A_WYX, A_WYY,
                                 G_CELL, G_DT, G_GX, G_GY, G_L, G_LE, G_LE_OFF, G_LE_OFF0, G_LE_U, G_LY, G_SKIN,
                                 G_WALLS, IFX, IFY, II, IM, IOM, IR, ITQ, IVX, IVY, IWHI, IWLO, IX, IX0, IY, IY0,
                                 WALLS_BIN, WALLS_FLAT)
from granflow.dem.neighbours import rebuild
from granflow.dem.records import add_sums
from granflow.dem.walls import walls_range


# --------------------------------------------------------------------------- shared pieces
@njit(cache=True, inline="always", error_model="numpy")
def half_kick(vx, vy, om, fx, fy, tq, a, b):
    """v + a F, omega + b T for one particle (a = dt/(2 m), b = dt/(2 I))."""
    return vx + a * fx, vy + a * fy, om + b * tq


@njit(cache=True, inline="always", error_model="numpy")
def drift(x, y, vx, vy, x0, dt, ax, ymid):
    """x + dt v for one particle, and its reference x0 for the displacement since the last
    rebuild: returns (x, y, x0).

    In a Lees-Edwards box (``ax`` = gamma_dot dt, else 0) the reference x0 is carried along
    by the mean shear flow gamma_dot (y - ymid), so the displacement is the one relative to
    the shear (``needs_rebuild`` adds what the shear does to a pair). With ymid = L_y/2, the
    flow of a cell with no net momentum (``periodic_cell``): a uniform drift of the disks
    against the reference would count as displacement and only cost rebuilds."""
    x = x + dt * vx
    y = y + dt * vy
    if ax != 0.0:
        x0 = x0 + ax * (y - ymid)
    return x, y, x0


@njit(cache=True, error_model="numpy")
def kick_range(P, geom, lo, hi, closing, opening, d2):
    """Velocity Verlet on the particles lo..hi-1 with the forces in P: the closing half kick
    of a step (``closing``), then the opening half kick and the drift of the next
    (``opening``), each particle's squared displacement since the last rebuild into d2.
    Returns the largest of these (``largest_displacement``)."""
    dt = geom[G_DT]
    dtf = 0.5 * dt
    ax = geom[G_LE_U] / geom[G_LY] * dt if geom[G_LE] != 0.0 else 0.0  # gamma_dot dt: the drift of x0
    ymid = 0.5 * geom[G_LY]
    x, y, vx, vy, om, x0, y0 = P[IX], P[IY], P[IVX], P[IVY], P[IOM], P[IX0], P[IY0]
    fx, fy, tq, m, inert = P[IFX], P[IFY], P[ITQ], P[IM], P[II]
    # no reduction in this loop, so that it vectorises (4x faster than with the max inside)
    for i in range(lo, hi):
        a = dtf / m[i]
        b = dtf / inert[i]
        u, w, o = vx[i], vy[i], om[i]
        if closing:
            u, w, o = half_kick(u, w, o, fx[i], fy[i], tq[i], a, b)
        if opening:
            u, w, o = half_kick(u, w, o, fx[i], fy[i], tq[i], a, b)
        vx[i] = u
        vy[i] = w
        om[i] = o
        if opening:
            xi, yi, xr = drift(x[i], y[i], u, w, x0[i], dt, ax, ymid)
            x[i] = xi
            y[i] = yi
            x0[i] = xr
            ddx = xi - xr
            ddy = yi - y0[i]
            d2[i] = ddx * ddx + ddy * ddy
    if not opening:
        return 0.0
    return largest_displacement(d2, lo, hi)


#: the bits of 1e300: a squared displacement at or above it (or inf, or NaN) stops the run
_BAD_BITS = np.uint64(0x7E37E43C8800759C)


@njit(cache=True, error_model="numpy")
def largest_displacement(d2, lo, hi):
    """The largest of d2[lo:hi], or inf where one is not finite or not below 1e300 (NaN fails
    every comparison): the caller stops the run.

    The squared displacements are sums of squares: +0 or above, or NaN. For those, the order of
    the bits read as unsigned integers is the order of the numbers, with +inf and every NaN
    (of either sign) above all finite ones; so an integer max, which vectorises, gives both."""
    bits = d2.view(np.uint64)
    top = np.uint64(0)
    for i in range(lo, hi):
        v = bits[i]
        top = v if v > top else top
    if top >= _BAD_BITS:
        return math.inf
    found = np.uint64(top)  # (one definition: numba will not take .view of a reassigned name)
    return found.view(np.float64)


@njit(cache=True, inline="always", error_model="numpy")
def advance_offset(geom):
    """Move the Lees-Edwards image offset on by one step (U_le dt), kept in [0, L)."""
    L = geom[G_L]
    off = geom[G_LE_OFF] + geom[G_LE_U] * geom[G_DT]
    if off >= L:
        off -= L
    elif off < 0.0:
        off += L
    geom[G_LE_OFF] = off


@njit(cache=True, inline="always", error_model="numpy")
def needs_rebuild(maxd2, geom, half_skin_sq):
    """Whether the list may miss a contact: some particle moved more than half the skin since
    the build (no pair then came closer than the skin allowed).

    In a Lees-Edwards box the displacements d are taken relative to the mean shear flow
    (``drift``), and the shear itself moves two disks apart along x by gamma_dot s_y dt, s_y
    their y separation. A pair not listed at the build was at least r_i + r_j + skin apart; it
    can touch only with |s_y| within r_c + skin (r_c the cell size, the largest cutoff; any more
    and the y motion, at most the skin, cannot close it), so in a time t the shear closes it by
    at most gamma_dot (r_c + skin) t, which is (r_c + skin)/L_y times the offset change (the
    images across y move with the offset, which makes up the same shear for them): rebuild
    when 2 max|d| + (r_c + skin) |offset change| / L_y > skin."""
    if geom[G_LE] == 0.0:
        return maxd2 > half_skin_sq
    L = geom[G_L]
    d = geom[G_LE_OFF] - geom[G_LE_OFF0]
    d -= L * math.floor(d / L + 0.5)
    skin = geom[G_SKIN]
    half = 0.5 * (skin - (geom[G_CELL] + skin) * abs(d) / geom[G_LY])
    return half <= 0.0 or maxd2 > half * half


@njit(cache=True, error_model="numpy")
def relist(P, pid, nb_start, nb_j, H, geom, maxd2, acc):
    """After a drift with largest squared displacement ``maxd2``: move the Lees-Edwards offset
    on, and rebuild the list if it is due (``needs_rebuild``; counted in ``acc``). Returns the
    state (new arrays after a rebuild) and whether it was rebuilt."""
    if geom[G_LE] != 0.0:
        advance_offset(geom)
    due = needs_rebuild(maxd2, geom, (0.5 * geom[G_SKIN]) ** 2)
    if due:
        P, pid, nb_start, nb_j, H = rebuild(P, pid, nb_start, nb_j, H, geom)
        acc[A_REBUILDS] += 1.0
    return P, pid, nb_start, nb_j, H, due


# --------------------------------------------------------------------------- the pair loop
#: the ``acc`` entries of the pair loop's sums (and of the rows 0..5 of its per-row record)
VIRIAL_TARGETS = (A_WXX, A_WXY, A_WYX, A_WYY, A_CONTACTS, A_SLIDING)


@njit(cache=True, error_model="numpy")
def pair_rows(P, nb_start, nb_j, H, geom, law, update, lo, hi, PF, acc):
    """The pair loop, over the rows lo..hi-1 of the list: every listed pair's contact (the law of
    ``contact_kernels.pair_force``, with m_eff computed once per mass met in a row) and history,
    and the contact virial, counts and largest overlap. Out of contact a pair's history is forgotten (LAMMPS zeroes it likewise).

    Where the forces go is the mode, fixed at compile time by the type of ``PF`` (numba prunes
    the other branches, so each mode compiles to its own loop):

    * ``PF`` None (the serial kernel): each pair's force and torque are added to both of its
      particles in P[IFX], P[IFY], P[ITQ] (row i's sum once at the end of the row);
    * ``PF`` an array (3, M) (the threaded kernel's first pass): each pair's force and tor3 are
      stored in its slot of ``PF`` (zero out of contact); P's forces are not touched, so ranges
      of rows run in any order and on any thread.

    Either way the range's virial, counts and largest overlap go into ``acc`` (the threaded
    kernel gives each range an ``acc`` of its own).
    """
    L, Ly, periodic_y, le, off, ule = box_of(geom)
    dt = geom[G_DT]
    kn, kt, gamman, gammat, xmu = law[0], law[1], law[2], law[3], law[4]
    x, y, vx, vy, om, rad, mass = P[IX], P[IY], P[IVX], P[IVY], P[IOM], P[IR], P[IM]
    fx, fy, tq = P[IFX], P[IFY], P[ITQ]
    maxovl = acc[A_MAXOVL]
    wxx = wxy = wyx = wyy = ncont = nslid = 0.0
    for i in range(lo, hi):
        xi, yi, vxi, vyi, omi, ri, mi = x[i], y[i], vx[i], vy[i], om[i], rad[i], mass[i]
        fxi = fyi = tqi = 0.0
        mlast = math.nan
        meff = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx, dy, dvx = sheared_image(xi - x[j], yi - y[j], L, Ly, periodic_y, le, off, ule)
            rsq = dx * dx + dy * dy
            radsum = ri + rad[j]
            if rsq >= radsum * radsum:
                H[0, k] = 0.0
                H[1, k] = 0.0
                if PF is not None:
                    PF[0, k] = 0.0
                    PF[1, k] = 0.0
                    PF[2, k] = 0.0
                continue
            # the largest overlap (r_i + r_j - r)/(r_i + r_j); the division only where the
            # overlap may be a new largest (the margin 1e-12 is far above the roundings)
            gap = radsum - math.sqrt(rsq)
            if not (gap <= maxovl * radsum * (1.0 - 1e-12) and maxovl > 1e-200):
                ovl = gap / radsum
                if ovl > maxovl:
                    maxovl = ovl
            mj = mass[j]
            if mj != mlast:  # m_eff of the pair, as pair_force has it; one division per mass met
                meff = mi * mj / (mi + mj)
                mlast = mj
            fpx, fpy, tor3, s1, s2, slid = contact_force(
                dx, dy, rsq, radsum, ri * omi + rad[j] * om[j], meff, vxi - vx[j] + dvx, vyi - vy[j],
                H[0, k], H[1, k], kn, kt, gamman, gammat, xmu, dt, update)
            H[0, k] = s1
            H[1, k] = s2
            wxx += dx * fpx
            wxy += dx * fpy
            wyx += dy * fpx
            wyy += dy * fpy
            ncont += 1.0
            nslid += slid
            if PF is None:
                fxi += fpx
                fyi += fpy
                tqi -= ri * tor3
                fx[j] -= fpx
                fy[j] -= fpy
                tq[j] -= rad[j] * tor3
            else:
                PF[0, k] = fpx
                PF[1, k] = fpy
                PF[2, k] = tor3
        if PF is None:
            fx[i] += fxi
            fy[i] += fyi
            tq[i] += tqi
    acc[A_MAXOVL] = maxovl
    add_sums(acc, VIRIAL_TARGETS, (wxx, wxy, wyx, wyy, ncont, nslid))


# --------------------------------------------------------------------------- serial
@njit(cache=True, error_model="numpy")
def compute_forces(P, nb_start, nb_j, H, geom, law, update, acc, prof=None):
    """Contact, wall and gravity forces and torques into P[IFX], P[IFY], P[ITQ].

    ``update`` False evaluates without advancing the tangential history (LAMMPS's setup
    call). Wall forces (on the walls, i.e. minus those on the particles), the contact virial
    and the contact counts are added to ``acc``. ``prof``: an int64 array of
    ``clock.PROF_FIELDS`` slots that gets the cycles of the pair loop and of the walls.
    """
    t = mark(prof)
    N = P.shape[1]
    fx, fy, tq, mass = P[IFX], P[IFY], P[ITQ], P[IM]
    gx = geom[G_GX]
    gy = geom[G_GY]
    for i in range(N):
        fx[i] = mass[i] * gx
        fy[i] = mass[i] * gy
        tq[i] = 0.0
    pair_rows(P, nb_start, nb_j, H, geom, law, update, 0, N, None, acc)
    t = lap(prof, P_PAIRS, t)
    walls_range(P, geom, law, update, 0, N, acc)
    lap(prof, P_WALLS, t)


@njit(cache=True, error_model="numpy")
def run_steps(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc, prof=None):
    """Advance ``nsteps`` velocity-Verlet steps, rebuilding the neighbour list when needed;
    with ``prof`` (``clock.PROF_FIELDS`` int64 slots) the cycles spent in each loop are added.

    Returns
    -------
    P, pid, nb_start, nb_j, H : the state after the steps (arrays may be new after a rebuild).
    ok : bool
        False if a non-finite position or velocity appeared (the run stops at that step).
    """
    N = P.shape[1]
    ok = True
    if nsteps <= 0:
        return P, pid, nb_start, nb_j, H, ok
    d2 = np.empty(N)
    t = mark(prof)
    maxd = kick_range(P, geom, 0, N, False, True, d2)
    t = lap(prof, P_KICK, t)
    for step in range(nsteps):
        ok = maxd <= 1e300   # False for inf and NaN too: the run stops at this step
        if not ok:
            break
        P, pid, nb_start, nb_j, H, rebuilt = relist(P, pid, nb_start, nb_j, H, geom, maxd, acc)
        t = lap(prof, P_REBUILD, t)
        compute_forces(P, nb_start, nb_j, H, geom, law, True, acc, prof)
        t = mark(prof)
        # the closing half kick of this step and the opening kick + drift of the next share one
        # pass over the particles (same operations in the same order as two passes: same bits)
        maxd = kick_range(P, geom, 0, N, True, step < nsteps - 1, d2)
        acc[A_STEPS] += 1.0
        t = lap(prof, P_KICK, t)
    return P, pid, nb_start, nb_j, H, ok


@njit(cache=True, error_model="numpy")
def potential_energy(P, nb_start, nb_j, H, geom, law):
    """Elastic energy stored in the normal and tangential springs [J] (0.5 k delta^2 + 0.5 k_t s^2)."""
    L, Ly, periodic_y, le, off, ule = box_of(geom)
    e = 0.0
    for i in range(P.shape[1]):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx, dy, dvx = sheared_image(P[IX, i] - P[IX, j], P[IY, i] - P[IY, j], L, Ly, periodic_y, le, off, ule)
            d = P[IR, i] + P[IR, j] - math.sqrt(dx * dx + dy * dy)
            if d > 0.0:
                e += 0.5 * law[0] * d * d + 0.5 * law[1] * (H[0, k] ** 2 + H[1, k] ** 2)
        if geom[G_WALLS] == WALLS_FLAT:
            dlo = P[IR, i] - P[IY, i]
            if dlo > 0.0:
                e += 0.5 * law[5] * dlo * dlo + 0.5 * law[6] * P[IWLO, i] ** 2
            dhi = P[IR, i] - (geom[G_LY] - P[IY, i])
            if dhi > 0.0:
                e += 0.5 * law[5] * dhi * dhi + 0.5 * law[6] * P[IWHI, i] ** 2
    if geom[G_WALLS] == WALLS_BIN:
        e += bin_wall_energy(P, geom, law)
    return e
