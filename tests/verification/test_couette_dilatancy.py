"""The Couette solver with a strain-rate dependent pressure (mu(I)-phi(I), ``dilatancy =
"phi_I"``): eps_j inverts P = p_s + P_f(eps, S:S_j) with the node's own shear.

Expected values: the coloured finite-difference Jacobian equals a column-by-column one (the
colouring must see every coupling the rate dependence adds); standalone (kinetic part off,
packing law out of reach) the uniform stress makes mu and I uniform, so eps_s = phi(I) =
eps_mean everywhere and tau/P = mu(I) at I = I_phi(eps_mean); the two solution routes agree.
"""
import numpy as np
import pytest

import granflow
from granflow.closures.inertial import I_of_phi_linear, mu_of_I
from granflow.continuum import couette1d as c
from granflow.continuum import couette_jacobian as cj
from granflow.io.case import read_toml

CASE = "cases/couette_mui.toml"
PHI = ['frictional.dilatancy="phi_I"']


def test_coloured_jacobian_equals_the_dense_one():
    case = granflow.load_case(CASE, PHI + ["numerics.n_cells=12"])
    pb = c.problem_from_case(case)
    assert pb.eos.rate_dependent
    x = c.initial_guess(pb)
    rng = np.random.default_rng(5)
    m = pb.n_cells + 1
    x[:m] += 0.3 * rng.standard_normal(m)          # a sheared, uneven iterate
    x[m:2 * m] += 0.2 * rng.standard_normal(m)
    base = c.evaluate(pb, x)
    jac = cj.jacobian(pb, x, base).toarray()
    dense = np.zeros_like(jac)
    for k in range(x.size):
        h = 1e-11 * pb.u_w if k < m else 1e-7
        xp = x.copy()
        xp[k] += h
        ev = c.evaluate(pb, xp, base.eps)
        dense[:, k] = (ev.residual - base.residual) / h
        # the mass row is linear in eps: its derivative from the eps changes themselves (the
        # residual's own difference loses it to the round-off of a sum of O(1) terms)
        dense[-1, k] = np.dot(pb.vol, ev.eps - base.eps) / h if k < x.size - 1 else dense[-1, k]
    scale = np.max(np.abs(dense), axis=1, keepdims=True) + 1e-300
    np.testing.assert_allclose(jac / scale, dense / scale, rtol=0, atol=1e-6)


def test_routes_agree_and_mass_is_exact():
    sols = {}
    for route in ("newton", "march"):
        case = granflow.load_case(CASE, PHI + [f'numerics.route="{route}"'])
        pb = c.problem_from_case(case)
        _, ev, stats = c.solve(pb, route, 1e-10, 4000)
        assert stats.converged, (route, stats.residual)
        sols[route] = (pb, ev)
    (pb, a), (_, b) = sols["newton"], sols["march"]
    assert b.p == pytest.approx(a.p, rel=1e-6)
    np.testing.assert_allclose(b.eps, a.eps, rtol=1e-6)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-6 * pb.u_w)
    assert abs(np.dot(pb.vol, a.eps) / pb.h - pb.eps_mean) < 1e-14
    # the dilatancy shows: the core is below phi_max, looser than the packing law alone makes it
    local = c.solve(c.problem_from_case(granflow.load_case(CASE)), "newton", 1e-10, 2000)[1]
    assert a.eps.max() < pb.frictional_params.phi_max
    assert a.eps.max() < local.eps.max()


def test_standalone_dilatant_layer_is_uniform_at_phi_of_I():
    """Kinetic part off and eq 19's onset above every eps (eps_min = 0.85): P_f = P_phi alone.
    Uniform tau and P in the gap give one mu, hence one I and one eps_s = phi(I) = eps_mean;
    then I = (phi_max - eps_mean)/a and tau/P = mu(I). mu(I) = 0.45 stays below the wall's
    tan(delta_w) = 0.5, so the walls stick (u is linear, gdot = 2 u_w / h): their regularised
    Coulomb traction is a stiff spring K u_slip, whose round-off in u leaves a residual floor
    near 1e-9, so the solve stops at 1e-8 (a sliding Coulomb wall would fix tau/P = tan(delta_w)
    and leave no uniform solution at this eps_mean)."""
    data = read_toml(CASE)
    data["kinetic"] = {"model": "none"}
    data["frictional"] = {**data["frictional"], "dilatancy": "phi_I", "eps_min": 0.85}
    case = granflow.load_case(data, base_dir="cases")
    pb = c.problem_from_case(case)
    _, ev, stats = c.solve(pb, "newton", 1e-8, 2000)
    assert stats.converged, stats.residual
    fp = pb.frictional_params
    assert float(mu_of_I(I_of_phi_linear(pb.eps_mean, fp.phi_max, fp.phi_coeff), fp.mu_static, fp.mu_2,
                         fp.I_0)) < 0.5
    np.testing.assert_allclose(ev.eps, pb.eps_mean, rtol=1e-8)
    I_expected = float(I_of_phi_linear(pb.eps_mean, fp.phi_max, fp.phi_coeff))
    gdot = np.abs(ev.faces["gdot"])
    I = gdot * fp.d_p / np.sqrt(ev.p / fp.rho_s)
    np.testing.assert_allclose(I, I_expected, rtol=1e-6)
    tau = ev.faces["tau"]
    np.testing.assert_allclose(tau / ev.p, float(mu_of_I(I_expected, fp.mu_static, fp.mu_2, fp.I_0)), rtol=1e-6)


