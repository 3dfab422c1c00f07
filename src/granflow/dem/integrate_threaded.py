"""The DEM engine's step on numba threads: ``run_steps_threaded``, ``integrate.run_steps`` in two
race-free parallel passes per step (docs/numerics.md#dem).

The serial kernel adds each pair's force to both of its particles, which threads cannot do
without races. Here the rows of the list are cut into one range per thread, and (1) each
range runs ``integrate.pair_rows`` in its per-pair mode (each pair's force and history into
per-pair arrays); (2) each range of particles sums the pairs of its own rows and of its
transposed rows in a fixed order, then runs the same wall loop (``walls.walls_range``) and the
same kick and drift (``integrate.kick_range``) as the serial kernel. The sums therefore do not
depend on the number of threads or on where the ranges are cut: results are the same for any
thread count (they differ from the serial kernel's only by the order of floating-point
additions). Rebuilds, the skin test and the sums into the accumulators stay serial.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from granflow.dem.clock import P_KICK, P_OTHER, P_PAIRS, P_REBUILD, lap, mark
from granflow.dem.layout import A_MAXOVL, A_STEPS, G_GX, G_GY, G_WALLS, IFX, IFY, IM, IR, ITQ, WALLS_BIN
from granflow.dem.integrate import VIRIAL_TARGETS, kick_range, pair_rows, relist
from granflow.dem.walls import NW, wall_targets, walls_range


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def row_chunks(nb_start, n):
    """``n`` contiguous ranges of rows with about the same number of listed pairs each (their
    n + 1 boundaries); where the ranges are cut changes no result."""
    N = nb_start.size - 1
    M = nb_start[N]
    out = np.empty(n + 1, np.int64)
    out[0] = 0
    i = 0
    for c in range(1, n):
        target = (M * c) // n
        while i < N and nb_start[i] < target:
            i += 1
        out[c] = i
    out[n] = N
    return out


@njit(cache=True, error_model="numpy")
def gather_range(P, nb_start, tr_start, tr_k, PF, geom, lo, hi):
    """Each particle's force and torque (lo..hi-1) from gravity and its pairs: its own row, then
    its transposed row (a fixed order), into P[IFX], P[IFY], P[ITQ]."""
    fx, fy, tq, rad, m = P[IFX], P[IFY], P[ITQ], P[IR], P[IM]
    gx = geom[G_GX]
    gy = geom[G_GY]
    for i in range(lo, hi):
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
        fx[i] = a
        fy[i] = b
        tq[i] = -rad[i] * t


@njit(cache=True, error_model="numpy")
def sum_records(acc, RW, W, wtargets, nw):
    """The step's records into ``acc``, each sum in particle order (so the same for any thread
    count): the largest overlap of RW[6], the rows' virial and counts RW[0:6]
    (``VIRIAL_TARGETS``, with the walls' virial W[5:7]) and the first ``nw`` (at most 5) rows of
    the walls' W (``wtargets``). One pass over the particles with every sum a scalar of its own:
    the chains of dependent additions overlap (row by row, the same sums cost about 20 us a step
    more on 1528 disks; kept in a small array, each addition waits on a store and a load)."""
    mo = acc[A_MAXOVL]
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    w0 = w1 = w2 = w3 = w4 = 0.0
    for i in range(RW.shape[1]):
        if RW[6, i] > mo:
            mo = RW[6, i]
        s0 += RW[0, i]
        s1 += RW[1, i]
        s2 += RW[2, i] + W[5, i]   # the walls' virial joins the row's (W is zero without walls)
        s3 += RW[3, i] + W[6, i]
        s4 += RW[4, i]
        s5 += RW[5, i]
        w0 += W[0, i]   # rows beyond the walls' nw are zero and are not added to acc below
        w1 += W[1, i]
        w2 += W[2, i]
        w3 += W[3, i]
        w4 += W[4, i]
    acc[A_MAXOVL] = mo
    s = (s0, s1, s2, s3, s4, s5)
    for r in range(6):
        acc[VIRIAL_TARGETS[r]] += s[r]
    sw = (w0, w1, w2, w3, w4)
    for r in range(min(nw, 5)):
        acc[wtargets[r]] += sw[r]


@njit(cache=True, parallel=True, error_model="numpy")
def _pairs_threaded(P, nb_start, nb_j, H, PF, RW, geom, law, chunks, acc):
    """Pass 1: ``pair_rows`` in its per-pair mode, one range of rows per task: each pair's force
    and tor3 into PF, each row's virial, counts and largest overlap into RW (``acc`` untouched)."""
    for c in prange(chunks.size - 1):
        pair_rows(P, nb_start, nb_j, H, geom, law, True, chunks[c], chunks[c + 1], PF, RW, acc)


@njit(cache=True, parallel=True, error_model="numpy")
def _particles_threaded(P, nb_start, tr_start, tr_k, PF, RW, W, d2, dmax, geom, law, chunks, acc, closing, opening):
    """Pass 2, one range of particles per task: gather the pair forces (with gravity), add the
    walls (what they take, and their virial, into W; ``sum_records`` adds them up), then the
    closing half kick and, if ``opening``, the next step's opening kick and drift (the range's
    largest squared displacement into dmax[c]). Without ``closing`` (the batch's first opening kick)
    only the kick and drift."""
    for c in prange(chunks.size - 1):
        lo = chunks[c]
        hi = chunks[c + 1]
        if closing:
            gather_range(P, nb_start, tr_start, tr_k, PF, geom, lo, hi)
            walls_range(P, geom, law, True, lo, hi, W, acc)
        dmax[c] = kick_range(P, geom, lo, hi, closing, opening, d2)


@njit(cache=True, error_model="numpy")
def run_steps_threaded(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc, nthreads, prof=None):
    """``run_steps`` on numba threads: two parallel passes per step, the rows and particles cut
    into ``nthreads`` ranges (pairs; then per particle gather, walls, kicks and drift);
    rebuilds, the skin check and the sums stay serial. ``prof``: as ``run_steps``'s, with the
    second pass (gather, walls, kicks, drift) under "integration"."""
    N = P.shape[1]
    ok = True
    if nsteps <= 0:
        return P, pid, nb_start, nb_j, H, ok
    tr_start, tr_k = transpose_list(nb_start, nb_j, N)
    PF = np.empty((3, nb_j.size))
    chunks = row_chunks(nb_start, nthreads)
    RW = np.zeros((7, N))
    W = np.zeros((NW, N))
    d2 = np.empty(N)
    dmax = np.zeros(chunks.size - 1)
    walls = geom[G_WALLS] != 0.0
    nwf = 5 if geom[G_WALLS] == WALLS_BIN else 4
    t = mark(prof)
    _particles_threaded(P, nb_start, tr_start, tr_k, PF, RW, W, d2, dmax, geom, law, chunks, acc, False, True)
    maxd = dmax.max()
    t = lap(prof, P_KICK, t)
    for step in range(nsteps):
        if not (maxd <= 1e300):
            ok = False
            break
        P, pid, nb_start, nb_j, H, rebuilt = relist(P, pid, nb_start, nb_j, H, geom, maxd, acc)
        if rebuilt:
            tr_start, tr_k = transpose_list(nb_start, nb_j, N)
            PF = np.empty((3, nb_j.size))
            chunks = row_chunks(nb_start, nthreads)
        t = lap(prof, P_REBUILD, t)
        _pairs_threaded(P, nb_start, nb_j, H, PF, RW, geom, law, chunks, acc)
        t = lap(prof, P_PAIRS, t)
        opening = step < nsteps - 1
        _particles_threaded(P, nb_start, tr_start, tr_k, PF, RW, W, d2, dmax, geom, law, chunks, acc, True, opening)
        t = lap(prof, P_KICK, t)
        # serial sums in a fixed order: the diagnostics do not depend on the thread count
        sum_records(acc, RW, W, wall_targets(geom), nwf if walls else 0)
        if opening:
            maxd = dmax.max()
        acc[A_STEPS] += 1.0
        t = lap(prof, P_OTHER, t)
    return P, pid, nb_start, nb_j, H, ok
