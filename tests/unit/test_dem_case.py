"""couette_dem case file: the shipped case resolves to the paper's cell; bad values are refused."""
import math

import pytest

import granflow
from granflow.errors import InputError


def test_dem_case_file_is_the_paper_cell():
    p = granflow.load_case("cases/couette_dem.toml").to_params()
    assert p.n_particles == 1528                 # eps_mean = 0.75 in 40 d x 40 d
    assert (p.h, p.L, p.eps_mean, p.u_w) == (0.4, 0.4, 0.75, 10.0)
    assert p.mass == pytest.approx(1.0e-3)       # 1 g: sphere mass of d = 1 cm, rho_s = 6000/pi
    assert p.law.k_n == pytest.approx(8.0e7)     # k/m = 8e10 1/s^2 times 1 g
    assert p.stiffness_number == pytest.approx(8.0e4)
    assert p.dt == pytest.approx(p.t_c / 50)
    # t_c of a pair: pi / sqrt(2 k/m - gamma^2/4) (m_eff = m/2)
    g = p.law.gamma_n
    assert p.t_c == pytest.approx(math.pi / math.sqrt(2 * 8e10 - g * g / 4), rel=1e-12)
    assert p.law.gamma_t == pytest.approx(0.5 * p.law.gamma_n)


def test_dem_case_quick_preset_keeps_stiffness_number():
    q = granflow.load_case("cases/couette_dem.toml", ['run.preset="quick"']).to_params()
    assert q.stiffness_number == pytest.approx(1.0e3)
    assert q.dt > granflow.load_case("cases/couette_dem.toml").to_params().dt


@pytest.mark.parametrize("override, field", [
    ("geometry.eps_mean=0.95", "geometry.eps_mean"),
    ("geometry.h=0.03", "geometry.h"),
    ("geometry.L=0.03", "geometry.L"),
    ("contact.e_w=1.5", "contact.e_w"),
    ("run.quick_stiffness=10", "run.quick_stiffness"),
    ("contact.k_t=1.0", "contact.k_t"),
])
def test_dem_case_bad_values_name_the_field(override, field):
    with pytest.raises(InputError, match=field.replace(".", r"\.")):
        granflow.load_case("cases/couette_dem.toml", [override])
