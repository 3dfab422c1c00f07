"""The base of every case block: an immutable pydantic model that refuses unknown keys.

Case kinds (``granflow.io``) and the case blocks registered beside each closure
(``granflow.closures``) both derive from :class:`Frozen`, so one set of rules (frozen, no
unknown keys) holds for every key a user can write.
"""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class Frozen(BaseModel):
    """Base of every case block: immutable, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class Particles(Frozen):
    """The particles: diameter d [m], material density rho_s [kg/m^3], restitution e [-]."""

    d: float = Field(gt=0.0, description="particle diameter [m]")
    rho_s: float = Field(gt=0.0, description="particle material density [kg/m^3]")
    e: float = Field(gt=0.0, le=1.0, description="particle-particle restitution coefficient [-]")
