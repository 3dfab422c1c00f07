"""The couette_dem runner: a run stopped at a checkpoint and resumed through the shared run loop
(granflow.simulation + granflow.io.checkpoint) ends bit for bit where an uninterrupted run ends."""
import numpy as np

import granflow
from granflow.api import case_hash
from granflow.runs.couette_dem import _make_model, series_of, writers
from granflow.simulation import IterationInterval, Simulation


def _run(case, stop=None, folder=None, meta=None, resume=False):
    """A model and its writers driven to ``stop`` (default: the end), checkpoints in ``folder``."""
    m = _make_model(case)
    ws = writers(m, folder)
    stops = {"stop_iteration": m.max_total_steps, "stop_when": lambda mm: mm.finished} if stop is None else \
        {"stop_iteration": stop}
    sim = Simulation(m, **stops, checkpoint_dir=folder,
                     meta=meta or {}, checkpoint_schedule=IterationInterval(10**9), writers=ws)
    if resume:
        assert sim.resume()
        assert 0 < m.iteration < m.total_steps
    sim.run()
    return m, series_of(ws[0]), ws[1].accumulator

SMALL = ['run.preset="quick"', "geometry.h=0.1", "geometry.L=0.1", "geometry.eps_mean=0.65",
         "run.settle_strain=1", "run.average_strain=2", "run.n_bins=5", "run.n_blocks=2",
         "run.samples_per_block=3", "run.series_strain=0.5", "numerics.batch_steps=300",
         "run.settle_strain_max=1"]


def small_case():
    return granflow.load_case("cases/couette_dem.toml", SMALL)


