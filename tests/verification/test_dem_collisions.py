"""DEM contact law against the analytic linear spring-dashpot solution.

Reference (granflow.dem.contact module docstring): m_eff delta'' + m_eff gamma_n delta' +
k_n delta = 0 gives delta(t) = (v0/omega) exp(-gamma_n t/2) sin(omega t), contact time
t_c = pi/omega, restitution e = exp(-gamma_n t_c/2); a wall is a body of infinite mass, so
m_eff = m there. Tangential (sliding) impulse = mu * integral |F_n| dt over the contact.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from granflow.dem import Box, DEMSystem, HookeHistory
from granflow.dem.contact import contact_time, gamma_n_from_restitution

m = 1.0e-3          # 1 g (DESIGN.md section 3)
d = 0.01
r = 0.5 * d
K_OVER_M = 8.0e10   # the paper's k/m


def law(e=0.8, e_w=0.8, mu=0.5, mu_w=0.5, k_over_m=K_OVER_M):
    return HookeHistory.from_restitution(m, k_over_m, k_over_m, e, e_w, mu, mu_w)


def open_box():
    return Box(L=20 * d, Ly=20 * d, walls=False, periodic_y=True)


def wall_box(g_y=0.0, U_lo=0.0):
    return Box(L=20 * d, Ly=20 * d, walls=True, U_lo=U_lo, g_y=g_y)


def binary(e, n_per_tc, v0=1.0):
    """Head-on collision of two disks; returns (measured e, measured t_c, analytic t_c, dt)."""
    lw = law(e=e)
    tc = lw.pair_contact_time(0.5 * m)
    dt = tc / n_per_tc
    gap = 0.5 * v0 * dt * 3.3  # contact starts a few steps in, at a fractional step
    s = DEMSystem([0.05, 0.05 + d + gap], [0.1, 0.1], [0.5 * v0, -0.5 * v0], [0, 0], [0, 0],
                  r, m, open_box(), lw, dt, 0.1 * d)
    steps_in_contact = 0
    for _ in range(int(3 * n_per_tc) + 10):
        s.run(1)
        x = s.field("x")
        if abs(x[1] - x[0]) < d:
            steps_in_contact += 1
    vx = s.field("vx")
    return (vx[1] - vx[0]) / v0, steps_in_contact * dt, tc, dt


@pytest.mark.parametrize("e", [0.8, 0.5, 1.0])
def test_dem_binary_restitution_and_contact_time(e):
    # at the case resolution dt = t_c/50: within 2 % of e and 2 steps of t_c. The dashpot
    # sees the half-step velocity (as in LAMMPS), an O(dt) error in e, 1.5 % at e = 0.5
    e_meas, tc_meas, tc, dt = binary(e, 50)
    assert e_meas == pytest.approx(e, rel=2e-2)
    assert abs(tc_meas - tc) <= 2 * dt
    # refined 8x: the error falls about 8x (first order); e = 1 is exact to O(dt^2)
    e_fine, tc_fine, _, dt_f = binary(e, 400)
    assert e_fine == pytest.approx(e, rel=3e-3)
    assert abs(tc_fine - tc) <= 2 * dt_f
    if e < 1.0:
        assert abs(e_meas - e) / abs(e_fine - e) > 5.0


def test_dem_contact_time_formula():
    # independent check of the inversion: e recovered from gamma_n, t_c from k/m_eff
    k = K_OVER_M * m
    g = gamma_n_from_restitution(k, 0.5 * m, 0.8)
    tc = contact_time(k, 0.5 * m, g)
    assert math.exp(-0.5 * g * tc) == pytest.approx(0.8, rel=1e-12)
    # undamped limit: half a period of sqrt(k/m_eff)
    assert contact_time(k, 0.5 * m, 0.0) == pytest.approx(math.pi / math.sqrt(2 * K_OVER_M), rel=1e-14)


@pytest.mark.parametrize("e_w", [0.8, 0.3])
def test_dem_wall_restitution(e_w):
    lw = law(e_w=e_w)
    tc = lw.wall_contact_time(m)
    # the wall contact (m_eff = m) lasts sqrt(2) longer than the pair one at equal k
    assert tc == pytest.approx(math.sqrt(2) * contact_time(lw.k_n, 0.5 * m, gamma_n_from_restitution(lw.k_n, 0.5 * m, e_w)), rel=1e-12)
    dt = tc / 400
    v0 = 1.0
    s = DEMSystem([0.1], [r + 3.3 * v0 * dt], [0.0], [-v0], [0.0], r, m, wall_box(), lw, dt, 0.1 * d)
    n_contact = 0
    for _ in range(1400):
        s.run(1)
        if s.field("y")[0] < r:
            n_contact += 1
    assert s.field("vy")[0] / v0 == pytest.approx(e_w, rel=2e-3)
    assert abs(n_contact * dt - tc) <= 2 * dt


def _normal_force_integral(lw, v_n):
    """Integral of |F_n| over the wall contact, from the analytic delta(t) (scipy quad)."""
    g = lw.gamma_n_w
    w0sq = lw.k_n_w / m
    w = math.sqrt(w0sq - 0.25 * g * g)
    tc = math.pi / w

    def fn(t):
        delta = (v_n / w) * math.exp(-0.5 * g * t) * math.sin(w * t)
        ddelta = v_n * math.exp(-0.5 * g * t) * (math.cos(w * t) - 0.5 * g / w * math.sin(w * t))
        return abs(m * (w0sq * delta + g * ddelta))

    val, _ = quad(fn, 0.0, tc, limit=200, points=[0.9 * tc])
    return val


def test_dem_oblique_wall_impact_sliding():
    """Grazing impact: the contact point slides throughout, so the tangential impulse is
    mu_w * integral |F_n| dt (Coulomb); the spin follows from torque = -r F_t."""
    lw = law(e_w=0.8, mu_w=0.5)
    tc = lw.wall_contact_time(m)
    dt = tc / 1000
    v_n, v_t = 1.0, 10.0  # sliding needs v_t > (1 + m r^2/I) mu (1+e) v_n = 3.15 v_n
    s = DEMSystem([0.1], [r + 2.5 * v_n * dt], [v_t], [-v_n], [0.0], r, m, wall_box(), lw, dt,
                  0.1 * d)
    s.run(int(1.5 * tc / dt))
    J_t = lw.mu_w * _normal_force_integral(lw, v_n)
    I = 0.4 * m * r * r
    assert s.field("vx")[0] == pytest.approx(v_t - J_t / m, rel=2e-3)
    assert s.field("omega")[0] == pytest.approx(-r * J_t / I, rel=5e-3)
    assert s.field("vy")[0] == pytest.approx(0.8 * v_n, rel=5e-3)


def test_dem_sliding_disk_reaches_rolling_velocity():
    """A sphere launched sliding along a wall under gravity: Coulomb friction mu g decelerates
    it until v = -omega r, reached at t_s = 2 v0 / (7 mu g) with v = 5/7 v0 (I = 2/5 m r^2)."""
    g = 9.81
    mu_w = 0.5
    lw = law(k_over_m=1e8, mu_w=mu_w)  # softer: many steps of slip are cheap to simulate
    dt = lw.wall_contact_time(m) / 50
    v0 = 1.0
    y_eq = r - m * g / lw.k_n_w  # resting overlap
    s = DEMSystem([0.1], [y_eq], [v0], [0.0], [0.0], r, m, wall_box(g_y=-g), lw, dt, 0.1 * d)
    t_s = 2 * v0 / (7 * mu_w * g)
    n_half = int(0.5 * t_s / dt)
    s.run(n_half)
    # sliding: v(t) = v0 - mu g t
    assert s.field("vx")[0] == pytest.approx(v0 - mu_w * g * n_half * dt, rel=2e-3)
    s.run(int(1.5 * t_s / dt))
    vx, om = s.field("vx")[0], s.field("omega")[0]
    assert vx == pytest.approx(5.0 / 7.0 * v0, rel=2e-3)
    assert -om * r == pytest.approx(vx, rel=2e-3)


@pytest.mark.parametrize("e_w", [0.8, 1.0])
def test_dem_oblique_impact_never_gains_energy(e_w):
    """An oblique frictional impact on a wall never ends with more kinetic energy (translation
    + rotation) than it started with, at any angle from normal incidence up to grazing."""
    lw = law(e_w=e_w, mu_w=0.5)
    tc = lw.wall_contact_time(m)
    dt = tc / 50
    V = 1.0
    worst = -np.inf
    for theta in np.radians(np.concatenate([np.linspace(0.0, 85.0, 35), [87.0, 88.0, 89.0, 89.5, 89.9]])):
        vx, vy = V * math.sin(theta), -V * math.cos(theta)
        s = DEMSystem([0.1], [r + 0.37 * V * dt], [vx], [vy], [0.0], r, m, wall_box(), lw, dt,
                      0.1 * d)
        e0 = sum(s.kinetic_energy())
        n = 0
        while s.field("y")[0] < r + 1e-12 and n < 20000 or n < 5:
            s.run(10)
            n += 10
        s.run(10)
        e1 = sum(s.kinetic_energy())
        worst = max(worst, (e1 - e0) / e0)
        assert e1 <= e0 * (1 + 1e-12), f"energy gained at {math.degrees(theta):.1f} deg"
    assert worst < 1e-12
