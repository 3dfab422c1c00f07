"""2D soft-sphere DEM engine (numba). No file I/O here (docs/architecture.md).

- ``contact``: the Hookean law with tangential history (LAMMPS gran/hooke/history) parameters;
- ``engine``: the kernels (linked cells with skin, forces, walls, velocity Verlet);
- ``system``: ``Box`` and ``DEMSystem`` (structure of arrays, stepping, checkpoint state);
- ``measure``: binned area fraction (exact strip areas), velocity, Theta, block errors;
- ``cases``: the paper's shear cell (``ShearCellParams``, ``shear_cell``, ``quick_preset``);
- ``run``: the ``couette_dem`` runner on the shared run loop;
- ``lammps``: LAMMPS input/data text for a case and dump parsing.
"""
from granflow.dem.contact import HookeHistory, contact_time, gamma_n_from_restitution
from granflow.dem.system import Box, DEMSystem

__all__ = ["Box", "DEMSystem", "HookeHistory", "contact_time", "gamma_n_from_restitution"]
