"""Boundaries of the DEM engine: how the box turns a pair's coordinates into a displacement, and
what the box's walls do to a particle (docs/numerics.md#dem).

Two functions make a boundary, and the neighbour list, the contact loops and both integrators
call only these:

* ``minimum_image(dx, dy, L, Ly, periodic_y)``: the displacement x_i - x_j of the nearest image
  (periodic in x, and in y where ``periodic_y``);
* ``flat_walls(P, i, geom, law, update)``: the forces of the walls y = 0 and y = Ly, which move
  in x at U_lo and U_hi and have infinite mass, on particle i (when the geometry has walls).

Which boundary a box has is data: flags in the geometry array (``G_PERY``, ``G_WALLS``), so one
cached compilation serves every box. A new boundary (a sheared periodic cell, walls with an
orifice, inflow and outflow) is a new pair of functions here, selected by a new flag. Numba
cannot cache kernels that take functions as arguments, or closures over them (measured: every
process recompiles), so the selection stays a branch on data.
"""
from __future__ import annotations

from numba import njit

from granflow.dem.contact_kernels import wall_contact
from granflow.dem.layout import G_DT, G_LY, G_UHI, G_ULO, IR, IWHI, IWLO, IY


@njit(cache=True, inline="always")
def minimum_image(dx, dy, L, Ly, periodic_y):
    """The nearest image of a displacement (dx, dy) = x_i - x_j in a box of L x Ly [m]."""
    if dx > 0.5 * L:
        dx -= L
    elif dx < -0.5 * L:
        dx += L
    if periodic_y:
        if dy > 0.5 * Ly:
            dy -= Ly
        elif dy < -0.5 * Ly:
            dy += Ly
    return dx, dy


@njit(cache=True, inline="always")
def flat_walls(P, i, geom, law, update):
    """Forces of the lower and upper wall on particle i.

    Returns ``touch_lo, fx_lo, fy_lo, tq_lo, touch_hi, fx_hi, fy_hi, tq_hi``: each wall's force
    and torque on the particle, and whether it touches (a wall that does not touch forgets the
    particle's wall history, as LAMMPS's ``fix wall/gran`` does).
    """
    Ly = geom[G_LY]
    dt = geom[G_DT]
    y = P[IY, i]
    r = P[IR, i]
    kn, kt, gamman, gammat, xmu = law[5], law[6], law[7], law[8], law[9]
    dlo = y
    dhi = y - Ly
    touch_lo = dlo <= r
    if touch_lo:
        a_lo, b_lo, c_lo = wall_contact(P, i, dlo, geom[G_ULO], kn, kt, gamman, gammat, xmu, dt, update, IWLO)
    else:
        P[IWLO, i] = 0.0
        a_lo, b_lo, c_lo = 0.0, 0.0, 0.0
    touch_hi = -dhi <= r
    if touch_hi:
        a_hi, b_hi, c_hi = wall_contact(P, i, dhi, geom[G_UHI], kn, kt, gamman, gammat, xmu, dt, update, IWHI)
    else:
        P[IWHI, i] = 0.0
        a_hi, b_hi, c_hi = 0.0, 0.0, 0.0
    return touch_lo, a_lo, b_lo, c_lo, touch_hi, a_hi, b_hi, c_hi
