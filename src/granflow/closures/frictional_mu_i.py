"""The mu(I) family as a frictional closure (docs/physics.md#mu-i): local (Jop et al. 2006),
partially regularised (Barker & Gray 2017), and compressible with phi(I).

Kind ``"frictional"``, name ``"mu_i"``; the case block ``MuISpec`` selects the variant:

* ``form = "local"``: mu(I) = mu_static + (mu_2 - mu_static)/(1 + I_0/I);
* ``form = "regularised"``: Barker & Gray's low-I branch sqrt(alpha / ln(A/I)) below I_1;
* ``dilatancy = "phi_I"``: the compressible variant. The pressure of the dense phase is
  phi(I) inverted (``granflow.closures.inertial.PHI_FORMS``): at a solids fraction eps the
  law gives I(eps), hence P_phi = rho_s (d gamma_dot / I(eps))^2, which rises with the shear
  and with eps, as the DEM cell shows (``granflow study rheology``). ``dilatancy = "none"``
  leaves only the packing law below, the incompressible limit. With ``phi_eps_min`` set,
  P_phi is faded by (eps/phi_eps_min)^2 below that fraction (``dilatancy_pressure``).

In every variant

* the pressure is P_f = P_pack(eps) [+ P_phi(eps, gamma_dot)], P_pack the packing law of the
  case (``pressure_law``): ``"johnson_jackson"`` Fr (eps - eps_min)^r / (eps_max - eps)^s
  (paper eq 19, the S-S closure's P_c) or ``"stiff"`` 1e24 Pa (eps - eps_max)^10 (eq 17);
* gamma_dot = 2 sqrt(I_2D) = sqrt(2 S:S) in our strain convention (granflow.closures.strain:
  a simple shear du/dy gives gamma_dot = |du/dy|), regularised as
  gamma_dot_r = sqrt(gamma_dot^2 + gdot0^2), the same regularisation as S-R-O's;
* I = gamma_dot_r d / sqrt(P_f / rho_s) from the closure's own pressure (with the kinetic
  theory on, the collisional pressure is the kinetic closure's and does not enter I: the
  frictional part is a dense-phase law over the kinetic part, like S-S and S-R-O);
* mu_f = mu(I) P_f / gamma_dot_r, so that a simple shear carries tau_f = mu(I) P_f: the
  effective viscosity mu P / (2 sqrt(I_2D)) of the issue in our convention.

Standalone (the kinetic part off) is the same closure with ``[kinetic] model = "none"``
(``granflow.closures.kinetic_none``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from granflow.closures._registry import register
from granflow.closures.frictional import (I2D_FLOOR, FrictionalResult, SrivastavaSundaresanParams, _apply_cap,
                                          _stiff_branch, ss_critical_pressure)
from granflow.closures.inertial import PHI_FORMS, RegularisedMuI, dmu_dI, mu_of_I
from granflow.spec import Frozen, Particles

#: the inertial number below which the phi(I) inversion is held (eps within a I_MIN of phi_max):
#: P_phi stays finite there and the packing law takes the load of a static zone
I_MIN_PHI = 1.0e-3
#: gamma_dot of S-R-O's floor on I_2D: 2 sqrt(I2D_FLOOR)
GDOT_FLOOR = 2.0 * math.sqrt(I2D_FLOOR)


@dataclass(frozen=True)
class MuIParams:
    """Coefficients of the mu(I) closure.

    Attributes
    ----------
    d_p, rho_s : particle diameter [m] and material density [kg/m^3], for I
    mu_static, mu_2, I_0 : Jop et al.'s mu_s, mu_2, I_0 [-]
    form : "local" or "regularised" (Barker & Gray 2017, with ``alpha``)
    alpha : the regularised branch's constant, 0 < alpha < 2 [-]
    mu_inf : the regularised high-I branch's quadratic coefficient [-]
    dilatancy : "none" (incompressible) or "phi_I" (pressure from phi(I) inverted)
    phi_form, phi_max, phi_coeff : the phi(I) law ("linear": phi_max - a I, "ratio":
        phi_max/(1 + b I); phi_coeff is a or b)
    phi_eps_min : below this solids fraction P_phi is faded by (eps/phi_eps_min)^2; None: not
        faded (dilatancy_pressure)
    pressure_law : the packing law, "johnson_jackson" (eq 19) or "stiff" (eq 17)
    eps_max, eps_min, Fr, r, s : its coefficients (eps_min, Fr, r, s only for eq 19)
    gdot0 : strain-rate regularisation [1/s]
    mu_f_max : optional cap on mu_f [Pa s]
    """

    d_p: float = 1.0e-3
    rho_s: float = 2500.0
    mu_static: float = 0.38
    mu_2: float = 0.64
    I_0: float = 0.28
    form: str = "local"
    alpha: float = 1.9
    mu_inf: float = 0.05
    dilatancy: str = "none"
    phi_form: str = "linear"
    phi_max: float = 0.63
    phi_coeff: float = 0.3
    phi_eps_min: float | None = None
    pressure_law: str = "johnson_jackson"
    eps_max: float = 0.65
    eps_min: float = 0.5
    Fr: float = 0.05
    r: float = 2.0
    s: float = 5.0
    gdot0: float = 0.0
    mu_f_max: float | None = None

    def __post_init__(self):
        if not (self.d_p > 0.0 and self.rho_s > 0.0):
            raise ValueError(f"d_p = {self.d_p!r} m, rho_s = {self.rho_s!r} kg/m^3: allowed > 0")
        if not 0.0 <= self.mu_static < self.mu_2:
            raise ValueError(f"mu_static = {self.mu_static!r}, mu_2 = {self.mu_2!r}: allowed 0 <= mu_static < mu_2")
        if not self.I_0 > 0.0:
            raise ValueError(f"I_0 = {self.I_0!r}: allowed > 0")
        if self.form not in ("local", "regularised"):
            raise ValueError(f"form = {self.form!r}: allowed 'local' or 'regularised'")
        if self.dilatancy not in ("none", "phi_I"):
            raise ValueError(f"dilatancy = {self.dilatancy!r}: allowed 'none' or 'phi_I'")
        if self.phi_form not in PHI_FORMS:
            raise ValueError(f"phi_form = {self.phi_form!r}: allowed {', '.join(PHI_FORMS)}")
        if not (0.0 < self.phi_max < 1.0 and self.phi_coeff > 0.0):
            raise ValueError(f"phi_max = {self.phi_max!r}, phi_coeff = {self.phi_coeff!r}: allowed 0 < phi_max < 1, "
                             "phi_coeff > 0")
        if self.phi_eps_min is not None and not 0.0 < self.phi_eps_min <= self.phi_max:
            raise ValueError(f"phi_eps_min = {self.phi_eps_min!r}: allowed 0 < phi_eps_min <= phi_max = "
                             f"{self.phi_max!r}, or None")
        if self.pressure_law not in ("johnson_jackson", "stiff"):
            raise ValueError(f"pressure_law = {self.pressure_law!r}: allowed 'johnson_jackson' or 'stiff'")
        if not 0.0 < self.eps_max < 1.0:
            raise ValueError(f"eps_max = {self.eps_max!r}: allowed 0 < eps_max < 1")
        if self.gdot0 < 0.0:
            raise ValueError(f"gdot0 = {self.gdot0!r} 1/s: allowed >= 0")
        if self.mu_f_max is not None and not self.mu_f_max > 0.0:
            raise ValueError(f"mu_f_max = {self.mu_f_max!r} Pa s: allowed > 0, or None for no cap")
        if self.form == "regularised":
            self.regularised_curve()  # raises if the curve cannot be regularised

    @property
    def friction_onset(self) -> float:
        """The solids fraction at and below which P_f = 0: eq 19's eps_min, the stiff law's
        eps_max, or 0 with dilatancy (P_phi is positive at any eps > 0 under shear)."""
        if self.dilatancy == "phi_I":
            return 0.0
        return self.eps_min if self.pressure_law == "johnson_jackson" else self.eps_max

    def regularised_curve(self) -> RegularisedMuI:
        return RegularisedMuI(self.mu_static, self.mu_2, self.I_0, self.alpha, self.mu_inf)

    def eq19(self) -> SrivastavaSundaresanParams:
        """The packing law's coefficients in the S-S closure's own parameter class (eq 19)."""
        return SrivastavaSundaresanParams(eps_max=self.eps_max, eps_min=self.eps_min, Fr=self.Fr, r=self.r,
                                          s=self.s)


def mu_i_packing_pressure(eps_s, params: MuIParams):
    """P_pack(eps) and its derivative: the closure's pressure at rest (no shear)."""
    eps = np.asarray(eps_s, dtype=float)
    if params.pressure_law == "stiff":
        return _stiff_branch(eps, params.eps_max)
    return ss_critical_pressure(eps, params.eq19())


