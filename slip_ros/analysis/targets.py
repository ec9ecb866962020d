"""Energy per stride and the behaviours' targets, from a stride table.

Energy (J, datum the world's z = 0, the flat ground, over a terrain too): the apex energy
E = m g z + m vx^2 / 2 of each start apex (table column ``energy_J``), its change over
each successful stride (``energy_change_J`` = the thrust's work + the pushes' energy:
the stance is conservative on any level, so the ground height does not enter), the
balance over the bag and per run (:data:`ENERGY_DATUM`), and per behaviour label the
sum of those changes and the thrust range.

Targets.  The bag holds no target as such: a behaviour's target is judged by where its
strides lead.  A *segment* is a run of consecutive strides with one behaviour label (as
the switches cut them).  Its *final apex* is the end apex of its last stride (its last
successful one where the recording ends inside the segment: ``final_stride``); its *steady
state* is the repeating apex sequence the strides settle into, searched in the apexes of
the segment and, if they do not settle there (a transition: speed, height, an energy
jump or reverse, ...), of the segment that follows too (the planner's "then run"):

    the smallest period p (1 .. MAX_PERIOD strides) and the earliest stride s from which
    apex j+p equals apex j (speed and height within ``tol``) for every later apex, seen
    repeating at least p times (one whole period again);

``strides_to_settle`` = s - first stride of the segment.  ``reached``: the final apex of
the behaviour is an apex of its steady state (the behaviour ended on the state it settles
into: for speed, the settled speed and height that then repeat with period 1).  The
planner's prediction of the final apex (``/slip/prediction``, the apex its last stride
was planned to reach) is given beside it where recorded.  Behaviour-specific:

    jump         top: the end apex of the segment with the smallest |speed| (speed,
                 height, energy) and back_to_start: the final apex against the start apex
                 of the jump (the energy-aware jump returns to the apex before it)
    hold_energy  energy_drift_J: the largest |E - E_first| over the segment's apexes
    reverse      start_speed_mps, final_speed_mps (the sign turned)

Units SI: m/s, m, J; thrust a fraction of l0.
"""

from __future__ import annotations

import math

import numpy as np

from .stride_table import StrideTable

__all__ = ["MAX_PERIOD", "segments", "energy_summary", "behavior_targets", "steady_state"]

#: longest period (strides) searched for a steady state (a shuttle's energy turns take
#: several strides each way)
MAX_PERIOD = 24


def segments(labels) -> list[tuple[int, int]]:
    """(first, last) stride of each run of one behaviour label."""
    out, k, n = [], 0, len(labels)
    while k < n:
        j = k
        while j + 1 < n and labels[j + 1] == labels[k]:
            j += 1
        out.append((k, j))
        k = j + 1
    return out


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _range(u: np.ndarray) -> tuple:
    u = u[np.isfinite(u)]
    return (float(u.min()), float(u.max())) if u.size else (None, None)


def _balance(e, de, work, push, sel) -> dict:
    """The energy balance of the strides ``sel`` (J): first and last apex energy, the change
    over their successful strides = thrust work + push energy, and the rest."""
    ok = sel & np.isfinite(de)
    change, w, p = (float(np.sum(a[ok])) if ok.any() else None for a in (de, work, push))
    idx = np.flatnonzero(sel)
    return {
        "start_J": _f(e[idx[0]]) if idx.size else None,
        "end_J": _f(e[idx[-1]]) if idx.size else None,
        "strides": int(idx.size),
        "strides_ok": int(ok.sum()),
        # every stride between the first and the last apex ok: end - start = change
        "chain_complete": bool(idx.size and ok[idx[:-1]].all()),
        "change_J": change,
        "thrust_work_J": w,
        "push_energy_J": p,
        "unexplained_J": None if change is None else change - w - p,
    }


#: the datum of every apex energy of the analysis
ENERGY_DATUM = (
    "m g z + m vx^2 / 2 at the apex, z above the world's z = 0 (the flat ground); "
    "over a terrain the ground height does not enter the change: the stance is "
    "conservative on any level, so change = thrust work + push energy"
)


