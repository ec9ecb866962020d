"""The batch stride map's stance phase, compiled (numba): one stride at a time, no arrays
in the inner loop.

For each stride, from its touchdown state (relative to the foot) to liftoff, a fall or
the stance time limit:

* steps of DOP853 (scipy's tableau, ``fixed_step.TABLEAU_A/B``), each the fraction
  ``step`` of the local radial period 1/sqrt(R + 3 L^2/l^4) (L = px*vy - py*vx the angular
  momentum about the foot), the last one cut to end on the time limit;
* events located inside their step by the Illinois iteration on partial steps from the
  step's start (``fixed_step.locate_event``'s update and tolerances): liftoff l = rest
  (from inside stance: on the touchdown step from the first of h/2, h/4, ... clearly
  below l = 1), ground contact y = 0 and, with thrust pending, the first leg turn
  l*dl/dt = 0, where the step is cut, the rest length becomes 1 + u and a leg already
  longer leaves at once;
* per step the running extrema at the step's end (|px|/py, the normal force, the leg
  length) and, inside it, the first crossing of the friction cone |px| = cof*py, the
  leg-angle extrema (L = 0: |px|/py there) and the leg turns (dl/dt = 0: l there; not
  again the turn located as the thrust switch).

The results go straight into the batch map's result rows (``FIELDS``) at the stride's
column; FALL and NO_LIFTOFF into its outcome.  Numerical failures are reported per
stride in ``err`` (ERR_*) with the values the message needs in ``errinfo``; the caller
raises UnresolvedStride.

One compiled function, ``run_stances``, its helpers compiled into it
(``register_jitable``): about 2.3 s of CPU here, against 2.6 s for the 16 functions
(six of them ``_kind``'s literal specialisations) compiled each on its own before.
Cached on disk by numba (NUMBA_CACHE_DIR if writable, else __pycache__ next to this
file if writable, else ~/.cache/numba), loaded by a later process in about 0.2 s; with
none writable it is compiled in every process and ``CACHE_PROBLEM`` (also a
RuntimeWarning at import) says why.  ``warm_up`` loads or compiles it and runs a stride.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
from numba import njit
from numba.extending import register_jitable

from .fixed_step import EVENT_GTOL, EVENT_MAX_ITER, EVENT_TOL, TABLEAU_A, TABLEAU_B
from .outcome import Outcome

__all__ = ["FIELDS", "ERR_OK", "ERR_STEP", "ERR_EVENT", "ERR_CAP", "run_stances", "warm_up"]
__all__ += ["CACHE_PROBLEM"]

#: the result fields the kernel reads (t_touchdown, foot_x) and writes; run_stances gets
#: their rows in the caller's result block as ``rows`` (rows[k]: FIELDS[k]), so that the
#: block's layout is the caller's and never frozen into the compiled code
FIELDS = (
    "t_touchdown",
    "foot_x",
    "stance_time",
    "lo_x",
    "lo_y",
    "lo_vx",
    "lo_vy",
    "liftoff_angle",
    "friction_ratio",
    "min_normal_force",
    "max_compression",
    "switch_time",
    "switch_length",
    "energy_change",
    "fail_time",
    "fail_x",
    "fail_y",
)
(
    _T_TD,
    _FOOT,
    _STANCE,
    _LO_X,
    _LO_Y,
    _LO_VX,
    _LO_VY,
    _LO_ANGLE,
    _FRIC,
    _MIN_N,
    _COMP,
    _SW_T,
    _SW_L,
    _DE,
    _FAIL_T,
    _FAIL_X,
    _FAIL_Y,
) = range(len(FIELDS))

#: err codes: none; a step that cannot advance (errinfo: h, t, state); an event not
#: located within EVENT_MAX_ITER iterations; MAX_STANCE_STEPS reached (errinfo[1]: t)
ERR_OK, ERR_STEP, ERR_EVENT, ERR_CAP = 0, 1, 2, 3

# Globals are frozen into the compiled code, and numba's cache is invalidated by changes
# to this file only: the values other modules own are therefore written out here and
# checked against their owners on import (the tableau is scipy's, fixed).
_TOL, _GTOL, _MAX_ITER = 1e-15, 1e-14, 60
_FALL, _NO_LIFTOFF = 3, 4
if (_TOL, _GTOL, _MAX_ITER) != (EVENT_TOL, EVENT_GTOL, EVENT_MAX_ITER):
    raise ImportError(
        f"stance_jit's event tolerances {(_TOL, _GTOL, _MAX_ITER)} differ from "
        f"fixed_step's {(EVENT_TOL, EVENT_GTOL, EVENT_MAX_ITER)}: change them in "
        "stance_jit.py too"
    )
if (_FALL, _NO_LIFTOFF) != (Outcome.FALL, Outcome.NO_LIFTOFF):
    raise ImportError(
        f"stance_jit's outcome codes {(_FALL, _NO_LIFTOFF)} differ from Outcome's "
        f"{(int(Outcome.FALL), int(Outcome.NO_LIFTOFF))}: change them in "
        "stance_jit.py too"
    )
_NS = TABLEAU_B.size
_A = TABLEAU_A
_B = TABLEAU_B

#: why the compiled kernel is not cached on disk (no writable cache directory), or None
CACHE_PROBLEM: str | None = None


def _compiled(fn):
    """numba.njit with the on-disk cache; without it, CACHE_PROBLEM saying why, where
    numba finds no writable cache directory (it then refuses ``cache=True`` outright)."""
    global CACHE_PROBLEM
    try:
        return njit(cache=True)(fn)
    except RuntimeError as exc:
        if "no locator available" not in str(exc):
            raise
        CACHE_PROBLEM = (
            "no writable cache directory for the compiled stance kernel (NUMBA_CACHE_DIR, "
            f"{os.path.dirname(__file__)}/__pycache__ and ~/.cache/numba are not writable): "
            "it is compiled again in every process (about 3 s of CPU); set NUMBA_CACHE_DIR "
            "to a writable directory"
        )
        warnings.warn(CACHE_PROBLEM, RuntimeWarning, stacklevel=2)
        return njit(fn)


# event functions
_LIFT, _GROUND, _RADIAL, _ANGMOM, _LEGRATE, _CONE = 0, 1, 2, 3, 4, 5


@register_jitable
def _rk(x, y, vx, vy, h, R, Rl, K):
    """One DOP853 step of length h of the stance equations (eq. 21); K: (n_stages, 4) scratch."""
    s = Rl / math.sqrt(x * x + y * y) - R
    K[0, 0] = vx
    K[0, 1] = vy
    K[0, 2] = s * x
    K[0, 3] = s * y - 1.0
    for i in range(1, _NS):
        d0 = d1 = d2 = d3 = 0.0
        for j in range(i):
            a = _A[i, j]
            d0 += a * K[j, 0]
            d1 += a * K[j, 1]
            d2 += a * K[j, 2]
            d3 += a * K[j, 3]
        px = x + h * d0
        py = y + h * d1
        s = Rl / math.sqrt(px * px + py * py) - R
        K[i, 0] = vx + h * d2
        K[i, 1] = vy + h * d3
        K[i, 2] = s * px
        K[i, 3] = s * py - 1.0
    d0 = d1 = d2 = d3 = 0.0
    for j in range(_NS):
        b = _B[j]
        d0 += b * K[j, 0]
        d1 += b * K[j, 1]
        d2 += b * K[j, 2]
        d3 += b * K[j, 3]
    return x + h * d0, y + h * d1, vx + h * d2, vy + h * d3


@register_jitable
def _event(kind, z, p):
    x, y, vx, vy = z
    if kind == _LIFT:
        return math.hypot(x, y) - p
    if kind == _GROUND:
        return y
    if kind == _RADIAL:
        return x * vx + y * vy
    if kind == _ANGMOM:
        return x * vy - y * vx
    if kind == _LEGRATE:
        return (x * vx + y * vy) / math.hypot(x, y)
    return abs(x) - p * y


@register_jitable
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return v  # 0 or NaN (NaN equals no sign)


@register_jitable
def _nmax(a, b):
    """np.maximum: NaN wins."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@register_jitable
