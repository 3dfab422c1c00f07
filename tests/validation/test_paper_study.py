"""``granflow study paper`` end to end on a tiny preset (plumbing only, no physics to read):
figures and tables written, the report's structure, its numbers traced back to the result
files, the cache reused on a rerun, and the specularity fit improving its own objective.

To stay short the bin part runs two orifices for 0.1 s of discharge."""
import csv
import re

import numpy as np
import pytest

from granflow.cli import main
from granflow.io.netcdf import read_dataset
from granflow.studies import beverloo as bv
from granflow.studies.beverloo_fits import fit_beverloo
from granflow.studies import couette as cs
from granflow.studies.paper import paper_study

TINY_BIN = ["numerics.dy=0.02", "numerics.dy_fine=0.02", "geometry.height=0.2", "geometry.fill_height=0.14", "geometry.extension=0.04",
            "output.t_end=0.1", "output.plateau_min=0.03", "output.w_window=0.01"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bv, "ORIFICES", (0.016, 0.020))
        mp.setitem(bv.PRESETS, "tiny", TINY_BIN)
        path = paper_study(out, "tiny", progress=False, cap=10.0, dem=True)
        # a rerun with everything cached must not touch a single result file
        stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.nc")}
        assert main(["study", "paper", "--preset", "tiny", "-o", str(out), "--quiet", "--dem"]) == 0
        assert stamps == {p: p.stat().st_mtime_ns for p in out.rglob("*.nc")}
    return path


def test_report_structure_and_figures(report):
    text = report.read_text()
    for heading in ("# granflow: the paper's study, regenerated", "## Bin discharge and Beverloo's law",
                    "## Couette cell: DEM against both continuum models"):
        assert heading in text
    for fig in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (report.parent / fig).stat().st_size > 0, fig
    assert len(re.findall(r"!\[", text)) == 4
    assert (report.parent / "cases_resolved.json").exists()
    assert "C (paper)" in text and "1.08" in text and "0.61" in text  # the paper's figures beside ours
    assert "QUICK PRESET" in text  # the softer DEM is said


@pytest.mark.parametrize("model, pattern", [("S-S", "bin-bin_ss_[0-9]*.nc"), ("S-R-O", "bin-bin_sro_[0-9]*.nc"),
                                            ("S-S cap 10 Pa s", "bin-bin_ss_cap10_*.nc")])
def test_beverloo_numbers_come_from_the_result_files(report, model, pattern):
    """Refit C from the plateau W stored in the cached bin runs of each model."""
    from granflow.continuum.bin_analysis import detect_plateau

    w, d_o, rho_b = [], [], None
    for p in sorted((report.parent / "beverloo" / "runs").glob(pattern)):
        ds = read_dataset(p)
        pl = detect_plateau(ds["time"].values, ds["W"].values, 0.03, _tol(p), 0.01)
        if pl.found:
            w.append(pl.w_mean)
            d_o.append(float(ds.attrs["orifice_width"]))
            rho_b = float(ds.attrs["rho_B"])
    rows = [l for l in report.read_text().splitlines() if l.startswith(f"| {model} | ") and "+-" in l]
    if not w:  # no plateau in so short a run: the report must not print a number for it
        assert rows == [] or rows[0].split("|")[2].strip().startswith("n/a")
        return
    c = fit_beverloo(d_o, w, rho_b)[0]
    assert rows[0].split("|")[2].strip().startswith(f"{c:.3g}")


def test_dem_bin_rows_come_from_the_dem_result_files(report):
    """With --dem the Beverloo section carries one DEM row per DEM bin result (its plateau W as
    the run stored it) and links the conventions table, which the study wrote."""
    files = sorted((report.parent / "closures" / "runs").glob("bin_dem-*.nc"))
    assert len(files) == 2
    rows = [l.split("|") for l in report.read_text().splitlines() if l.startswith("| DEM | 0.8 |")]
    assert len(rows) == 2
    for p in files:
        a = read_dataset(p).attrs
        shown = {r[4].strip() for r in rows}
        assert (f"{float(a['W_plateau']):.3g}" if a["plateau_found"] else "n/a") in shown
    assert (report.parent / "beverloo" / "conventions.md").exists()
    assert "(beverloo/conventions.md)" in report.read_text()


def test_small_dem_bin_section_comes_from_its_result_file(report):
    """The quick presets' small DEM bin (``make run``'s particles in the bin): its own section,
    labelled, with the plateau W, the halves and the overlaps as its result file stores them."""
    files = sorted((report.parent / "beverloo" / "runs").glob("bin_dem-bin_dem_small_tiny-*.nc"))
    assert len(files) == 1
    a = read_dataset(files[0]).attrs
    text = report.read_text()
    section = text.split("## The bin with particles: a small DEM bin")[1].split("\n## ")[0]
    assert "QUICK PRESET" in section and "not the Beverloo study's bin" in section
    w = f"{float(a['W_plateau']):.3g}" if a["plateau_found"] else "n/a"
    assert f"| W [kg/(s m)] | {w} +- " in section
    assert f"| plateau found | {'yes' if a['plateau_found'] else 'NO'} |" in section
    assert f"| largest overlap / d (fill; discharge) | {float(a['overlap_max']):.3f}; " in section
    assert f"{int(a['n_particles'])} disks" in section


def _tol(path):
    import json

    return json.loads(read_dataset(path).attrs["case"])["output"]["plateau_tol"]


def test_couette_numbers_come_from_the_result_files(report):
    runs = sorted((report.parent / "couette" / "runs").glob("*.nc"))
    dem = read_dataset(next(p for p in runs if p.name.startswith("couette_dem-")))
    ss = read_dataset(next(p for p in runs if p.name.startswith("couette-couette_ss-")))
    bins = cs.continuum_on_bins(ss, dem)
    expected = np.sqrt(np.mean((bins["eps_s"] - dem["eps_s"].values) ** 2))
    with open(report.parent / "couette" / "couette.csv") as fh:
        rows = list(csv.DictReader(fh))
    row = next(r for r in rows if r["model"] == "S-S" and r["field"] == "eps_s" and r["region"] == "gap")
    assert float(row["rms"]) == pytest.approx(expected, rel=1e-12)
    assert f"| S-S | eps_s | gap | {expected:.3g} |" in report.read_text()


def test_specularity_fit_in_report(report):
    text = report.read_text()
    assert text.count("Specularity fit,") == 2
    for m in re.finditer(r"takes S from ([0-9.]+) to ([0-9.]+)", text):
        assert float(m.group(2)) <= float(m.group(1))


def test_bin_average_of_a_linear_profile_is_its_centre_value():
    y = np.linspace(0.0, 1.0, 11)
    centres = np.array([0.25, 0.75])
    np.testing.assert_allclose(cs.bin_average(y, 3.0 * y + 1.0, centres, 0.5), 3.0 * centres + 1.0, rtol=1e-12)