def test_dem_runner_resume_bit_identical(tmp_path):
    case = small_case()
    a, sa, pa = _run(case)
    meta = {"case_hash": case_hash(case)}
    b, _, _ = _run(case, a.total_steps // 2 + 7, tmp_path, meta)   # not on an event boundary
    assert (tmp_path / "checkpoint.npz").exists()
    del b
    c, sc, pc = _run(case, None, tmp_path, meta, resume=True)

    assert c.iteration == a.iteration == a.total_steps
    for k in ("P", "H", "nb_j", "pid"):
        assert np.array_equal(getattr(a.system, k), getattr(c.system, k)), k
    ra, rc = pa.result(), pc.result()
    for k in ("eps_s", "u", "theta", "se_theta"):
        assert np.array_equal(ra[k], rc[k]), k
    assert sa["time"].size > 3
    for k in sa:
        assert np.array_equal(sa[k], sc[k]), k


def test_dem_run_outputs(tmp_path):
    """granflow.run on the small quick cell: the profile variables and the preset's note."""
    ds = granflow.run(small_case())
    for k in ("eps_s", "u", "theta", "se_eps_s", "se_u", "se_theta", "u_over_u_w", "theta_over_u_w2",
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
    eps_mean = p.n_particles * np.pi * (0.5 * p.d) ** 2 / (p.L * p.h)
    assert abs(float(ds["eps_s"].mean()) - eps_mean) < 1e-4
    assert "area fraction of the disks" in ds["eps_s"].attrs["long_name"]
    assert ds.attrs["u_w"] == 10.0 and ds.attrs["h"] == 0.1 and ds.attrs["eps_mean"] == 0.65
    # u antisymmetric in sign at the two walls (walls move at -u_w, +u_w)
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


DEVELOP = ["geometry.h=0.1", "geometry.L=0.1", "geometry.eps_mean=0.65",
           "run.develop_strain=0.3", "run.settle_strain=0.1", "run.average_strain=0.1", "run.n_bins=5",
           "run.n_blocks=2", "run.samples_per_block=3", "run.series_strain=0.05", "numerics.batch_steps=3000",
           # no settling extension: the case's own limit (500 strain units, in steps of its 100-unit
           # test window) turned this 0.5-strain check into 3e6 steps when the short settle failed
           # the steady-state test; the extension has tests of its own
           "run.settle_strain_max=0.1"]


def test_dem_develop_phase_switch_and_resume(tmp_path):
    """A softer development phase hands over to the case's stiffness (dt and law switch, clock
    continuous), and a run resumed from a checkpoint in either phase ends bit for bit alike."""
    case = granflow.load_case("cases/couette_dem.toml", DEVELOP)
    assert _make_model(case).system.dt > case.to_params().dt  # starts soft
    a, sa, pa = _run(case)
    assert a.phase == 1 and a.system.dt == case.to_params().dt
    assert np.all(np.diff(sa["time"]) > 0)
    assert a.time == a.average_to_time
    meta = {"case_hash": case_hash(case)}
    for stop in (a.develop_steps // 2 + 3, a.develop_steps + a.main_steps // 3 + 5):
        d = tmp_path / str(stop)
        _run(case, stop, d, meta)
        c, sc, pc = _run(case, None, d, meta, resume=True)
        assert c.iteration == a.iteration
        for k in ("P", "H"):
            assert np.array_equal(getattr(a.system, k), getattr(c.system, k)), (stop, k)
        for k in sa:
            assert np.array_equal(sa[k], sc[k]), (stop, k)
        assert np.array_equal(pa.result()["theta"], pc.result()["theta"])


def test_dem_checkpoint_holds_state_not_history(tmp_path):
    """The checkpoint keeps the particles, the neighbour list, the profile and CG stress sums and
    the series writer's count: the same keys early and late in a run, every array the same size
    except the neighbour list (its length follows the packing) and the profile and CG blocks (at
    most n_blocks of them), while the series grows."""
    from granflow.io.checkpoint import load_checkpoint

    case = small_case()
    total = _make_model(case).total_steps
    sizes, counts = [], []
    for stop in (total // 4, total - 3):
        d = tmp_path / str(stop)
        _run(case, stop, d)
        state, _ = load_checkpoint(d / "checkpoint.npz")
        sizes.append({k: np.asarray(v).size for k, v in state.items() if not k.endswith("_count")})
        counts.append(int(state["writer_series_count"]))
    assert sizes[0].keys() == sizes[1].keys()
    varying = {"sys_H", "sys_nb_j", "writer_profiles_blocks", "writer_cg_blocks", "model_rows"}
    assert {k: v for k, v in sizes[0].items() if k not in varying} == {k: v for k, v in sizes[1].items() if k not in varying}
    r = case.run
    assert sizes[1]["writer_profiles_blocks"] <= r.n_blocks * r.n_bins * 16   # bounded by the case, not the run
    assert sizes[1]["writer_cg_blocks"] <= r.n_blocks * (r.n_bins + 1) * 11   # the CG stress sums likewise
    m = _make_model(case)
    for sz in sizes:  # the steady-state test keeps at most its window of records
        assert sz["model_rows"] <= 3 * (m.test_steps // m.series_every + 1)
    assert counts[1] > counts[0] > 0


def test_dem_run_warns_when_overlaps_leave_the_valid_range(capsys):
    """Contacts 100 times softer than the quick preset's (k/m = 1e7 1/s^2, stiffness number 10)
    let the disks sink far into each other: the run says so with the number (issue 14, item 9);
    the small quick cell, whose overlaps stay near 1 % of d, does not."""
    import granflow.runs.couette_dem as cd

    granflow.run(small_case())
    assert "warning" not in capsys.readouterr().err
    fast = granflow.load_case("cases/couette_dem.toml", SMALL + ["contact.k_n_over_m=1e7", "contact.k_t_over_m=1e7",
                                                                 'run.preset="paper"', "run.average_strain=0.5"])
    ds = granflow.run(fast)
    err = capsys.readouterr().err
    worst = float(ds["max_overlap"].max())
    assert worst > cd.OVERLAP_WARN
    assert f"the largest DEM overlap reached {worst:.3g} of the disk diameter" in err


def test_settling_extended_while_the_steady_test_fails_and_resumed_through(tmp_path):
    """At the end of settling (1 strain) the test window holds too few records to call the state
    steady, so settling goes on by the test window (3 strain: 6 records of 0.5); at 4 strain,
    the limit, averaging starts anyway. The extension, its record and the averaging window
    survive a checkpoint taken before it."""
    case = granflow.load_case("cases/couette_dem.toml", [*SMALL[:-1], "run.settle_strain_max=4",
                                                          "run.test_strain=1", "run.test_blocks=3"])
    a, sa, pa = _run(case)
    assert a.settle_extended == 1
    p = a.params
    np.testing.assert_allclose(a.settle_steps * p.dt * p.strain_rate, 4.0, rtol=0.02)
    assert a.iteration == a.total_steps and a.total_steps > a.settle_steps
    assert set(a.trend) == {"kinetic_energy", "wall_shear_stress_top"}
    meta = {"case_hash": case_hash(case)}
    _run(case, a.settle_steps // 3, tmp_path, meta)  # stopped before the extension
    c, sc, pc = _run(case, None, tmp_path, meta, resume=True)
    assert c.settle_extended == 1 and c.iteration == a.iteration
    assert np.array_equal(a.system.P, c.system.P)
    assert c.trend == a.trend
