"""The shear cell is symmetric under a half turn about its centre, (x, y) -> (L - x, h - y),
v -> -v, omega -> omega: the wall at y = 0 moving at -u_w becomes the wall at y = h moving at
+u_w. A run from the turned state must be the turned run (to round-off over a short span, where
the chaos of the collisions has not yet amplified it); this checks the two walls, the periodic
wrap and the contact law for any up-down or left-right bias."""
import numpy as np

from granflow.dem import DEMSystem
from granflow.dem import engine as E
from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell


def test_dem_half_turn_symmetry():
    p = quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, v0_over_u_w=0.3, seed=8))
    a = shear_cell(p)
    turned = DEMSystem(p.L - a.field("x"), p.h - a.field("y"), -a.field("vx"), -a.field("vy"),
                       a.field("omega"), 0.5 * p.d, p.mass, a.box, p.law, p.dt, p.skin_over_d * p.d,
                       inertia=p.inertia)
    n = 1500
    a.run(n)
    turned.run(n)
    assert a.acc[E.A_MAXOVL] > 1e-3  # particle and wall contacts happened
    dx = (p.L - turned.field("x") - a.field("x")) % p.L
    dx = np.minimum(dx, p.L - dx)
    assert np.max(dx) < 1e-9 * p.d
    assert np.max(np.abs(p.h - turned.field("y") - a.field("y"))) < 1e-9 * p.d
    assert np.max(np.abs(-turned.field("vx") - a.field("vx"))) < 1e-7 * p.u_w
    assert np.max(np.abs(-turned.field("vy") - a.field("vy"))) < 1e-7 * p.u_w
    assert np.max(np.abs(turned.field("omega") - a.field("omega"))) < 1e-7 * p.u_w / p.d
