"""Measurement module: exact strip areas, binned means, temperature about the local mean,
block standard errors."""
import math

import numpy as np
import pytest

from granflow.dem.measure import ProfileAccumulator, block_standard_error, segment_area_below, strip_areas


def test_dem_segment_area_limits_and_half():
    r = 0.3
    assert segment_area_below(-r, r) == 0.0
    assert segment_area_below(r, r) == pytest.approx(math.pi * r * r, rel=1e-15)
    assert segment_area_below(0.0, r) == pytest.approx(0.5 * math.pi * r * r, rel=1e-15)


def test_dem_segment_area_against_quadrature():
    # independent: midpoint-rule integral of the chord length 2 sqrt(r^2 - s^2)
    r, t = 1.0, 0.37
    s = np.linspace(-r, t, 200001)
    mid = 0.5 * (s[1:] + s[:-1])
    quad = np.sum(2 * np.sqrt(r * r - mid**2) * np.diff(s))
    assert segment_area_below(t, r) == pytest.approx(quad, rel=1e-8)


def test_dem_strip_areas_partition_the_disks():
    rng = np.random.default_rng(0)
    y = rng.uniform(0.1, 0.9, 50)
    r = rng.uniform(0.01, 0.05, 50)
    edges = np.linspace(0.0, 1.0, 13)
    a = strip_areas(y, r, edges)
    assert a.sum() == pytest.approx(np.sum(math.pi * r * r), rel=1e-12)
    assert np.all(a >= 0)


def test_dem_profiles_and_theta_about_local_mean():
    """Bin 0 particles move at u = 1 + noise, bin 1 at u = -2 + noise: u is the bin mean and
    Theta the half sum of the variances about it (not about the global mean)."""
    rng = np.random.default_rng(1)
    acc = ProfileAccumulator(L=1.0, Ly=1.0, n_bins=2, samples_per_block=10)
    n = 400
    for _ in range(40):
        y = np.r_[np.full(n, 0.25), np.full(n, 0.75)]
        vx = np.r_[1 + 0.1 * rng.standard_normal(n), -2 + 0.3 * rng.standard_normal(n)]
        vy = np.r_[0.2 * rng.standard_normal(n), 0.1 * rng.standard_normal(n)]
        acc.sample(y, vx, vy, np.full(2 * n, 0.001))
    res = acc.result()
    assert res["n_blocks"] == 4
    np.testing.assert_allclose(res["u"], [1.0, -2.0], atol=0.01)
    np.testing.assert_allclose(res["theta"], [0.5 * (0.01 + 0.04), 0.5 * (0.09 + 0.01)], rtol=0.05)
    # area: n disks of area pi r^2 per strip of area 0.5
    np.testing.assert_allclose(res["eps_s"], n * math.pi * 1e-6 / 0.5, rtol=1e-12)
    assert np.all(res["se_u"] > 0) and np.all(res["se_u"] < 0.01)


def test_dem_block_standard_error():
    v = np.array([1.0, 2.0, 3.0, 4.0])
    assert block_standard_error(v) == pytest.approx(np.std(v, ddof=1) / 2.0)
    with pytest.raises(ValueError, match="n_bins"):
        ProfileAccumulator(1.0, 1.0, 0, 1)
