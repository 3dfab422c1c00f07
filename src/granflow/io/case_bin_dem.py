"""Case model of the DEM bin discharge, ``kind = "bin_dem"`` (docs/physics.md#dem-bin, issue 15).

Paper symbols, SI: ``particles`` d (the mean diameter), rho_s, e; ``geometry`` the continuum
bin's names where they mean the same (``width`` W, ``orifice`` D_o, ``fill_height``, ``g``;
a DEM bed has no ``height`` or ``fill_eps`` of its own: the count follows from the fill
height and ``eps_fill``, and the bulk fraction is measured); ``contact`` the law as the DEM
shear cell's (k/m for the mean disk); ``run`` the phases, recycling and the measurements.
"""
from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field, model_validator

from granflow.io.case import CaseName, Frozen, Particles, register_case_kind

__all__ = ["BinDEMCase"]


class BinDEMGeometry(Frozen):
    """A flat-bottomed bin of width W with a centred orifice D_o in its bottom plate."""

    width: float = Field(0.08, gt=0.0, description="bin width W [m]")
    orifice: float = Field(0.014, ge=0.0, description="orifice width D_o [m]; 0 keeps the bottom shut")
    fill_height: float = Field(0.2, gt=0.0, description="bed height after settling [m] (sets the number of disks)")
    eps_fill: float = Field(0.82, gt=0.3, lt=0.91, description="area fraction that counts the disks of the bed [-]")
    g: float = Field(9.81, gt=0.0, description="gravity, pointing to -y [m/s^2]")
    chamber: float = Field(0.03, gt=0.0, description="free-fall chamber below the plate [m]; recycle line at its middle")
    side_walls: bool = Field(True, description="frictional side walls at x = 0 and W (false: periodic in x)")


class BinDEMParticles(Particles):
    spread: float = Field(0.1, ge=0.0, lt=0.5, description="diameters uniform in d (1 +- spread) [-]")


class BinDEMContact(Frozen):
    """Contact law ``hooke_history`` (LAMMPS gran/hooke/history + fix wall/gran)."""

    model: Literal["hooke_history"] = "hooke_history"
    k_n_over_m: float = Field(1.0e9, gt=0.0, description="normal stiffness per mass of the mean disk [1/s^2]")
    k_t_over_m: float = Field(1.0e9, gt=0.0, description="tangential stiffness per mass of the mean disk [1/s^2]")
    e_w: float = Field(0.9, gt=0.0, le=1.0, description="particle-wall restitution [-]")
    mu: float = Field(0.5, ge=0.0, description="particle-particle friction coefficient [-]")
    mu_w: float = Field(0.5, ge=0.0, description="particle-wall friction coefficient [-]")
    inertia: Literal["sphere", "disk"] = Field("sphere", description="moment of inertia: sphere 2/5 m r^2 or disk 1/2 m r^2")


class BinDEMNumerics(Frozen):
    dt_over_tc: float = Field(25.0, ge=10.0, description="steps per contact time t_c of two mean disks [-]")
    skin_over_d: float = Field(0.2, gt=0.0, le=1.0, description="neighbour-list skin in mean diameters [-]")
    seed: int = Field(1, ge=0, description="seed of the diameters, the fill and the recycling")
    threads: int = Field(1, ge=1, le=1024, description="numba threads: 1 serial kernel, more the threaded one")


class BinDEMRun(Frozen):
    """Settling, the discharge and what is measured."""

    preset: Literal["full", "quick"] = Field("full", description="a label said in the output (quick: a smaller case)")
    recycle: bool = Field(True, description="put leaving disks back on top of the bed (false: the bin empties)")
    v_insert: float = Field(0.01, ge=0.0, description="downward speed of a recycled disk [m/s]")
    insert_gap: float = Field(0.005, ge=0.0, description="recycled disks start this far above the settled bed's top [m]")
    insert_band: float = Field(0.02, ge=0.0, description="height of the band above that where recycled disks are put, "
                               "at random free spots (0: a line, which takes only ~6 disks per ms on 8 cm) [m]")
    t_discharge: float = Field(2.0, gt=0.0, description="simulated time after the orifice opens [s]")
    settle_ke: float = Field(1e-6, gt=0.0, lt=1.0, description="open once KE < settle_ke * sum m g (y - y_p) [-]")
    settle_min: float = Field(0.2, ge=0.0, description="earliest opening [s] (the lattice has to fall first)")
    settle_max: float = Field(1.0, gt=0.0, description="latest opening [s] (said in the output if not settled)")
    record_interval: float = Field(1e-3, gt=0.0, description="time between records (crossings counted, recycling) [s]")
    w_window: float = Field(0.1, gt=0.0, description="W is the mass through the orifice over this window / its length [s]")
    plateau_min: float = Field(0.5, gt=0.0, description="shortest plateau accepted [s]")
    plateau_tol: float = Field(0.05, gt=0.0, lt=1.0, description="plateau: relative drift and scatter of W below this [-]")
    field_from: float = Field(0.3, ge=0.0, description="fields are averaged from this long after the opening [s]")
    field_interval: float = Field(0.005, gt=0.0, description="time between field samples [s]")
    field_dx: float = Field(0.002, gt=0.0, description="field cell width [m] (the continuum bin's dx)")
    field_dy: float = Field(0.0025, gt=0.0, description="field cell height [m] (the continuum bin's fine rows)")
    slab_over_d: float = Field(2.0, gt=0.0, description="thickness of the flux slab under the plate [mean d]")
    bulk_y_lo: float = Field(0.03, ge=0.0, description="bulk-fraction window: bottom, above the plate [m]")
    bulk_y_hi: float = Field(0.06, gt=0.0, description="bulk-fraction window: top, above the plate [m]")
    bulk_width: float = Field(0.04, gt=0.0, description="bulk-fraction window width, centred [m]")
    checkpoint_wall_s: float = Field(60.0, gt=0.0, description="wall seconds between checkpoints [s]")


