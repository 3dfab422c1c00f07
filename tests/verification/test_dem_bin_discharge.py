"""The DEM bin as a whole: weight carried by plate and walls (Janssen), disk count held,
the shut orifice, the opening, the two W estimates, recycling and resume.

References: a bed at rest is in static equilibrium, so the plate and the side walls carry its
weight, F_plate + F_sides = M g (Newton). With frictionless walls the plate carries it all.
With frictional walls in the active state (the plate let down a little so that the bed slides
down the walls, as in Janssen's silo) the walls carry part; Coulomb bounds the walls' shear by
mu_w times their normal force, and Janssen's formula for a 2D bin of width W,
F_plate / M g = (1 - exp(-a)) / a with a = 2 mu_w K H / W, gives the least plate load for
K = 1 (the horizontal stress does not exceed the vertical one in the active state: Rankine's
K_a = (1 - sin phi)/(1 + sin phi) < 1), fully mobilised wall friction.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from granflow.dem import engine as E
from granflow.dem.bin_cases import BinDEMParams, bin_system
from granflow.dem.bin_model import SERIES, BinDEMModel

d = 1.0e-3


def column(mu_w):
    """A 1 cm x 5 cm column (520 disks) settled on the shut plate; with friction, the plate is
    then let down in ten steps of 0.02 d so the bed slides down the walls (the active state)."""
    p = BinDEMParams(width=0.01, fill_height=0.05, orifice=0.0, headroom=0.03, chamber=0.005, mu_w=mu_w)
    s = bin_system(p)
    s.run(int(0.25 / p.dt))
    if mu_w > 0:
        for _ in range(10):
            s.set_box(replace(s.box, plate_y=s.box.plate_y - 0.02 * d))
            s.run(int(0.01 / p.dt))
        s.run(int(0.05 / p.dt))
    s.acc[:] = 0.0
    s.run(4000)
    n = s.acc[E.A_STEPS]
    weight = float(s.P[E.IM].sum()) * p.g
    return p, s, {"plate": -s.acc[E.A_BIN_FY_PLATE] / n / weight, "sides": -s.acc[E.A_BIN_FY_SIDES] / n / weight,
                  "normal": (s.acc[E.A_BIN_FX_RIGHT] - s.acc[E.A_BIN_FX_LEFT]) / n / weight,
                  "H": float(np.percentile(s.P[E.IY] - s.box.plate_y, 99.5)), "ke": sum(s.kinetic_energy()),
                  "pe": float(np.sum(s.P[E.IM] * p.g * (s.P[E.IY] - s.box.plate_y)))}


def test_column_at_rest_carries_its_weight_to_plate_and_walls_janssen():
    p, s, f = column(mu_w=0.5)
    assert f["ke"] < 1e-6 * f["pe"]                          # at rest
    assert f["plate"] + f["sides"] == pytest.approx(1.0, abs=1e-3)   # static balance
    assert f["plate"] < 0.8                                  # frictional walls carry part of it
    assert f["sides"] <= 0.5 * f["normal"] * (1 + 1e-9)     # Coulomb: |tau_w| <= mu_w sigma_w
    a = 2.0 * 0.5 * 1.0 * f["H"] / p.width                   # Janssen, K = 1, mu_w fully mobilised
    assert f["plate"] > (1.0 - math.exp(-a)) / a


def test_column_on_frictionless_walls_puts_its_weight_on_the_plate():
    p, s, f = column(mu_w=0.0)
    assert f["sides"] == 0.0                                 # no tangential force at all
    assert f["plate"] == pytest.approx(1.0, abs=1e-2)        # to the residual vibration


def small_bin(**kw):
    p = BinDEMParams(width=0.015, fill_height=0.02, orifice=kw.pop("orifice", 0.005), headroom=0.012, chamber=0.01)
    args = dict(t_discharge=0.25, settle_min=0.08, settle_max=0.2, settle_ke=1e-5, field_from=0.05)
    args.update(kw)
    return BinDEMModel(p, **args)


def run_model(m, until=None):
    rows = []
    while not m.finished and (until is None or m.iteration < until):
        m.step()
        assert m.check() is None
        if m.pending_series is not None:
            rows.append(m.pending_series)
    R = np.array(rows)
    return {k: R[:, c] for c, k in enumerate(SERIES)}


@pytest.fixture(scope="module")
def recycled():
    m = small_bin()
    return m, run_model(m)


def test_recycling_holds_the_count_and_the_bed(recycled):
    m, r = recycled
    assert m.settled
    assert np.all(r["n_total"] == m.n0) and np.all(r["n_removed"] == 0)
    assert r["n_recycled"][-1] > 50                          # disks did go round
    dis = r["phase"] == 1
    # the fill height is held: the bed's top moves by less than 2 d over the discharge
    assert np.ptp(r["bed_height"][dis][20:]) < 2 * d


def test_recycling_band_takes_more_disks_at_once_than_a_line_can():
    """25 disks below the recycle line at once in a 1.5 cm bin: a line at the insertion height
    holds at most W / d = 15 of them (fewer at random), the band of ``insert_band`` (1 cm,
    here cut to about 0.5 cm by the box's top) has room for all (an area fraction of ~0.25). Each is put in the band, on no other disk, the count held;
    with a zero band (a line) some are left waiting (``n_waiting``), tried again later."""
    out = {}
    for band in (0.0, 0.01):
        m = small_bin(insert_band=band)
        while m.phase == 0:
            m.step()
        s = m.system
        low = np.argsort(s.P[E.IY])[::-1][:25]    # the 25 highest disks, moved below the line
        pids = set(s.pid[low].tolist())            # (by id: the relocation re-sorts the disks)
        s.relocate(low, s.P[E.IX, low], np.full(25, m.params.recycle_y - 2 * d), 0.0, -1.0)
        n_before = s.n
        m._leave()
        y = s.P[E.IY]
        moved = np.array([k for k in range(s.n) if s.pid[k] in pids])
        out[band] = m.n_waiting
        assert s.n == n_before
        placed = moved[y[moved] >= m.y_insert - 1e-12]
        assert placed.size + m.n_waiting == 25
        assert np.all(y[placed] <= m.y_insert + band + 1e-12)
        # no placed disk overlaps any other disk
        for k in placed:
            dist = np.hypot(s.P[E.IX] - s.P[E.IX, k], y - y[k])
            dist[k] = np.inf
            assert np.all(dist >= s.P[E.IR] + s.P[E.IR, k] - 1e-12)
    assert out[0.01] == 0
    assert out[0.0] >= 25 - 15


def test_flow_starts_soon_after_opening(recycled):
    m, r = recycled
    t = r["time"] - m.t_open
    first = t[np.flatnonzero(r["area_down"] > 0)[0]]
    assert 0.0 < first < 0.1      # a disk over a 5 d orifice falls its diameter in ~15 ms


def test_crossing_count_and_slab_flux_agree(recycled):
    """Both measure the mass through the plate's plane; over 0.2 s they differ by the disks
    inside the slab at the window's ends and the sampling of the slab every record."""
    m, r = recycled
    p = m.params
    t = r["time"] - m.t_open
    sel = (t > 0.05) & (r["phase"] == 1)
    ts = t[sel]
    w_count = p.rho_s * ((r["area_down"] - r["area_up"])[sel][-1] - (r["area_down"] - r["area_up"])[sel][0]) \
        / (ts[-1] - ts[0])
    w_slab = float(np.mean(r["W_slab"][sel][1:]))
    assert w_count > 0.5
    # end effects: at most one slab's content, 2 d x D_o at eps 0.5, over the window
    end = 2 * p.rho_s * 0.5 * 2 * d * p.orifice / (ts[-1] - ts[0])
    assert abs(w_slab - w_count) < end + 0.05 * w_count


def test_plain_discharge_removes_disks_and_counts_every_one():
    m = small_bin(recycle=False, t_discharge=0.15)
    r = run_model(m)
    assert r["n_removed"][-1] > 20
    assert np.all(r["n_total"] + r["n_removed"] == m.n0)     # none lost, none created
    # every removed disk crossed the plate: the crossing count holds them all
    assert r["n_bin"][-1] + r["n_removed"][-1] <= m.n0
    assert r["area_down"][-1] >= r["n_removed"][-1] * math.pi * (0.45 * d) ** 2


def test_shut_orifice_stays_static_with_no_flow():
    m = small_bin(orifice=0.0, t_discharge=0.05)
    r = run_model(m)
    dis = r["phase"] == 1
    assert np.all(r["area_down"] == 0.0) and np.all(r["W_slab"] == 0.0)
    assert np.all(r["n_bin"] == m.n0)
    assert np.all(r["kinetic_energy"][dis] < 1e-4 * r["potential_scale"][dis])


def test_resume_takes_the_same_steps():
    a = small_bin(t_discharge=0.03, settle_max=0.1, settle_min=0.08)
    ra = run_model(a)
    b = small_bin(t_discharge=0.03, settle_max=0.1, settle_min=0.08)
    run_model(b, until=a.open_step + 3 * a.record_steps)
    st = b.state()
    c = small_bin(t_discharge=0.03, settle_max=0.1, settle_min=0.08)
    c.load_state(st)
    rc = run_model(c)
    n = len(rc["time"])
    assert n > 3
    for k in ("time", "area_down", "W_slab", "n_recycled", "kinetic_energy"):
        assert np.array_equal(ra[k][-n:], rc[k]), k
    assert np.array_equal(a.system.field("x"), c.system.field("x"))
