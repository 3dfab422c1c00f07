"""The DEM engine's step on numba threads: ``run_steps_threaded``, ``integrate.run_steps`` in two
race-free parallel passes per step (docs/numerics.md#dem).

The serial kernel adds each pair's force to both of its particles, which threads cannot do
without races. Here the rows of the list are cut into ``NBLOCKS`` blocks (about the same number
of listed pairs each; threads take whole blocks), and (1) each block runs
``integrate.pair_rows`` in its per-pair mode (each pair's force and history into per-pair
arrays); (2) each block of particles sums the pairs of its own rows and of its transposed rows
in a fixed order, then runs the same wall loop (``walls.walls_range``) and the same kick and
drift (``integrate.kick_range``) as the serial kernel. The diagnostics of each block (virial,
counts, largest overlap, what the walls take) go into the block's own accumulator row, added to
the run's in block order after the step. The blocks are cut from the list alone, never from the
thread count, and each particle's sum has a fixed order: results are the same for any thread
count (they differ from the serial kernel's only by the order of floating-point additions).
Rebuilds and the skin test stay serial.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from granflow.dem.clock import P_KICK, P_OTHER, P_PAIRS, P_REBUILD, lap, mark
from granflow.dem.layout import A_MAXOVL, A_STEPS, G_GX, G_GY, IFX, IFY, IM, IR, ITQ, NACC
from granflow.dem.integrate import kick_range, pair_rows, relist
from granflow.dem.walls import walls_range

#: the blocks of rows (and particles) of the threaded step: threads take whole blocks, so
#: results do not depend on the thread count up to NBLOCKS threads (more threads than blocks
#: idle); the blocks' accumulators are added in block order
NBLOCKS = 16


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
def add_blocks(acc, B):
    """The blocks' accumulators B (NBLOCKS, NACC) into ``acc``, in block order: the largest
    overlap as a maximum, every other entry as a sum (entries no block touched stay as they are)."""
    for e in range(B.shape[1]):
        if e == A_MAXOVL:
            mo = acc[e]
            for c in range(B.shape[0]):
                if B[c, e] > mo:
                    mo = B[c, e]
            acc[e] = mo
            continue
        s = 0.0
        touched = False
        for c in range(B.shape[0]):
            if B[c, e] != 0.0:
                s += B[c, e]
                touched = True
        if touched:
            acc[e] += s


@njit(cache=True, parallel=True, error_model="numpy")
def _pairs_threaded(P, nb_start, nb_j, H, PF, geom, law, chunks, B):
    """Pass 1: ``pair_rows`` in its per-pair mode, one block of rows per task: each pair's force
    and tor3 into PF, the block's virial, counts and largest overlap into its row of B (zeroed
    here: the step's first touch of it)."""
    for c in prange(chunks.size - 1):
        blk = B[c]
        blk[:] = 0.0
        pair_rows(P, nb_start, nb_j, H, geom, law, True, chunks[c], chunks[c + 1], PF, blk)


@njit(cache=True, parallel=True, error_model="numpy")
def _particles_threaded(P, nb_start, tr_start, tr_k, PF, d2, dmax, geom, law, chunks, B, closing, opening):
    """Pass 2, one block of particles per task: gather the pair forces (with gravity), add the
    walls (what they take into the block's row of B), then the closing half kick and, if
    ``opening``, the next step's opening kick and drift (the block's largest squared
    displacement into dmax[c]). Without ``closing`` (the batch's first opening kick) only the
    kick and drift."""
    for c in prange(chunks.size - 1):
        lo = chunks[c]
        hi = chunks[c + 1]
        if closing:
            gather_range(P, nb_start, tr_start, tr_k, PF, geom, lo, hi)
            walls_range(P, geom, law, True, lo, hi, B[c])
        dmax[c] = kick_range(P, geom, lo, hi, closing, opening, d2)


@njit(cache=True, error_model="numpy")
def run_steps_threaded(P, pid, nb_start, nb_j, H, geom, law, nsteps, acc, prof=None):
    """``run_steps`` on numba threads (as many as the caller set with ``numba.set_num_threads``;
    the blocks do not depend on it): two parallel passes per step
    (pairs; then per particle gather, walls, kicks and drift); rebuilds, the skin check and the
    blocks' sums stay serial. ``prof``: as ``run_steps``'s, with the second pass (gather,
    walls, kicks, drift) under "integration"."""
    N = P.shape[1]
    ok = True
    if nsteps <= 0:
        return P, pid, nb_start, nb_j, H, ok
    tr_start, tr_k = transpose_list(nb_start, nb_j, N)
    PF = np.empty((3, nb_j.size))
    chunks = row_chunks(nb_start, NBLOCKS)
    B = np.zeros((NBLOCKS, NACC))
    d2 = np.empty(N)
    dmax = np.zeros(NBLOCKS)
    t = mark(prof)
    _particles_threaded(P, nb_start, tr_start, tr_k, PF, d2, dmax, geom, law, chunks, B, False, True)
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
            chunks = row_chunks(nb_start, NBLOCKS)
        t = lap(prof, P_REBUILD, t)
        _pairs_threaded(P, nb_start, nb_j, H, PF, geom, law, chunks, B)
        t = lap(prof, P_PAIRS, t)
        opening = step < nsteps - 1
        _particles_threaded(P, nb_start, tr_start, tr_k, PF, d2, dmax, geom, law, chunks, B, True, opening)
        t = lap(prof, P_KICK, t)
        add_blocks(acc, B)   # serial, in block order: the diagnostics do not depend on the thread count
        if opening:
            maxd = dmax.max()
        acc[A_STEPS] += 1.0
        t = lap(prof, P_OTHER, t)
    return P, pid, nb_start, nb_j, H, ok