def _variants() -> dict:
    """The branches the default parameters miss, for the common closure tests."""
    return {"regularised": MuIParams(form="regularised"),
            "stiff": MuIParams(pressure_law="stiff", gdot0=1e-3),
            "phi_I-linear": MuIParams(dilatancy="phi_I", pressure_law="stiff", phi_max=0.63, eps_max=0.63),
            "phi_I-ratio-regularised": MuIParams(dilatancy="phi_I", form="regularised", phi_form="ratio",
                                                 phi_max=0.6, phi_coeff=0.5),
            "phi_I-faded": MuIParams(dilatancy="phi_I", phi_max=0.63, phi_eps_min=0.45)}


def _rate_dependent(params: MuIParams) -> bool:
    return params.dilatancy == "phi_I"


def _monotone_limit(params: MuIParams) -> float:
    # eq 19 as printed is singular at eps_max (the S-S closure's reason); the stiff law rises to 1
    return params.eps_max if params.pressure_law == "johnson_jackson" else 1.0


def dilatancy_pressure(eps, gdot, params: MuIParams):
    """P_phi = rho_s (d gamma_dot / I(eps))^2 with I(eps) the phi(I) law inverted, held at
    I_MIN_PHI near phi_max, and dP_phi/deps at fixed gamma_dot. Zero where the law gives
    I(eps) = inf (eps <= 0).

    With ``params.phi_eps_min`` set, P_phi is multiplied by w = min(1, eps/phi_eps_min)^2.
    The linear law's I(eps) tends to phi_max/a as eps -> 0, so unfaded its P_phi does not
    vanish in the dilute limit: in a nearly empty cell (the free-fall jet, the spray over the
    bed) a pressure of the bed's size acts on 1e-4 of its mass, and since P_phi ~ gamma_dot^2
    while mu_f ~ gamma_dot, the normal stress of a cell that extends grows more compressive
    with the extension rate (a negative longitudinal viscosity where P_pack = 0): the bin
    runs away there (docs/physics.md#mu-i). The fade gives P_phi ~ eps^2, the ratio law's
    dilute limit, and leaves phi(I) unchanged at and above phi_eps_min."""
    _, inverse, d_inverse, _, _ = PHI_FORMS[params.phi_form]
    eps = np.asarray(eps, dtype=float)
    safe = np.maximum(eps, 1e-12)
    I_raw = inverse(safe, params.phi_max, params.phi_coeff)
    held = I_raw < I_MIN_PHI
    I = np.where(held, I_MIN_PHI, I_raw)
    scale = params.rho_s * (params.d_p * gdot) ** 2
    p = scale / I**2
    # dP/deps = -2 P / I * dI/deps, zero where I is held
    dp = np.where(held, 0.0, -2.0 * p / I * d_inverse(safe, params.phi_max, params.phi_coeff))
    if params.phi_eps_min is not None:
        w = np.minimum(safe / params.phi_eps_min, 1.0)
        dw = np.where(safe < params.phi_eps_min, 2.0 * w / params.phi_eps_min, 0.0)
        p, dp = w**2 * p, w**2 * dp + dw * p
    return np.where(eps > 0.0, p, 0.0), np.where(eps > 0.0, dp, 0.0)


