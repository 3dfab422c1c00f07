"""Linked-cell neighbour list against the O(N^2) brute-force pair search."""
import numpy as np
import pytest

from granflow.dem import Box, DEMSystem, HookeHistory
from granflow.dem import engine as E

m = 1.0e-3
d = 0.01


def random_system(n, L, Ly, walls, periodic_y, skin, seed, polydisperse=False):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, L, n)
    y = rng.uniform(0.0, Ly, n)
    rad = 0.5 * d * (rng.uniform(0.6, 1.0, n) if polydisperse else np.ones(n))
    law = HookeHistory.from_restitution(m, 1e9, 1e9, 0.8, 0.8, 0.5, 0.5)
    box = Box(L=L, Ly=Ly, walls=walls, periodic_y=periodic_y)
    v = rng.standard_normal((2, n))
    return DEMSystem(x, y, v[0], v[1], np.zeros(n), rad, m, box, law,
                     law.pair_contact_time(0.5 * m) / 50, skin)


def brute(s):
    pairs = E.brute_force_pairs(s.P, s._geom, s.skin)
    return {(min(int(s.pid[i]), int(s.pid[j])), max(int(s.pid[i]), int(s.pid[j]))) for i, j in pairs}


@pytest.mark.parametrize("L_over_d, Ly_over_d, walls, periodic_y, poly", [
    (40, 40, True, False, False),   # the shear cell shape
    (17.3, 9.1, True, False, True),  # non-integer cell counts, polydisperse
    (2.5, 30, True, False, False),  # two cells across x: the periodic stencil must not double count
    (12, 12, False, True, False),   # doubly periodic
    (2.3, 2.3, False, True, False),  # smallest legal box: one or two cells each way
])
def test_dem_cell_list_equals_brute_force(L_over_d, Ly_over_d, walls, periodic_y, poly):
    L, Ly = L_over_d * d, Ly_over_d * d
    n = max(4, int(0.6 * L * Ly / d**2))
    s = random_system(n, L, Ly, walls, periodic_y, 0.15 * d, seed=7, polydisperse=poly)
    listed = s.pairs()
    assert len(listed) == s.nb_j.size  # no pair twice
    assert listed == brute(s)
    assert listed  # the case is not vacuous


def test_dem_list_covers_every_contact_between_rebuilds():
    """After many steps (rebuilds on the half-skin criterion), every pair in contact is listed."""
    s = random_system(300, 20 * d, 20 * d, True, False, 0.1 * d, seed=11)
    for _ in range(20):
        s.run(50)
        contacts = {p for p in brute_pairs_within(s, 0.0)}
        assert contacts <= s.pairs()
    assert s.acc[E.A_REBUILDS] > 0


def brute_pairs_within(s, extra):
    pairs = E.brute_force_pairs(s.P, s._geom, extra)
    return {(min(int(s.pid[i]), int(s.pid[j])), max(int(s.pid[i]), int(s.pid[j]))) for i, j in pairs}


def test_dem_too_small_box_refused():
    with pytest.raises(ValueError, match="L = "):
        random_system(4, 1.5 * d, 10 * d, True, False, 0.1 * d, seed=1)
