"""DEM conservation: energy to integrator order (e = 1, mu = 0), momentum in periodic boxes,
and the tangential history surviving neighbour rebuilds."""
import math

import numpy as np

from granflow.dem import Box, DEMSystem, HookeHistory

m = 1.0e-3
d = 0.01
r = 0.5 * d


def gas(n_side, law, dt, skin=0.1 * d, seed=3, v0=1.0, spacing=1.05):
    """n_side^2 disks on a square lattice in a doubly periodic box, random velocities and spins."""
    rng = np.random.default_rng(seed)
    L = n_side * spacing * d
    g = (np.arange(n_side) + 0.5) * spacing * d
    X, Y = np.meshgrid(g, g)
    n = n_side * n_side
    box = Box(L=L, Ly=L, walls=False, periodic_y=True)
    return DEMSystem(X.ravel(), Y.ravel(), v0 * rng.standard_normal(n), v0 * rng.standard_normal(n),
                     100.0 * rng.standard_normal(n), r, m, box, law, dt, skin)


def elastic_law(k_over_m=1e9):
    return HookeHistory.from_restitution(m, k_over_m, k_over_m, 1.0, 1.0, 0.0, 0.0)


def max_energy_error(law, dt, t_end):
    s = gas(6, law, dt)
    e0 = sum(s.kinetic_energy()) + s.potential_energy()
    worst = 0.0
    n_chunks = 200
    for _ in range(n_chunks):
        s.run(int(round(t_end / dt / n_chunks)))
        e = sum(s.kinetic_energy()) + s.potential_energy()
        worst = max(worst, abs(e - e0) / e0)
    return worst


def test_dem_energy_conserved_to_second_order():
    """e = 1, mu = 0: velocity Verlet keeps the total (kinetic + spring) energy to O(dt^2).
    Halving dt twice must divide the largest energy error by about 4 each time."""
    law = elastic_law()
    tc = law.pair_contact_time(0.5 * m)
    t_end = 60 * tc  # many collisions in a dense gas
    errs = [max_energy_error(law, tc / n, t_end) for n in (25, 50, 100)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert errs[1] < 1e-3
    for p in orders:
        assert 1.7 < p < 2.5, (errs, orders)


def test_dem_momentum_conserved_without_walls():
    """Doubly periodic, friction and damping on: pair forces are equal and opposite, so the
    total momentum stays at its initial value to round-off through collisions and rebuilds."""
    law = HookeHistory.from_restitution(m, 1e9, 1e9, 0.8, 0.8, 0.5, 0.5)
    tc = law.pair_contact_time(0.5 * m)
    s = gas(8, law, tc / 50, v0=2.0)
    p0 = np.array(s.momentum())
    scale = float(np.sum(m * np.hypot(s.field("vx"), s.field("vy"))))
    s.run(5000)
    assert s.acc[5] > 0, "the run should have rebuilt the neighbour list"
    et0 = sum(s.kinetic_energy())
    assert et0 > 0
    p1 = np.array(s.momentum())
    assert np.all(np.abs(p1 - p0) <= 1e-12 * scale)


def test_dem_history_carried_across_rebuilds():
    """A frictional pair in a long sliding-sticking contact: rebuilding the list every step
    (tiny skin) or never (large skin) must give the same motion, so the history is carried."""
    law = HookeHistory.from_restitution(m, 1e8, 1e8, 0.9, 0.9, 0.5, 0.5)
    tc = law.pair_contact_time(0.5 * m)
    dt = tc / 100
    box = Box(L=20 * d, Ly=20 * d, walls=False, periodic_y=True)
    out = []
    for skin in (1e-9, 2 * d):
        s = DEMSystem([0.05, 0.05 + 0.999 * d], [0.1, 0.1 + 0.002 * d], [0.05, -0.05], [0.3, -0.3],
                      [50.0, -20.0], r, m, box, law, dt, skin)
        s.run(300)
        out.append((s.acc[5], s.field("vx"), s.field("vy"), s.field("omega")))
    (nr_small, *a), (nr_big, *b) = out
    assert nr_small > 100 and nr_big == 0
    for u, w in zip(a, b):
        np.testing.assert_allclose(u, w, rtol=1e-9, atol=1e-12)
    # and the tangential force did act: spins changed from their initial values
    assert abs(a[2][0] - 50.0) > 1.0


def test_dem_threaded_kernel_gives_the_same_bits_on_any_thread_count():
    """The threaded kernel cuts its work into blocks from the neighbour list alone and sums each
    particle's pairs and the blocks' diagnostics in fixed orders, so on one thread and on two it
    gives the same state and the same accumulators, bit for bit (through rebuilds)."""
    import numba

    from granflow.dem import engine as E
    from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell

    p = quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, seed=2))
    runs = []
    before = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            s = shear_cell(p)
            numba.set_num_threads(threads)
            state = (s.P, s.pid, s.nb_start, s.nb_j, s.H, s._geom, s._law, 400, s.acc)
            runs.append(E.run_steps_threaded(*state)[:5] + (s.acc.copy(),))
    finally:
        numba.set_num_threads(before)
    (a, b) = runs
    assert a[5][E.A_REBUILDS] > 0 and a[5][E.A_CONTACTS] > 0
    for u, w in zip(a, b):
        assert u.dtype == w.dtype and np.array_equal(u, w)


def test_dem_threaded_kernel_matches_serial():
    """The threaded force kernel (two race-free passes) follows the serial one to round-off,
    and gives bit-identical results run twice (deterministic)."""
    import numba

    from granflow.dem.cases import ShearCellParams, quick_preset, shear_cell

    p = quick_preset(ShearCellParams(h=0.12, L=0.12, eps_mean=0.7, seed=2))
    runs = []
    for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS), min(2, numba.config.NUMBA_NUM_THREADS)):
        s = shear_cell(p)
        s.threads = threads
        s.run(400)
        runs.append(s)
    a, b, c = runs
    assert a.acc[5] > 0
    for k in ("P", "H"):
        assert np.array_equal(getattr(b, k), getattr(c, k))
    for name in ("x", "y", "vx", "vy", "omega"):
        np.testing.assert_allclose(b.field(name), a.field(name), rtol=1e-9, atol=1e-9)
