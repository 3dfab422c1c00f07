"""Binned time averages of a DEM run: solids (area) fraction, mean velocity, granular temperature.

Samples are taken every few steps over the steady part of a run and accumulated per block of
consecutive samples; the estimate pools all samples and its standard error is the spread of the
block estimates (batch means), which accounts for the correlation between nearby samples as
long as a block is longer than the correlation time.

Definitions (docs/physics.md#dem-granular-temperature), for bins j of width dy across the gap:

- solids fraction eps_s_j = <sum_i A_ij> / (L dy), the area fraction of the disks, A_ij the
  exact area of disk i inside strip j (difference of two circular-segment areas), averaged
  over samples;
- mean velocity u_j = <u>_j over the particles whose centre lies in the bin, all samples pooled;
- granular temperature Theta_j = (<u'u'>_j + <v'v'>_j) / 2 with u' = u - u_j, v' = v - v_j,
  fluctuations about the local (bin, time-averaged) mean. 2D, translational only.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["segment_area_below", "strip_areas", "ProfileAccumulator", "block_standard_error"]


def segment_area_below(t, r):
    """Area [m^2] of a disk of radius r below a line at height t above its centre.

    Notes
    -----
    A(t) = t sqrt(r^2 - t^2) + r^2 asin(t/r) + pi r^2 / 2 for |t| <= r, clipped to 0 and
    pi r^2 outside (the integral of the chord length 2 sqrt(r^2 - s^2) from -r to t).
    """
    t = np.clip(t, -r, r)
    return t * np.sqrt(np.maximum(r * r - t * t, 0.0)) + r * r * np.arcsin(t / r) + 0.5 * math.pi * r * r


def strip_areas(y, r, edges):
    """Area of each disk inside each strip, summed over disks: shape (len(edges) - 1,).

    Parameters
    ----------
    y, r : ndarray (N,)
        Centre heights and radii [m].
    edges : ndarray (nb + 1,)
        Strip edges [m], increasing.
    """
    y = np.asarray(y)[:, None]
    r = np.asarray(r)[:, None]
    A = segment_area_below(edges[None, :] - y, r)
    return np.sum(np.diff(A, axis=1), axis=0)


def block_standard_error(values):
    """Standard error of the mean of block estimates, axis 0: std(ddof=1) / sqrt(n_blocks)."""
    values = np.asarray(values, dtype=np.float64)
    nb = values.shape[0]
    if nb < 2:
        return np.full(values.shape[1:], np.nan)
    return np.std(values, axis=0, ddof=1) / math.sqrt(nb)


class ProfileAccumulator:
    """Accumulates binned sums over samples, in blocks of ``samples_per_block`` samples.

    Parameters
    ----------
    L : float
        Periodic length [m] (strip area = L dy).
    Ly : float
        Gap [m]; bins span [0, Ly].
    n_bins : int
        Number of bins across the gap.
    samples_per_block : int
        Samples per block for the block standard errors.
    """

    # per-bin sums kept per block: area, count, sum u, sum v, sum u^2, sum v^2
    _NS = 6

    def __init__(self, L, Ly, n_bins, samples_per_block):
        if n_bins < 1:
            raise ValueError(f"n_bins = {n_bins!r} outside the allowed range [1, inf)")
        if samples_per_block < 1:
            raise ValueError(f"samples_per_block = {samples_per_block!r} outside the allowed range [1, inf)")
        self.L = float(L)
        self.Ly = float(Ly)
        self.n_bins = int(n_bins)
        self.samples_per_block = int(samples_per_block)
        self.edges = np.linspace(0.0, self.Ly, self.n_bins + 1)
        self.blocks: list[np.ndarray] = []  # completed blocks: (NS, n_bins) sums
        self._cur = np.zeros((self._NS, self.n_bins))
        self._cur_n = 0

    @property
    def y_centres(self):
        """Bin centres [m]."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def sample(self, y, vx, vy, r):
        """Add one snapshot (arrays (N,)): positions [m], velocities [m/s], radii [m]."""
        s = self._cur
        s[0] += strip_areas(y, r, self.edges)
        idx = np.clip((np.asarray(y) / self.Ly * self.n_bins).astype(np.int64), 0, self.n_bins - 1)
        s[1] += np.bincount(idx, minlength=self.n_bins)
        s[2] += np.bincount(idx, weights=vx, minlength=self.n_bins)
        s[3] += np.bincount(idx, weights=vy, minlength=self.n_bins)
        s[4] += np.bincount(idx, weights=np.asarray(vx) ** 2, minlength=self.n_bins)
        s[5] += np.bincount(idx, weights=np.asarray(vy) ** 2, minlength=self.n_bins)
        self._cur_n += 1
        if self._cur_n == self.samples_per_block:
            self.blocks.append(np.concatenate([[self._cur_n * np.ones(self.n_bins)], self._cur]))
            self._cur = np.zeros((self._NS, self.n_bins))
            self._cur_n = 0

    def _profiles(self, sums):
        ns, area, cnt, su, sv, suu, svv = sums
        dy = self.Ly / self.n_bins
        with np.errstate(invalid="ignore", divide="ignore"):
            eps_s = area / (ns * self.L * dy)
            u = su / cnt
            v = sv / cnt
            theta = 0.5 * (suu / cnt - u * u + svv / cnt - v * v)
        return eps_s, u, v, theta

    def result(self):
        """Profiles and block standard errors from the completed blocks.

        Returns
        -------
        dict with ``y`` (bin centres [m]), ``eps_s`` (area fraction of the disks), ``u``, ``v``
        [m/s], ``theta`` [m^2/s^2], the ``se_*`` of each, ``n_blocks`` and ``n_samples``.
        """
        if not self.blocks:
            raise ValueError("no completed averaging block: run longer or use shorter blocks")
        B = np.array(self.blocks)  # (nblocks, 1 + NS, n_bins)
        eps_s, u, v, th = self._profiles(B.sum(axis=0))
        per = np.array([self._profiles(b) for b in B])  # (nblocks, 4, n_bins)
        se = block_standard_error(per)
        return {
            "y": self.y_centres, "eps_s": eps_s, "u": u, "v": v, "theta": th,
            "se_eps_s": se[0], "se_u": se[1], "se_v": se[2], "se_theta": se[3],
            "n_blocks": len(self.blocks), "n_samples": len(self.blocks) * self.samples_per_block,
        }

    # checkpointing: the accumulator is part of the run state
    def state_dict(self):
        return {"blocks": np.array(self.blocks).reshape(-1, 1 + self._NS, self.n_bins),
                "cur": self._cur.copy(), "cur_n": np.int64(self._cur_n)}

    def load_state_dict(self, d):
        self.blocks = [b.copy() for b in np.asarray(d["blocks"])]
        self._cur = np.asarray(d["cur"]).copy()
        self._cur_n = int(d["cur_n"])