class InertialSpecBase(Frozen):
    """What the mu(I) and non-local case blocks share: Jop's law (from a material card or set
    here), the packing law that carries the load at rest, and the strain-rate regularisation."""

    material: str | None = Field(None, description="material card the coefficients were read from (as written)")
    mu_static: float = Field(ge=0.0, description="Jop et al.'s static friction mu_s [-]")
    mu_2: float = Field(gt=0.0, description="limiting friction at large I [-]")
    I_0: float = Field(gt=0.0, description="inertial-number scale [-]")
    pressure_law: Literal["johnson_jackson", "stiff"] = "johnson_jackson"
    eps_max: float = Field(gt=0.0, lt=1.0, description="packing limit [-]")
    eps_min: float = Field(0.5, ge=0.0, lt=1.0, description="onset of the eq 19 packing law [-]")
    Fr: float = Field(0.05, gt=0.0, description="coefficient of eq 19 [Pa]")
    r: float = Field(2.0, gt=0.0)
    s: float = Field(5.0, gt=0.0)
    gdot0: float = Field(0.0, ge=0.0, description="regularisation strain rate [1/s]")

    @model_validator(mode="after")
    def _jop_and_packing(self):
        if not self.mu_static < self.mu_2:
            raise ValueError(f"mu_static = {self.mu_static!r}: must be below mu_2 = {self.mu_2!r}")
        if self.pressure_law == "johnson_jackson" and not self.eps_min < self.eps_max:
            raise ValueError(f"eps_min = {self.eps_min!r}: must be below eps_max = {self.eps_max!r}")
        return self


