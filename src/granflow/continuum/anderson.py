"""Anderson acceleration of a fixed-point iteration x <- G(x).

The outer (SIMPLE-type) iterations of the bin solver are a fixed-point map: one pass of
momentum, eps correction, transport and Theta takes the iterate x to G(x). Its lagged
couplings (Coulomb wall friction ~ 1/|u_slip|, the stiff frictional pressure, the implicit
under-relaxation) make the plain iteration converge linearly and slowly, with factors near 0.8
per pass. Anderson mixing (Anderson 1965; Walker & Ni, SIAM J. Numer. Anal. 49, 2011, "type II"
with depth m) takes the next iterate as the combination of the last m+1 images G(x_i) whose
residuals f_i = G(x_i) - x_i combine to the smallest norm:

    gamma = argmin || f_k - dF gamma ||_2,   x_{k+1} = G(x_k) - dG gamma,

with dF, dG the differences of successive residuals and images. It costs a small least-squares
problem per pass and changes nothing at the fixed point, so the converged step is the same.
"""
from __future__ import annotations

import numpy as np


class Anderson:
    """Anderson mixing of depth ``depth`` on flat vectors (already scaled by the caller).

    ``restart`` : the history is dropped when the residual norm grows above ``restart`` times
    the smallest one seen, so a bad mix falls back to a plain fixed-point pass.
    """

    def __init__(self, depth: int = 5, restart: float = 10.0):
        self.depth = depth
        self.restart = restart
        self._f: list[np.ndarray] = []
        self._g: list[np.ndarray] = []
        self._best = np.inf

    def reset(self) -> None:
        self._f.clear()
        self._g.clear()

    def mix(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Next iterate from the current iterate ``x`` and its image ``g = G(x)``."""
        f = g - x
        norm = float(np.linalg.norm(f))
        if norm > self.restart * self._best:
            self.reset()
        self._best = min(self._best, norm)
        self._f.append(f)
        self._g.append(g)
        if len(self._f) > self.depth + 1:
            self._f.pop(0)
            self._g.pop(0)
        if len(self._f) < 2:
            return g
        d_f = np.stack([b - a for a, b in zip(self._f[:-1], self._f[1:])], axis=1)
        d_g = np.stack([b - a for a, b in zip(self._g[:-1], self._g[1:])], axis=1)
        gamma, *_ = np.linalg.lstsq(d_f, f, rcond=1e-10)
        if not np.all(np.isfinite(gamma)):
            self.reset()
            return g
        return g - d_g @ gamma
