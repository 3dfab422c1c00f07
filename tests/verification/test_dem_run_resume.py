"""The couette_dem runner: a run stopped at a checkpoint and resumed through the shared run loop
(granflow.simulation + granflow.io.checkpoint) ends bit for bit where an uninterrupted run ends."""
import numpy as np

import granflow
from granflow.api import case_hash
from granflow.runs.couette_dem import _make_model
from granflow.simulation import IterationInterval, Simulation

SMALL = ['run.preset="quick"', "geometry.h_over_d=10", "geometry.L_over_d=10", "geometry.nu=0.65",
         "run.settle_strain=1", "run.average_strain=2", "run.n_bins=5", "run.n_blocks=2",
         "run.samples_per_block=3", "run.series_strain=0.5", "numerics.batch_steps=300"]


def small_case():
    return granflow.load_case("cases/couette_dem.toml", SMALL)


def test_dem_runner_resume_bit_identical(tmp_path):
    case = small_case()
    a = _make_model(case)
    Simulation(a, stop_iteration=a.total_steps).run()

    b = _make_model(case)
    half = b.total_steps // 2 + 7  # not on an event boundary
    meta = {"case_hash": case_hash(case)}
    Simulation(b, stop_iteration=half, checkpoint_dir=tmp_path, meta=meta,
               checkpoint_schedule=IterationInterval(10**9)).run()
    assert (tmp_path / "checkpoint.npz").exists()
    del b
    c = _make_model(case)
    sim = Simulation(c, stop_iteration=c.total_steps, checkpoint_dir=tmp_path, meta=meta,
                     checkpoint_schedule=IterationInterval(10**9))
    assert sim.resume()
    assert 0 < c.iteration < c.total_steps
    sim.run()

    assert c.iteration == a.iteration == a.total_steps
    for k in ("P", "H", "nb_j", "pid"):
        assert np.array_equal(getattr(a.system, k), getattr(c.system, k)), k
    ra, rc = a.profiles.result(), c.profiles.result()
    for k in ("area_fraction", "u", "theta", "se_theta"):
        assert np.array_equal(ra[k], rc[k]), k
    for k in a.series:
        assert np.array_equal(a.series[k], c.series[k]), k


def test_dem_run_outputs(tmp_path):
    """granflow.run on the small quick cell: the profile variables and the preset's note."""
    ds = granflow.run(small_case())
    for k in ("area_fraction", "u", "theta", "se_area_fraction", "se_u", "se_theta",
              "kinetic_energy", "wall_shear_stress_top"):
        assert k in ds
    assert ds["y_over_h"].size == 5
    assert ds["particle_x"].size == small_case().to_params().n_particles
    assert "QUICK PRESET" in ds.attrs["preset_note"]
    assert "sphere mass" in ds.attrs["mass_convention"]
    assert ds.attrs["stiffness_number"] == 1000.0
    # exact strip areas partition every disk, so the bin average is N pi r^2 / (L h) up to the
    # slivers of disks pressed into the walls (overlaps ~1 % of d)
    p = small_case().to_params()
    nu_mean = p.n_particles * np.pi * (0.5 * p.d) ** 2 / (p.L * p.h)
    assert abs(float(ds["area_fraction"].mean()) - nu_mean) < 1e-4
    # u antisymmetric in sign at the two walls (walls move at -U_w, +U_w)
    assert ds["u"].values[0] < 0 < ds["u"].values[-1]


def test_dem_nan_stops_the_run_with_last_good_state(tmp_path):
    """A non-finite velocity stops the run (RunAborted) and the last good state is saved."""
    import pytest

    from granflow.dem import engine as E
    from granflow.errors import RunAborted

    case = small_case()
    m = _make_model(case)
    sim = Simulation(m, stop_iteration=m.total_steps, checkpoint_dir=tmp_path,
                     checkpoint_schedule=IterationInterval(10**9))

    def poison(sim):
        if sim.model.iteration >= 900:
            sim.model.system.P[E.IVX, 3] = np.nan

    sim.add_callback(IterationInterval(1), poison)
    with pytest.raises(RunAborted, match="non-finite"):
        sim.run()
    assert (tmp_path / "checkpoint.npz").exists()


DEVELOP = ["geometry.h_over_d=10", "geometry.L_over_d=10", "geometry.nu=0.65",
           "run.develop_strain=0.3", "run.settle_strain=0.1", "run.average_strain=0.1", "run.n_bins=5",
           "run.n_blocks=2", "run.samples_per_block=3", "run.series_strain=0.05", "numerics.batch_steps=3000"]


def test_dem_develop_phase_switch_and_resume(tmp_path):
    """A softer development phase hands over to the case's stiffness (dt and law switch, clock
    continuous), and a run resumed from a checkpoint in either phase ends bit for bit alike."""
    case = granflow.load_case("cases/couette_dem.toml", DEVELOP)
    a = _make_model(case)
    assert a.system.dt > case.to_params().dt  # starts soft
    Simulation(a, stop_iteration=a.total_steps).run()
    assert a.phase == 1 and a.system.dt == case.to_params().dt
    t = np.asarray(a.series["time"])
    assert np.all(np.diff(t) > 0)
    assert a.time == a.average_to_time
    meta = {"case_hash": case_hash(case)}
    for stop in (a.develop_steps // 2 + 3, a.develop_steps + a.main_steps // 3 + 5):
        d = tmp_path / str(stop)
        b = _make_model(case)
        Simulation(b, stop_iteration=stop, checkpoint_dir=d, meta=meta,
                   checkpoint_schedule=IterationInterval(10**9)).run()
        c = _make_model(case)
        sim = Simulation(c, stop_iteration=c.total_steps, checkpoint_dir=d, meta=meta,
                         checkpoint_schedule=IterationInterval(10**9))
        assert sim.resume()
        sim.run()
        assert c.iteration == a.iteration
        for k in ("P", "H"):
            assert np.array_equal(getattr(a.system, k), getattr(c.system, k)), (stop, k)
        for k in a.series:
            assert np.array_equal(a.series[k], c.series[k]), (stop, k)
        ra, rc = a.profiles.result(), c.profiles.result()
        assert np.array_equal(ra["theta"], rc["theta"])