@register_case_kind
class BinDEMCase(Frozen):
    """The DEM bin discharge: settle on a shut plate, open, discharge (recycling or emptying)."""

    kind: Literal["bin_dem"]
    name: CaseName = "bin_dem"
    particles: BinDEMParticles
    contact: BinDEMContact = BinDEMContact()
    geometry: BinDEMGeometry = BinDEMGeometry()
    numerics: BinDEMNumerics = BinDEMNumerics()
    run: BinDEMRun = BinDEMRun()

    renamed_keys: ClassVar[dict[str, str]] = {
        "geometry.height": "the DEM bin has no height: give geometry.fill_height (the bed) [m]",
        "geometry.fill_eps": "use geometry.eps_fill (the area fraction that counts the disks; the bulk fraction "
                             "is measured)",
        "geometry.depth": "the DEM bin is 2D: W is per unit depth [kg/(s m)]; remove geometry.depth",
        "geometry.extension": "use geometry.chamber (the free-fall chamber below the plate [m])",
        "numerics.dt": "use numerics.dt_over_tc (dt = t_c / dt_over_tc)",
    }

    @model_validator(mode="after")
    def _consistent(self):
        g, pa, r = self.geometry, self.particles, self.run
        dmax = pa.d * (1.0 + pa.spread)
        if g.orifice > 0.0 and not dmax < g.orifice < g.width:
            raise ValueError(f"geometry.orifice = {g.orifice!r}: must lie between the largest diameter "
                             f"{dmax!r} and geometry.width = {g.width!r} (or be 0: shut)")
        if not g.width >= 6.0 * dmax:
            raise ValueError(f"geometry.width = {g.width!r}: at least 6 largest diameters ({6.0 * dmax!r} m)")
        if not g.fill_height >= 4.0 * pa.d:
            raise ValueError(f"geometry.fill_height = {g.fill_height!r}: at least 4 diameters ({4.0 * pa.d!r} m)")
        if not r.bulk_y_lo < r.bulk_y_hi:
            raise ValueError(f"run.bulk_y_lo = {r.bulk_y_lo!r}: must be below run.bulk_y_hi = {r.bulk_y_hi!r}")
        if not r.settle_min <= r.settle_max:
            raise ValueError(f"run.settle_min = {r.settle_min!r}: must not exceed run.settle_max = {r.settle_max!r}")
        nx = g.width / r.field_dx
        if abs(nx - round(nx)) > 1e-6:
            raise ValueError(f"run.field_dx = {r.field_dx!r}: must divide geometry.width = {g.width!r} (the field "
                             "cells are the continuum bin's columns)")
        if not r.bulk_width <= g.width:
            raise ValueError(f"run.bulk_width = {r.bulk_width!r}: must not exceed geometry.width = {g.width!r}")
        return self

    def to_params(self):
        """The engine's ``BinDEMParams`` of this case."""
        from granflow.dem.bin_cases import BinDEMParams

        g, pa, c, n = self.geometry, self.particles, self.contact, self.numerics
        return BinDEMParams(width=g.width, orifice=g.orifice, fill_height=g.fill_height, eps_fill=g.eps_fill,
                            d=pa.d, spread=pa.spread, rho_s=pa.rho_s, k_n_over_m=c.k_n_over_m,
                            k_t_over_m=c.k_t_over_m, e=pa.e, e_w=c.e_w, mu=c.mu, mu_w=c.mu_w,
                            dt_over_tc=n.dt_over_tc, g=g.g, chamber=g.chamber,
                            headroom=0.5 * g.fill_height, inertia=c.inertia,
                            skin_over_d=n.skin_over_d, periodic_x=not g.side_walls, seed=n.seed)
