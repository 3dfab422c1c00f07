"""Radial distribution functions at contact, g0(eps_s), with d g0 / d eps_s.

Kind ``"radial"``: ``func(eps_s, params) -> RadialResult(g0, dg0_deps)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from granflow.closures._registry import register


class RadialResult(NamedTuple):
    g0: np.ndarray        #: radial distribution function at contact [-]
    dg0_deps: np.ndarray  #: its derivative with respect to eps_s [-]


@dataclass(frozen=True)
class RadialParams:
    """Radial distribution functions here take no coefficients; kept for a uniform signature."""


@register("radial", "carnahan_starling", RadialParams)
def carnahan_starling(eps_s, params: RadialParams | None = None) -> RadialResult:
    """Carnahan & Starling (1969) g0 for hard spheres, paper eq 8.

    Parameters
    ----------
    eps_s : array [-]
        Solids volume fraction, 0 <= eps_s < 1.

    Notes
    -----
    g0 = (1 - eps/2) / (1 - eps)^3, and
    dg0/deps = (5/2 - eps) / (1 - eps)^4  (quotient rule: [-(1-eps)/2 + 3(1 - eps/2)] / (1-eps)^4).

    References
    ----------
    Carnahan, N.F.; Starling, K.E. J. Chem. Phys. 1969, 51, 635-636.
    """
    eps = np.asarray(eps_s, dtype=float)
    one_m = 1.0 - eps
    g0 = (1.0 - 0.5 * eps) / one_m**3
    dg0 = (2.5 - eps) / one_m**4
    return RadialResult(g0, dg0)


@register("radial", "henderson", RadialParams)
def henderson(eps_s, params: RadialParams | None = None) -> RadialResult:
    """Henderson (1975) g0 for hard disks (2D area fraction nu).

    Notes
    -----
    g0 = (1 - 7 nu/16) / (1 - nu)^2 and dg0/dnu = (25/16 - 7 nu/16) / (1 - nu)^3
    (quotient rule: [-(7/16)(1-nu) + 2(1 - 7 nu/16)] / (1-nu)^3). At nu = 0.75 it is a
    quarter of Carnahan-Starling's value (docs/physics.md#2d-vs-3d).

    References
    ----------
    Henderson, D. Mol. Phys. 1975, 30, 971-972.
    """
    nu = np.asarray(eps_s, dtype=float)
    one_m = 1.0 - nu
    g0 = (1.0 - 7.0 * nu / 16.0) / one_m**2
    dg0 = (25.0 / 16.0 - 7.0 * nu / 16.0) / one_m**3
    return RadialResult(g0, dg0)
