"""A frictional closure registered here, in the test, runs through both continuum solvers.

The closure contract (``granflow.closures.register`` with ``spec=`` and capabilities) is
complete when a new model needs no solver code: this file registers a constant-friction
Coulomb law, ``test_coulomb`` (P_f = P_c = A (eps - eps_max)^m above eps_max, mu_f =
mu_c P_f / (2 sqrt(I_2D + gdot0^2/4))), selects it from a case file's ``[frictional]`` table,
and runs the Couette and the bin solvers on it.

Expected values: with A = 1e24 Pa, m = 10 and mu_c = sin(28.5 deg) the law is the Schaeffer
law of eqs 17-18 written independently here, so both solvers must reproduce their S-R-O
results (to round-off: the two codes order a few operations differently). A larger mu_c must
change the result (the solver uses the closure it was given, not a built-in one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pytest
from pydantic import Field

import granflow
from granflow.errors import InputError
from granflow import closures
from granflow.closures._registry import unregister
from granflow.closures.frictional import FrictionalResult
from granflow.spec import Frozen, Particles

NAME = "test_coulomb"


@dataclass(frozen=True)
class CoulombParams:
    mu_c: float
    eps_max: float
    gdot0: float = 0.0
    a: float = 1.0e24      # [Pa]
    m: float = 10.0


class CoulombSpec(Frozen):
    model: Literal["test_coulomb"]
    mu_c: float = Field(gt=0.0)
    eps_max: float = Field(gt=0.0, lt=1.0)
    gdot0: float = Field(0.0, ge=0.0)

    def to_params(self, particles: Particles) -> CoulombParams:
        return CoulombParams(mu_c=self.mu_c, eps_max=self.eps_max, gdot0=self.gdot0)


def coulomb(eps_s, theta, div_v, strain_sq, params: CoulombParams) -> FrictionalResult:
    eps = np.asarray(eps_s, dtype=float)
    shape = np.broadcast_shapes(eps.shape, np.shape(theta), np.shape(div_v), np.shape(strain_sq))
    over = np.broadcast_to(np.maximum(eps - params.eps_max, 0.0), shape)
    p_c = params.a * over**params.m
    dp_c = params.a * params.m * over ** (params.m - 1.0)
    sqrt_i2d = np.sqrt(np.maximum(0.5 * np.broadcast_to(strain_sq, shape) + 0.25 * params.gdot0**2, 1e-30))
    mu_f = params.mu_c * p_c / (2.0 * sqrt_i2d)
    zero = np.zeros(shape)
    return FrictionalResult(p_c, dp_c, p_c, dp_c, mu_f, zero.astype(bool), zero)


@pytest.fixture(scope="module")
def registered():
    closures.register("frictional", NAME, CoulombParams, spec=CoulombSpec, regularisation="gdot0",
                      theta_floor_above_packing=True)(coulomb)
    yield
    unregister("frictional", NAME)


SRO_ANGLE = math.sin(math.radians(28.5))


def _couette(case_file, frictional=None):
    case = granflow.load_case(case_file)
    if frictional is not None:
        data = case.model_dump(mode="json")
        data["frictional"] = frictional
        case = granflow.load_case(data)
    return granflow.run(case)


def test_the_case_file_selects_the_registered_closure(registered):
    case = granflow.load_case("cases/couette_sro.toml")
    data = case.model_dump(mode="json")
    data["frictional"] = {"model": NAME, "mu_c": 0.5, "eps_max": 0.9, "gdot0": 1e-3}
    loaded = granflow.load_case(data)
    assert isinstance(loaded.frictional, CoulombSpec)
    # its own keys are validated by its own block
    data["frictional"]["mu_c"] = -1.0
    with pytest.raises(InputError, match="mu_c"):
        granflow.load_case(data)
    # and the capability "needs a regularisation" is enforced without naming the closure
    data["frictional"].update(mu_c=0.5, gdot0=0.0)
    with pytest.raises(InputError, match="gdot0"):
        granflow.load_case(data)


def test_couette_runs_the_foreign_closure(registered):
    ref = _couette("cases/couette_sro.toml")
    fr = granflow.load_case("cases/couette_sro.toml").frictional
    same = _couette("cases/couette_sro.toml", {"model": NAME, "mu_c": SRO_ANGLE, "eps_max": fr.eps_max, "gdot0": fr.gdot0})
    for k in ("eps_s", "u", "theta"):
        np.testing.assert_allclose(same[k].values, ref[k].values, rtol=1e-8, atol=1e-12 * float(np.abs(ref[k]).max()))
    stiffer = _couette("cases/couette_sro.toml", {"model": NAME, "mu_c": 3 * SRO_ANGLE, "eps_max": fr.eps_max,
                                                  "gdot0": fr.gdot0})
    assert np.max(np.abs(stiffer["u"].values - ref["u"].values)) > 1e-3 * float(np.abs(ref["u"]).max())


#: the small bin of tests/verification/test_bin_discharge.py
SMALL = ["numerics.dx=0.01", "numerics.dy=0.01", "numerics.dy_fine=0.01", "geometry.orifice=0.02", "geometry.height=0.2",
         "geometry.fill_height=0.15", "geometry.extension=0.02"]


def _bin(frictional=None, steps=30):
    from granflow.continuum.bin2d import BinModel

    case = granflow.load_case("cases/bin_sro.toml", SMALL)
    if frictional is not None:
        data = case.model_dump(mode="json")
        data["frictional"] = frictional
        case = granflow.load_case(data)
    m = BinModel(case)
    for _ in range(steps):
        m.step()
    return m


def test_bin_runs_the_foreign_closure(registered):
    ref = _bin()
    eps_max = granflow.load_case("cases/bin_sro.toml").frictional.eps_max
    same = _bin({"model": NAME, "mu_c": SRO_ANGLE, "eps_max": eps_max})
    assert same.time == pytest.approx(ref.time, rel=1e-12)
    for k in ("eps", "u", "v", "theta"):
        a, b = getattr(same, k), getattr(ref, k)
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9 * float(np.abs(b).max()))
    other = _bin({"model": NAME, "mu_c": 3 * SRO_ANGLE, "eps_max": eps_max})
    assert np.max(np.abs(other.v - ref.v)) > 1e-3 * float(np.abs(ref.v).max())
