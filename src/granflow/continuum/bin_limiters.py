"""Face values for the bin's convection: upwind, and the TVD-limited second-order
corrections that ``numerics.eps_scheme`` and ``numerics.momentum_scheme`` select
(docs/numerics.md#transport). Pure numpy over the MAC grid's arrays."""
from __future__ import annotations

import numpy as np


def upwind(a_minus, a_plus, vel):
    """Upwind value on faces: a_minus where vel > 0 (flow from the minus side), else a_plus."""
    return np.where(vel > 0.0, a_minus, a_plus)


def upwind_faces(eps, u, v):
    """Upwind eps on the u- and v-faces; at the bottom and top boundary faces only outflow
    carries solids (nothing re-enters)."""
    ex = np.zeros_like(u)
    ex[:, 1:-1] = upwind(eps[:, :-1], eps[:, 1:], u[:, 1:-1])
    ey = np.zeros_like(v)
    ey[1:-1] = upwind(eps[:-1], eps[1:], v[1:-1])
    ey[0] = np.where(v[0] < 0.0, eps[0], 0.0)
    ey[-1] = np.where(v[-1] > 0.0, eps[-1], 0.0)
    return ex, ey


def limited_slope(a, b, limiter):
    """psi(r) b with r = a/b: the TVD-limited half-slope of a face value (Sweby's form).

    a = eps_C - eps_U (upwind side), b = eps_D - eps_C (downwind side). Zero at an extremum
    (a b <= 0), so the face value stays between eps_C and eps_D and the scheme adds no new
    extrema: what keeps eps >= 0 at the bed surface and the orifice jet's edges.
    """
    same = a * b > 0.0
    if limiter == "minmod":
        out = np.where(np.abs(a) < np.abs(b), a, b)
    elif limiter == "van_leer":
        out = 2.0 * a * b / np.where(same, a + b, 1.0)
    elif limiter == "superbee":
        sgn = np.sign(b)
        aa, bb = np.abs(a), np.abs(b)
        out = sgn * np.maximum(np.minimum(2.0 * aa, bb), np.minimum(aa, 2.0 * bb))
    else:
        raise ValueError(f"unknown limiter {limiter!r}: allowed minmod, van_leer, superbee")
    return np.where(same, out, 0.0)


def tvd_corrections(eps, u, v, limiter, solid):
    """Second-order corrections to the upwind face values of eps on the u- and v-faces.

    face value = eps_C + psi(r)/2 (eps_D - eps_C) (C the upwind cell, D the downwind one, U the
    cell upwind of C; ``limited_slope``). Returns only the part beyond eps_C, so the transport
    keeps its implicit upwind matrix and takes the correction from the iterate (deferred
    correction): at convergence of the outer iterations the fluxes are the limited ones. Faces
    on the domain boundary, or whose U cell is missing or solid, keep the upwind value.
    """
    cx = _tvd_along_rows(eps.T, u.T, solid.T, limiter).T
    cy = _tvd_along_rows(eps, v, solid, limiter)
    return cx, cy


def _tvd_along_rows(eps, w, solid, limiter):
    """``tvd_corrections`` along axis 0: eps (n, m) cells, w (n+1, m) the face velocities
    between them; returns the corrections on those faces (zero on the two boundary rows)."""
    n, m = eps.shape
    corr = np.zeros((n + 1, m))
    if n < 3:
        return corr
    e = np.where(solid, 0.0, eps)
    lo, hi = e[:-1], e[1:]                       # the cells below and above inner face k
    pad = np.zeros((1, m))
    below2 = np.concatenate([pad, e[:-2]])       # cell k-2: U for flow in +axis
    above2 = np.concatenate([e[2:], pad])        # cell k+1: U for flow in -axis
    ok_up = np.concatenate([pad.astype(bool), ~solid[:-2]])
    ok_dn = np.concatenate([~solid[2:], pad.astype(bool)])
    plus = np.where(ok_up, 0.5 * limited_slope(lo - below2, hi - lo, limiter), 0.0)
    minus = np.where(ok_dn, 0.5 * limited_slope(hi - above2, lo - hi, limiter), 0.0)
    corr[1:-1] = np.where(w[1:-1] > 0.0, plus, minus)
    return corr


def convection_correction(q, w, axis, limiter):
    """Limited second-order part of the upwind derivative of q along ``axis`` (times the
    spacing), signed by the advecting velocity w: the deferred correction of w dq/dn.

    With M_k = psi-limited slope of q at point k (``limited_slope`` of its two one-sided
    differences, 0 at the ends), the MUSCL face values give
    dq*dn = (q_P - q_upwind) + (M_P - M_upwind)/2 for w > 0 and mirrored for w < 0.
    Returns w * (that extra part), to go to the right side with a minus sign.
    """
    q = np.moveaxis(q, axis, 0)
    wq = np.moveaxis(w, axis, 0)
    d = np.diff(q, axis=0)
    m = np.zeros_like(q)
    if q.shape[0] >= 3:
        m[1:-1] = limited_slope(d[:-1], d[1:], limiter)
    m_prev = np.zeros_like(m)
    m_prev[1:] = m[:-1]
    m_next = np.zeros_like(m)
    m_next[:-1] = m[1:]
    extra = np.maximum(wq, 0.0) * 0.5 * (m - m_prev) - np.maximum(-wq, 0.0) * 0.5 * (m - m_next)
    return np.moveaxis(extra, 0, axis)
