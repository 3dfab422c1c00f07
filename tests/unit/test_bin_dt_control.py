"""The bin's time-step controller: a rejected step is remembered, so dt does not grow straight
back to the size that failed (each rejection wastes max_outer passes)."""
import numpy as np

from granflow.continuum.bin2d import BinModel
from granflow.io.case import load_case

TINY = ["numerics.dx=0.01", "numerics.dy=0.02", "numerics.dy_fine=0.02", "geometry.orifice=0.02", "geometry.height=0.2",
        "geometry.fill_height=0.14", "geometry.extension=0.04", "numerics.dt_initial=5e-4",
        "numerics.cfl=5.0"]
DT_LIMIT = 1e-3   # [s] the fake outer iterations fail above this step


def _model():
    m = BinModel(load_case("cases/bin_ss.toml", TINY))

    def fake_try_step(dt):
        # converges in one pass below DT_LIMIT, fails above: the controller alone decides dt
        if dt > DT_LIMIT:
            return None
        return m.eps, m.theta, m.u, m.v, 1, {"capped": np.zeros(m.eps.shape, dtype=bool)}

    m._try_step = fake_try_step
    m._cfl_dt = lambda: np.inf
    return m


def test_rejected_step_size_is_not_retried_at_once():
    m = _model()
    steps = []
    for _ in range(60):
        before = m.rejections
        m.step()
        steps.append(m.rejections - before)
    hits = np.flatnonzero(np.array(steps) > 0)
    # without the memory dt regrows by 1.25 a step: a rejection every 3 to 4 steps (~16 in 60).
    # With it, dt stays at 0.8 dt_fail until the 2 %-a-step fading brings it back to
    # DT_LIMIT: about 12 steps between rejections (ln 1.25 / ln 1.02 ~ 11)
    # (the first failure, at 1.25^n x 5e-4 = 1.22e-3, is remembered 22 % above the limit, so
    # the second comes after 3 steps; from then on dt_fail sits just above the limit)
    assert 1 <= hits.size <= 6
    assert np.all(np.diff(hits)[1:] >= 8)
    # and between rejections the steps are accepted at up to the limit, not far below it
    assert m.last_dt > 0.5 * DT_LIMIT


def test_dt_fail_survives_a_checkpoint():
    m = _model()
    for _ in range(8):
        m.step()
    assert np.isfinite(m.dt_fail)
    state = m.state()
    m2 = BinModel(m.case)
    m2.load_state(state)
    assert m2.dt_fail == m.dt_fail
    # a checkpoint from before dt_fail existed loads with no failure remembered
    del state["dt_fail"]
    m3 = BinModel(m.case)
    m3.load_state(state)
    assert m3.dt_fail == np.inf


def test_a_run_that_cannot_step_says_why_its_steps_failed():
    """With two outer passes and velocity tolerance far below round-off, no step converges, so
    dt halves down to dt_min; the failure then names the last rejection's reason, its
    tolerances and where in the bin the velocity changed most, not only the step size."""
    import pytest

    m = BinModel(load_case("cases/bin_ss.toml", TINY + ["numerics.max_outer=2", "numerics.tol_vel=1e-300",
                                                        "numerics.dt_min=1e-5"]))
    with pytest.raises(RuntimeError) as info:
        m.step()
    text = str(info.value)
    assert "time step fell below dt_min" in text
    assert "the last rejected step: outer passes not converged in 2" in text
    assert "largest v change at x = " in text and "m/s" in text
