"""The 5-point solver of the bin (numba BiCGSTAB on the coefficient arrays, LU fallback),
checked against numpy's dense solve of the same system built independently."""
import numpy as np
import pytest

from granflow.continuum import stencil


def _dense(a_p, a_w, a_e, a_s, a_n):
    nr, nc = a_p.shape
    m = np.zeros((nr * nc, nr * nc))
    for j in range(nr):
        for i in range(nc):
            k = j * nc + i
            m[k, k] = a_p[j, i]
            if i > 0:
                m[k, k - 1] = -a_w[j, i]
            if i < nc - 1:
                m[k, k + 1] = -a_e[j, i]
            if j > 0:
                m[k, k - nc] = -a_s[j, i]
            if j < nr - 1:
                m[k, k + nc] = -a_n[j, i]
    return m


def _system(rng, nr, nc, dominance):
    a_w, a_e, a_s, a_n = (rng.random((nr, nc)) for _ in range(4))
    a_p = a_w + a_e + a_s + a_n + dominance * (0.5 + rng.random((nr, nc)))
    # coefficients pointing out of the grid are dropped: give them values to show it
    b = rng.standard_normal((nr, nc))
    return a_p, a_w, a_e, a_s, a_n, b


def test_five_point_matrix_is_the_dense_assembly():
    rng = np.random.default_rng(1)
    a_p, a_w, a_e, a_s, a_n, _ = _system(rng, 4, 3, dominance=5.0)
    # out-of-grid coefficients are nonzero here: five_point drops them, _dense never reads them
    dense = _dense(a_p, a_w, a_e, a_s, a_n)
    assert np.array_equal(stencil.five_point(a_p, a_w, a_e, a_s, a_n).toarray(), dense)


@pytest.mark.parametrize("shape", [(7, 5), (30, 12), (1, 9)])
def test_iterative_solve_matches_dense(shape):
    rng = np.random.default_rng(3)
    a_p, a_w, a_e, a_s, a_n, b = _system(rng, *shape, dominance=0.5)
    before = dict(stencil.SOLVE_STATS)
    x = stencil.solve(a_p, a_w, a_e, a_s, a_n, b)
    assert stencil.SOLVE_STATS["iterative"] == before["iterative"] + 1
    # expected: the dense solve with out-of-grid coefficients dropped
    ref = np.linalg.solve(_dense(a_p, a_w, a_e, a_s, a_n), b.ravel()).reshape(shape)
    assert np.max(np.abs(x - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_warm_start_reaches_the_same_solution():
    rng = np.random.default_rng(4)
    a_p, a_w, a_e, a_s, a_n, b = _system(rng, 20, 20, dominance=0.2)
    ref = np.linalg.solve(_dense(a_p, a_w, a_e, a_s, a_n), b.ravel()).reshape(b.shape)
    x = stencil.solve(a_p, a_w, a_e, a_s, a_n, b, x0=ref + 1e-3 * rng.standard_normal(b.shape))
    assert np.max(np.abs(x - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_weakly_dominant_system_falls_back_to_the_direct_solve():
    # a nearly singular Laplacian-like system: BiCGSTAB cannot reach 1e-13 in IT_MAXITER
    # iterations, so the LU must answer, and correctly
    rng = np.random.default_rng(5)
    a_p, a_w, a_e, a_s, a_n, b = _system(rng, 60, 60, dominance=1e-9)
    before = dict(stencil.SOLVE_STATS)
    x = stencil.solve(a_p, a_w, a_e, a_s, a_n, b)
    assert stencil.SOLVE_STATS["direct"] == before["direct"] + 1
    m = _dense(a_p, a_w, a_e, a_s, a_n)
    assert np.linalg.norm(m @ x.ravel() - b.ravel()) <= 1e-9 * np.linalg.norm(b)


def test_zero_right_hand_side_gives_zero():
    rng = np.random.default_rng(6)
    a_p, a_w, a_e, a_s, a_n, _ = _system(rng, 5, 5, dominance=1.0)
    x = stencil.solve(a_p, a_w, a_e, a_s, a_n, np.zeros((5, 5)), x0=np.ones((5, 5)))
    assert np.array_equal(x, np.zeros((5, 5)))


@pytest.mark.parametrize("strong", ["x", "y"])
def test_anisotropic_diffusion_stays_iterative(strong):
    # a diffusion-dominated system coupled 1000x more strongly along one direction (the bin's
    # conduction and viscous terms: dy/dx = 2.5, and packed columns along y): the line
    # preconditioner solves the strong direction exactly, so BiCGSTAB converges to 1e-13
    # within IT_MAXITER instead of falling back to the LU. Expected: the dense solve.
    rng = np.random.default_rng(7)
    nr, nc = 40, 30
    big, small = 1000.0 * (1.0 + 0.1 * rng.random((nr, nc))), 1.0 + 0.1 * rng.random((nr, nc))
    a_w = a_e = big if strong == "x" else small
    a_s = a_n = small if strong == "x" else big
    a_p = a_w + a_e + a_s + a_n + 1.0
    b = rng.standard_normal((nr, nc))
    before = dict(stencil.SOLVE_STATS)
    x = stencil.solve(a_p, a_w, a_e, a_s, a_n, b)
    assert stencil.SOLVE_STATS["iterative"] == before["iterative"] + 1
    ref = np.linalg.solve(_dense(a_p, a_w, a_e, a_s, a_n), b.ravel()).reshape(b.shape)
    assert np.max(np.abs(x - ref)) <= 1e-10 * np.max(np.abs(ref))