def _disk_theory_case(extra=()):
    data = read_toml(CASE)
    data["kinetic"] = {"model": "jenkins_richman", "radial": "henderson"}
    return granflow.load_case(data, PHI + ["numerics.n_cells=40", *extra], base_dir="cases")


def test_newton_passes_the_fold_of_the_disk_theory_case_and_equals_the_march(monkeypatch):
    """mu(I)-phi(I) over the disk kinetic theory has two steady states below eps_mean 0.713:
    a nearly uniform one, which the continuation follows until its branch ends in a fold,
    and the banded one, which goes on to the case's 0.75. Expected: at 0.75 the Newton route,
    having met the fold, ends where the pseudo-time march from the uniform start ends (an
    independent route); a state of the continuation's branch, converged to 1e-10, differs from
    the banded solution at the same eps_mean (followed down from 0.75): two solutions of one
    discrete problem, so the stall was the end of a branch, not a solver fault."""
    from granflow.continuum import couette_solve as cs

    accepted = []
    newton = cs._newton

    def recording(problem, *args, **kw):
        out = newton(problem, *args, **kw)
        if out[2]:
            accepted.append((problem, out[0], out[1]))
        return out

    monkeypatch.setattr(cs, "_newton", recording)
    sols = {}
    for route in ("newton", "march"):
        pb = c.problem_from_case(_disk_theory_case([f'numerics.route="{route}"']))
        x, ev, stats = c.solve(pb, route, 1e-10, 4000)
        assert stats.converged, (route, stats.residual)
        sols[route] = (ev, stats, x)
    (a, sa, _), (b, _, _) = sols["newton"], sols["march"]
    assert sa.folds == 1
    np.testing.assert_allclose(a.eps, b.eps, rtol=1e-7)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-7 * pb.u_w)
    assert a.p == pytest.approx(b.p, rel=1e-7)

    # the branch the continuation followed: its states before the fold, tightened to 1e-10
    # (the intermediate stages stop at 1e-3; next to the fold itself the Jacobian is near
    # singular and they do not tighten, so the first that does is taken)
    monkeypatch.setattr(cs, "_newton", newton)
    uniform = None
    for prob, x, ev in sorted((r for r in accepted if 0.70 < r[0].eps_mean < pb.eps_mean), key=lambda r: r[0].eps_mean):
        _, tight, ok, _ = newton(prob, x, 1e-10, 40, c.SolveStats("newton"), ev.eps)
        if ok:
            uniform, eps_mean = tight, prob.eps_mean
            break
    assert uniform is not None
    # the banded branch at the same eps_mean: down from the solution at 0.75 in small steps
    x_b, banded = sols["newton"][2], a
    for e in [*np.arange(pb.eps_mean - 0.005, eps_mean, -0.005), eps_mean]:
        x_b, banded, ok, _ = newton(pb.with_(eps_mean=float(e)), x_b, 1e-10, 40, c.SolveStats("newton"), banded.eps)
        assert ok, e
    assert uniform.eps.min() > banded.eps.min() + 0.1      # denser at the walls
    assert uniform.eps.max() < banded.eps.max() - 0.03     # looser in the core


def test_a_stalled_newton_route_is_a_failed_run_not_a_traceback(monkeypatch):
    """A continuation that stalls (here made to, at its first stage) stops the run with
    RunAborted (exit 3 at the CLI), so a study keeps it as a row."""
    from granflow.errors import RunAborted
    from granflow.runs import couette as run_couette

    def stalled(*args, **kw):
        raise RuntimeError("Couette Newton: continuation in eps_mean stalled at 0.7139")

    monkeypatch.setattr(run_couette, "solve_newton", stalled)
    with pytest.raises(RunAborted, match="continuation"):
        granflow.run(_disk_theory_case())
