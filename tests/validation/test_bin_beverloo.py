"""Validation against the paper's bin discharge (figs 1-2): slow, run with ``-m slow``.

What is asserted is what the paper claims qualitatively: every run reaches a plateau, the
rate grows with the orifice, and S-R-O discharges more slowly than S-S at every orifice
("lower values of discharge rate are computed using the S-R-O model"). C and the exponent
are printed beside the paper's (1.08 / 1.4 S-S, 0.61 / 1.9 S-R-O), not asserted: they are
results to report, not targets.
"""
import numpy as np
import pytest

from granflow.studies.beverloo import ORIFICES, PAPER, beverloo_study


@pytest.mark.slow
def test_bin_beverloo_quick_preset(tmp_path):
    study = beverloo_study(tmp_path, "quick", progress=False)
    rows = study.rows
    assert all(r["found"] for r in rows), [(r["model"], r["D_o"]) for r in rows if not r["found"]]
    for model in ("S-S", "S-R-O"):
        w = [next(r["W"] for r in rows if r["model"] == model and r["D_o"] == d) for d in ORIFICES]
        assert np.all(np.diff(w) > 0.0), (model, w)
    for d in ORIFICES:
        w_ss = next(r["W"] for r in rows if r["model"] == "S-S" and r["D_o"] == d)
        w_sro = next(r["W"] for r in rows if r["model"] == "S-R-O" and r["D_o"] == d)
        assert w_sro < w_ss, (d, w_ss, w_sro)
    for model, (c, c_ci, b, b_ci) in study.fits.items():
        print(f"{model}: C = {c:.3f} +- {c_ci:.3f} (paper {PAPER[model][0]}), "
              f"exponent {b:.2f} +- {b_ci:.2f} (paper {PAPER[model][1]})")
    assert all(p.exists() for p in study.files)
