"""Contact law parameters for the linear spring-dashpot (Hookean) law with tangential history.

The law is the one of LAMMPS ``pair_style gran/hooke/history`` with ``fix wall/gran
hooke/history`` (same equations, written independently here), so that a granflow run and a
LAMMPS run of the same case integrate the same physics.

Notes
-----
Normal force on particle i from j (unit vector n from j to i, overlap delta = r_i + r_j - |x_ij|)::

    F_n = k_n delta n - m_eff gamma_n v_n            m_eff = m_i m_j / (m_i + m_j)

so the normal relative motion obeys m_eff delta'' + m_eff gamma_n delta' + k_n delta = 0 with
the solution delta(t) = (v0 / omega) exp(-gamma_n t / 2) sin(omega t),
omega = sqrt(k_n / m_eff - gamma_n^2 / 4). The contact ends at delta = 0, t_c = pi / omega, and
the coefficient of restitution is e = exp(-gamma_n t_c / 2). Inverting gives
gamma_n = 2 sqrt(k_n / m_eff) |ln e| / sqrt(pi^2 + ln^2 e): for a given e the damping rate
depends on m_eff, which is why a wall (infinite mass, m_eff = m_i) gets its own gamma_n.

Tangential force: a spring on the accumulated tangential displacement s (the history, kept
while the pair stays in contact, rotated into the tangent plane each step) plus a dashpot,
F_t = -(k_t s + m_eff gamma_t v_t), capped at mu |F_n| by rescaling s (Coulomb sliding).
Tangential damping gamma_t = gamma_n / 2 (the LAMMPS default when given as NULL).

References
----------
LAMMPS documentation, ``pair_style gran/hooke/history`` and ``fix wall/gran``,
https://docs.lammps.org/pair_gran.html, https://docs.lammps.org/fix_wall_gran.html.
Silbert, L. E. et al. (2001) Granular flow down an inclined plane: Bagnold scaling and
rheology. Phys. Rev. E 64, 051302 (the model as implemented in LAMMPS).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "HookeHistory",
    "gamma_n_from_restitution",
    "contact_time",
    "restitution_from_gamma",
]


def gamma_n_from_restitution(k_n, m_eff, e):
    """Normal damping rate gamma_n [1/s] giving restitution e for a linear spring-dashpot.

    Parameters
    ----------
    k_n : float
        Normal spring stiffness [N/m].
    m_eff : float
        Effective mass of the contact [kg] (m_i m_j/(m_i+m_j); m_i for a wall).
    e : float
        Normal coefficient of restitution, 0 < e <= 1.

    Notes
    -----
    gamma_n = 2 sqrt(k_n/m_eff) |ln e| / sqrt(pi^2 + ln^2 e), from e = exp(-gamma_n t_c/2)
    with t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4) (module docstring).
    """
    if not (0.0 < e <= 1.0):
        raise ValueError(f"restitution e = {e!r} outside the allowed range (0, 1]")
    ln_e = math.log(e)
    return 2.0 * math.sqrt(k_n / m_eff) * abs(ln_e) / math.sqrt(math.pi**2 + ln_e**2)


def contact_time(k_n, m_eff, gamma_n):
    """Duration t_c [s] of a binary spring-dashpot contact: pi / sqrt(k_n/m_eff - gamma_n^2/4)."""
    w2 = k_n / m_eff - 0.25 * gamma_n**2
    if w2 <= 0.0:
        raise ValueError("overdamped contact: gamma_n^2/4 >= k_n/m_eff")
    return math.pi / math.sqrt(w2)


def restitution_from_gamma(k_n, m_eff, gamma_n):
    """Coefficient of restitution exp(-gamma_n t_c / 2) of the spring-dashpot contact."""
    return math.exp(-0.5 * gamma_n * contact_time(k_n, m_eff, gamma_n))


@dataclass(frozen=True)
class HookeHistory:
    """Parameters of the Hookean contact law with tangential history [SI].

    Parameters
    ----------
    k_n, k_t : float
        Particle-particle normal and tangential spring stiffness [N/m].
    gamma_n, gamma_t : float
        Particle-particle normal and tangential damping rates [1/s] (multiplied by m_eff).
    mu : float
        Particle-particle Coulomb friction coefficient [-].
    k_n_w, k_t_w, gamma_n_w, gamma_t_w, mu_w : float
        The same for particle-wall contacts (wall of infinite mass: m_eff = m_i).
    """

    k_n: float
    k_t: float
    gamma_n: float
    gamma_t: float
    mu: float
    k_n_w: float
    k_t_w: float
    gamma_n_w: float
    gamma_t_w: float
    mu_w: float

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value!r} outside the allowed range [0, inf)")
        # the Coulomb rescale divides by k_t (as LAMMPS does), so a zero k_t is refused here
        for name in ("k_n", "k_t", "k_n_w", "k_t_w"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} outside the allowed range (0, inf)")

    @classmethod
    def from_restitution(cls, mass, k_n_over_m, k_t_over_m, e, e_w, mu, mu_w,
                         tangential_damping_ratio=0.5):
        """Build the law for monodisperse particles of mass ``mass`` [kg] from k/m and e.

        gamma_n uses m_eff = m/2 for particle pairs and m_eff = m for walls, so both
        contacts have the requested restitution (e, e_w); gamma_t = ratio * gamma_n.
        """
        k_n = k_n_over_m * mass
        k_t = k_t_over_m * mass
        g_n = gamma_n_from_restitution(k_n, 0.5 * mass, e)
        g_nw = gamma_n_from_restitution(k_n, mass, e_w)
        return cls(k_n=k_n, k_t=k_t, gamma_n=g_n, gamma_t=tangential_damping_ratio * g_n, mu=mu,
                   k_n_w=k_n, k_t_w=k_t, gamma_n_w=g_nw,
                   gamma_t_w=tangential_damping_ratio * g_nw, mu_w=mu_w)

    def as_array(self) -> np.ndarray:
        """The parameters packed for the kernels (order fixed by ``engine.LAW_FIELDS``)."""
        return np.array([self.k_n, self.k_t, self.gamma_n, self.gamma_t, self.mu,
                         self.k_n_w, self.k_t_w, self.gamma_n_w, self.gamma_t_w, self.mu_w],
                        dtype=np.float64)

    def pair_contact_time(self, m_eff):
        """Binary contact duration t_c [s] for a pair of effective mass m_eff [kg]."""
        return contact_time(self.k_n, m_eff, self.gamma_n)

    def wall_contact_time(self, mass):
        """Wall contact duration t_c [s] for a particle of mass [kg]."""
        return contact_time(self.k_n_w, mass, self.gamma_n_w)