def _nmin(a, b):
    """np.minimum: NaN wins."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@register_jitable
def _kind(k):
    """k as a plain int64: one compiled _locate for every event, not one per literal."""
    return np.int64(k)


@register_jitable
def _locate(kind, p, z0, h, g0, g1, R, Rl, K):
    """tau in [0, h] where event kind (parameter p) of the state tau after z0 is zero, given
    its values g0, g1 at the ends (of opposite sign).  Returns (tau, state, converged)."""
    x, y, vx, vy = z0
    a, b, ga, gb = 0.0, h, g0, g1
    side = 0
    tau = h
    z = (math.nan, math.nan, math.nan, math.nan)
    for _ in range(_MAX_ITER):
        denom = gb - ga
        if denom != 0.0:
            t = (a * gb - b * ga) / denom
        else:
            t = 0.5 * (a + b)
        if t < a:
            t = a
        if t > b:
            t = b
        z = _rk(x, y, vx, vy, t, R, Rl, K)
        gt = _event(kind, z, p)
        tau = t
        if _sign(gt) == _sign(ga):  # root in [t, b]
            a, ga = t, gt
            if side == 1:
                gb = 0.5 * gb
            side = 1
        else:
            b, gb = t, gt
            if side == -1:
                ga = 0.5 * ga
            side = -1
        if abs(gt) <= _GTOL or b - a <= _TOL * h:
            return tau, z, True
    return tau, z, False


@register_jitable
def _inside_stance(z, h, R, Rl, rest, at_touchdown, K):
    """Where to start locating liftoff in a step of length h from z: (t0, state, l - rest).
    The step's start, but on a step from touchdown (l - 1 = 0 there, a trivial root) the
    first of h/2, h/4, ... (at most 60) that is clearly inside stance (l - 1 < -1e-14)."""
    g0 = math.hypot(z[0], z[1]) - rest
    if not g0 < -1e-300:
        g0 = -1e-300 if g0 == g0 else g0
    if at_touchdown:
        tau = 0.5 * h
        for _ in range(60):
            w = _rk(z[0], z[1], z[2], z[3], tau, R, Rl, K)
            g = math.hypot(w[0], w[1]) - 1.0
            if g < -1e-14:
                return tau, w, g
            tau = 0.5 * tau
    return 0.0, z, g0


@register_jitable
def _stance(j, c, s, R, mu, u, hfrac, t_limit, max_steps, res, rows, outcome, err, errinfo, K):
    """The stance of stride c (touchdown state s[:, c]); j: its slot in err/errinfo."""
    z = (s[0, c], s[1, c], s[2, c], s[3, c])
    rest = 1.0
    Rl = R * 1.0
    pend = u != 0.0
    sw_t = sw_l = math.nan
    t = 0.0
    fric = abs(z[0]) / z[1]
    min_n = 0.0
    min_l = 1.0
    gam_max = comp_max = -math.inf  # refined extrema: |px|/py at L = 0, 1 - l at dl/dt = 0
    finite_mu = math.isfinite(mu)
    mu_f = mu if finite_mu else 0.0
    if abs(z[0]) > mu * z[1]:
        cone_t, cone_x, cone_y = 0.0, z[0], z[1]
    else:
        cone_t = cone_x = cone_y = math.nan
    nan4 = (math.nan, math.nan, math.nan, math.nan)
    lifted = ending = False
    done = False
    for _ in range(max_steps):
        x, y, vx, vy = z
        l2 = x * x + y * y
        L = x * vy - y * vx
        h = hfrac / math.sqrt(R + 3.0 * L * L / (l2 * l2))
        left = t_limit - t
        if h != h or left != left:
            h = math.nan
        elif left < h:
            h = left  # end on the time limit exactly
        if not h > 0.0:  # an underflowed or NaN step would never end the stance
            err[j] = ERR_STEP
            errinfo[j, 0], errinfo[j, 1] = h, t
            errinfo[j, 2], errinfo[j, 3], errinfo[j, 4], errinfo[j, 5] = x, y, vx, vy
            return
        new = _rk(x, y, vx, vy, h, R, Rl, K)
        g_lo = math.sqrt(new[0] * new[0] + new[1] * new[1]) - rest
        lift = g_lo >= 0.0
        ground = new[1] <= 0.0
        ending = lift or ground
        r0 = x * vx + y * vy
        r1 = new[0] * new[2] + new[1] * new[3]
        # thrust pending: this step passes the leg's turn
        switching = pend and r0 < 0.0 and r1 >= 0.0
        switched = lifted = False
        tau = h
        if ending or switching:
            tl = tg = math.inf
            sl = sg = nan4
            if lift:
                t0, z0, g0 = _inside_stance(z, h, R, Rl, rest, t == 0.0, K)
                dt, sl, ok = _locate(_kind(_LIFT), rest, z0, h - t0, g0, g_lo, R, Rl, K)
                if not ok:
                    err[j] = ERR_EVENT
                    return
                tl = t0 + dt
            if ground:
                tg, sg, ok = _locate(_kind(_GROUND), 0.0, z, h, y, new[1], R, Rl, K)
                if not ok:
                    err[j] = ERR_EVENT
                    return
            first = tl <= tg
            t_end = tl if first else tg
            s_end = sl if first else sg
            if switching:
                ts, ss, ok = _locate(_kind(_RADIAL), 0.0, z, h, r0, r1, R, Rl, K)
                if not ok:
                    err[j] = ERR_EVENT
                    return
                if ts < t_end:
                    t_end, s_end = ts, ss
                    first = False
                    switched = True
                    ending = False
            lifted = first and ending
            tau = t_end
            new = s_end
        # running extrema over the step z -> new (length tau)
        nx, ny, nvx, nvy = new
        L1 = nx * nvy - ny * nvx
        if L * L1 < 0.0:
            _, se, ok = _locate(_kind(_ANGMOM), 0.0, z, tau, L, L1, R, Rl, K)
            if not ok:
                err[j] = ERR_EVENT
                return
            gam_max = _nmax(gam_max, abs(se[0]) / se[1])
        lr0 = r0 / math.hypot(x, y)
        lr1 = (nx * nvx + ny * nvy) / math.hypot(nx, ny)
        # the leg turn of a step that ends or starts at the switch is located already
        if lr0 < 0.0 and lr1 >= 0.0 and not (switched or t == sw_t):
            _, se, ok = _locate(_kind(_LEGRATE), 0.0, z, tau, lr0, lr1, R, Rl, K)
            if not ok:
                err[j] = ERR_EVENT
                return
            comp_max = _nmax(comp_max, 1.0 - math.hypot(se[0], se[1]))
        if finite_mu and cone_t != cone_t:
            c0 = abs(x) - mu_f * y
            c1 = abs(nx) - mu_f * ny
            if c0 <= 0.0 and c1 > 0.0:
                tc, sc, ok = _locate(_kind(_CONE), mu_f, z, tau, c0, c1, R, Rl, K)
                if not ok:
                    err[j] = ERR_EVENT
                    return
                cone_t, cone_x, cone_y = t + tc, sc[0], sc[1]
        fric = _nmax(fric, abs(nx) / ny if ny > 0.0 else math.inf)
        l_end = math.sqrt(nx * nx + ny * ny)
        min_n = _nmin(min_n, R * (rest - l_end) * ny / l_end)
        min_l = _nmin(min_l, l_end)
        t = t + tau
        z = new
        if switched:  # the rest length changes at the maximum compression
            l_min = math.hypot(nx, ny)
            rest = 1.0 + u
            Rl = R * rest
            pend = False
            sw_t, sw_l = t, l_min
            if l_min >= rest:  # already longer than the new rest length: leaves now
                lifted = ending = True
        if ending or t >= t_limit:
            done = True
            break
    if not done:
        err[j] = ERR_CAP
        errinfo[j, 1] = t
        return

    x, y, vx, vy = z
    foot = res[rows[_FOOT], c]
    res[rows[_FRIC], c] = _nmax(fric, gam_max)
    res[rows[_MIN_N], c] = min_n
    res[rows[_COMP], c] = _nmax(1.0 - min_l, comp_max)
    res[rows[_SW_T], c] = sw_t
    res[rows[_SW_L], c] = sw_l
    if not lifted:  # ground contact (located) or the time limit
        outcome[c] = _FALL if ending else _NO_LIFTOFF
        res[rows[_FAIL_T], c] = res[rows[_T_TD], c] + t
        res[rows[_FAIL_X], c] = foot + x
        res[rows[_FAIL_Y], c] = y
        return
    res[rows[_STANCE], c] = t
    res[rows[_LO_X], c] = foot + x
    res[rows[_LO_Y], c] = y
    res[rows[_LO_VX], c] = vx
    res[rows[_LO_VY], c] = vy
    res[rows[_LO_ANGLE], c] = math.atan2(-x, y)
    if math.isfinite(sw_l):  # thrust_energy_change, closed form
        m = 1.0 + u - sw_l
        if not m >= 0.0:
            m = 0.0 if m == m else m
        res[rows[_DE], c] = 0.5 * R * (m * m - (1.0 - sw_l) * (1.0 - sw_l))
    else:
        res[rows[_DE], c] = 0.0
    if math.isfinite(cone_t):  # where the friction cone was first left
        res[rows[_FAIL_T], c] = res[rows[_T_TD], c] + cone_t
        res[rows[_FAIL_X], c] = foot + cone_x
        res[rows[_FAIL_Y], c] = cone_y


@_compiled
def run_stances(cols, s, R, mu, u, hfrac, t_limit, max_steps, res, rows, outcome, err, errinfo):
    """Integrate the stances of strides ``cols`` (int64) of a batch: touchdown states s
    (4, n) relative to the foot, R, mu (cof, inf: none) and u (thrust) of shape (n,).
    Writes the result block res (rows[k]: FIELDS[k]; t_touchdown and foot_x read from it)
    and outcome (n,) at those columns, err (len(cols),) int8 and errinfo (len(cols), 6)
    per stride.  Arrays C-contiguous and writable, rows int64."""
    K = np.empty((_NS, 4))
    for j in range(cols.size):
        c = cols[j]
        _stance(
            j,
            c,
            s,
            R[c],
            mu[c],
            u[c],
            hfrac,
            t_limit,
            max_steps,
            res,
            rows,
            outcome,
            err,
            errinfo,
            K,
        )


def warm_up() -> None:
    """Load the kernel from its cache or compile it, and run it once on a single stride."""
    s = np.array([[-0.1], [0.995], [1.0], [-0.7]])
    one = np.ones(1)
    res = np.zeros((len(FIELDS), 1))
    run_stances(
        np.zeros(1, dtype=np.int64),
        s,
        84.1 * one,
        np.inf * one,
        0.01 * one,
        0.25,
        20.0,
        1000,
        res,
        np.arange(len(FIELDS)),
        np.zeros(1, dtype=np.int8),
        np.zeros(1, dtype=np.int8),
        np.zeros((1, 6)),
    )
