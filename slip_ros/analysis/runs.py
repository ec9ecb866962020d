"""The sim's runs in a bag: where its time went back (a restart) or a reset began one.

Sim restarts.  A sim restarted during a recording starts its time again at 0: in the
order the messages were written, the sim's own stamps go back (its densest stamped
topic, /slip/state where recorded, is the reference; within one run they only grow).
Each restart starts a new run.  A topic of one publisher whose own times go back as
many times is cut where they do (the restarted sim's first apex may be written just
before its first state); any other message (/diagnostics has several publishers, and a
sparse topic may show no step back) belongs to the run in force when it was written.

Sim resets.  A /sim/reset (or an on_fault reset) puts the hopper back at its start apex
(x = 0) while sim time runs on; the sim publishes its robot on /slip/robot (latched)
after every reset, so each /slip/robot message of a run after its first one (the one
in force when the recorder joined; a repeat of the same text at the same time is a
re-delivery) marks a reset.  The message is logged at the sim time of its publication,
the last /clock before the restart; the new run starts at the first apex at or after
it at x = 0 (else the first one after it), and every message from that time on
belongs to the new run.  :func:`slip_ros.analysis.events.read_events` reads each run
apart.
"""

from __future__ import annotations

import numpy as np

__all__ = ["message_times", "split_runs"]


_STAMPED = (
    "/slip/state",
    "/slip/leg",
    "/slip/ground_force",
    "/slip/apex",
    "/slip/touchdown",
    "/slip/liftoff",
    "/slip/prediction",
)


#: topics whose messages come from more than one node (or are latched and re-sent)
_SEVERAL_PUBLISHERS = ("/diagnostics", "/slip/behavior")


def message_times(tc) -> np.ndarray:
    """Sim time (s) of each message: header stamp, or log time for unstamped types."""
    c = tc.columns
    if "sec" in c:
        return (c["sec"] * 1_000_000_000 + c["nanosec"]) / 1e9
    return tc.log_time_ns / 1e9


def _after(key: np.ndarray, at: np.ndarray) -> np.ndarray:
    """key >= at, comparing (file, chunk, record) rows lexicographically."""
    k0, k1, k2 = key.T
    return (k0 > at[0]) | ((k0 == at[0]) & ((k1 > at[1]) | ((k1 == at[1]) & (k2 >= at[2]))))


def _restarts(cols: dict, times: dict) -> tuple[list, list]:
    """(write keys of the first message of each run after the first, restart dicts)."""
    candidates = [t for t in _STAMPED if t in cols and len(cols[t]) > 1]
    if not candidates:
        return [], []
    ref = max(candidates, key=lambda t: (len(cols[t]), -_STAMPED.index(t)))
    t = times[ref]
    back = np.flatnonzero(t[1:] < t[:-1]) + 1
    keys = [cols[ref].write_key[i] for i in back]
    info = [
        {"run": r + 1, "from_s": float(t[i - 1]), "to_s": float(t[i]), "topic": ref}
        for r, i in enumerate(back)
    ]
    return keys, info


def split_runs(cols: dict, times: dict) -> tuple[dict, list, list, int]:
    """The runs of decoded topics ``cols`` (topic -> columns) with message ``times`` (s):
    (topic -> run of each message, restarts [{run, from_s, to_s, topic}], resets [{run,
    t_s, robot_s}], the number of runs)."""
    starts, restarts = _restarts(cols, times)
    run_of = {}
    for topic, tc in cols.items():
        r = np.zeros(len(tc), dtype=np.int64)
        for key in starts:
            r += _after(tc.write_key, key)
        if starts and topic not in _SEVERAL_PUBLISHERS:
            t = times[topic]
            back = np.flatnonzero(t[1:] < t[:-1]) + 1
            if back.size == len(starts):
                r = np.searchsorted(back, np.arange(t.size), side="right")
        run_of[topic] = r
    boundaries = _resets(cols, times, run_of, len(starts) + 1)
    offset = np.cumsum([0] + [len(b) + 1 for b in boundaries])
    for topic in cols:
        r = run_of[topic]
        local = np.zeros(r.size, dtype=np.int64)
        for base, b in enumerate(boundaries):
            if b:
                mine = r == base
                local[mine] = np.searchsorted(
                    np.array([x[0] for x in b]), times[topic][mine], side="right"
                )
        run_of[topic] = offset[r] + local
    for x in restarts:
        x["run"] = int(offset[x["run"]])
    resets = [
        {"run": int(offset[base]) + j + 1, "t_s": float(t_b), "robot_s": float(t_r)}
        for base, b in enumerate(boundaries)
        for j, (t_b, t_r) in enumerate(b)
    ]
    n_runs = int(offset[-1])
    return run_of, restarts, resets, n_runs


def _resets(cols: dict, times: dict, run_of: dict, n: int) -> list:
    """Per run of the restarts (0 .. n-1): [(first apex time s of the run a reset starts,
    the /slip/robot time s that marks it), ...] (module docstring)."""
    out = [[] for _ in range(n)]
    if "/slip/robot" not in cols or "/slip/apex" not in cols:
        return out
    robot_t, text = times["/slip/robot"], cols["/slip/robot"].columns["data"]
    apex_t, apex_x = times["/slip/apex"], cols["/slip/apex"].columns["x"]
    for base in range(n):
        mine = run_of["/slip/apex"] == base
        t, x = apex_t[mine], apex_x[mine]
        order = np.argsort(t, kind="stable")
        t, x = t[order], x[order]
        previous = None
        for k, i in enumerate(np.flatnonzero(run_of["/slip/robot"] == base)):  # write order
            key = (float(robot_t[i]), text[i])
            if k == 0 or key == previous:  # in force at the join, or re-delivered
                previous = key
                continue
            previous = key
            t_r = key[0]
            at_start = np.flatnonzero((t >= t_r) & (x == 0.0))
            later = np.flatnonzero(t > t_r)
            j = at_start[0] if at_start.size else later[0] if later.size else None
            if j is None or j == 0 or (out[base] and t[j] <= out[base][-1][0]):
                continue
            out[base].append((float(t[j]), t_r))
    return out
