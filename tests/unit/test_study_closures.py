"""`granflow study closures`: its measures on data whose answers are known, and the study's
plumbing end to end on the tiny preset (one pair, so it stays seconds)."""
import math

import numpy as np
import pytest

from granflow.continuum.bin_setup import BinSetup
from granflow.studies import beverloo_fits, closures, closures_metrics
from granflow.studies.runs import RunFailed


def test_richardson_recovers_order_and_limit_of_a_second_order_sequence():
    """W(h) = 20 + 3 h^2 on h = 4, 2, 1: order 2 and the limit 20 exactly."""
    w = [20.0 + 3.0 * h**2 for h in (4.0, 2.0, 1.0)]
    order, limit = closures_metrics.richardson(*w)
    assert order == pytest.approx(2.0, rel=1e-12)
    assert limit == pytest.approx(20.0, rel=1e-12)


def test_richardson_refuses_a_sequence_outside_its_asymptotic_range():
    assert all(math.isnan(x) for x in closures_metrics.richardson(20.0, 21.0, 20.5))   # oscillating
    assert all(math.isnan(x) for x in closures_metrics.richardson(20.0, 21.0, 23.0))   # diverging


def test_shifted_beverloo_fit_recovers_c_prime_and_k():
    """W = C' rho_B g^0.5 (D_o - k d)^1.5 with C' = 0.58, k = 1.4, d = 1 mm, rho_B = 1500: the
    fit returns both (the law is linear in W^(2/3))."""
    d_o = np.array([0.014, 0.016, 0.018, 0.020])
    w = 0.58 * 1500.0 * math.sqrt(9.81) * (d_o - 1.4e-3) ** 1.5
    c, c_ci, k, k_ci = beverloo_fits.beverloo_shifted(d_o, w, 1500.0, 1e-3)
    assert c == pytest.approx(0.58, rel=1e-10) and k == pytest.approx(1.4, rel=1e-8)
    assert c_ci < 1e-8 and k_ci < 1e-6   # exact data: no scatter
    noisy = w * (1 + np.array([0.01, -0.01, 0.01, -0.01]))
    c2, c2_ci, k2, k2_ci = beverloo_fits.beverloo_shifted(d_o, noisy, 1500.0, 1e-3)
    assert abs(c2 - 0.58) < 3 * c2_ci and c2_ci > 0 and k2_ci > 0


def test_ranking_orders_by_goals_then_couette_score():
    combos = [closures.Combination(label, "Lun", label) for label in ("A", "B", "C")]
    couette = {"A": dict(score=0.5, core_u_rms=0.01, core_eps_rms=0.005),
               "B": dict(score=0.2, core_u_rms=0.05, core_eps_rms=0.005),
               "C": dict(score=0.1, core_u_rms=0.05, core_eps_rms=0.02)}
    grid = dict(order=math.nan, distance=math.nan, goal=False)
    bins = {k: dict(max_rel_w=0.1, goal_w=False, grid=grid) for k in couette}
    rows = closures_metrics.rank(combos, couette, bins)
    assert [r["label"] for r in rows] == ["A", "C", "B"]   # A reaches (c); then by S
    assert rows[0]["goal_c"] and rows[0]["goals"] == 1


def test_combinations_name_what_they_cannot_run():
    combos = {c.label: c for c in closures.combinations("tiny")}
    phi = combos["mu(I)-phi(I) / Lun"]
    assert phi.couette.frictional.dilatancy == "phi_I" and not phi.not_run
    assert phi.bin and all(c.frictional.dilatancy == "phi_I" for _, c in phi.bin)
    # the disk theory runs in both flows: its bins take the theory (and its 2D dimension)
    jr = combos["S-S / JR"]
    assert jr.couette.kinetic.model == "jenkins_richman" and not jr.not_run
    assert len(jr.bin) == 2 and len(jr.grid) == 3
    assert all(c.kinetic.model == "jenkins_richman" and c.kinetic.radial == "henderson" for _, c in jr.bin + jr.grid)
    assert BinSetup.from_case(jr.bin[0][1]).dimension == 2
    assert BinSetup.from_case(combos["S-S / Lun"].bin[0][1]).dimension == 3
    # the mu(I) cases carry the material card's values
    assert combos["mu(I) / Lun"].couette.frictional.material == "materials/disks_quick.toml"


def test_tiny_study_writes_the_report(tmp_path, monkeypatch):
    monkeypatch.setattr(closures, "FRICTIONAL", {"S-S": closures.FRICTIONAL["S-S"]})
    monkeypatch.setattr(closures, "KINETIC", {"Lun": None})
    monkeypatch.setattr(closures, "available", lambda kind: ())   # no non-local pair here
    study = closures.closures_study(tmp_path, "tiny", progress=False, fit_phi=False)
    names = {p.name for p in study.files}
    assert {"report.md", "ranking.csv", "bin.csv", "grid.csv", "couette.csv", "fig_bin.png"} <= names
    text = (tmp_path / "closures" / "report.md").read_text()
    assert "| 1 | S-S / Lun |" in text and "## Reading" in text
    row = study.ranking[0]
    assert math.isfinite(row["couette_S"]) and math.isfinite(row["core_u_rms"])
    assert len(study.bins["S-S / Lun"]["rows"]) == 2 and len(study.dem_bin) == 2


def test_a_failed_bin_run_is_a_row_not_a_crash():
    combo = closures.combinations("tiny")[0]
    res = {"bin": [RunFailed("x", "time step fell below dt_min")] * len(combo.bin),
           "grid": [RunFailed("x", "time step fell below dt_min")] * len(combo.grid)}
    out = closures_metrics.bin_summary(combo, res, [])
    assert all(r["failed"] and not r["found"] for r in out["rows"])
    assert math.isnan(out["grid"]["order"]) and not out["goal_w"]


