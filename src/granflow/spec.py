"""The base of every case block: an immutable pydantic model that refuses unknown keys.

Case kinds (``granflow.io``) and the case blocks registered beside each closure
(``granflow.closures``) both derive from :class:`Frozen`, so one set of rules (frozen, no
unknown keys) holds for every key a user can write.
"""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class Frozen(BaseModel):
    """Base of every case block: immutable, unknown keys refused, every number finite (no inf
    or NaN in any float field), and strict types: a float field takes a float or an int, a bool
    field only true / false, an int field only an int, a string field only a string (nothing
    converted quietly: ``t_end = true`` or ``no_slip = "yes"`` are refused)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)


class Particles(Frozen):
    """The particles: diameter d [m], material density rho_s [kg/m^3], restitution e [-]."""

    d: float = Field(gt=0.0, description="particle diameter [m]")
    rho_s: float = Field(gt=0.0, description="particle material density [kg/m^3]")
    e: float = Field(gt=0.0, le=1.0, description="particle-particle restitution coefficient [-]")
