"""2D soft-sphere DEM engine (numba): state, contact law, neighbours, walls, integrator,
measurement and the shear cell case. No file I/O here (DESIGN.md section 1)."""
from granflow.dem.contact import HookeHistory, contact_time, gamma_n_from_restitution
from granflow.dem.system import Box, DEMSystem

__all__ = ["Box", "DEMSystem", "HookeHistory", "contact_time", "gamma_n_from_restitution"]
