"""Johnson & Jackson (1987) wall conditions for momentum and granular energy (eqs 15-16).

Kind ``"wall"``: ``func(eps_s, theta, u_slip, p_f, params) -> WallResult``.

Sign convention. ``u_slip`` is the solids velocity at the wall minus the wall's own velocity
(tangential component). The wall pulls the bed against its slip with the traction magnitude
``shear_stress`` (``tau_w``), and feeds the bed with the granular-energy flux
``energy_flux``. With n the unit normal from the bed into the wall (the bed's outward normal)
the boundary conditions read

    (mu_s + mu_f) du/dn + tau_w = 0,        kappa_s dTheta/dn = energy_flux ... (*)

so at a bottom wall (n = -y): (mu_s + mu_f) du/dy = tau_w and -kappa_s dTheta/dy = energy_flux.
(*) Read with n "pointing into the bed", as the condition is sometimes written, the wall
traction would drive the slip and net wall heating would cool the bed; we take the physical
reading: traction opposes slip and production heats the bed (docs/physics.md#johnson-jackson).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from math import radians, sqrt, tan
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from granflow.closures._registry import entry, register
from granflow.spec import Frozen, Particles


class WallResult(NamedTuple):
    g0: np.ndarray                #: radial distribution at the wall state [-]
    shear_stress: np.ndarray      #: tau_w, wall traction opposing slip (same sign as u_slip) [Pa]
    slip_coefficient: np.ndarray  #: phi pi rho_s eps g0 sqrt(Theta)/(2 sqrt3 eps_max) [Pa s/m]
    energy_flux: np.ndarray       #: net granular-energy flux from the wall into the bed [W/m^2]
    production: np.ndarray        #: slip heating term of eq 16 [W/m^2]
    dissipation: np.ndarray       #: inelastic wall-collision term of eq 16 [W/m^2]
    implicit_coefficient: np.ndarray  #: tau_w / u_slip, with |u_slip| floored at slip_reg [Pa s/m]


@dataclass(frozen=True)
class JohnsonJacksonParams:
    """Coefficients of the Johnson-Jackson wall.

    Attributes
    ----------
    phi : specularity coefficient, 0 <= phi <= 1 [-]
    e_w : particle-wall restitution coefficient, 0 < e_w <= 1 [-]
    delta_w : wall friction angle [rad]
    eps_max : packing limit of eqs 15-16 [-]
    rho_s : particle material density [kg/m^3]
    radial : registered radial distribution function for g0
    slip_reg : slip speed under which the Coulomb term of ``implicit_coefficient`` stops
        growing, P_f tan(delta_w)/max(|u_slip|, slip_reg) [m/s]; keeps the implicit wall
        traction finite where the bed sticks
    """

    phi: float = 0.6
    e_w: float = 0.9
    delta_w: float = radians(11.31)
    eps_max: float = 0.65
    rho_s: float = 2500.0
    radial: str = "carnahan_starling"
    slip_reg: float = 1.0e-6

    def __post_init__(self):
        if not self.slip_reg > 0.0:
            raise ValueError(f"slip_reg = {self.slip_reg!r} m/s: allowed > 0")
        if not 0.0 <= self.phi <= 1.0:
            raise ValueError(f"phi = {self.phi!r}: the specularity coefficient must lie in [0, 1]")
        if not 0.0 < self.e_w <= 1.0:
            raise ValueError(f"e_w = {self.e_w!r}: allowed 0 < e_w <= 1")
        if not 0.0 <= self.delta_w < np.pi / 2:
            raise ValueError(f"delta_w = {self.delta_w!r} rad: allowed 0 <= delta_w < pi/2")


class WallSpec(Frozen):
    """Johnson-Jackson wall block (eqs 15-16); ``no_slip`` replaces it by u = 0 at the wall."""

    model: Literal["johnson_jackson"] = "johnson_jackson"
    phi: float = Field(ge=0.0, le=1.0, description="specularity coefficient [-]")
    e_w: float = Field(gt=0.0, le=1.0, description="particle-wall restitution [-]")
    delta_w_deg: float = Field(ge=0.0, lt=90.0, description="wall friction angle [deg]")
    no_slip: bool = False

    def to_params(self, particles: Particles, eps_max: float, radial: str, **extra) -> JohnsonJacksonParams:
        return JohnsonJacksonParams(phi=self.phi, e_w=self.e_w, delta_w=math.radians(self.delta_w_deg),
                                    eps_max=eps_max, rho_s=particles.rho_s, radial=radial, **extra)


@register("wall", "johnson_jackson", JohnsonJacksonParams, spec=WallSpec)
def johnson_jackson(eps_s, theta, u_slip, p_f, params: JohnsonJacksonParams = JohnsonJacksonParams()) -> WallResult:
    """Johnson & Jackson (1987) frictional-collisional wall, paper eqs 15-16.

    Parameters
    ----------
    eps_s : array, solids fraction at the wall [-]
    theta : array, granular temperature at the wall [m^2/s^2]
    u_slip : array, solids minus wall tangential velocity [m/s]
    p_f : array, frictional normal stress n.tau_f.n in magnitude (P_f >= 0) [Pa]
    params : JohnsonJacksonParams

    Notes
    -----
    With C = phi pi rho_s eps g0 sqrt(Theta) / (2 sqrt3 eps_max):

    * eq 15: tau_w = C u_sl + P_f tan(delta_w) u_sl/|u_sl|, and as an implicit solver takes it,
      tau_w = K u_sl with K = C + P_f tan(delta_w)/max(|u_sl|, slip_reg)
    * eq 16: energy_flux = C |u_sl|^2 - sqrt3 pi rho_s eps g0 (1 - e_w^2) Theta^(3/2) / (4 eps_max)

    References
    ----------
    Johnson, P.C.; Jackson, R. J. Fluid Mech. 1987, 176, 67-93.
    """
    p = params
    eps = np.asarray(eps_s, dtype=float)
    theta = np.asarray(theta, dtype=float)
    u_slip = np.asarray(u_slip, dtype=float)
    g0 = entry("radial", p.radial).func(eps).g0
    base = np.pi * p.rho_s * eps * g0 * np.sqrt(theta) / p.eps_max
    slip_coeff = p.phi * base / (2.0 * sqrt(3.0))
    shear = slip_coeff * u_slip + np.asarray(p_f, dtype=float) * tan(p.delta_w) * np.sign(u_slip)
    production = slip_coeff * u_slip**2
    dissipation = sqrt(3.0) / 4.0 * base * (1.0 - p.e_w**2) * theta
    g0 = np.broadcast_to(g0, shear.shape)
    slip_coeff = np.broadcast_to(slip_coeff, shear.shape)
    implicit = slip_coeff + np.asarray(p_f, dtype=float) * np.tan(p.delta_w) / np.maximum(np.abs(u_slip), p.slip_reg)
    return WallResult(g0, shear, slip_coeff, production - dissipation, production, dissipation, implicit)
