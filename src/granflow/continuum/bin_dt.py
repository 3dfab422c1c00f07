"""The bin's time-step controller (docs/numerics.md#adaptive-dt).

A step is tried at the smallest of the controller's dt, ``dt_max`` and the CFL limit. A step
whose outer iterations fail is retried at half the size, and the failed size is remembered.
After an accepted step, dt grows by 25 % while the iterations converge easily
(``easy_outer``), but not back beyond 0.8 of the size that failed last. That memory fades by
2 % a step, so dt probes upward again as the flow changes. dt shrinks by 20 % when a step
needs more than 3/4 of ``max_outer`` passes. A rejected step costs ``max_outer`` passes, more
than several easy steps save.
"""
from __future__ import annotations

import numpy as np


class TimeStepController:
    """Chooses the bin's time steps; its state is ``dt``, ``dt_fail`` and ``rejections``."""

    def __init__(self, num):
        self.num = num
        self.dt = num.dt_initial
        self.dt_fail = np.inf         # the last time step whose outer iterations failed [s]
        self.rejections = 0

    def cfl_dt(self, grid, eps, u, v) -> float:
        """``numerics.cfl`` cells per step at the fastest face that carries solids [s]."""
        carry_v = np.zeros_like(v, dtype=bool)
        carry_v[1:-1] = 0.5 * (eps[1:] + eps[:-1]) > 1e-3
        carry_u = np.zeros_like(u, dtype=bool)
        carry_u[:, 1:-1] = 0.5 * (eps[:, 1:] + eps[:, :-1]) > 1e-3
        # |v| over the smaller of the two cells a v-face joins
        h_v = np.concatenate([grid.hy[:1], np.minimum(grid.hy[1:], grid.hy[:-1]), grid.hy[-1:]])[:, None]
        vmax = max(float(np.max((np.abs(v) / h_v)[carry_v], initial=0.0)),
                   float(np.max(np.abs(u[carry_u]), initial=0.0)) / grid.dx, 1e-12)
        return self.num.cfl / vmax

    def first_try(self, cfl_dt: float) -> float:
        return min(self.dt, self.num.dt_max, cfl_dt)

    def rejected(self, dt: float, time: float) -> float:
        """The size to retry a failed step of ``dt`` with; RuntimeError below ``dt_min``."""
        self.rejections += 1
        self.dt_fail = dt
        dt *= 0.5
        if dt < self.num.dt_min:
            raise RuntimeError(f"time step fell below dt_min = {self.num.dt_min} s at t = {time:.6g} s")
        return dt

    def accepted(self, dt: float, outer: int) -> None:
        """Set the next step's size after a step of ``dt`` that took ``outer`` passes."""
        num = self.num
        self.dt_fail *= 1.02
        if outer <= num.easy_outer:
            dt = max(dt, min(1.25 * dt, 0.8 * self.dt_fail))
        elif outer > 0.75 * num.max_outer:
            dt *= 0.8
        self.dt = min(dt, num.dt_max)
