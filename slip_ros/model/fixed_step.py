"""Vectorised fixed-step Dormand-Prince 8(5,3) steps and event location over many states.

The Butcher tableau is scipy's (``scipy.integrate.DOP853``), written out here so that the
compiled stance and its users do not import scipy.integrate (0.5-0.8 s of CPU);
test/unit/model/test_physics.py checks it against scipy's bit for bit.  Each state column
gets its own step length.  Events are located inside a step by a bracketed Illinois (modified
regula falsi) iteration on partial steps taken from the step's start, so a located event
is exact to the order of the method, not to the nearest step.

The stride map's stance (``stance_jit``) runs the same steps, the same Illinois update
and the same tolerances (TABLEAU_A, TABLEAU_B, EVENT_TOL, EVENT_GTOL, EVENT_MAX_ITER
below) compiled, one stride at a time.
"""

from __future__ import annotations

import numpy as np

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

#: DOP853's stage coefficients below the diagonal, row by row (row i: stages 0..i-1)
_A_ROWS = (
    (),
    (0.05260015195876773,),
    (
        0.0197250569845379,
        0.0591751709536137,
    ),
    (
        0.02958758547680685,
        0.0,
        0.08876275643042054,
    ),
    (
        0.2413651341592667,
        0.0,
        -0.8845494793282861,
        0.924834003261792,
    ),
    (
        0.037037037037037035,
        0.0,
        0.0,
        0.17082860872947386,
        0.12546768756682242,
    ),
    (
        0.037109375,
        0.0,
        0.0,
        0.17025221101954405,
        0.06021653898045596,
        -0.017578125,
    ),
    (
        0.03709200011850479,
        0.0,
        0.0,
        0.17038392571223998,
        0.10726203044637328,
        -0.015319437748624402,
        0.008273789163814023,
    ),
    (
        0.6241109587160757,
        0.0,
        0.0,
        -3.3608926294469414,
        -0.868219346841726,
        27.59209969944671,
        20.154067550477894,
        -43.48988418106996,
    ),
    (
        0.47766253643826434,
        0.0,
        0.0,
        -2.4881146199716677,
        -0.590290826836843,
        21.230051448181193,
        15.279233632882423,
        -33.28821096898486,
        -0.020331201708508627,
    ),
    (
        -0.9371424300859873,
        0.0,
        0.0,
        5.186372428844064,
        1.0914373489967295,
        -8.149787010746927,
        -18.52006565999696,
        22.739487099350505,
        2.4936055526796523,
        -3.0467644718982196,
    ),
    (
        2.273310147516538,
        0.0,
        0.0,
        -10.53449546673725,
        -2.0008720582248625,
        -17.9589318631188,
        27.94888452941996,
        -2.8589982771350235,
        -8.87285693353063,
        12.360567175794303,
        0.6433927460157636,
    ),
)
#: DOP853's weights
_B_ROW = (
    0.054293734116568765,
    0.0,
    0.0,
    0.0,
    0.0,
    4.450312892752409,
    1.8915178993145003,
    -5.801203960010585,
    0.3111643669578199,
    -0.1521609496625161,
    0.20136540080403034,
    0.04471061572777259,
)
_NS = len(_B_ROW)
#: DOP853's stage coefficients (n_stages x n_stages, lower triangular) and weights: scipy's
#: ``DOP853.A[:n_stages, :n_stages]`` and ``DOP853.B``
TABLEAU_A = np.array([row + (0.0,) * (_NS - len(row)) for row in _A_ROWS])
TABLEAU_B = np.array(_B_ROW)
#: event location: bracket below EVENT_TOL * step or |event| below EVENT_GTOL, at most
#: EVENT_MAX_ITER Illinois iterations (inside the stride maps' input limits 30 are the most
#: seen).  stance_jit holds a copy (its compiled cache cannot see this file) and checks it.
EVENT_TOL = 1e-15
EVENT_GTOL = 1e-14
EVENT_MAX_ITER = 60

_A = TABLEAU_A
_B = TABLEAU_B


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
