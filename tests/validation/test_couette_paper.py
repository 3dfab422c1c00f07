"""The paper's Couette cases (figs 3-4): what the text says of each continuum model.

The paper: S-R-O, with friction only from eps_max = 0.9, "predicts packed regions at the
centre of the channel"; S-S, with friction from 0.6, is less dense there. Both show dilute
regions at the walls (high wall granular temperature).
"""
import numpy as np
import pytest

import granflow


@pytest.fixture(scope="module")
def results():
    return {name: granflow.run(f"cases/{name}.toml") for name in ("couette_ss", "couette_sro")}


def test_sro_core_packed_over_about_half_the_gap(results):
    ds = results["couette_sro"]
    eps = ds["eps_s"].values
    packed = eps >= 0.9  # at or above eps_max
    assert 0.35 < packed.mean() < 0.7
    assert np.all(eps[packed] < 0.92)  # the 10th-power law stops compaction just above eps_max
    assert ds.attrs["eps_s_max_reached"] == pytest.approx(eps.max())


def test_ss_core_less_dense_and_both_dilute_at_walls(results):
    ss, sro = results["couette_ss"]["eps_s"].values, results["couette_sro"]["eps_s"].values
    assert ss.max() < 0.9 and ss.max() < sro.max()
    assert ss.max() > 0.6  # its friction is active in the core
    for eps in (ss, sro):
        assert eps[0] < 0.5 * eps.max() and eps[-1] < 0.5 * eps.max()


def test_dataset_contract(results):
    ds = results["couette_ss"]
    for var in ("eps_s", "u", "theta", "p_total", "tau", "mu_s", "mu_f", "p_f"):
        assert var in ds and ds[var].dims == ("y_over_h",)
    np.testing.assert_allclose(ds["p_total"], ds.attrs["normal_stress_Pa"], rtol=1e-9)
    assert ds["y_over_h"].values[0] == 0.0 and ds["y_over_h"].values[-1] == 1.0
    for key in ("case", "granflow_version", "git_commit", "route", "residual"):
        assert key in ds.attrs
