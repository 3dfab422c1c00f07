"""Issue 13, item 5: one vocabulary for the shear cell. The continuum and DEM Couette cases share
one geometry block (h, u_w, eps_mean [, L]) in the paper's symbols; the keys and the flag of
earlier versions are refused naming the new one; the Couette study refuses cases that are not
the same cell, before any run."""
import shutil

import pytest

import granflow
from granflow.cli import main
from granflow.errors import InputError
from granflow.io.case_couette import CouetteCase
from granflow.io.case_couette_cell import CouetteGeometry
from granflow.io.case_dem import CouetteDEMCase
from granflow.studies import couette as cs
from tests.cli_checks import refused


_refused = refused


def test_one_geometry_model_for_both_case_kinds():
    assert CouetteCase.model_fields["geometry"].annotation is CouetteGeometry
    assert CouetteDEMCase.model_fields["geometry"].annotation is CouetteGeometry
    dem = granflow.load_case("cases/couette_dem.toml")
    for name in ("couette_ss", "couette_sro"):
        cont = granflow.load_case(f"cases/{name}.toml")
        assert cont.geometry.model_dump(exclude={"L"}) == dem.geometry.model_dump(exclude={"L"})
    # the paper's cell: h = L = 40 d with d = 1 cm, eps_mean = 0.75, u_w = 10 m/s
    g, d = dem.geometry, dem.particles.d
    assert (g.h, g.L, g.eps_mean, g.u_w) == (40 * d, 40 * d, 0.75, 10.0)
    p = dem.to_params()
    assert (p.h, p.L, p.eps_mean, p.u_w) == (g.h, g.L, g.eps_mean, g.u_w)


def test_dem_case_needs_L_and_the_continuum_ignores_it():
    with pytest.raises(InputError, match=r"geometry\.L: required key is missing"):
        granflow.load_case({**granflow.load_case("cases/couette_dem.toml").model_dump(mode="json"),
                            "geometry": {"h": 0.4, "u_w": 10.0, "eps_mean": 0.75}})
    a = granflow.run(granflow.load_case("cases/couette_ss.toml", ["numerics.n_cells=40"]))
    b = granflow.run(granflow.load_case("cases/couette_ss.toml", ["numerics.n_cells=40", "geometry.L=0.4"]))
    for k in a.data_vars:
        assert a[k].equals(b[k]), k


@pytest.mark.parametrize("case, old, new", [
    ("couette_dem", "geometry.U_w=5", "use geometry.u_w (wall speed [m/s])"),
    ("couette_dem", "geometry.h_over_d=40", "use geometry.h (the gap, now in metres: h = h_over_d * d)"),
    ("couette_dem", "geometry.L_over_d=40", "use geometry.L (the periodic length, now in metres: L = L_over_d * d)"),
    ("couette_dem", "geometry.nu=0.75", "use geometry.eps_mean"),
    ("couette_dem", "numerics.v0_over_U=0.1", "use numerics.v0_over_u_w"),
    ("couette_ss", "geometry.U_w=5", "use geometry.u_w"),
])
def test_old_keys_refused_naming_the_new_key(tmp_path, capsys, case, old, new):
    out = tmp_path / "out"
    key = old.split("=")[0]
    err = _refused(capsys, ["run", f"cases/{case}.toml", "-o", str(out), "--quiet", "--set", old],
                   f"{key}: renamed; {new}")
    assert "unknown key" not in err
    assert not out.exists()


def test_old_keys_refused_in_a_case_file(tmp_path, capsys):
    text = open("cases/couette_dem.toml").read().replace("u_w = 10.0", "U_w = 10.0")
    path = tmp_path / "old.toml"
    path.write_text(text)
    _refused(capsys, ["check", str(path)], "geometry.U_w: renamed; use geometry.u_w (wall speed [m/s])")


@pytest.mark.parametrize("flags", [["--U-w", "10"], ["--U-w=10"], ["--U-w"]])
def test_import_lammps_old_flag_refused_naming_the_new_one(tmp_path, capsys, flags):
    out = tmp_path / "p.nc"
    _refused(capsys, ["dem", "import-lammps", "dump.none", "-o", str(out), *flags],
             "--U-w: renamed; use --u-w (wall speed [m/s])")
    assert not out.exists()


@pytest.mark.parametrize("edit, needle", [
    (("couette_dem.toml", "h = 0.4          # 40 d", "h = 0.3"), "geometry.h = 0.4 in 'couette_ss' but geometry.h = 0.3"),
    (("couette_dem.toml", "eps_mean = 0.75", "eps_mean = 0.7"), "geometry.eps_mean = 0.75"),
    (("couette_dem.toml", "u_w = 10.0", "u_w = 5.0"), "geometry.u_w = 10.0"),
    (("couette_dem.toml", "e = 0.8", "e = 0.9"), "particles.e = 0.8"),
    (("couette_dem.toml", "e_w = 0.8", "e_w = 0.7"), "wall.e_w = 0.8 in 'couette_ss' but contact.e_w = 0.7"),
    (("couette_dem.toml", "mu_w = 0.5", "mu_w = 0.4"), "but contact.mu_w = 0.4"),
    (("couette_sro.toml", "rho_s = 1909.8593171027440", "rho_s = 2500.0"), "particles.rho_s = 2500.0 in 'couette_sro'"),
    (("couette_ss.toml", "d = 0.01", "d = 0.02"), "particles.d = 0.02 in 'couette_ss' but particles.d = 0.01"),
])
@pytest.mark.parametrize("study", ["couette", "paper"])
def test_study_refuses_cells_that_differ(tmp_path, capsys, monkeypatch, edit, needle, study):
    cases = tmp_path / "cases"
    shutil.copytree("cases", cases)
    name, old, new = edit
    text = (cases / name).read_text()
    assert old in text
    (cases / name).write_text(text.replace(old, new, 1))
    monkeypatch.setattr(cs, "cases_dir", lambda: cases)
    out = tmp_path / "out"
    err = _refused(capsys, ["study", study, "--preset", "tiny", "-o", str(out), "--quiet"], needle)
    assert "are not the same cell" in err
    assert not out.exists()  # refused before any run, nothing written


def test_study_accepts_the_shipped_cells():
    dem, cont = cs.study_cases("tiny")
    assert set(cont) == set(cs.MODELS)
    for case in cont.values():
        cs.check_same_cell(case, dem)
    compared = {c for c, _, _ in cs.CELL_FIELDS}
    assert {"geometry.h", "geometry.u_w", "geometry.eps_mean", "particles.d", "particles.rho_s", "particles.e",
            "wall.e_w", "wall.delta_w_deg"} == compared
