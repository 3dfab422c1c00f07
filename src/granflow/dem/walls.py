"""The box's walls on the disks, one loop for both step kernels (docs/numerics.md#dem).

Two kinds, chosen by the geometry flag ``G_WALLS``: the flat walls y = 0 and y = L_y moving
along x (``WALLS_FLAT``: the shear cell; the law of ``contact_kernels.wall_contact``) and the
bin's plate, orifice edges and side walls (``WALLS_BIN``: ``bin_walls.bin_wall_particle``).

``walls_range`` adds the walls' forces to the particles lo..hi-1 and sums what the walls take
(their forces, and their part of the contact virial) into ``acc``: the serial kernel's
accumulators, or the threaded kernel's own record of the range. The per-particle functions take
and return scalars only: an array handed to an inlined function costs its reference counting at
every call, which for the walls was ten times their work.
"""
from __future__ import annotations

from numba import njit

from granflow.dem.bin_walls import bin_wall_particle, wall_params
from granflow.dem.contact_kernels import wall_contact
from granflow.dem.records import add_sums
from granflow.dem.layout import (A_BIN_FX_LEFT, A_BIN_FX_PLATE, A_BIN_FX_RIGHT, A_BIN_FY_PLATE, A_BIN_FY_SIDES,
                                 A_FX_HI, A_FX_LO, A_FY_HI, A_FY_LO, A_WYX, A_WYY, G_DT, G_LY, G_UHI, G_ULO,
                                 G_WALLS, IBP1, IBP2, IBSL, IBSR, IFX, IFY, IM, IOM, IR, ITQ, IVX, IVY, IWHI,
                                 IWLO, IY, IX, WALLS_BIN, WALLS_FLAT)

__all__ = ["flat_wall", "walls_range", "wall_targets"]


@njit(cache=True, inline="always", error_model="numpy")
def flat_wall(d, side, u, rad, vx, vy, om, m, h, a, b, c, wl, dt, update):
    """One flat wall y = y_w on a disk, d = y_i - y_w, ``side`` +1 for the lower wall and -1 for
    the upper (the disk touches where side d <= r_i); the wall moves at u along x; h its
    history on the disk; wl the law's wall entries (k_n, k_t, gamma_n, gamma_t, mu).

    Returns the disk's force and torque so far (a, b, c) with the wall's added, the new history,
    the wall's force (minus that on the disk) and its virial (yx, yy): zero out of contact,
    where the history is forgotten. A wall contact's branch vector runs from the wall (the foot
    of the contact) to the centre, (0, d), so only the yx and yy parts of the virial get it."""
    if side * d <= rad:
        wa, wb, wc, h = wall_contact(d, u, rad, vx, vy, om, m, h, wl[0], wl[1], wl[2], wl[3], wl[4], dt, update)
        return a + wa, b + wb, c + wc, h, -wa, -wb, d * wa, d * wb
    return a, b, c, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def wall_targets(geom):
    """The ``acc`` entries of the force rows of a wall record, for this box's kind of walls."""
    if geom[G_WALLS] == WALLS_BIN:
        return (A_BIN_FX_PLATE, A_BIN_FY_PLATE, A_BIN_FX_LEFT, A_BIN_FX_RIGHT, A_BIN_FY_SIDES)
    return (A_FX_LO, A_FY_LO, A_FX_HI, A_FY_HI, A_FX_LO)


@njit(cache=True, inline="always", error_model="numpy")
def far_from_walls(kind, x, y, rad, Ly, bw):
    """Whether a disk touches none of the walls, by the same tests the contact functions make
    (for the plate its height alone: the distance to the plate's nearest point is no smaller)."""
    if kind == WALLS_FLAT:
        return not (y <= rad) and not (-(y - Ly) <= rad)
    dy = y - bw[0]
    if not (dy * dy >= rad * rad):
        return False
    if bw[4] == 0.0:
        return True
    dx = x - bw[3]
    return x * x >= rad * rad and dx * dx >= rad * rad


@njit(cache=True, error_model="numpy")
def walls_range(P, geom, law, update, lo, hi, acc):
    """The walls' forces and torques added to P[IFX], P[IFY], P[ITQ] of the particles lo..hi-1,
    their histories advanced; what the walls take summed into ``acc`` (module doc). Nothing for a box without walls."""
    kind = geom[G_WALLS]
    if kind != WALLS_FLAT and kind != WALLS_BIN:
        return
    Ly = geom[G_LY]
    dt = geom[G_DT]
    ulo = geom[G_ULO]
    uhi = geom[G_UHI]
    wl = (law[5], law[6], law[7], law[8], law[9])
    bw = wall_params(geom, law)
    x, y, vx, vy, om, rad, m = P[IX], P[IY], P[IVX], P[IVY], P[IOM], P[IR], P[IM]
    fx, fy, tq = P[IFX], P[IFY], P[ITQ]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = 0.0
    for i in range(lo, hi):
        w0 = w1 = w2 = w3 = w4 = v1 = v2 = v3 = v4 = 0.0
        if far_from_walls(kind, x[i], y[i], rad[i], Ly, bw):
            # the common case: no force, the histories forgotten (and nothing added to the
            # sums: each add waits for the one before)
            if kind == WALLS_FLAT:
                P[IWLO, i] = 0.0
                P[IWHI, i] = 0.0
            else:
                # (the bin's contact functions add their zeros: -0.0 + 0.0 is +0.0, kept so)
                fx[i] += 0.0
                fy[i] += 0.0
                tq[i] += 0.0
                P[IBP1, i] = 0.0
                P[IBP2, i] = 0.0
                if bw[4] != 0.0:
                    P[IBSL, i] = 0.0
                    P[IBSR, i] = 0.0
            continue
        if kind == WALLS_FLAT:
            a, b, c, h, w0, w1, v1, v2 = flat_wall(y[i], 1.0, ulo, rad[i], vx[i], vy[i], om[i], m[i],
                                                   P[IWLO, i], fx[i], fy[i], tq[i], wl, dt, update)
            P[IWLO, i] = h
            a, b, c, h, w2, w3, v3, v4 = flat_wall(y[i] - Ly, -1.0, uhi, rad[i], vx[i], vy[i], om[i], m[i],
                                                   P[IWHI, i], a, b, c, wl, dt, update)
            P[IWHI, i] = h
            fx[i] = a
            fy[i] = b
            tq[i] = c
        else:
            wa, wb, wc, q1, q2, q3, q4, w0, w1, w2, w3, w4 = bin_wall_particle(
                x[i], y[i], vx[i], vy[i], om[i], rad[i], m[i], P[IBP1, i], P[IBP2, i], P[IBSL, i], P[IBSR, i],
                bw, update)
            P[IBP1, i] = q1
            P[IBP2, i] = q2
            P[IBSL, i] = q3
            P[IBSR, i] = q4
            fx[i] += wa
            fy[i] += wb
            tq[i] += wc
        s0 += w0
        s1 += w1
        s2 += w2
        s3 += w3
        s4 += w4
        s5 += v1
        s5 += v3
        s6 += v2
        s6 += v4
    if kind == WALLS_BIN:
        add_sums(acc, wall_targets(geom), (s0, s1, s2, s3, s4))
    else:
        add_sums(acc, (A_FX_LO, A_FY_LO, A_FX_HI, A_FY_HI, A_WYX, A_WYY), (s0, s1, s2, s3, s5, s6))
