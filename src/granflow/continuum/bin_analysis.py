"""Discharge-rate analysis of a bin run: W(t) from the cumulative orifice mass, plateau detection,
Beverloo's constant (docs/physics.md#beverloo, paper eq 23)."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


def windowed_rate(t, m_out, window):
    """W(t_k) = (M(t_k) - M(t_k - window)) / window from the cumulative mass M [kg/m] -> [kg/(s m)].

    M is interpolated linearly between samples; samples with t_k < window are NaN.
    """
    t = np.asarray(t, dtype=float)
    m_out = np.asarray(m_out, dtype=float)
    w = np.full(t.shape, np.nan)
    ok = t >= window - 1e-12
    if t.size < 2 or not ok.any():
        return w
    w[ok] = (m_out[ok] - np.interp(t[ok] - window, t, m_out)) / window
    return w


class Plateau(NamedTuple):
    found: bool
    t_start: float     #: [s]
    t_end: float       #: [s]
    w_mean: float      #: mean W over the window [kg/(s m)]
    w_err: float       #: standard error of that mean from the scatter (independent windows) [kg/(s m)]
    drift: float       #: |slope| * duration / mean over the window [-]
    scatter: float     #: rms residual about the linear fit / mean [-]


def detect_plateau(t, w, min_duration, tol, window):
    """The longest time window over which W(t) is flat: the linear fit's relative change over
    the window, the rms scatter about it and every sample's deviation from the window's mean
    are all below ``tol`` (relative to the mean).

    Parameters
    ----------
    t, w : samples of W(t) (NaN samples are skipped) [s], [kg/(s m)]
    min_duration : shortest window accepted [s]
    tol : relative drift and scatter allowed [-]
    window : the averaging window of W, for the standard error (independent samples) [s]
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float)
    good = np.isfinite(w)
    t, w = t[good], w[good]
    n = t.size
    none = Plateau(False, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan)
    if n < 3:
        return none
    # prefix sums: O(1) least squares for every (start, end) pair
    c = lambda a: np.concatenate([[0.0], np.cumsum(a)])  # noqa: E731
    s1, st, sw, stt, stw, sww = c(np.ones(n)), c(t), c(w), c(t * t), c(t * w), c(w * w)
    i, j = np.triu_indices(n, k=2)
    j = j + 1                                   # window is samples i .. j-1
    j = np.minimum(j, n)
    dur = t[j - 1] - t[i]
    keep = dur >= min_duration
    i, j, dur = i[keep], j[keep], dur[keep]
    if i.size == 0:
        return none
    nn = s1[j] - s1[i]
    mt, mw = (st[j] - st[i]) / nn, (sw[j] - sw[i]) / nn
    vtt = (stt[j] - stt[i]) / nn - mt**2
    vtw = (stw[j] - stw[i]) / nn - mt * mw
    vww = (sww[j] - sww[i]) / nn - mw**2
    slope = vtw / np.maximum(vtt, 1e-300)
    resid = np.sqrt(np.maximum(vww - slope * vtw, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        drift = np.abs(slope) * dur / np.abs(mw)
        scatter = resid / np.abs(mw)
    # every sample within tol of the window's mean: a window may not begin on the start-up ramp
    run_max = np.full((n, n), -np.inf)
    run_min = np.full((n, n), np.inf)
    for a in range(n):
        run_max[a, a:] = np.maximum.accumulate(w[a:])
        run_min[a, a:] = np.minimum.accumulate(w[a:])
    hi, lo = run_max[i, j - 1], run_min[i, j - 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.maximum(hi - mw, mw - lo) / np.abs(mw)
    ok = (drift < tol) & (scatter < tol) & (spread < tol) & (mw > 0.0)
    if not ok.any():
        return none
    k = np.flatnonzero(ok)[np.argmax(dur[ok])]
    n_ind = max(dur[k] / window, 1.0)
    std = np.sqrt(max(vww[k], 0.0))
    return Plateau(True, float(t[i[k]]), float(t[j[k] - 1]), float(mw[k]), float(std / np.sqrt(n_ind)),
                   float(drift[k]), float(scatter[k]))


def beverloo_c(w, rho_b, d_o, g=9.81):
    """Beverloo's constant from W per unit depth: C = W / (rho_B g^0.5 D_o^1.5) (paper eq 23 / H)."""
    return np.asarray(w) / (rho_b * np.sqrt(g) * np.asarray(d_o) ** 1.5)


def checkerboard_ratio(eps, eps_dense=0.5):
    """Grid-scale (2-dx) content of eps in the dense bed, relative to its mean [-].

    r = eps - S eps, with S the 3x3 binomial smoother ([1,2,1] x [1,2,1] / 16), over cells
    whose 5x5 neighbourhood holds more than ``eps_dense`` everywhere (the bed two cells below
    its surface, away from the orifice and the channel). S removes the checkerboard (-1)^(i+j) and the
    one-directional modes (-1)^i, (-1)^j entirely, so r keeps their full amplitude, while a
    smooth field leaves only -(dx^2 eps_xx + dy^2 eps_yy)/4. Returns max|r| / mean(eps).
    """
    e = np.asarray(eps, dtype=float)
    if e.shape[0] < 3 or e.shape[1] < 3:
        return 0.0
    c = e[1:-1, 1:-1]
    edges = e[:-2, 1:-1] + e[2:, 1:-1] + e[1:-1, :-2] + e[1:-1, 2:]
    corners = e[:-2, :-2] + e[:-2, 2:] + e[2:, :-2] + e[2:, 2:]
    smooth = (4.0 * c + 2.0 * edges + corners) / 16.0
    # cells with solids above eps_dense over a 5 x 5 neighbourhood: two cells clear of the bed
    # surface, whose curvature (eps falls from ~0.58 to 0 over two cells) is no flutter
    dense = np.pad(e > eps_dense, 1, constant_values=False)
    ok = np.ones(c.shape, dtype=bool)
    ny, nx = c.shape
    for dj in range(5):
        for di in range(5):
            ok &= dense[dj:dj + ny, di:di + nx]
    if not ok.any():
        return 0.0
    return float(np.max(np.abs(c - smooth)[ok]) / np.mean(c[ok]))