def energy_summary(table: StrideTable) -> dict:
    """Energy at the first and the last recorded apex (J), the total change over the
    successful strides and what it is made of (the thrust's work in the strides rebuilt,
    the pushes' energy, the rest: ``unexplained_J``), the same per run, the thrust range
    and the strides with thrust, the largest |change - thrust work - push energy| of a
    stride, and the change and thrust per behaviour label."""
    e = table.column("energy_J").astype(float)
    de = table.column("energy_change_J").astype(float)
    model = table.column("energy_change_model_J").astype(float)
    # no push in a stride: no push energy (also where the stride was not rebuilt)
    push = np.where(table.column("pushes") > 0, table.column("push_energy_J").astype(float), 0.0)
    u = table.column("thrust").astype(float)
    labels = table.data["behavior"]
    lo, hi = _range(u)
    res = np.abs(de - model - push)
    res = res[np.isfinite(res)]
    runs = table.column("run")
    whole = _balance(e, de, model, push, np.ones(e.size, bool))
    out = {
        "datum": ENERGY_DATUM,
        "start_J": whole["start_J"],
        "end_J": whole["end_J"],
        "change_J": whole["change_J"],
        "thrust_work_J": whole["thrust_work_J"],
        "push_energy_J": whole["push_energy_J"],
        "unexplained_J": whole["unexplained_J"],
        "pushes": int(np.sum(table.column("pushes"))),
        "per_run": [
            dict(_balance(e, de, model, push, runs == r), run=int(r))
            for r in dict.fromkeys(runs.tolist())
        ],
        "thrust_min": lo,
        "thrust_max": hi,
        "thrust_strides": int(np.sum(u != 0)),
        "largest_energy_residual_J": float(res.max()) if res.size else None,
        "per_behavior": {},
    }
    for b in dict.fromkeys(labels):
        sel = np.array([lab == b for lab in labels])
        lo, hi = _range(u[sel])
        d = de[sel]
        out["per_behavior"][b] = {
            "strides": int(sel.sum()),
            "thrust_strides": int(np.sum(u[sel] != 0)),
            "energy_change_J": float(np.nansum(d)) if np.isfinite(d).any() else None,
            "thrust_min": lo,
            "thrust_max": hi,
        }
    return out


