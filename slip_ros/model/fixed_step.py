"""Vectorised fixed-step Dormand-Prince 8(5,3) steps and event location over many states.

The Butcher tableau is scipy's (``scipy.integrate.DOP853``).  Each state column gets its
own step length.  Events are located inside a step by a bracketed Illinois (modified
regula falsi) iteration on partial steps taken from the step's start, so a located event
is exact to the order of the method, not to the nearest step.

The stride map's stance (``stance_jit``) runs the same steps, the same Illinois update
and the same tolerances (TABLEAU_A, TABLEAU_B, EVENT_TOL, EVENT_GTOL, EVENT_MAX_ITER
below) compiled, one stride at a time.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import DOP853

from .outcome import UnresolvedStride

__all__ = [
    "rk_step",
    "locate_event",
    "illinois_update",
    "TABLEAU_A",
    "TABLEAU_B",
    "EVENT_TOL",
    "EVENT_GTOL",
    "EVENT_MAX_ITER",
]

#: DOP853's stage coefficients (n_stages x n_stages, lower triangular) and weights
TABLEAU_A = np.ascontiguousarray(DOP853.A[: DOP853.n_stages, : DOP853.n_stages], dtype=float)
TABLEAU_B = np.ascontiguousarray(DOP853.B, dtype=float)
#: event location: bracket below EVENT_TOL * step or |event| below EVENT_GTOL, at most
#: EVENT_MAX_ITER Illinois iterations (inside the stride maps' input limits 30 are the most
#: seen).  stance_jit holds a copy (its compiled cache cannot see this file) and checks it.
EVENT_TOL = 1e-15
EVENT_GTOL = 1e-14
EVENT_MAX_ITER = 60

_A = TABLEAU_A
_B = TABLEAU_B
_NS = DOP853.n_stages


def rk_step(rhs, state: np.ndarray, h: np.ndarray, *args) -> np.ndarray:
    """One 8th-order step of length h (shape (n,)) for states of shape (d, n).

    rhs(state, *args) gives the time derivative; args are per-column arrays of shape (n,).
    """
    d, n = state.shape
    k = np.empty((_NS, d * n))
    k[0] = rhs(state, *args).reshape(-1)
    for i in range(1, _NS):
        k[i] = rhs(state + h * (_A[i, :i] @ k[:i]).reshape(d, n), *args).reshape(-1)
    return state + h * (_B @ k).reshape(d, n)


def illinois_update(a, b, ga, gb, side, idx, t, gt) -> None:
    """One Illinois (modified regula falsi) update, in place, of the brackets ``idx`` of
    [a, b] (end values ga, gb; side: which end moved last, -1 a / +1 b / 0 none) given the
    function values gt at their new points t: t replaces the end of its sign, and the
    value kept at an end that stays twice in a row is halved."""
    ai, bi, gai, gbi = a[idx], b[idx], ga[idx], gb[idx]
    left = np.sign(gt) == np.sign(gai)  # root lies in [t, b]
    a[idx] = np.where(left, t, ai)
    ga[idx] = np.where(left, gt, np.where(side[idx] == -1, 0.5 * gai, gai))
    b[idx] = np.where(left, bi, t)
    gb[idx] = np.where(left, np.where(side[idx] == 1, 0.5 * gbi, gbi), gt)
    side[idx] = np.where(left, 1, -1)


def locate_event(
    rhs,
    event,
    state0: np.ndarray,
    h: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
    args=(),
    event_args=(),
    tol: float = EVENT_TOL,
    gtol: float = EVENT_GTOL,
    max_iter: int = EVENT_MAX_ITER,
):
    """Find tau in [0, h] where event(state(tau)) = 0, given its values g0, g1 at the ends.

    state0 (d, n) is the state at the step's start; g0 and g1 must differ in sign;
    args and event_args are per-column arguments of rhs and of event.
    Returns (tau, state_at_tau).  Converges superlinearly; stops when every column's
    bracket is below tol*h or its event value is below gtol in magnitude.  A column
    still unconverged after max_iter iterations raises UnresolvedStride.
    """
    a = np.zeros_like(h)
    b = h.copy()
    ga, gb = g0.copy(), g1.copy()
    side = np.zeros(h.shape, dtype=np.int8)
    tau = b.copy()
    active = np.ones(h.shape, dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        ai, bi, gai, gbi = a[idx], b[idx], ga[idx], gb[idx]
        denom = gbi - gai
        t = np.where(
            denom != 0, (ai * gbi - bi * gai) / np.where(denom != 0, denom, 1.0), 0.5 * (ai + bi)
        )
        t = np.clip(t, ai, bi)
        gt = event(
            rk_step(rhs, state0[:, idx], t, *(a_[idx] for a_ in args)),
            *(a_[idx] for a_ in event_args),
        )
        tau[idx] = t
        illinois_update(a, b, ga, gb, side, idx, t, gt)
        done = (np.abs(gt) <= gtol) | (b[idx] - a[idx] <= tol * h[idx])
        active[idx[done]] = False
    else:
        if active.any():
            raise UnresolvedStride(
                f"event location did not converge in {max_iter} iterations for "
                f"{np.count_nonzero(active)} of {active.size} strides"
            )
    return tau, rk_step(rhs, state0, tau, *args)
