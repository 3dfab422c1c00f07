"""An independent bookkeeping of the DEM contact history, for checking the engine step by step.

The engine re-sorts its particles at every neighbour rebuild and carries the tangential history
from the old list to the new one through the permutation (with a sign flip where a pair changes
orientation). This module keeps the same quantities another way: every pair of particles is
examined at every step by the O(N^2) double loop over *original* particle ids, which never
re-sort, and the history lives in a dense (N, N) table indexed by (lower id, higher id),
oriented from the lower id to the higher one; the wall histories are indexed by id too. The
contact law is written out again here from LAMMPS's ``pair gran/hooke/history`` and ``fix
wall/gran hooke/history`` sources (``PairGranHookeHistory::compute``,
``FixWallGran::hooke_history``), not imported from the engine.

``check_run`` drives a ``DEMSystem`` one step at a time (``run(1)`` is bit-identical to one
step of ``run(n)``: same kernel), feeds the reference the very positions and half-step
velocities the engine's force call saw, and compares after every step:

- the set of overlapping pairs (brute force) with the engine's neighbour list: none missing;
- every overlapping pair's tangential history, oriented by id, with the reference table;
- both wall histories of every particle;
- every particle's force and torque with the reference sums.

Run as a script for the long check on the paper's shear cell (minutes)::

    python -m tests.verification.dem_bookkeeping --steps 20000 --inertia disk
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from granflow.dem import engine as E


@njit(cache=True)
def reference_step(x, y, vx, vy, om, rad, mass, S, SW, L, Ly, walls, ulo, uhi, law, dt,
                   fx, fy, tq, contact):
    """One force evaluation over all pairs by id, updating the history tables in place.

    x, y: positions at the force call; vx, vy, om: the half-step velocities; S (2, N, N) pair
    history for id a < b, oriented from a to b (the displacement of a relative to b); SW (2, N)
    lower and upper wall history. fx, fy, tq: out; contact (N, N) bool out (a < b overlapping).
    """
    N = x.size
    nslide = 0
    ncontact = 0
    kn, kt, gn, gt, xmu = law[0], law[1], law[2], law[3], law[4]
    for a in range(N):
        fx[a] = 0.0
        fy[a] = 0.0
        tq[a] = 0.0
    for a in range(N):
        for b in range(a + 1, N):
            delx = x[a] - x[b]
            delx -= L * math.floor(delx / L + 0.5)
            dely = y[a] - y[b]
            rsq = delx * delx + dely * dely
            radsum = rad[a] + rad[b]
            if rsq >= radsum * radsum:
                contact[a, b] = False
                S[0, a, b] = 0.0
                S[1, a, b] = 0.0
                continue
            contact[a, b] = True
            ncontact += 1
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = 1.0 / rsq
            vr1 = vx[a] - vx[b]
            vr2 = vy[a] - vy[b]
            vnnr = vr1 * delx + vr2 * dely
            vt1 = vr1 - delx * vnnr * rsqinv
            vt2 = vr2 - dely * vnnr * rsqinv
            wr3 = (rad[a] * om[a] + rad[b] * om[b]) * rinv
            meff = mass[a] * mass[b] / (mass[a] + mass[b])
            ccel = kn * (radsum - r) * rinv - meff * gn * vnnr * rsqinv
            vtr1 = vt1 + dely * wr3  # vt1 - (delz wr2 - dely wr3), delz = 0
            vtr2 = vt2 - delx * wr3  # vt2 - (delx wr3 - delz wr1)
            s1 = S[0, a, b] + vtr1 * dt
            s2 = S[1, a, b] + vtr2 * dt
            shrmag = math.sqrt(s1 * s1 + s2 * s2)
            rsht = (s1 * delx + s2 * dely) * rsqinv
            s1 -= rsht * delx
            s2 -= rsht * dely
            fs1 = -(kt * s1 + meff * gt * vtr1)
            fs2 = -(kt * s2 + meff * gt * vtr2)
            fs = math.sqrt(fs1 * fs1 + fs2 * fs2)
            fn = xmu * abs(ccel * r)
            if fs > fn:
                nslide += 1
                if shrmag != 0.0:
                    s1 = (fn / fs) * (s1 + meff * gt * vtr1 / kt) - meff * gt * vtr1 / kt
                    s2 = (fn / fs) * (s2 + meff * gt * vtr2 / kt) - meff * gt * vtr2 / kt
                    fs1 *= fn / fs
                    fs2 *= fn / fs
                else:
                    fs1 = 0.0
                    fs2 = 0.0
            S[0, a, b] = s1
            S[1, a, b] = s2
            ffx = delx * ccel + fs1
            ffy = dely * ccel + fs2
            tor3 = rinv * (delx * fs2 - dely * fs1)
            fx[a] += ffx
            fy[a] += ffy
            tq[a] -= rad[a] * tor3
            fx[b] -= ffx
            fy[b] -= ffy
            tq[b] -= rad[b] * tor3
    if not walls:
        return nslide, ncontact
    knw, ktw, gnw, gtw, muw = law[5], law[6], law[7], law[8], law[9]
    for a in range(N):
        for side in range(2):
            if side == 0:
                dy = y[a]          # particle minus wall (y = 0)
                uw = ulo
            else:
                dy = y[a] - Ly     # particle minus wall (y = Ly)
                uw = uhi
            rsq = dy * dy
            if rsq > rad[a] * rad[a]:
                SW[side, a] = 0.0
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = 1.0 / rsq
            vr1 = vx[a] - uw
            vr2 = vy[a]
            vnnr = vr2 * dy
            vt1 = vr1
            wr3 = rad[a] * om[a] * rinv
            meff = mass[a]
            ccel = knw * (rad[a] - r) * rinv - meff * gnw * vnnr * rsqinv
            vtr1 = vt1 + dy * wr3
            s1 = SW[side, a] + vtr1 * dt
            shrmag = abs(s1)
            fs1 = -(ktw * s1 + meff * gtw * vtr1)
            fs = abs(fs1)
            fn = muw * abs(ccel * r)
            if fs > fn:
                nslide += 1
                if shrmag != 0.0:
                    s1 = (fn / fs) * (s1 + meff * gtw * vtr1 / ktw) - meff * gtw * vtr1 / ktw
                    fs1 *= fn / fs
                else:
                    fs1 = 0.0
            SW[side, a] = s1
            fx[a] += fs1
            fy[a] += dy * ccel
            tq[a] -= rad[a] * (-dy * fs1 * rinv)
    return nslide, ncontact


@njit(cache=True)
def engine_history_by_id(P, pid, nb_start, nb_j, H, N):
    """The engine's history as a dense (2, N, N) table oriented from lower id to higher id,
    and the (N, N) table of listed pairs (lower id, higher id)."""
    T = np.zeros((2, N, N))
    listed = np.zeros((N, N), np.bool_)
    for i in range(N):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            a = pid[i]
            b = pid[j]
            sign = 1.0
            if a > b:
                a, b = b, a
                sign = -1.0
            T[0, a, b] = sign * H[0, k]
            T[1, a, b] = sign * H[1, k]
            listed[a, b] = True
    return T, listed


@njit(cache=True)
def compare_pairs(pid, nb_start, nb_j, H, S, contact, n_contacts):
    """Walk the engine's list once (O(M)): returns (overlapping pairs missing from the list,
    listed pairs out of contact with a non-zero history, pairs listed twice, contacts whose
    list slot is oriented against the id order, largest |history difference|, largest
    |reference history| over the contacts)."""
    found = 0
    stale = 0
    twice = 0
    flipped = 0
    dmax = 0.0
    hmax = 0.0
    N = pid.size
    seen = np.zeros((N, N), np.bool_) if nb_j.size > 0 else np.zeros((1, 1), np.bool_)
    for i in range(N):
        for k in range(nb_start[i], nb_start[i + 1]):
            a = pid[i]
            b = pid[nb_j[k]]
            sign = 1.0
            if a > b:
                a, b = b, a
                sign = -1.0
            if seen[a, b]:
                twice += 1
            seen[a, b] = True
            if contact[a, b]:
                found += 1
                if sign < 0.0:
                    flipped += 1
                for c in range(2):
                    dmax = max(dmax, abs(sign * H[c, k] - S[c, a, b]))
                    hmax = max(hmax, abs(S[c, a, b]))
            elif H[0, k] != 0.0 or H[1, k] != 0.0:
                stale += 1
    return n_contacts - found, stale, twice, flipped, dmax, hmax


class Mismatch(AssertionError):
    pass


def check_run(system, steps, rel_tol=1e-7, corrupt_after_rebuild=False):
    """Step ``system`` ``steps`` times, comparing the engine with the reference after each step.

    Raises ``Mismatch`` at the first step where a contact is missing from the list, a history
    (pair or wall) differs, or a force or torque differs, by more than ``rel_tol`` relative to
    the typical size of that quantity. Returns a dict of counts (steps, rebuilds, pair contacts
    compared, contacts whose orientation in the engine's list is opposite to the id order,
    wall contacts, wall contacts that began again after a break, contacts at the Coulomb cap,
    largest relative differences).

    ``corrupt_after_rebuild`` flips the sign of the engine's history of the first pair in
    contact right after the first rebuild (to show that the check can fail).
    """
    s = system
    N = s.n
    geom = s._geom
    law = s._law
    L, Ly = geom[E.G_L], geom[E.G_LY]
    walls = geom[E.G_WALLS] != 0.0
    if geom[E.G_PERY] != 0.0:
        raise ValueError("the reference handles the walled shear-cell box (periodic x only)")
    dt = s.dt
    dtf = 0.5 * dt
    # reference tables start from the engine's present history (by id)
    S, _ = engine_history_by_id(s.P, s.pid, s.nb_start, s.nb_j, s.H, N)
    SW = np.zeros((2, N))
    SW[0, s.pid] = s.P[E.IWLO]
    SW[1, s.pid] = s.P[E.IWHI]
    fx = np.empty(N)
    fy = np.empty(N)
    tq = np.empty(N)
    contact = np.zeros((N, N), np.bool_)
    stats = {"steps": 0, "rebuilds": 0, "pair_contacts": 0, "flipped_orientation": 0,
             "wall_contacts": 0, "wall_recontacts": 0, "max_rel_hist": 0.0, "max_rel_force": 0.0,
             "sliding_contacts": 0}
    wall_was = np.zeros((2, N), bool)
    wall_ever = np.zeros((2, N), bool)
    corrupted = False
    for step in range(steps):
        P = s.P
        # the half-step velocities the force call will see (same operations as the kernel)
        a = dtf / P[E.IM]
        b = dtf / P[E.II]
        vxh = np.empty(N)
        vyh = np.empty(N)
        omh = np.empty(N)
        vxh[s.pid] = P[E.IVX] + a * P[E.IFX]
        vyh[s.pid] = P[E.IVY] + a * P[E.IFY]
        omh[s.pid] = P[E.IOM] + b * P[E.ITQ]
        rebuilds = s.acc[E.A_REBUILDS]
        s.run(1)
        rebuilt = s.acc[E.A_REBUILDS] > rebuilds
        stats["rebuilds"] += int(rebuilt)
        P = s.P
        if corrupt_after_rebuild and rebuilt and not corrupted:
            for k in range(s.nb_j.size):
                if s.H[0, k] != 0.0:
                    s.H[:, k] *= -1.0
                    corrupted = True
                    break
        x = np.empty(N)
        y = np.empty(N)
        x[s.pid] = P[E.IX]
        y[s.pid] = P[E.IY]
        rad = s.field("radius")
        mass = s.field("mass")
        nslide, ncont = reference_step(x, y, vxh, vyh, omh, rad, mass, S, SW, L, Ly, walls,
                                       geom[E.G_ULO], geom[E.G_UHI], law, dt, fx, fy, tq, contact)
        stats["sliding_contacts"] += nslide
        where = f"step {s.step_count} ({stats['rebuilds']} rebuilds so far{', one this step' if rebuilt else ''})"
        missing, stale, twice, flipped, dmax, hs = compare_pairs(s.pid, s.nb_start, s.nb_j, s.H, S,
                                                                 contact, ncont)
        stats["pair_contacts"] += ncont
        stats["flipped_orientation"] += flipped
        if twice:
            raise Mismatch(f"{where}: {twice} pairs listed twice")
        if missing or stale or (hs > 0.0 and dmax / hs > rel_tol):
            # describe the first difference with dense tables (slow, only on failure)
            T, listed = engine_history_by_id(P, s.pid, s.nb_start, s.nb_j, s.H, N)
            if missing:
                raise Mismatch(f"{where}: overlapping pairs (ids) missing from the list: "
                               f"{np.argwhere(contact & ~listed)[:5].tolist()}")
            if stale:
                bad = listed & ~contact & ((T[0] != 0.0) | (T[1] != 0.0))
                raise Mismatch(f"{where}: non-zero history kept for pairs out of contact: "
                               f"{np.argwhere(bad)[:5].tolist()}")
            ca, cb = np.nonzero(contact)
            k = np.argmax(np.max(np.abs(T[:, ca, cb] - S[:, ca, cb]), axis=0))
            raise Mismatch(f"{where}: pair history differs by {dmax / hs:.3g} (relative to the largest "
                           f"history {hs:.3g} m), ids {int(ca[k])}-{int(cb[k])}: engine "
                           f"{T[:, ca[k], cb[k]].tolist()}, reference {S[:, ca[k], cb[k]].tolist()}")
        if hs > 0.0:
            stats["max_rel_hist"] = max(stats["max_rel_hist"], dmax / hs)
        ew = np.zeros((2, N))
        ew[0, s.pid] = P[E.IWLO]
        ew[1, s.pid] = P[E.IWHI]
        touching = np.vstack([y <= rad, y - Ly >= -rad]) if walls else np.zeros((2, N), bool)
        stats["wall_contacts"] += int(np.count_nonzero(touching))
        stats["wall_recontacts"] += int(np.count_nonzero(touching & ~wall_was & wall_ever))
        wall_ever |= touching
        wall_was = touching
        ws = np.max(np.abs(SW)) if np.any(SW) else 0.0
        if ws > 0.0:
            dw = np.max(np.abs(ew - SW)) / ws
            stats["max_rel_hist"] = max(stats["max_rel_hist"], dw)
            if dw > rel_tol:
                raise Mismatch(f"{where}: wall history differs by {dw:.3g} relative")
        elif np.any(ew):
            raise Mismatch(f"{where}: the engine keeps a wall history where no particle touches")
        F = np.empty((3, N))
        F[0, s.pid] = P[E.IFX]
        F[1, s.pid] = P[E.IFY]
        F[2, s.pid] = P[E.ITQ]
        R = np.vstack([fx, fy, tq])
        for c, name in enumerate(("fx", "fy", "torque")):
            scale = np.max(np.abs(R[c]))
            if scale == 0.0:
                if np.any(F[c]):
                    raise Mismatch(f"{where}: engine {name} non-zero where the reference has none")
                continue
            df = np.max(np.abs(F[c] - R[c])) / scale
            stats["max_rel_force"] = max(stats["max_rel_force"], df)
            if df > rel_tol:
                i = int(np.argmax(np.abs(F[c] - R[c])))
                raise Mismatch(f"{where}: {name} of particle {i} differs by {df:.3g} relative "
                               f"(engine {F[c, i]!r}, reference {R[c, i]!r})")
        stats["steps"] += 1
    return stats


def _main(argv=None):
    import argparse
    import time
    from dataclasses import replace

    from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell
    from granflow.dem.system import DEMSystem

    ap = argparse.ArgumentParser(description="Step-by-step bookkeeping check of the DEM engine "
                                             "on the paper's shear cell (1528 disks)")
    ap.add_argument("--steps", type=int, default=20000, help="checked steps at the paper stiffness")
    ap.add_argument("--develop-strain", type=float, default=60.0,
                    help="strain units developed first at the quick stiffness (unchecked)")
    ap.add_argument("--inertia", default="disk", choices=("sphere", "disk"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--state", default=None,
                    help="start from this .npz of fields x, y, vx, vy, omega by id (e.g. the "
                         "developed state benchmarks/dem_equivalence.py caches) instead")
    args = ap.parse_args(argv)
    p = ShearCellParams(inertia=args.inertia)
    t0 = time.perf_counter()
    if args.state:
        with np.load(args.state) as f:
            s = {k: f[k] for k in ("x", "y", "vx", "vy", "omega")}
        field = s.__getitem__
        box = shear_cell(replace(p, eps_mean=0.01)).box
    else:
        q = quick_preset(p)
        sq = shear_cell(q)
        sq.run(int(args.develop_strain / q.strain_rate / q.dt))
        field = sq.field
        box = sq.box
    stiff = DEMSystem(field("x"), field("y"), field("vx"), field("vy"), field("omega"),
                      0.5 * p.d, p.mass, box, p.law, p.dt, p.skin_over_d * p.d, inertia=p.inertia)
    stiff.run(20000)  # let the overlaps relax to the stiff contacts (and the history build up)
    stiff.threads = args.threads
    print(f"developed in {time.perf_counter() - t0:.0f} s; checking {args.steps} steps", flush=True)
    t0 = time.perf_counter()
    st = check_run(stiff, args.steps)
    print(f"{time.perf_counter() - t0:.0f} s: all checks passed: {st}")


if __name__ == "__main__":
    _main()