def test_fit_log_parameter_finds_a_known_minimum():
    """An objective of the solved case whose minimum is known, (log10 phi + 1)^2 read back from
    the Dataset's own case: the bounded fit returns phi = 0.1 within its tolerance, each
    candidate a real Couette solve."""
    import json

    import granflow
    from granflow.studies.couette import fit_log_parameter

    case = granflow.load_case("cases/couette_ss.toml", ["numerics.n_cells=40"])

    def objective(ds):
        return (math.log10(json.loads(ds.attrs["case"])["wall"]["phi"]) + 1.0) ** 2

    phi, value, ds, n = fit_log_parameter(case, "wall.phi", objective, (-3.0, 0.0), xatol=0.01)
    assert type(phi) is float   # it goes back into a case as an override
    assert abs(math.log10(phi) + 1.0) < 0.02 and value < 4e-4
    assert json.loads(ds.attrs["case"])["wall"]["phi"] == pytest.approx(phi, rel=1e-12)
    assert 3 <= n <= 40


def test_without_the_dem_bin_goal_b_is_not_judged():
    combos = [closures.Combination("A", "Lun", "A")]
    grid = dict(order=math.nan, distance=math.nan, goal=False)
    rows = closures_metrics.rank(combos, {"A": dict(score=0.5, core_u_rms=0.01, core_eps_rms=0.005)},
                         {"A": dict(max_rel_w=math.nan, goal_w=False, grid=grid)}, judge_w=False)
    assert rows[0]["goal_b"] is None and rows[0]["goals"] == 1


def test_run_many_records_an_aborted_run(tmp_path):
    """A case whose model aborts (mu(I)-phi(I) in the quick bin with P_phi unfaded in the dilute
    cells, phi_eps_min = 1e-6: its time step collapses within 0.02 s, the measured outcome) is a
    RunFailed in its place with record_failures, and raises RunAborted without it; nothing is
    cached for it either way."""
    import granflow
    from granflow.errors import RunAborted
    from granflow.studies.beverloo import PRESETS
    from granflow.studies.runs import cached_result, run_many

    case = granflow.load_case("cases/bin_mui.toml", PRESETS["quick"] + [
        "geometry.orifice=0.02", 'frictional.dilatancy="phi_I"', "frictional.phi_eps_min=1e-6",
        "output.t_end=0.05"])
    out = run_many([case], tmp_path, progress=False, record_failures=True)
    assert isinstance(out[0], RunFailed) and "time step" in out[0].message
    assert cached_result(case, tmp_path) is None
    with pytest.raises(RunAborted):
        run_many([case], tmp_path, progress=False)


def test_conventions_table_on_exact_beverloo_data(tmp_path):
    """Rows built from W = C rho_B g^0.5 D_o^1.5 exactly (C = 1.2 for a model with rho_B = 1500,
    C = 0.9 for the DEM with rho_B = 1300): each C is recovered on its own density, the model's
    on the DEM's density is 1.2 x 1500/1300, the exponent is 1.5 and k = 0; the W table gives
    (W - W_DEM)/W_DEM = 1.2 x 1500 / (0.9 x 1300) - 1 at every orifice."""
    from granflow.studies.beverloo_report import conventions_table

    rows = []
    for model, c, rho in (("M", 1.2, 1500.0), ("DEM", 0.9, 1300.0)):
        for d_o in (0.014, 0.016, 0.018, 0.020):
            rows.append(dict(model=model, role="main", found=True, D_o=d_o, rho_B=rho, d=1e-3,
                             W=c * rho * math.sqrt(9.81) * d_o**1.5, W_err=0.01))
    text = conventions_table(rows, tmp_path).read_text()
    line = next(x for x in text.splitlines() if x.startswith("| M |"))
    assert "1.200 +- 0.000" in line and f"{1.2 * 1500 / 1300:.3f}" in line and "1.50 +- 0.00" in line
    assert "0.00 +-" in line.split("|")[7]   # k = 0
    assert text.count(f"{1.2 * 1500 / (0.9 * 1300) - 1:+.3f}") == 4


def test_conventions_reading_names_the_closest_w_and_tests_the_paper_on_convention_free_numbers(tmp_path):
    """Exact Beverloo rows for S-S (C = 1.3) and S-R-O (C = 1.2), both on rho_B = 1500, and a DEM
    (C = 1.2 on 2000): S-S's W lies 1.3 x 1500 / (1.2 x 2000) - 1 = -18.75 % from the DEM's and
    S-R-O's -25 %, so S-S is closer; the exponent 1.5 is no paper's (1.4, 1.9); and the C ratio
    1.3/1.2 = 1.08 against the paper's 1.08/0.61 = 1.77 is beyond any density convention."""
    from granflow.studies.beverloo_report import conventions_table

    rows = []
    for model, c, rho in (("S-S", 1.3, 1500.0), ("S-R-O", 1.2, 1500.0), ("DEM", 1.2, 2000.0)):
        for d_o in (0.014, 0.016, 0.018, 0.020):
            rows.append(dict(model=model, role="main", found=True, D_o=d_o, rho_B=rho, d=1e-3,
                             W=c * rho * math.sqrt(9.81) * d_o**1.5, W_err=0.01))
    text = conventions_table(rows, tmp_path).read_text()
    reading = text.split("## Reading")[1]
    assert "Closest: S-S." in reading
    assert "S-S differs from the DEM by at most 18.8 %" in reading and "S-R-O differs from the DEM by at most 25.0 %" in reading
    assert "b = 1.50 +- 0.00, which no density convention changes and which differs from the paper's." in reading
    assert "ours 1.08, the paper's 1.77. No density convention can close that gap" in reading
