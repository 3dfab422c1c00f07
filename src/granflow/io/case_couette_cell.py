"""The shear (Couette) cell's geometry, one block shared by the continuum case (``kind =
"couette"``) and the DEM case (``kind = "couette_dem"``), in the paper's symbols
(docs/physics.md#couette-case):

- ``h`` [m]: the gap between the walls at y = 0 (moving at -u_w along x) and y = h (+u_w);
- ``u_w`` [m/s]: the wall speed;
- ``eps_mean`` [-]: the mean solids fraction across the gap (the continuum's volume fraction
  eps_s; in the 2D DEM the area fraction of the disks, which the continuum stands for);
- ``L`` [m]: the periodic length along x. The DEM cell needs it (it sets, with h and
  eps_mean, the number of disks); the continuum cell is 1D, uniform along x, so it has no
  length: it accepts ``L`` (the block can be copied between the two kinds) and ignores it.

The keys of earlier versions (``h_over_d``, ``L_over_d``, ``nu``, ``U_w``) are refused with the
new key named (``RENAMED_KEYS``).
"""
from __future__ import annotations

from pydantic import Field

from granflow.spec import Frozen

__all__ = ["CouetteGeometry", "RENAMED_KEYS"]


class CouetteGeometry(Frozen):
    """Walls at y = 0 (moving at -u_w) and y = h (moving at +u_w) along x; periodic in x."""

    h: float = Field(gt=0.0, description="gap between the walls [m]")
    u_w: float = Field(gt=0.0, description="wall speed [m/s]; walls move at -u_w and +u_w")
    eps_mean: float = Field(gt=0.0, lt=1.0, description=(
        "mean solids fraction across the gap [-] (continuum: volume fraction; DEM: area fraction of the disks)"))
    L: float | None = Field(None, gt=0.0, description=(
        "periodic length along x [m]; required by the DEM cell, ignored by the continuum cell (1D: uniform in x)"))


#: keys of earlier versions, dotted as in a case file -> what to write instead
RENAMED_KEYS = {
    "geometry.U_w": "use geometry.u_w (wall speed [m/s])",
    "geometry.h_over_d": "use geometry.h (the gap, now in metres: h = h_over_d * d)",
    "geometry.L_over_d": "use geometry.L (the periodic length, now in metres: L = L_over_d * d)",
    "geometry.nu": "use geometry.eps_mean (mean solids fraction [-]; in the DEM the area fraction of the disks)",
}
