"""``granflow run``: writes the NetCDF and figure; bad cases fail before any work, exit 2."""
import pytest

from granflow.cli import main
from granflow.io.netcdf import read_dataset


def test_run_couette_writes_outputs(tmp_path, capsys):
    out = tmp_path / "ss"
    assert main(["run", "cases/couette_ss.toml", "-o", str(out), "--quiet", "--set", "numerics.n_cells=40"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["couette.nc", "couette.png"]
    ds = read_dataset(out / "couette.nc")
    assert ds.sizes["y_over_h"] == 41 and ds.attrs["case_name"] == "couette_ss"


@pytest.mark.parametrize("override, needle", [
    ("numerics.n_cells=4", "numerics.n_cells"),
    ("geometry.eps_mean=0.9", "eps_mean"),
    ("particles.d=-0.01", "particles.d"),
    ("frictional.model=\"mohr\"", "frictional"),
    ("frictional.gdot0=0", "gdot0"),
])
def test_impossible_case_refused_before_work(tmp_path, capsys, override, needle):
    out = tmp_path / "bad"
    case = "cases/couette_sro.toml" if "gdot0" in override else "cases/couette_ss.toml"
    assert main(["run", case, "-o", str(out), "--set", override]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_case_file(capsys, tmp_path):
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("study, grid_dy, needle", [
    ("beverloo", "10,5", "at least three"),
    ("beverloo", "10,five,2.5", "expected numbers"),
    ("paper", "10,5,2", "half the one before"),
    ("beverloo", "12,6,3", "grid check, dy = 12 mm: numerics.dy"),   # 3 mm does not divide the bin
])
def test_bad_grid_check_levels_refused_before_work(tmp_path, capsys, study, grid_dy, needle):
    out = tmp_path / "study"
    assert main(["study", study, "--preset", "tiny", "-o", str(out), "--quiet", "--grid-dy", grid_dy]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
