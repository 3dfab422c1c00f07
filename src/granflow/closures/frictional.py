"""Frictional stress models: Schaeffer / Syamlal-Rogers-O'Brien (eqs 17-18) and
Srivastava-Sundaresan in the paper's simplified form (eqs 19-21).

Kind ``"frictional"``: ``func(eps_s, theta, div_v, strain_sq, params) -> FrictionalResult``,
with ``strain_sq`` = S:S, the double contraction of the deviatoric strain rate
(``granflow.closures.strain``), I_2D = S:S/2.

The paper's 10^25 is in dyn/cm^2: 1e24 Pa in SI (docs/physics.md#units).

Every frictional closure returns what an implicit solver needs (``FrictionalResult``): the
pressures with their eps derivatives and ``lambda_f``, the slope -dP_f/d(div v) at div v = 0
that a solver puts into its momentum matrix as a frictional bulk viscosity. Each is
registered with its case block (``SchaefferSpec``, ``SrivastavaSundaresanSpec``: the
``[frictional]`` table of a case file, selected by ``model``) and its capabilities
(``granflow.closures._registry``). Every frictional case block has ``eps_max``, the packing
limit the wall closure and the case checks use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from math import radians, sin, sqrt
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from granflow.closures._registry import register
from granflow.spec import Frozen, Particles

#: Stiff packing law of eqs 17 and 19 above eps_max: P_c = PC_STIFF (eps - eps_max)^PC_EXPONENT.
PC_STIFF = 1.0e24   # [Pa] = 1e25 dyn/cm^2
PC_EXPONENT = 10
#: Floors that only keep a division finite at a state with no strain at all; far below any
#: strain rate a flow reaches, so they change no result at a state that has one.
I2D_FLOOR = 1.0e-30   # [1/s^2]
ZETA_FLOOR = 1.0e-30  # [1/s]


class FrictionalResult(NamedTuple):
    p_c: np.ndarray        #: critical (plastic) pressure [Pa]
    dp_c_deps: np.ndarray  #: d p_c / d eps_s [Pa]
    p_f: np.ndarray        #: frictional pressure [Pa]
    dp_f_deps: np.ndarray  #: d p_f / d eps_s at fixed strain rate and theta [Pa]
    mu_f: np.ndarray       #: frictional shear viscosity [Pa s] (after the cap, if any)
    capped: np.ndarray     #: bool, True where mu_f_max limited mu_f
    lambda_f: np.ndarray   #: -d p_f / d(div v) at div v = 0: frictional bulk viscosity [Pa s]


def _stiff_branch(eps, eps_max):
    """1e24 Pa (eps - eps_max)^10 and its derivative, zero at and below eps_max."""
    over = np.maximum(eps - eps_max, 0.0)
    return PC_STIFF * over**PC_EXPONENT, PC_STIFF * PC_EXPONENT * over ** (PC_EXPONENT - 1)


def _apply_cap(mu_f, mu_f_max):
    if mu_f_max is None:
        return mu_f, np.zeros(mu_f.shape, dtype=bool)
    capped = mu_f > mu_f_max
    return np.where(capped, mu_f_max, mu_f), capped


def _check_common(delta, eps_max, mu_f_max):
    if not 0.0 < delta < np.pi / 2:
        raise ValueError(f"delta = {delta!r} rad: the internal friction angle must lie in (0, pi/2)")
    if not 0.0 < eps_max < 1.0:
        raise ValueError(f"eps_max = {eps_max!r}: allowed 0 < eps_max < 1")
    if mu_f_max is not None and not mu_f_max > 0.0:
        raise ValueError(f"mu_f_max = {mu_f_max!r} Pa s: allowed > 0, or None for no cap")


@dataclass(frozen=True)
class SchaefferParams:
    """Coefficients of the S-R-O (Schaeffer) model.

    Attributes
    ----------
    delta : angle of internal friction [rad]
    eps_max : packing limit where friction starts [-]
    mu_f_max : optional cap on mu_f [Pa s]; None (default) means uncapped, as in the paper
    gdot0 : regularisation strain rate [1/s]: mu_f uses sqrt(I_2D + gdot0^2/4); 0 (default)
        is the paper's law. A solver may continue gdot0 down to 0 (docs/numerics.md#couette-solver).
    """

    delta: float = radians(28.5)
    eps_max: float = 0.65
    mu_f_max: float | None = None
    gdot0: float = 0.0

    def __post_init__(self):
        _check_common(self.delta, self.eps_max, self.mu_f_max)
        if self.gdot0 < 0.0:
            raise ValueError(f"gdot0 = {self.gdot0!r} 1/s: allowed >= 0")


def sro_critical_pressure(eps_s, params: SchaefferParams):
    """P_c of the S-R-O model (eq 17) and d P_c / d eps."""
    return _stiff_branch(np.asarray(eps_s, dtype=float), params.eps_max)


class FrictionalSpecBase(Frozen):
    """What every frictional case block has: the friction angle, the packing limit and the
    optional viscosity cap."""

    delta_deg: float = Field(28.5, gt=0.0, lt=90.0, description="internal friction angle [deg]")
    eps_max: float = Field(gt=0.0, lt=1.0, description="packing limit [-]")
    mu_f_max: float | None = Field(None, gt=0.0, description="optional cap on mu_f [Pa s]")


class SchaefferSpec(FrictionalSpecBase):
    """S-R-O (Schaeffer) frictional block, eqs 17-18."""

    model: Literal["schaeffer"]
    gdot0: float = Field(0.0, ge=0.0, description="regularisation strain rate [1/s]")

    def to_params(self, particles: Particles) -> SchaefferParams:
        return SchaefferParams(delta=math.radians(self.delta_deg), eps_max=self.eps_max,
                               mu_f_max=self.mu_f_max, gdot0=self.gdot0)


@register("frictional", "schaeffer", SchaefferParams, spec=SchaefferSpec, regularisation="gdot0",
          theta_floor_above_packing=True, critical_pressure=sro_critical_pressure)
def schaeffer(eps_s, theta, div_v, strain_sq, params: SchaefferParams = SchaefferParams()) -> FrictionalResult:
    """Schaeffer (1987) / Syamlal-Rogers-O'Brien (1993) frictional stress, eqs 17-18.

    Parameters
    ----------
    eps_s : array [-]
    theta : array [m^2/s^2]   (unused; kept for the common signature)
    div_v : array [1/s]       (unused; kept for the common signature)
    strain_sq : array, S:S [1/s^2]
    params : SchaefferParams

    Notes
    -----
    P_f = P_c = 1e24 Pa (eps - eps_max)^10 for eps > eps_max, else 0       (eq 17)
    mu_f = P_c sin(delta) / (2 sqrt(I_2D)),  I_2D = S:S/2                  (eq 18)
    with sqrt(I_2D) floored at a tiny value and an optional cap mu_f_max.

    References
    ----------
    Schaeffer, D.G. J. Diff. Eq. 1987, 66, 19-50.
    Syamlal, M.; Rogers, W.; O'Brien, T.J. MFIX documentation: theory guide, DOE/METC-94/1004, 1993.
    """
    eps = np.asarray(eps_s, dtype=float)
    strain_sq = np.asarray(strain_sq, dtype=float)
    shape = np.broadcast_shapes(eps.shape, np.shape(theta), np.shape(div_v), strain_sq.shape)
    eps = np.broadcast_to(eps, shape)
    p_c, dp_c = sro_critical_pressure(eps, params)
    i2d = 0.5 * np.broadcast_to(strain_sq, shape) + 0.25 * params.gdot0**2
    mu_f = p_c * sin(params.delta) / (2.0 * np.sqrt(np.maximum(i2d, I2D_FLOOR)))
    mu_f, capped = _apply_cap(mu_f, params.mu_f_max)
    # P_f = P_c does not depend on div v: no frictional bulk viscosity
    return FrictionalResult(p_c, dp_c, p_c.copy(), dp_c.copy(), mu_f, capped, np.zeros(shape))


@dataclass(frozen=True)
class SrivastavaSundaresanParams:
    """Coefficients of the S-S model in the paper's simplified form.

    Attributes
    ----------
    d_p : particle diameter, for zeta = sqrt(S:S + Theta/d_p^2) [m]
    delta : angle of internal friction [rad]
    eps_max : packing limit [-]
    eps_min : solids fraction where friction starts [-]
    Fr, r, s : coefficients of eq 19 [Pa], [-], [-] (MFIX: 0.5 dyn/cm^2, 2, 5)
    n_compaction : exponent n of eqs 20-21 under compaction (div v < 0) [-]; under dilation
        n = sqrt(3)/(2 sin delta)
    pc_form : "paper" (eq 19 as printed) or "continuous" (P_c continued linearly above
        eps_max - pc_delta with its slope there, as later MFIX releases do)
    pc_delta : where the "continuous" form leaves eq 19 [-]
    mu_f_max : optional cap on mu_f [Pa s]; None (default) means uncapped
    """

    d_p: float = 1.0e-3
    delta: float = radians(28.5)
    eps_max: float = 0.65
    eps_min: float = 0.5
    Fr: float = 0.05
    r: float = 2.0
    s: float = 5.0
    n_compaction: float = 1.03
    pc_form: str = "paper"
    pc_delta: float = 0.01
    mu_f_max: float | None = None

    def __post_init__(self):
        _check_common(self.delta, self.eps_max, self.mu_f_max)
        if not 0.0 <= self.eps_min < self.eps_max:
            raise ValueError(f"eps_min = {self.eps_min!r}: allowed 0 <= eps_min < eps_max = {self.eps_max!r}")
        if not self.d_p > 0.0:
            raise ValueError(f"d_p = {self.d_p!r} m: allowed > 0")
        if self.pc_form not in ("paper", "continuous"):
            raise ValueError(f"pc_form = {self.pc_form!r}: allowed 'paper' or 'continuous'")
        if self.pc_form == "continuous" and not 0.0 < self.pc_delta < self.eps_max - self.eps_min:
            raise ValueError(
                f"pc_delta = {self.pc_delta!r}: allowed 0 < pc_delta < eps_max - eps_min = "
                f"{self.eps_max - self.eps_min!r}"
            )
        if not self.n_compaction > 1.0:
            raise ValueError(f"n_compaction = {self.n_compaction!r}: allowed > 1")

    @property
    def n_dilation(self) -> float:
        """n = sqrt(3) / (2 sin delta) under dilation (div v >= 0) [-]."""
        return sqrt(3.0) / (2.0 * sin(self.delta))


def _pc_eq19(eps, p: SrivastavaSundaresanParams):
    """Eq 19 below eps_max: Fr (eps - eps_min)^r / (eps_max - eps)^s and its derivative.

    d P_c/d eps = P_c (r/(eps - eps_min) + s/(eps_max - eps)) on eps_min < eps < eps_max.
    """
    inside = (eps > p.eps_min) & (eps < p.eps_max)
    a = np.where(inside, eps - p.eps_min, 1.0)
    b = np.where(inside, p.eps_max - eps, 1.0)
    pc = np.where(inside, p.Fr * a**p.r / b**p.s, 0.0)
    dpc = np.where(inside, pc * (p.r / a + p.s / b), 0.0)
    return pc, dpc


def ss_critical_pressure(eps_s, params: SrivastavaSundaresanParams):
    """P_c of the S-S model (eq 19, or its continuous variant) and d P_c / d eps.

    ``"paper"``: eq 19 with the stiff 1e24 Pa (eps - eps_max)^10 law at and above eps_max
    (eq 19 is singular at eps_max itself; the value there is taken from the upper branch).
    ``"continuous"``: eq 19 up to eps_c = eps_max - pc_delta, then
    P_c(eps_c) + P_c'(eps_c) (eps - eps_c) for every eps above, which is continuous with a
    continuous slope and monotone.
    """
    eps = np.asarray(eps_s, dtype=float)
    p = params
    if p.pc_form == "paper":
        pc, dpc = _pc_eq19(eps, p)
        stiff, dstiff = _stiff_branch(eps, p.eps_max)
        upper = eps >= p.eps_max
        return np.where(upper, stiff, pc), np.where(upper, dstiff, dpc)
    eps_c = p.eps_max - p.pc_delta
    pc_c, dpc_c = (float(v) for v in _pc_eq19(np.array(eps_c), p))
    pc, dpc = _pc_eq19(eps, p)
    upper = eps > eps_c
    return np.where(upper, pc_c + dpc_c * (eps - eps_c), pc), np.where(upper, dpc_c, dpc)


class SrivastavaSundaresanSpec(FrictionalSpecBase):
    """S-S frictional block, eqs 19-21."""

    model: Literal["srivastava_sundaresan"]
    eps_min: float = Field(ge=0.0, lt=1.0, description="friction onset [-]")
    Fr: float = Field(0.05, gt=0.0, description="coefficient of eq 19 [Pa]")
    r: float = Field(2.0, gt=0.0)
    s: float = Field(5.0, gt=0.0)
    n_compaction: float = Field(1.03, gt=1.0)
    pc_form: Literal["paper", "continuous"] = "paper"
    pc_delta: float = Field(0.01, gt=0.0)

    @model_validator(mode="after")
    def _order(self):
        if not self.eps_min < self.eps_max:
            raise ValueError(f"eps_min = {self.eps_min!r}: must be below eps_max = {self.eps_max!r}")
        if self.pc_form == "continuous" and not self.pc_delta < self.eps_max - self.eps_min:
            raise ValueError(f"pc_delta = {self.pc_delta!r}: must be below eps_max - eps_min")
        return self

    def to_params(self, particles: Particles) -> SrivastavaSundaresanParams:
        return SrivastavaSundaresanParams(
            d_p=particles.d, delta=math.radians(self.delta_deg), eps_max=self.eps_max,
            eps_min=self.eps_min, Fr=self.Fr, r=self.r, s=self.s, n_compaction=self.n_compaction,
            pc_form=self.pc_form, pc_delta=self.pc_delta, mu_f_max=self.mu_f_max)


def _ss_monotone_limit(params: SrivastavaSundaresanParams) -> float:
    """Eq 19 as printed is singular at eps_max (P_c -> inf from below, ~0 just above), so its
    monotone branch ends there; the continuous form rises without bound up to 1."""
    return params.eps_max if params.pc_form == "paper" else 1.0


@register("frictional", "srivastava_sundaresan", SrivastavaSundaresanParams, spec=SrivastavaSundaresanSpec,
          critical_pressure=ss_critical_pressure, monotone_limit=_ss_monotone_limit)
def srivastava_sundaresan(
    eps_s, theta, div_v, strain_sq, params: SrivastavaSundaresanParams = SrivastavaSundaresanParams()
) -> FrictionalResult:
    """Srivastava & Sundaresan (2003) frictional stress, simplified as in the paper (eqs 19-21).

    Parameters
    ----------
    eps_s : array [-]
    theta : array, Theta_s [m^2/s^2]
    div_v : array, div v_s of the current iterate [1/s]
    strain_sq : array, S:S [1/s^2]
    params : SrivastavaSundaresanParams

    Notes
    -----
    zeta = sqrt(S:S + Theta/d_p^2); n = n_compaction if div v < 0 else sqrt(3)/(2 sin delta).

    * eq 20: P_f/P_c = (1 - div v / (n sqrt2 sin(delta) zeta))^(n-1); where the bracket is
      negative (strong dilation) P_f = 0; div v = 0 gives P_f = P_c.
    * eq 21: mu_f = sin(delta)/sqrt2 P_f/zeta {n - (n-1) (P_f/P_c)^(1/(n-1))}.
      Under strong compaction, where the brace would go negative, P_f/P_c is held at
      (n/(n-1))^(n-1) and mu_f = 0 (MFIX's treatment).

    An optional cap mu_f_max limits mu_f.

    References
    ----------
    Srivastava, A.; Sundaresan, S. Powder Technol. 2003, 129, 72-85.
    """
    p = params
    eps = np.asarray(eps_s, dtype=float)
    shape = np.broadcast_shapes(eps.shape, np.shape(theta), np.shape(div_v), np.shape(strain_sq))
    eps = np.broadcast_to(eps, shape)
    theta = np.broadcast_to(np.asarray(theta, dtype=float), shape)
    div_v = np.broadcast_to(np.asarray(div_v, dtype=float), shape)
    strain_sq = np.broadcast_to(np.asarray(strain_sq, dtype=float), shape)

    p_c, dp_c = ss_critical_pressure(eps, p)
    sin_d = sin(p.delta)
    zeta = np.maximum(np.sqrt(strain_sq + theta / p.d_p**2), ZETA_FLOOR)
    n = np.where(div_v < 0.0, p.n_compaction, p.n_dilation)
    bracket = 1.0 - div_v / (n * sqrt(2.0) * sin_d * zeta)
    # the brace of eq 21 equals n - (n-1) * bracket; it is negative past bracket = n/(n-1)
    bracket_cap = n / (n - 1.0)
    dilated_out = bracket < 0.0
    over_compacted = bracket > bracket_cap
    b = np.clip(bracket, 0.0, bracket_cap)
    ratio = np.where(dilated_out, 0.0, b ** (n - 1.0))
    brace = np.where(over_compacted | dilated_out, 0.0, n - (n - 1.0) * b)
    p_f = p_c * ratio
    mu_f = sin_d / sqrt(2.0) * p_f / zeta * brace
    mu_f, capped = _apply_cap(mu_f, p.mu_f_max)
    # the slope of eq 20 at div v = 0 (n of the current sign of div v): P_f ~ P_c - lambda_f div v
    lambda_f = p_c * (n - 1.0) / (n * np.sqrt(2.0) * np.sin(p.delta) * zeta)
    return FrictionalResult(p_c, dp_c, p_f, dp_c * ratio, mu_f, capped, lambda_f)
