"""``granflow study couette`` on the tiny preset: figures and tables written, numbers from the
result files, the cache reused, and the specularity fit improving its own objective."""
import csv
import json

import numpy as np
import pytest

from granflow.cli import main
from granflow.io.netcdf import read_dataset
from granflow.studies import couette as cs


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("couette_study")
    return cs.couette_study(out, "tiny", fit_phi=True, progress=False)


def test_outputs_written(study):
    names = sorted(p.name for p in study.files)
    assert names == ["couette.csv", "couette.md", "fig3_dem_snapshot.png", "fig4_profiles.png"]
    for p in study.files:
        assert p.exists() and p.stat().st_size > 0


def test_table_numbers_come_from_the_result_files(study):
    """Recompute the S-S area-fraction RMS over the gap from the cached NetCDF files."""
    runs = sorted((study.out_dir / "runs").glob("*.nc"))
    dem = read_dataset(next(p for p in runs if p.name.startswith("couette_dem-")))
    ss = read_dataset(next(p for p in runs if p.name.startswith("couette-couette_ss-")))
    bins = cs.continuum_on_bins(ss, dem)
    expected = np.sqrt(np.mean((bins["area_fraction"] - dem["area_fraction"].values) ** 2))
    with open(study.out_dir / "couette.csv") as fh:
        rows = list(csv.DictReader(fh))
    row = next(r for r in rows if r["model"] == "S-S" and r["field"] == "area_fraction" and r["region"] == "gap")
    assert float(row["rms"]) == pytest.approx(expected, rel=1e-12)
    assert f"{expected:.4g}" in (study.out_dir / "couette.md").read_text()
    assert "QUICK PRESET" in (study.out_dir / "couette.md").read_text()  # the softer DEM is said


def test_specularity_fit_does_not_worsen_its_objective(study):
    for model, fit in study.fits.items():
        assert 1e-3 <= fit["phi"] <= 1.0
        assert fit["score"] <= fit["score_before"] + 1e-12


def test_rerun_reuses_cached_runs(study, capsys):
    before = {p.name: p.stat().st_mtime_ns for p in (study.out_dir / "runs").glob("*.nc")}
    assert main(["study", "couette", "--preset", "tiny", "-o", str(study.out_dir.parent), "--quiet"]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (study.out_dir / "runs").glob("*.nc")}
    assert before == after


def test_bin_average_of_a_linear_profile_is_its_centre_value():
    y = np.linspace(0.0, 1.0, 11)
    centres = np.array([0.25, 0.75])
    np.testing.assert_allclose(cs.bin_average(y, 3.0 * y + 1.0, centres, 0.5), 3.0 * centres + 1.0, rtol=1e-12)
