"""A small helper of the step kernels: a tuple of sums added to accumulator entries
(docs/numerics.md#dem)."""
from __future__ import annotations

from numba import njit

__all__ = ["add_sums"]


@njit(cache=True, inline="always", error_model="numpy")
def add_sums(acc, targets, values):
    """acc[targets[r]] += values[r] for every r of the tuple ``values``."""
    for r in range(len(values)):
        acc[targets[r]] += values[r]
