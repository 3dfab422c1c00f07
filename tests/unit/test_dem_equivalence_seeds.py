"""benchmarks/dem_equivalence.py's seeds test and run store (issue 19): the exact permutation
test over runs, the stored runs that stand in for shorter ones, and the refusal of a stored run
made with other settings. Synthetic runs only: no DEM and no LAMMPS run here."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.benchmark_scripts import load

eq = load("dem_equivalence")
QS = ("ke_trans", "prof_theta")


def _run(ke, theta, err=0.1):
    """A run_means-like dict: one scalar and a 5-bin profile, with block errors ``err``."""
    theta = np.asarray(theta, float)
    return {"ke_trans": (float(ke), err), "prof_theta": (theta, np.full(theta.shape, err))}


def test_seeds_test_statistic_is_the_mean_z2_of_the_group_means():
    """D_q by hand: (mean_A - mean_B)^2 / (s^2 (1/n_A + 1/n_B)) averaged over the bins, s^2 the
    mean over all five runs of their squared errors (the runs' errors differ, so a pooling per
    group or per run would give another number)."""
    rng = np.random.default_rng(3)
    errs = [0.1, 0.2, 0.3, 0.4, 0.5]
    a = [_run(rng.normal(), rng.normal(size=5), errs[i]) for i in range(3)]
    b = [_run(rng.normal(), rng.normal(size=5), errs[3 + i]) for i in range(2)]
    _, per, _ = eq.seeds_test(a, b, QS)
    s2 = np.mean(np.square(errs))
    ma = np.mean([r["prof_theta"][0] for r in a], axis=0)
    mb = np.mean([r["prof_theta"][0] for r in b], axis=0)
    expect = np.mean((ma - mb) ** 2 / (s2 * (1 / 3 + 1 / 2)))
    assert per["prof_theta"][0] == pytest.approx(expect, rel=1e-12)
    ke = (np.mean([r["ke_trans"][0] for r in a]) - np.mean([r["ke_trans"][0] for r in b])) ** 2 / (s2 * (5 / 6))
    assert per["ke_trans"][0] == pytest.approx(ke, rel=1e-12)


def test_seeds_test_smallest_p_for_a_shifted_code_and_one_for_the_same_runs():
    """Four runs each: a code whose every run is 10 errors off in Theta is the most extreme of
    the 70 splits (with its mirror: p = 2/70); a code whose runs are the same draws with one
    error of noise more is not."""
    rng = np.random.default_rng(7)
    base = [rng.normal(scale=0.1, size=5) for _ in range(4)]   # seed-to-seed spread: one error
    a = [_run(0.0, t) for t in base]
    b = [_run(0.0, t + 1.0) for t in base]
    p, per, p_min = eq.seeds_test(a, b, QS)
    assert p_min == pytest.approx(2 / math.comb(8, 4))
    assert p == pytest.approx(p_min)
    assert per["prof_theta"][1] == pytest.approx(p_min)
    # no shift: the observed split is not among the extreme ones (p far above 5 %)
    same = [_run(0.0, t + rng.normal(scale=0.1, size=5)) for t in base]
    p_same, _, _ = eq.seeds_test(a, same, QS)
    assert p_same > 0.2


def test_seeds_test_cannot_decide_with_too_few_runs():
    """3 runs against 2: 10 splits (unequal groups: no mirror), so the smallest p is 1/10; 3
    against 1 has no test at all (one run shows no spread): p is nan, and the script then keeps
    the block-error rule and says why."""
    a = [_run(0.0, np.zeros(5)) for _ in range(3)]
    b = [_run(5.0, np.full(5, 5.0)) for _ in range(2)]
    p, _, p_min = eq.seeds_test(a, b, QS)
    assert p_min == pytest.approx(0.1)
    assert p == pytest.approx(0.1)   # the observed split is the most extreme of the 10
    p1, per1, p_min1 = eq.seeds_test(a, b[:1], QS)
    assert math.isnan(p1) and all(math.isnan(v[1]) for v in per1.values()) and p_min1 == 1.0


def test_between_seeds_pairs_of_one_code():
    r = [_run(0.0, np.zeros(5)), _run(0.0, np.full(5, 0.1)), _run(0.0, np.full(5, 0.3))]
    got = eq.between_seeds(r, "prof_theta")
    # pairs (0,1), (0,2), (1,2): (diff / (0.1 sqrt 2))^2
    assert got == pytest.approx([0.5, 4.5, 2.0])


def _meta(**kw):
    m = {"code": "granflow", "inertia": "disk", "k_n_over_m": 8e10, "dt": 1.6e-7, "every": 100, "per_block": 4,
         "develop_strain": 150.0, "settle_strain": 10.0, "seed": 1, "noise_over_u_w": 1e-6, "samples": 16}
    m.update(kw)
    return m


def test_a_longer_stored_run_serves_its_first_part_and_another_case_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(eq, "WORK", tmp_path)
    path = tmp_path / "run.npz"
    series = {k: np.arange(16.0) + i for i, k in enumerate(eq.SCALARS)}
    blocks = np.arange(4 * 7 * 3, dtype=float).reshape(4, 7, 3)
    eq.save_run(path, _meta(), series, blocks, 80.0)
    got = eq.load_run(path, _meta(samples=8))
    assert got is not None
    s, b, wall, stored = got
    assert np.array_equal(s["ke_trans"], np.arange(8.0)) and np.array_equal(b, blocks[:2]) and wall == 40.0
    assert eq.load_run(path, _meta(samples=32)) is None   # shorter than asked: run again
    with pytest.raises(SystemExit, match="every = 100"):
        eq.load_run(path, _meta(every=50))
    assert eq.load_run(tmp_path / "none.npz", _meta()) is None


def test_granflow_run_resumed_from_its_block_checkpoint_is_the_uninterrupted_run(tmp_path):
    """A small soft cell, 3 blocks of 4 snapshots: the run stopped after its first blocks (its
    checkpoint kept) and resumed gives the series and profile blocks of the run made in one go,
    bit for bit."""
    p = eq.quick_preset(eq.ShearCellParams(inertia="disk", L=0.1, h=0.1, eps_mean=0.7))
    s = eq.shear_cell(p)
    state = {k: s.field(k) for k in ("x", "y", "vx", "vy", "omega")}
    every, per_block, n_blocks = 20, 4, 3
    steps = every * per_block * n_blocks
    whole = eq.Measure(p, per_block)
    eq.run_granflow(state, p, steps, every, whole, tmp_path / "whole.ckpt.npz")
    ckpt = tmp_path / "whole.ckpt.npz"
    assert ckpt.exists()   # written after block 2 of 3, left for the caller to remove
    with np.load(ckpt) as f:
        assert int(f["done"]) == 2 * every * per_block
    resumed = eq.Measure(p, per_block)
    eq.run_granflow(state, p, steps, every, resumed, ckpt)
    for k in eq.SCALARS:
        assert np.array_equal(np.asarray(whole.series[k]), np.asarray(resumed.series[k])), k
    assert np.array_equal(np.array(whole.prof.blocks), np.array(resumed.prof.blocks))


def test_a_checkpoint_of_another_run_is_refused(tmp_path):
    """run_granflow refuses (exit, naming the file) a checkpoint whose settings differ."""
    p = eq.quick_preset(eq.ShearCellParams(inertia="disk", L=0.1, h=0.1, eps_mean=0.7))
    s = eq.shear_cell(p)
    state = {k: s.field(k) for k in ("x", "y", "vx", "vy", "omega")}
    ckpt = tmp_path / "run.ckpt.npz"
    eq.run_granflow(state, p, 2 * 20 * 4, 20, eq.Measure(p, 4), ckpt, _meta(every=20, per_block=4))
    assert ckpt.exists()
    with pytest.raises(SystemExit, match="run.ckpt.npz: a checkpoint of another run \\(every\\)"):
        eq.run_granflow(state, p, 2 * 20 * 4, 20, eq.Measure(p, 4), ckpt, _meta(every=10, per_block=4))


def test_pair_distances_splits_twins_from_other_pairs():
    """Seeds 0 and 1 of both codes with the same two profiles (0 and 0.1, errors 0.1): twins
    of one seed are 0 apart, the other pairs (0.1 / (0.1 sqrt 2))^2 = 0.5 in every profile."""
    m = []
    for level in (0.0, 0.1):
        r = _run(0.0, np.full(5, level))
        r["prof_nu"] = r["prof_u"] = r["prof_theta"]
        m.append(r)
    seeds = [(0, None), (1, None)]
    twins, others = eq.pair_distances({"granflow": seeds, "LAMMPS": seeds}, {"granflow": m, "LAMMPS": m})
    assert twins == pytest.approx([0.0, 0.0]) and others == pytest.approx([0.5, 0.5])
