"""The DEM shear cell (quick preset) against the trends the paper reports for its DEM (fig 4):
lower area fraction at the walls than in the centre, granular temperature highest at the walls,
a velocity profile rising across the gap and antisymmetric about the mid-plane. Slow (minutes): run with ``-m slow``.
Not a fit: nothing here is tuned, and the quick preset's stiffness (1e3 instead of 8e4) makes
Theta some 10-20 % higher than the paper's (DESIGN.md section 3)."""
import numpy as np
import pytest

import granflow

pytestmark = pytest.mark.slow


def test_dem_shear_cell_quick_trends():
    case = granflow.load_case("cases/couette_dem.toml", ['run.preset="quick"', "run.settle_strain=150",
                                                          "run.average_strain=150", "run.n_bins=20",
                                                          "run.n_blocks=10"])
    ds = granflow.run(case)
    eps, u, th = ds["eps_s"].values, ds["u"].values, ds["theta"].values
    se_u = ds["se_u"].values
    n = eps.size
    centre = slice(n // 2 - 2, n // 2 + 2)
    # mean area fraction is the case's (exact strip areas)
    assert abs(eps.mean() - 0.75) < 2e-3
    # dilute at the walls, dense in the centre (the paper's reading of fig 4)
    assert eps[0] < eps[centre].mean() - 0.1 and eps[-1] < eps[centre].mean() - 0.1
    # Theta highest next to the walls
    assert th[0] > 3 * th[centre].mean() and th[-1] > 3 * th[centre].mean()
    # u antisymmetric, u(y) = -u(h - y) (the case is symmetric under a half turn, see
    # test_dem_symmetry), within 4 block standard errors plus 2 % of u_w: the bed as a whole may
    # drift a little (a 750-strain quick run had a mean of -0.01 u_w)
    tol = 4 * np.hypot(se_u, se_u[::-1]) + 0.02 * 10.0
    assert np.all(np.abs(u + u[::-1]) < tol)
    assert np.all(np.diff(u) > 0)
    assert u[0] < 0 < u[-1]
    assert np.all(se_u < 0.05 * 10.0)
