"""The bin runner: a resumed run matches an uninterrupted one bit for bit, and the runner's
Dataset carries W(t), snapshots and the run figures (issue 5)."""
import numpy as np

from granflow.api import run
from granflow.continuum.bin2d import BinModel
from granflow.io.case import load_case
from granflow.simulation import Simulation

TINY = ["numerics.dx=0.01", "numerics.dy=0.02", "numerics.dy_fine=0.02", "geometry.orifice=0.02", "geometry.height=0.2",
        "geometry.fill_height=0.14", "geometry.extension=0.04", "output.t_end=0.06",
        "output.w_window=0.02", "output.series_interval=0.005", "output.snapshot_interval=0.02",
        "output.plateau_min=0.02"]


def test_bin_resume_is_bit_for_bit(tmp_path):
    case = load_case("cases/bin_ss.toml", TINY)
    meta = {"case": "tiny"}
    a = BinModel(case)
    Simulation(a, stop_time=0.03, checkpoint_dir=tmp_path, meta=meta).run()
    b = BinModel(case)
    sim = Simulation(b, stop_time=0.06, checkpoint_dir=tmp_path, meta=meta)
    assert sim.resume()
    assert b.time == a.time and b.iteration == a.iteration
    sim.run()
    c = BinModel(case)
    Simulation(c, stop_time=0.06).run()
    for name in ("eps", "theta", "u", "v", "series", "snap_eps"):
        assert np.array_equal(getattr(b, name), getattr(c, name)), name
    assert b.mass_orifice == c.mass_orifice and b.time == c.time


def test_bin_runner_dataset(tmp_path):
    ds = run(load_case("cases/bin_sro.toml", TINY))
    assert {"W", "mass_orifice", "mass_bin", "mass_balance", "eps_s", "u_s", "v_s", "theta"} <= set(ds.data_vars)
    assert ds["W"].attrs["units"] == "kg/(s m)"
    assert ds.sizes["t_snap"] >= 3
    assert np.nanmax(ds["W"].values) > 0.0
    assert ds.attrs["mass_balance_max"] < 1e-10
    assert ds.attrs["eps_reached"] > 0.65          # S-R-O compacts above eps_max
    for key in ("plateau_found", "W_plateau", "cap_time", "cap_cell_seconds", "orifice_width", "case"):
        assert key in ds.attrs
    from granflow.continuum.bin2d import figure

    path = figure(ds, tmp_path / "w.png")
    assert path.exists() and path.stat().st_size > 1000