class MuISpec(InertialSpecBase):
    """The mu(I) frictional block (docs/physics.md#mu-i)."""

    model: Literal["mu_i"]
    form: Literal["local", "regularised"] = "local"
    alpha: float = Field(1.9, gt=0.0, lt=2.0, description="Barker-Gray low-I branch constant [-]")
    mu_inf: float = Field(0.05, ge=0.0, description="Barker-Gray high-I quadratic coefficient [-]")
    dilatancy: Literal["none", "phi_I"] = "none"
    phi_form: Literal["linear", "ratio"] = "linear"
    phi_max: float = Field(0.63, gt=0.0, lt=1.0, description="phi(I) at I = 0 [-]")
    phi_coeff: float = Field(0.3, gt=0.0, description="a (linear) or b (ratio) of phi(I) [-]")
    phi_eps_min: float | None = Field(None, gt=0.0, lt=1.0, description="below this eps, P_phi is faded by "
                                      "(eps/phi_eps_min)^2 (None: not faded) [-]")
    mu_f_max: float | None = Field(None, gt=0.0, description="optional cap on mu_f [Pa s]")

    @model_validator(mode="after")
    def _branches(self):
        if self.dilatancy == "phi_I" and not self.phi_max <= self.eps_max:
            raise ValueError(f"phi_max = {self.phi_max!r}: must not exceed eps_max = {self.eps_max!r} (phi(I) is "
                             "the flowing state's fraction; the packing law takes over at eps_max)")
        if self.phi_eps_min is not None and not self.phi_eps_min <= self.phi_max:
            raise ValueError(f"phi_eps_min = {self.phi_eps_min!r}: must not exceed phi_max = {self.phi_max!r}")
        if self.form == "regularised" and self.mu_static < self.mu_2:
            try:
                RegularisedMuI(self.mu_static, self.mu_2, self.I_0, self.alpha, self.mu_inf)
            except ValueError as exc:
                raise ValueError(f"form = 'regularised': {exc}") from None
        return self

    def to_params(self, particles: Particles) -> MuIParams:
        return MuIParams(d_p=particles.d, rho_s=particles.rho_s, mu_static=self.mu_static, mu_2=self.mu_2,
                         I_0=self.I_0, form=self.form, alpha=self.alpha, mu_inf=self.mu_inf, dilatancy=self.dilatancy,
                         phi_form=self.phi_form, phi_max=self.phi_max, phi_coeff=self.phi_coeff,
                         phi_eps_min=self.phi_eps_min, pressure_law=self.pressure_law, eps_max=self.eps_max, eps_min=self.eps_min, Fr=self.Fr,
                         r=self.r, s=self.s, gdot0=self.gdot0, mu_f_max=self.mu_f_max)


