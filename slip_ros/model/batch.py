"""The vectorised stride map: many apex-to-apex strides at once, no Python loop per stride.

Same physics, conventions and outcomes as ``stride.stride`` (non-dimensional units,
angles in rad from the vertical, x measured from the start apex).  Stance is integrated
with 8th-order steps, each a fixed fraction of the stride's local radial period
1/sqrt(R + 3 L^2/l^4) (L the angular momentum about the foot); liftoff, ground contact,
the extrema of the leg angle and of the leg length, and the friction-cone crossing are
located inside their step.

Thrust (per stride, fraction of l0): at the first minimum of the leg length, located
inside its step like the other events (the step is cut there), the stride's rest length
becomes 1 + u and the integration goes on from the located state; liftoff is where the
leg reaches its rest length, at once where it is already longer.  Strides with u = 0 take
exactly the operations they took without thrust.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .dynamics import (angular_momentum, apex_after_liftoff, leg_angle, leg_rate,
                       stance_rhs, thrust_energy_change, touchdown_state)
from .fixed_step import locate_event, rk_step
from .outcome import Outcome, UnresolvedStride
from .robot import check_apex_bounds, check_relative_stiffness, check_thrust
from . import stride as _stride     # its STANCE_TIME_LIMIT, read at call time

__all__ = ["StrideBatch", "stride_batch", "DEFAULT_STEP"]

#: Step length as a fraction of 1/sqrt(R + 3 L^2/l^4), the local stance time scale.
DEFAULT_STEP = 0.25
#: strides integrated together (larger batches are split to stay in cache)
CHUNK = 16384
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

    def counts(self) -> dict:
        """Number of strides per outcome label."""
        return {o.label: int(np.count_nonzero(self.outcome == o)) for o in Outcome}


def _rhs(state, R, Rl):
    return stance_rhs(state, R, Rl)


def _length_excess(z, rest):
    """l - rest: negative in stance, zero at liftoff."""
    return np.hypot(z[0], z[1]) - rest


def _radial(z):
    """l * dl/dt (the sign of the leg rate)."""
    return z[0] * z[2] + z[1] * z[3]


def _validate(speed, height, angle, R, cof, thrust):
    check_apex_bounds(speed, height)
    bad = ~(np.abs(angle) < np.pi / 2)
    if bad.any():
        raise ValueError("touchdown angle must lie in (-90, 90) deg from the vertical, got "
                         f"{np.degrees(angle[bad].flat[0])!r} deg")
    check_relative_stiffness(R)
    bad = ~(cof >= 0)
    if bad.any():
        raise ValueError("friction coefficient cof must be non-negative (inf: no check), got "
                         f"{cof[bad].flat[0]!r}")
    check_thrust(thrust)


def stride_batch(speed, height, angle, R, cof=np.inf, thrust=0.0, step: float = DEFAULT_STEP) -> StrideBatch:
    """Apex (speed, height) and touchdown angle -> next apex, for arrays of strides.

    speed (sqrt(g*l0), signed), height (l0), angle (rad from the vertical), R, cof and
    thrust (rest-length change at maximum compression, fraction of l0, |u| <= MAX_THRUST)
    are broadcast together; cof = inf skips the friction check.  step sets the
    integration step (see DEFAULT_STEP); apex values agree with a tight solve_ivp to
    about 1e-11.
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (speed, height, angle, R, cof, thrust)))
    shape = arrays[0].shape
    v0, y0, g0, Rr, mu, u = (a.ravel().copy() for a in arrays)
    _validate(v0, y0, g0, Rr, mu, u)
    n = v0.size
    nan = lambda: np.full(n, np.nan)  # noqa: E731
    out = {f.name: nan() for f in fields(StrideBatch) if f.name != "outcome"}
    out["thrust"][:] = u
    outcome = np.full(n, Outcome.OK, dtype=np.int8)

    t_td, x_td, s = touchdown_state(v0, y0, g0)
    stumble = ~np.isfinite(t_td)
    outcome[stumble] = Outcome.STUMBLE
    out["fail_time"][stumble] = 0.0
    out["fail_x"][stumble] = 0.0
    out["fail_y"][stumble] = y0[stumble]
    out["t_touchdown"][:] = t_td
    out["foot_x"][:] = x_td - s[0]
    for k, i in (("td_x", None), ("td_y", 1), ("td_vx", 2), ("td_vy", 3)):
        out[k][:] = x_td if i is None else s[i]
        out[k][stumble] = np.nan                # no touchdown

    unloaded = ~stumble & (leg_rate(np.where(stumble, 1.0, s)) >= 0)
    outcome[unloaded] = Outcome.UNLOADED_TOUCHDOWN
    out["fail_time"][unloaded] = t_td[unloaded]
    out["fail_x"][unloaded] = x_td[unloaded]
    out["fail_y"][unloaded] = s[1][unloaded]

    live = np.flatnonzero(~stumble & ~unloaded)
    for chunk in np.array_split(live, max(1, -(-live.size // CHUNK))):   # cache-sized pieces
        _integrate_stance(s[:, chunk], Rr[chunk], mu[chunk], u[chunk], chunk, out, outcome, step)

    # Flight from liftoff to the next apex.
    lifted = np.isfinite(out["stance_time"])
    lo = np.stack((out["lo_x"] - out["foot_x"], out["lo_y"], out["lo_vx"], out["lo_vy"]))
    slip = lifted & np.isfinite(mu) & (out["friction_ratio"] > mu)
    outcome[slip] = Outcome.SLIP
    no_apex = lifted & ~slip & (out["lo_vy"] <= 0)
    outcome[no_apex] = Outcome.NO_APEX
    t_no = t_td + out["stance_time"]
    out["fail_time"][no_apex] = t_no[no_apex]
    out["fail_x"][no_apex] = out["lo_x"][no_apex]
    out["fail_y"][no_apex] = out["lo_y"][no_apex]
    good = outcome == Outcome.OK
    t_rise, dx, v_ap, y_ap = apex_after_liftoff(lo[:, good])
    out["t_rise"][good] = t_rise
    out["apex_speed"][good] = v_ap
    out["apex_height"][good] = y_ap
    out["apex_x"][good] = out["lo_x"][good] + dx

    result = {k: v.reshape(shape) for k, v in out.items()}
    return StrideBatch(outcome=outcome.reshape(shape), **result)


def _integrate_stance(s, R, mu, u, cols, out, outcome, step=DEFAULT_STEP):
    """Integrate the stances of global columns ``cols`` (states s relative to the foot).

    Results are written into ``out`` and ``outcome``.  The working set is kept compact:
    columns whose stance has ended are dropped from every per-column array.
    """
    w = dict(col=cols, st=s.copy(), R=R, mu=mu, u=u,
             rest=np.ones(cols.size), Rl=R * 1.0, pend=u != 0.0,
             sw_t=np.full(cols.size, np.nan), sw_l=np.full(cols.size, np.nan),
             h=np.full(cols.size, float(step)),
             t=np.zeros(cols.size), fric=np.abs(s[0]) / s[1], min_n=np.zeros(cols.size),
             min_l=np.ones(cols.size), cone_t=np.where(np.abs(s[0]) > mu * s[1], 0.0, np.nan),
             cone_x=np.where(np.abs(s[0]) > mu * s[1], s[0], np.nan),
             cone_y=np.where(np.abs(s[0]) > mu * s[1], s[1], np.nan))
    refine_gamma, refine_leg = [], []      # interior extrema to locate after the loop
    any_switch = False
    for _ in range(MAX_STANCE_STEPS):
        if not w["col"].size:
            break
        st, Ra, Rl, rest = w["st"], w["R"], w["Rl"], w["rest"]
        # step: a fraction of the local radial period, 1/sqrt(R + 3 L^2/l^4) (L = l^2 dgamma/dt),
        # so deep compressions and fast swings are resolved as well as the touchdown
        l2 = st[0] ** 2 + st[1] ** 2
        L = angular_momentum(st)
        with np.errstate(over="ignore"):
            h = np.minimum(w["h"] / np.sqrt(Ra + 3.0 * L * L / (l2 * l2)),
                           _stride.STANCE_TIME_LIMIT - w["t"])      # and end on the limit exactly
        if not np.all(h > 0):       # an underflowed or NaN step would never end the stance
            k = int(np.flatnonzero(~(h > 0))[0])
            raise UnresolvedStride(f"stance step {h[k]!r} at t = {w['t'][k]:.6g} (state {st[:, k].tolist()}, "
                                   f"R = {Ra[k]:.6g}) cannot advance the integration")
        new = rk_step(_rhs, st, h, Ra, Rl)
        g_lo = np.sqrt(new[0] ** 2 + new[1] ** 2) - rest
        lift, ground = g_lo >= 0.0, new[1] <= 0.0
        ending = lift | ground
        switching = None
        if w["pend"].any():         # thrust pending: does this step pass the leg's turn?
            p = np.flatnonzero(w["pend"])
            r0, r1 = _radial(st[:, p]), _radial(new[:, p])
            turn = (r0 < 0.0) & (r1 >= 0.0)
            if turn.any():
                switching = np.zeros(ending.shape, dtype=bool)
                switching[p[turn]] = True
        lifted = np.zeros(ending.shape, dtype=bool)
        switched = np.zeros(ending.shape, dtype=bool)
        tau = h
        events = ending if switching is None else ending | switching
        if events.any():
            tau = h.copy()
            e = np.flatnonzero(events)
            tl = np.full(e.size, np.inf)
            tg = np.full(e.size, np.inf)
            sl = np.full((4, e.size), np.nan)
            sg = np.full((4, e.size), np.nan)
            li, gi = np.flatnonzero(lift[e]), np.flatnonzero(ground[e])
            if li.size:
                c = e[li]
                t0, s0, g0 = _inside_stance(st[:, c], h[c], Ra[c], Rl[c], rest[c], w["t"][c] == 0.0)
                dt, sl[:, li] = locate_event(_rhs, _length_excess, s0, h[c] - t0, g0, g_lo[c],
                                             (Ra[c], Rl[c]), (rest[c],))
                tl[li] = t0 + dt
            if gi.size:
                c = e[gi]
                tg[gi], sg[:, gi] = locate_event(_rhs, lambda z: z[1], st[:, c], h[c],
                                                 st[1, c], new[1, c], (Ra[c], Rl[c]))
            first = tl <= tg
            t_end = np.where(first, tl, tg)
            s_end = np.where(first, sl, sg)
            if switching is not None:
                si = np.flatnonzero(switching[e])
                if si.size:
                    c = e[si]
                    ts, ss = locate_event(_rhs, _radial, st[:, c], h[c], _radial(st[:, c]), _radial(new[:, c]),
                                          (Ra[c], Rl[c]))
                    sw = ts < t_end[si]
                    k = si[sw]
                    t_end[k], s_end[:, k] = ts[sw], ss[:, sw]
                    first[k] = False
                    switched[e[k]] = True
                    ending[e[k]] = False
            lifted[e] = first & ending[e]
            tau[e] = t_end
            new[:, e] = s_end
        # the leg turn of a step that ends or starts at the switch is located already
        known_turn = switched | (w["t"] == w["sw_t"]) if any_switch else None
        _track_step(w, st, new, tau, refine_gamma, refine_leg, known_turn)
        w["t"] = w["t"] + tau
        w["st"] = new
        if switched.any():          # the rest length changes at the located maximum compression
            any_switch = True
            k = np.flatnonzero(switched)
            l_min = np.hypot(new[0, k], new[1, k])
            rest_k = 1.0 + w["u"][k]
            w["rest"][k] = rest_k
            w["Rl"][k] = w["R"][k] * rest_k
            w["pend"][k] = False
            w["sw_t"][k] = w["t"][k]
            w["sw_l"][k] = l_min
            at_once = l_min >= rest_k         # already longer than the new rest length: leaves now
            lifted[k[at_once]] = True
            ending[k[at_once]] = True
        finished = ending | (w["t"] >= _stride.STANCE_TIME_LIMIT)
        if finished.any():
            _finish(w, finished, lifted[finished], ending[finished], out, outcome)
            keep = ~finished
            w = {k: (v[:, keep] if v.ndim == 2 else v[keep]) for k, v in w.items()}
    else:
        if w["col"].size:
            raise UnresolvedStride(f"stance integration of {w['col'].size} strides did not end within "
                                   f"{MAX_STANCE_STEPS} steps (t = {w['t'].min():.6g} of "
                                   f"{_stride.STANCE_TIME_LIMIT:g})")

    for pending, event, key in ((refine_gamma, angular_momentum, "gamma"), (refine_leg, leg_rate, "leg")):
        for col, st, tau, g0, g1, Ra, Rl in pending:
            _, se = locate_event(_rhs, event, st, tau, g0, g1, (Ra, Rl))
            if key == "gamma":
                out["friction_ratio"][col] = np.maximum(out["friction_ratio"][col], np.abs(se[0]) / se[1])
            else:
                out["max_compression"][col] = np.maximum(out["max_compression"][col],
                                                         1.0 - np.hypot(se[0], se[1]))


def _inside_stance(st, h, R, Rl, rest, at_touchdown, max_halvings: int = 60):
    """Where to start locating liftoff inside a step of length h from states st.

    Returns (t0, s0, g0): time into the step, state there and l - rest there.  That is
    the step's start, except for a step that starts at touchdown, where l - 1 = 0 is a
    trivial root the bracketing would converge to: there the first of h/2, h/4, ... that
    is still clearly inside stance (l - 1 below rounding) is used.
    """
    t0 = np.zeros(h.shape)
    s0 = st.copy()
    g0 = np.minimum(np.hypot(st[0], st[1]) - rest, -1e-300)
    idx = np.flatnonzero(at_touchdown)
    tau = 0.5 * h[idx]
    for _ in range(max_halvings):
        if idx.size == 0:
            break
        z = rk_step(_rhs, st[:, idx], tau, R[idx], Rl[idx])
        g = np.hypot(z[0], z[1]) - 1.0
        inside = g < -1e-14
        j = idx[inside]
        t0[j], s0[:, j], g0[j] = tau[inside], z[:, inside], g[inside]
        idx, tau = idx[~inside], 0.5 * tau[~inside]
    return t0, s0, g0


def _track_step(w, st, new, tau, refine_gamma, refine_leg, known_turn=None):
    """Update the running extrema over one step from ``st`` to ``new`` (length tau).

    known_turn: columns whose leg turn in this step is located already (at the switch)."""
    Ra, Rl, ma = w["R"], w["Rl"], w["mu"]
    L0, L1 = angular_momentum(st), angular_momentum(new)
    flip = np.flatnonzero(L0 * L1 < 0)
    if flip.size:
        refine_gamma.append((w["col"][flip], st[:, flip], tau[flip], L0[flip], L1[flip], Ra[flip], Rl[flip]))
    r0, r1 = leg_rate(st), leg_rate(new)
    turning = (r0 < 0) & (r1 >= 0)
    if known_turn is not None:
        turning &= ~known_turn
    turn = np.flatnonzero(turning)
    if turn.size:
        refine_leg.append((w["col"][turn], st[:, turn], tau[turn], r0[turn], r1[turn], Ra[turn], Rl[turn]))
    finite_mu = np.isfinite(ma)
    mu_f = np.where(finite_mu, ma, 0.0)
    c0 = np.abs(st[0]) - mu_f * st[1]
    c1 = np.abs(new[0]) - mu_f * new[1]
    cross = np.flatnonzero(finite_mu & (c0 <= 0) & (c1 > 0) & np.isnan(w["cone_t"]))
    if cross.size:
        tc, sc = locate_event(_rhs, lambda z, m: np.abs(z[0]) - m * z[1], st[:, cross],
                              tau[cross], c0[cross], c1[cross], (Ra[cross], Rl[cross]), (mu_f[cross],))
        w["cone_t"][cross] = w["t"][cross] + tc
        w["cone_x"][cross], w["cone_y"][cross] = sc[0], sc[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        np.maximum(w["fric"], np.where(new[1] > 0, np.abs(new[0]) / new[1], np.inf), out=w["fric"])
    l_end = np.sqrt(new[0] ** 2 + new[1] ** 2)
    np.minimum(w["min_n"], Ra * (w["rest"] - l_end) * new[1] / l_end, out=w["min_n"])
    np.minimum(w["min_l"], l_end, out=w["min_l"])


def _finish(w, fin, lifted, ended, out, outcome):
    """Record the end of stance for the working-set columns selected by mask ``fin``.

    lifted / ended (per selected column): stance ended by liftoff / by liftoff or ground
    contact (the located contact state has y = 0 only to rounding, so ``ended`` and not
    the sign of y tells a fall from a timeout).
    """
    g = w["col"][fin]
    end = w["st"][:, fin]
    t = w["t"][fin]
    foot = out["foot_x"][g]
    out["friction_ratio"][g] = w["fric"][fin]
    out["min_normal_force"][g] = w["min_n"][fin]
    out["max_compression"][g] = 1.0 - w["min_l"][fin]
    grounded = ~lifted & ended
    timeout = ~lifted & ~grounded
    outcome[g[grounded]] = Outcome.FALL
    outcome[g[timeout]] = Outcome.NO_LIFTOFF
    bad = ~lifted
    out["fail_time"][g[bad]] = out["t_touchdown"][g[bad]] + t[bad]
    out["fail_x"][g[bad]] = foot[bad] + end[0, bad]
    out["fail_y"][g[bad]] = end[1, bad]
    gk = g[lifted]
    out["stance_time"][gk] = t[lifted]
    out["lo_x"][gk] = foot[lifted] + end[0, lifted]
    out["lo_y"][gk] = end[1, lifted]
    out["lo_vx"][gk] = end[2, lifted]
    out["lo_vy"][gk] = end[3, lifted]
    out["liftoff_angle"][gk] = leg_angle(end[:, lifted])
    sw_t, sw_l = w["sw_t"][fin], w["sw_l"][fin]
    out["switch_time"][g] = sw_t
    out["switch_length"][g] = sw_l
    changed = np.isfinite(sw_l[lifted])
    out["energy_change"][gk] = np.where(
        changed, thrust_energy_change(w["u"][fin][lifted], np.where(changed, sw_l[lifted], 1.0),
                                      w["R"][fin][lifted]), 0.0)
    # where the friction cone was first left (used by slipping strides)
    slip = lifted & np.isfinite(w["cone_t"][fin])
    gs = g[slip]
    out["fail_time"][gs] = out["t_touchdown"][gs] + w["cone_t"][fin][slip]
    out["fail_x"][gs] = foot[slip] + w["cone_x"][fin][slip]
    out["fail_y"][gs] = w["cone_y"][fin][slip]
