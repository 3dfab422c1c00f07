"""Contact-law parameters: m_eff-scaled damping, LAMMPS defaults kept explicit, bad values refused."""
import math

import pytest

from granflow.dem.contact import HookeHistory, gamma_n_from_restitution, restitution_from_gamma


def test_dem_gamma_scales_with_m_eff():
    # gamma_n = 2 sqrt(k/m_eff) |ln e| / sqrt(pi^2 + ln^2 e): pair (m/2) is sqrt(2) x wall (m)
    law = HookeHistory.from_restitution(1e-3, 8e10, 8e10, 0.8, 0.8, 0.5, 0.5)
    assert law.gamma_n == pytest.approx(math.sqrt(2) * law.gamma_n_w, rel=1e-14)
    assert law.gamma_t == pytest.approx(0.5 * law.gamma_n) and law.gamma_t_w == pytest.approx(0.5 * law.gamma_n_w)
    assert restitution_from_gamma(law.k_n, 0.5e-3, law.gamma_n) == pytest.approx(0.8, rel=1e-12)
    assert restitution_from_gamma(law.k_n_w, 1e-3, law.gamma_n_w) == pytest.approx(0.8, rel=1e-12)
    assert gamma_n_from_restitution(1.0, 1.0, 1.0) == 0.0


@pytest.mark.parametrize("kw, field", [({"e": 0.0}, "restitution"), ({"e": 1.2}, "restitution"),
                                       ({"k_t_over_m": 0.0}, "k_t"), ({"mu": -0.1}, "mu")])
def test_dem_bad_law_values_refused(kw, field):
    args = dict(mass=1e-3, k_n_over_m=8e10, k_t_over_m=8e10, e=0.8, e_w=0.8, mu=0.5, mu_w=0.5)
    args.update(kw)
    with pytest.raises(ValueError, match=field):
        HookeHistory.from_restitution(**args)