def friction_coefficient(I, params: MuIParams):
    """mu(I) of the chosen form and d mu / dI."""
    if params.form == "regularised":
        return params.regularised_curve().mu(I)
    I = np.asarray(I, dtype=float)
    return mu_of_I(I, params.mu_static, params.mu_2, params.I_0), dmu_dI(I, params.mu_static, params.mu_2, params.I_0)


@register("frictional", "mu_i", MuIParams, spec=MuISpec, regularisation="gdot0",
          critical_pressure=mu_i_packing_pressure, monotone_limit=_monotone_limit, variants=_variants,
          rate_dependent_pressure=_rate_dependent)
def mu_i(eps_s, theta, div_v, strain_sq, params: MuIParams = MuIParams()) -> FrictionalResult:
    """The mu(I) frictional stress: local, regularised or compressible (module docstring).

    Parameters
    ----------
    eps_s : array [-]
    theta : array [m^2/s^2]   (unused; the common signature)
    div_v : array [1/s]       (unused: P_f does not depend on div v, lambda_f = 0)
    strain_sq : array, S:S [1/s^2]
    params : MuIParams

    Notes
    -----
    gamma_dot = sqrt(2 S:S), gamma_dot_r = sqrt(gamma_dot^2 + gdot0^2);
    P_f = P_pack(eps) + P_phi(eps, gamma_dot) (the second only with dilatancy = "phi_I");
    I = gamma_dot_r d_p sqrt(rho_s / P_f);  mu_f = mu(I) P_f / gamma_dot_r.
    p_c (the pressure at rest) is P_pack: with no shear P_phi vanishes. dp_f_deps is at fixed
    strain rate. Where P_f = 0, mu_f = 0.

    References
    ----------
    Jop, P.; Forterre, Y.; Pouliquen, O. Nature 2006, 441, 727-730.
    Barker, T.; Gray, J.M.N.T. J. Fluid Mech. 2017, 828, 5-32.
    da Cruz, F.; Emam, S.; Prochnow, M.; Roux, J.-N.; Chevoir, F. Phys. Rev. E 2005, 72, 021309.
    """
    p = params
    eps = np.asarray(eps_s, dtype=float)
    strain_sq = np.asarray(strain_sq, dtype=float)
    shape = np.broadcast_shapes(eps.shape, np.shape(theta), np.shape(div_v), strain_sq.shape)
    eps = np.broadcast_to(eps, shape)
    gdot = np.sqrt(2.0 * np.broadcast_to(strain_sq, shape))
    gdot_r = np.sqrt(gdot**2 + p.gdot0**2)
    p_c, dp_c = mu_i_packing_pressure(eps, p)
    if p.dilatancy == "phi_I":
        p_phi, dp_phi = dilatancy_pressure(eps, gdot, p)
        p_f, dp_f = p_c + p_phi, dp_c + dp_phi
    else:
        p_f, dp_f = p_c.copy(), dp_c.copy()
    # the floor keeps a state with no strain at all finite, as S-R-O's does (I2D_FLOOR)
    gdot_r = np.maximum(gdot_r, GDOT_FLOOR)
    loaded = p_f > 0.0
    # I from the closure's own pressure; where P_f = 0 there is no frictional stress at all
    I = np.where(loaded, gdot_r * p.d_p * np.sqrt(p.rho_s / np.where(loaded, p_f, 1.0)), 1.0)
    mu, _ = friction_coefficient(I, p)
    mu_f = np.where(loaded, mu * p_f / gdot_r, 0.0)
    mu_f, capped = _apply_cap(mu_f, p.mu_f_max)
    return FrictionalResult(p_c, dp_c, p_f, dp_f, mu_f, capped, np.zeros(shape))


__all__ = ["MuIParams", "MuISpec", "mu_i", "dilatancy_pressure", "friction_coefficient", "mu_i_packing_pressure",
           "I_MIN_PHI"]
