"""Finite-volume continuum solvers over the closures: 1D Couette cell, 2D bin discharge."""
