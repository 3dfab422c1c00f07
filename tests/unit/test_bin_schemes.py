"""The limited second-order face values of the bin solver (numerics.eps_scheme, momentum_scheme).

Expected values come from the definitions: a TVD limiter psi(r) has psi(1) = 1, psi = 0 at an
extremum (r <= 0) and 0 <= psi(r) <= min(2 r, 2) (Sweby 1984); the MUSCL face value of a linear
profile is the exact midpoint value; the limited upwind derivative of a smooth monotone
function is second-order accurate where first-order upwind is first-order.
"""
import numpy as np
import pytest

from granflow.continuum.bin_limiters import convection_correction as _convection_correction, limited_slope as _limited_slope, tvd_corrections as _tvd_corrections

LIMITERS = ("minmod", "van_leer", "superbee")


@pytest.mark.parametrize("limiter", LIMITERS)
def test_limited_slope_is_tvd(limiter):
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=5000), rng.normal(size=5000)
    slope = _limited_slope(a, b, limiter)
    r = a / b
    psi = slope / b
    up = r > 0
    assert np.all(slope[~up] == 0.0)                       # extremum: first order
    assert np.all(psi[up] >= 0.0)
    assert np.all(psi[up] <= np.minimum(2.0 * r[up], 2.0) + 1e-12)
    assert np.allclose(_limited_slope(b, b, limiter), b)   # psi(1) = 1


@pytest.mark.parametrize("limiter", LIMITERS)
def test_tvd_faces_are_exact_for_a_linear_profile(limiter):
    ny, nx = 7, 6
    j, i = np.mgrid[0:ny, 0:nx]
    eps = 0.2 + 0.01 * i + 0.03 * j
    rng = np.random.default_rng(2)
    u = rng.choice([-1.0, 1.0], size=(ny, nx + 1))
    v = rng.choice([-1.0, 1.0], size=(ny + 1, nx))
    solid = np.zeros((ny, nx), dtype=bool)
    cx, cy = _tvd_corrections(eps, u, v, limiter, solid)
    up_x = np.where(u[:, 1:-1] > 0, eps[:, :-1], eps[:, 1:])
    face_x = up_x + cx[:, 1:-1]
    mid_x = 0.5 * (eps[:, :-1] + eps[:, 1:])
    # faces whose upwind-upwind cell exists: x-faces 2..nx-2 have it for either direction
    assert np.allclose(face_x[:, 1:-1], mid_x[:, 1:-1], atol=1e-15)
    up_y = np.where(v[1:-1] > 0, eps[:-1], eps[1:])
    face_y = up_y + cy[1:-1]
    mid_y = 0.5 * (eps[:-1] + eps[1:])
    assert np.allclose(face_y[1:-1], mid_y[1:-1], atol=1e-15)
    # domain-boundary faces carry no correction
    assert np.all(cx[:, [0, -1]] == 0.0) and np.all(cy[[0, -1]] == 0.0)


@pytest.mark.parametrize("limiter", LIMITERS)
def test_tvd_faces_stay_between_their_two_cells(limiter):
    """No new extrema: on rough data every face value lies between the cells it separates,
    so a face next to an empty cell never carries more than its donor (eps >= 0)."""
    rng = np.random.default_rng(3)
    ny, nx = 12, 9
    eps = rng.uniform(0.0, 0.65, size=(ny, nx))
    eps[rng.uniform(size=eps.shape) < 0.3] = 0.0
    u = rng.normal(size=(ny, nx + 1))
    v = rng.normal(size=(ny + 1, nx))
    cx, cy = _tvd_corrections(eps, u, v, limiter, np.zeros((ny, nx), dtype=bool))
    fx = np.where(u[:, 1:-1] > 0, eps[:, :-1], eps[:, 1:]) + cx[:, 1:-1]
    lo, hi = np.minimum(eps[:, :-1], eps[:, 1:]), np.maximum(eps[:, :-1], eps[:, 1:])
    assert np.all(fx >= lo - 1e-15) and np.all(fx <= hi + 1e-15)
    fy = np.where(v[1:-1] > 0, eps[:-1], eps[1:]) + cy[1:-1]
    lo, hi = np.minimum(eps[:-1], eps[1:]), np.maximum(eps[:-1], eps[1:])
    assert np.all(fy >= lo - 1e-15) and np.all(fy <= hi + 1e-15)


def _derivative_error(n, limiter, sign, axis):
    """Max error of the limited upwind estimate of dq/dx for q = exp(x) on [0, 1]."""
    x = np.linspace(0.0, 1.0, n)
    h = x[1] - x[0]
    q1 = np.exp(x)
    w1 = np.full(n, sign)
    q = np.stack([q1] * 3, axis=1 - axis) if axis == 0 else np.stack([q1] * 3, axis=0)
    w = np.stack([w1] * 3, axis=1 - axis) if axis == 0 else np.stack([w1] * 3, axis=0)
    up = np.zeros_like(q)
    qm = np.moveaxis(q, axis, 0)
    upm = np.moveaxis(up, axis, 0)
    if sign > 0:
        upm[1:] = qm[1:] - qm[:-1]
    else:
        upm[:-1] = qm[1:] - qm[:-1]
    extra = 0.0 if limiter == "upwind" else _convection_correction(q, w, axis, limiter) / sign
    est = np.moveaxis((up + extra) / h, axis, 0)[3:-3]
    exact = np.exp(x)[3:-3]
    return float(np.max(np.abs(est - exact[:, None])))


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("limiter", LIMITERS)
def test_convection_correction_is_second_order(limiter, sign, axis):
    errs = [_derivative_error(n, limiter, sign, axis) for n in (41, 81, 161)]
    order = np.log2(errs[1] / errs[2])
    assert order > 1.8, (errs, order)
    # ... where plain upwind is first order (the reference the correction improves on)
    up = [_derivative_error(n, "upwind", sign, axis) for n in (81, 161)]
    assert 0.9 < np.log2(up[0] / up[1]) < 1.1
    assert errs[2] < 0.1 * up[1]
