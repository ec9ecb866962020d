"""The vectorised stride map: many apex-to-apex strides at once, no Python loop per stride.

Same physics, conventions and outcomes as ``stride.stride`` (non-dimensional units,
angles in rad from the vertical, x measured from the start apex).  The flights are closed
form (numpy, all strides together); the stances are integrated by a compiled kernel
(``stance_jit``, numba), one stride after the other, with 8th-order steps, each a fixed
fraction of the stride's local radial period 1/sqrt(R + 3 L^2/l^4) (L the angular
momentum about the foot); liftoff, ground contact, the extrema of the leg angle and of
the leg length, and the friction-cone crossing are located inside their step.

Thrust (per stride, fraction of l0): at the first minimum of the leg length, located
inside its step like the other events (the step is cut there), the stride's rest length
becomes 1 + u and the integration goes on from the located state; liftoff is where the
leg reaches its rest length, at once where it is already longer.  Strides with u = 0 take
exactly the operations they took without thrust.

The kernel is compiled once (about 3 s) and cached on disk by numba: in __pycache__ next
to stance_jit.py where that is writable, else in numba's user cache directory
(NUMBA_CACHE_DIR overrides both); a later process loads it on its first call (about 0.2 s).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from . import stride as _stride  # its STANCE_TIME_LIMIT, read at call time
from .dynamics import apex_after_liftoff, leg_rate, touchdown_state
from .fixed_step import EVENT_MAX_ITER
from .outcome import Outcome, UnresolvedStride
from .robot import check_apex_bounds, check_relative_stiffness, check_thrust

__all__ = ["StrideBatch", "stride_batch", "DEFAULT_STEP", "interpret_stances_until"]

#: Step length as a fraction of 1/sqrt(R + 3 L^2/l^4), the local stance time scale.
DEFAULT_STEP = 0.25
#: Iteration cap of the stance loop.  A stance lasts at most STANCE_TIME_LIMIT = 20 with
#: steps of at least 0.25/sqrt(R + 3 L^2/l^4); inside the input limits (R <= 1e6, apex
#: energy <= 5000) a stance of the largest R at the time limit takes about 8e4 steps and
#: a stride that ends takes well under 1e3.  Reaching the cap raises UnresolvedStride.
MAX_STANCE_STEPS = 200_000


@dataclass
class StrideBatch:
    """Arrays (all of the broadcast input shape) describing a batch of strides.

    Fields match ``stride.Stride``; states are split into x, y, vx, vy arrays.  Where a
    stride failed, the fields past its failure are NaN and ``fail_time`` (since the start
    apex), ``fail_x`` and ``fail_y`` say where.
    """

    outcome: np.ndarray
    t_touchdown: np.ndarray
    stance_time: np.ndarray
    t_rise: np.ndarray
    foot_x: np.ndarray
    td_x: np.ndarray
    td_y: np.ndarray
    td_vx: np.ndarray
    td_vy: np.ndarray
    lo_x: np.ndarray
    lo_y: np.ndarray
    lo_vx: np.ndarray
    lo_vy: np.ndarray
    liftoff_angle: np.ndarray
    apex_speed: np.ndarray
    apex_height: np.ndarray
    apex_x: np.ndarray
    friction_ratio: np.ndarray
    min_normal_force: np.ndarray
    max_compression: np.ndarray
    thrust: np.ndarray
    switch_time: np.ndarray
    switch_length: np.ndarray
    energy_change: np.ndarray
    fail_time: np.ndarray
    fail_x: np.ndarray
    fail_y: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.outcome == Outcome.OK

    @property
    def shape(self) -> tuple:
        return self.outcome.shape

    @property
    def min_length(self) -> np.ndarray:
        """The leg length at maximum compression (l0): the switch length, where the thrust
        is 0 the length at maximum compression."""
        return np.where(self.thrust == 0.0, 1.0 - self.max_compression, self.switch_length)

    def counts(self) -> dict:
        """Number of strides per outcome label."""
        return {o.label: int(np.count_nonzero(self.outcome == o)) for o in Outcome}


#: the result block's rows: StrideBatch's fields but outcome, in their order
ROWS = tuple(f.name for f in fields(StrideBatch) if f.name != "outcome")
ROW = {name: i for i, name in enumerate(ROWS)}
_TD = slice(ROW["td_x"], ROW["td_vy"] + 1)  # rows td_x, td_y, td_vx, td_vy
_LO = slice(ROW["lo_x"], ROW["lo_vy"] + 1)  # rows lo_x, lo_y, lo_vx, lo_vy
_FAIL = slice(ROW["fail_time"], ROW["fail_y"] + 1)  # rows fail_time, fail_x, fail_y
assert ROWS[_TD] == ("td_x", "td_y", "td_vx", "td_vy")
assert ROWS[_LO] == ("lo_x", "lo_y", "lo_vx", "lo_vy")
assert ROWS[_FAIL] == ("fail_time", "fail_x", "fail_y")


def _flat_broadcast(values):
    """The broadcast shape of values and each as a flat, C-contiguous, writable float array
    of that size (the stance kernel is compiled for these only: a read-only array would
    make numba compile it again)."""
    arrays = [np.asarray(a, dtype=float) for a in values]
    shape = np.broadcast(*arrays).shape
    n = math.prod(shape)
    flat = [
        a.ravel()
        if a.shape == shape
        else np.full(n, a.flat[0])
        if a.size == 1
        else np.broadcast_to(a, shape).ravel()
        for a in arrays
    ]
    return shape, [a if a.flags.writeable else a.copy() for a in flat]


def _validate(speed, height, angle, R, cof, thrust):
    check_apex_bounds(speed, height)
    bad = ~(np.abs(angle) < np.pi / 2)
    if bad.any():
        raise ValueError(
            "touchdown angle must lie in (-90, 90) deg from the vertical, got "
            f"{np.degrees(angle[bad].flat[0])!r} deg"
        )
    check_relative_stiffness(R)
    bad = ~(cof >= 0)
    if bad.any():
        raise ValueError(
            "friction coefficient cof must be non-negative (inf: no check), got "
            f"{cof[bad].flat[0]!r}"
        )
    check_thrust(thrust)


def stride_batch(
    speed, height, angle, R, cof=np.inf, thrust=0.0, step: float = DEFAULT_STEP, ground=0.0
) -> StrideBatch:
    """Apex (speed, height) and touchdown angle -> next apex, for arrays of strides.

    speed (sqrt(g*l0), signed), height (l0), angle (rad from the vertical), R, cof,
    thrust (rest-length change at maximum compression, fraction of l0, |u| <= MAX_THRUST)
    and ground (height of the ground the foot lands on, l0, the datum of ``height``) are
    broadcast together; cof = inf skips the friction check.  step sets the integration
    step (see DEFAULT_STEP); apex values agree with a tight solve_ivp to about 1e-11.
    Over ground at G the stride is the flat one from the apex height height - G with
    every height (touchdown, liftoff, apex, failure) shifted back by G, as stride.stride
    does; an apex at or below its ground is a stumble.
    """
    if np.ndim(ground) == 0 and ground == 0.0:
        return _flat_stride_batch(speed, height, angle, R, cof, thrust, step)
    g = np.asarray(ground, dtype=float)
    if not np.all(np.isfinite(g)):
        raise ValueError(f"ground height must be finite (l0), got {g[~np.isfinite(g)].flat[0]!r}")
    h = np.asarray(height, dtype=float)
    rel = h - g
    below = ~(rel > 0)
    b = _flat_stride_batch(speed, np.where(below, 2.0, rel), angle, R, cof, thrust, step)
    shape = b.outcome.shape
    g, below, h = (np.broadcast_to(a, shape) for a in (g, below, h))
    for name in ("td_y", "lo_y", "apex_height", "fail_y"):
        getattr(b, name)[...] += g
    if below.any():
        for f in fields(StrideBatch):
            if f.name not in ("outcome", "thrust"):
                getattr(b, f.name)[below] = np.nan
        b.outcome[below] = Outcome.STUMBLE
        b.fail_time[below] = 0.0
        b.fail_x[below] = 0.0
        b.fail_y[below] = h[below]
    return b


def _flat_stride_batch(speed, height, angle, R, cof, thrust, step) -> StrideBatch:
    """stride_batch() on flat ground at height 0."""
    shape, (v0, y0, g0, Rr, mu, u) = _flat_broadcast((speed, height, angle, R, cof, thrust))
    _validate(v0, y0, g0, Rr, mu, u)
    n = v0.size
    res = np.full((len(ROWS), n), np.nan)  # one block: the field rows the stance kernel writes
    out = dict(zip(ROWS, res, strict=False))
    out["thrust"][:] = u
    outcome = np.full(n, Outcome.OK, dtype=np.int8)

    t_td, x_td, s = touchdown_state(v0, y0, g0)
    stumble = np.isnan(t_td)
    out["t_touchdown"][:] = t_td
    out["foot_x"][:] = x_td - s[0]
    res[_TD] = x_td, s[1], s[2], s[3]
    if stumble.any():
        outcome[stumble] = Outcome.STUMBLE
        res[_TD, stumble] = np.nan  # no touchdown
        res[_FAIL, stumble] = 0.0
        out["fail_y"][stumble] = y0[stumble]
    unloaded = ~stumble & (leg_rate(np.where(stumble, 1.0, s)) >= 0)
    if unloaded.any():
        outcome[unloaded] = Outcome.UNLOADED_TOUCHDOWN
        out["fail_time"][unloaded] = t_td[unloaded]
        out["fail_x"][unloaded] = x_td[unloaded]
        out["fail_y"][unloaded] = s[1][unloaded]

    live = np.flatnonzero(~(stumble | unloaded))
    if live.size:
        _integrate_stances(live, s, Rr, mu, u, res, outcome, step)

    # Flight from liftoff to the next apex.
    lifted = ~np.isnan(out["stance_time"])
    slip = lifted & (out["friction_ratio"] > mu)  # false where mu = inf
    outcome[slip] = Outcome.SLIP
    no_apex = lifted & ~slip & (out["lo_vy"] <= 0)
    if no_apex.any():
        outcome[no_apex] = Outcome.NO_APEX
        out["fail_time"][no_apex] = t_td[no_apex] + out["stance_time"][no_apex]
        out["fail_x"][no_apex] = out["lo_x"][no_apex]
        out["fail_y"][no_apex] = out["lo_y"][no_apex]
    good = outcome == Outcome.OK
    if good.any():
        lo = res[_LO][:, good]
        lo[0] -= out["foot_x"][good]  # relative to the foot
        t_rise, dx, v_ap, y_ap = apex_after_liftoff(lo)
        out["t_rise"][good] = t_rise
        out["apex_speed"][good] = v_ap
        out["apex_height"][good] = y_ap
        out["apex_x"][good] = out["lo_x"][good] + dx

    if len(shape) != 1:
        out = {k: v.reshape(shape) for k, v in out.items()}
        outcome = outcome.reshape(shape)
    return StrideBatch(outcome=outcome, **out)


def _integrate_stances(cols, s, R, mu, u, res, outcome, step):
    """The stances of strides ``cols`` (touchdown states s relative to the foot), written
    into the field rows ``res`` and ``outcome``; a numerical failure raises UnresolvedStride."""
    jit, rows = _stance_kernel()
    err = np.zeros(cols.size, dtype=np.int8)
    info = np.zeros((cols.size, 6))
    t_limit = float(_stride.STANCE_TIME_LIMIT)
    interim = _interim
    run = interim[1] if interim is not None and not interim[0].is_set() else jit.run_stances
    run(
        cols.astype(np.int64, copy=False),
        s,
        R,
        mu,
        u,
        float(step),
        t_limit,
        int(MAX_STANCE_STEPS),
        res,
        rows,
        outcome,
        err,
        info,
    )
    if not err.any():
        return
    for code in (jit.ERR_STEP, jit.ERR_EVENT, jit.ERR_CAP):
        bad = np.flatnonzero(err == code)
        if not bad.size:
            continue
        k = int(bad[0])
        if code == jit.ERR_STEP:
            raise UnresolvedStride(
                f"stance step {float(info[k, 0])!r} at t = {info[k, 1]:.6g} "
                f"(state {info[k, 2:].tolist()}, R = {R[cols[k]]:.6g}) cannot "
                "advance the integration"
            )
        if code == jit.ERR_EVENT:
            raise UnresolvedStride(
                f"event location did not converge in {EVENT_MAX_ITER} "
                f"iterations for {bad.size} of {cols.size} strides"
            )
        raise UnresolvedStride(
            f"stance integration of {bad.size} strides did not end within "
            f"{MAX_STANCE_STEPS} steps (t = {info[bad, 1].min():.6g} of "
            f"{t_limit:g})"
        )


#: (ready, run_stances): stances integrated by the interpreted kernel until ready is set
_interim = None


def interpret_stances_until(ready) -> None:
    """Integrate every stance with the stance kernel's interpreted code (``stance_py``:
    the compiled kernel's numbers bit for bit, about 0.3 ms a stride) until the
    threading.Event ``ready`` is set (the compiled kernel loaded or compiled), instead of
    waiting for the compiled kernel.  For a process's first strides: a batch of
    thousands of strides takes seconds so."""
    global _interim
    from . import stance_py

    _interim = (ready, stance_py.run_stances)


@functools.cache
def _stance_kernel():
    """The stance kernel's module and the rows of its FIELDS in the result block.  Imported
    on the first stance of a process: numba (about 0.3 s to import) is loaded only where
    a stance is integrated."""
    from . import stance_jit

    return stance_jit, np.array([ROW[name] for name in stance_jit.FIELDS], dtype=np.int64)
