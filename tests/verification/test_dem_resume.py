"""A DEM run continued from a saved state matches the uninterrupted run bit for bit."""
import numpy as np

from granflow.dem import DEMSystem
from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell


def small_cell():
    p = quick_preset(ShearCellParams(h=0.1, L=0.1, eps_mean=0.65, seed=5))
    return shear_cell(p)


def test_dem_resume_bit_identical(tmp_path):
    a = small_cell()
    a.run(700)
    a.run(700)

    b = small_cell()
    b.run(700)
    path = tmp_path / "state.npz"
    np.savez(path, **b.state_dict())
    del b
    with np.load(path) as f:
        c = DEMSystem.from_state_dict({k: f[k] for k in f.files})
    c.run(700)

    assert c.step_count == a.step_count and c.time == a.time
    assert a.acc[5] > 0  # rebuilds happened in the compared span
    for name in ("P", "pid", "nb_start", "nb_j", "H", "acc"):
        assert np.array_equal(getattr(a, name), getattr(c, name)), name