def steady_state(apexes: np.ndarray, tol: float, max_period: int = MAX_PERIOD):
    """(s, p, repeats) of an apex sequence ((n, 2): speed, height): the smallest period p
    and the earliest index s from which apex j+p = apex j within tol for every j >= s,
    with at least p such comparisons (repeats: how many); None if there is none."""
    a = np.asarray(apexes, dtype=float).reshape(-1, 2)
    n = a.shape[0]
    for p in range(1, min(max_period, n // 2) + 1):
        close = np.all(np.abs(a[p:] - a[:-p]) <= tol, axis=1)  # j = 0 .. n-p-1
        bad = np.flatnonzero(~close)
        s = int(bad[-1]) + 1 if bad.size else 0
        repeats = close.size - s
        if repeats >= p:
            return s, p, repeats
    return None


def _apex_sequence(table: StrideTable, first: int, last: int) -> np.ndarray:
    """Start apexes of strides first..last and the end apex of the last, up to the first
    stride that did not end ok (then its start apex is the last one)."""
    v, z = table.column("speed_mps").astype(float), table.column("height_m").astype(float)
    v1, z1 = (
        table.column("next_speed_mps").astype(float),
        table.column("next_height_m").astype(float),
    )
    ok = table.ok
    rows = []
    for k in range(first, last + 1):
        rows.append((v[k], z[k]))
        if not ok[k]:
            return np.array(rows)
    rows.append((v1[last], z1[last]))
    return np.array(rows)


def _apex(table: StrideTable, v: float, z: float) -> dict:
    r = table.robot
    return {
        "speed_mps": _f(v),
        "height_m": _f(z),
        "energy_J": _f(r.mass * (r.gravity * z + 0.5 * v * v)),
    }


def behavior_targets(table: StrideTable, tol: float) -> list[dict]:
    """One dict per behaviour segment: strides, energy and thrust, final apex, steady
    state, whether the final apex is on it, the planner's prediction of it, and the
    behaviour-specific values (module docstring)."""
    labels = table.data["behavior"]
    segs = segments(labels)
    ok = table.ok
    e = table.column("energy_J").astype(float)
    de = table.column("energy_change_J").astype(float)
    u = table.column("thrust").astype(float)
    v, z = table.column("speed_mps").astype(float), table.column("height_m").astype(float)
    v1, z1 = (
        table.column("next_speed_mps").astype(float),
        table.column("next_height_m").astype(float),
    )
    pv = table.column("planner_residual_speed_mps").astype(float)
    pz = table.column("planner_residual_height_m").astype(float)
    number = table.column("stride")
    out = []
    for i, (a, last) in enumerate(segs):
        lo, hi = _range(u[a : last + 1])
        # the segment ends at its last successful stride (the recording may end in the next)
        b = last
        while b > a and not ok[b] and table.data["outcome"][b] == "incomplete":
            b -= 1
        done = bool(ok[b])
        seg = {
            "behavior": str(labels[a]),
            "first_stride": int(number[a]),
            "last_stride": int(number[last]),
            "strides": last - a + 1,
            "strides_ok": int(ok[a : last + 1].sum()),
            "final_stride": int(number[b]) if done else None,
            "thrust_strides": int(np.sum(u[a : last + 1] != 0)),
            "thrust_min": lo,
            "thrust_max": hi,
            "energy_start_J": _f(e[a]),
            "energy_end_J": _f(e[b] + de[b]) if done else None,
            "energy_change_J": float(np.nansum(de[a : last + 1]))
            if np.isfinite(de[a : last + 1]).any()
            else None,
            "start_apex": _apex(table, v[a], z[a]),
            "final_apex": _apex(table, v1[b], z1[b]) if done else None,
            "prediction_of_final_apex": None,
            "steady": None,
            "reached": None,
        }
        if done and np.isfinite(pv[b]):
            seg["prediction_of_final_apex"] = {
                "speed_mps": float(v1[b] - pv[b]),
                "height_m": float(z1[b] - pz[b]),
                "residual_speed_mps": float(pv[b]),
                "residual_height_m": float(pz[b]),
            }
        # the steady state: in the segment, else with the segment that follows
        found, seq, upto = None, None, b
        for upto in (b,) + ((segs[i + 1][1],) if i + 1 < len(segs) else ()):
            seq = _apex_sequence(table, a, upto)
            found = steady_state(seq, tol)
            if found is not None:
                break
        if found is not None:
            s, p, repeats = found
            period = [_apex(table, *seq[s + j]) for j in range(p)]
            seg["steady"] = {
                "from_stride": int(number[a]) + s,
                "strides_to_settle": s,
                "period": p,
                "repeats": repeats,
                "apexes": period,
                "in_next_behavior": upto != b,
            }
            if done:
                final = np.array([v1[b], z1[b]])
                seg["reached"] = bool(
                    any(np.all(np.abs(final - seq[s + j]) <= tol) for j in range(p))
                )
        name = seg["behavior"]
        if name == "jump" and ok[a : b + 1].any():
            ks = np.arange(a, b + 1)[ok[a : b + 1]]
            top = ks[np.argmin(np.abs(v1[ks]))]
            seg["top"] = dict(_apex(table, v1[top], z1[top]), stride=int(number[top]))
            if done:
                seg["back_to_start"] = {
                    "speed_mps": float(v1[b] - v[a]),
                    "height_m": float(z1[b] - z[a]),
                }
        elif name == "hold_energy":
            energies = np.append(e[a : b + 1], e[b] + de[b] if done else np.nan)
            drift = np.abs(energies - e[a])
            seg["energy_drift_J"] = float(np.nanmax(drift)) if np.isfinite(drift).any() else None
        elif name == "reverse":
            seg["start_speed_mps"] = _f(v[a])
            seg["final_speed_mps"] = _f(v1[b]) if done else None
        out.append(seg)
    return out
