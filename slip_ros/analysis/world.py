"""The sim's world as a bag holds it: the terrain of each run and the pushes the sim applied.

Terrain.  The sim publishes /slip/terrain (nav_msgs/Path, latched) at start and after
every reset once a terrain is set: the ground profile, poses at (x, 0, z) m in frame
world, a step as two consecutive poses at its x (the height before it, then after it),
x measured from the run's start apex (x = 0 of frame world at every reset), heights
above the world datum z = 0.  No message in a run means flat ground at z = 0 (a run
that never had a terrain publishes none).  :meth:`Terrain.from_profile` turns a profile
back into a :class:`slip_ros.model.terrain.Terrain` (m); :func:`run_terrain` picks the
one of a run.

Pushes.  The sim reports every push it applied on /diagnostics, "sim: push" OK, stamped
at the time it acted, with ``time`` (s: when it acted; the liftoff for one that fell in
a stance), ``stamp`` (the time asked for; 0 = at the next flight), ``where`` ('flight' or
'at liftoff'), ``dvx``, ``dvz`` (m/s), ``stride`` (the sim's stride counter since its
start or last reset), the body before it (``x``, ``z`` m, ``vx_before``, ``vz_before``
m/s) and ``energy_change_J`` = m/2 (|v + dv|^2 - |v|^2) (J); refused pushes are WARN
with the reason.  :func:`applied_pushes` and :func:`refused_pushes` read them;
:func:`rebuild_pushed` rebuilds a stride with its pushes the way the sim applies them
(:meth:`slip_ros.model.hopper.Hopper.push`).
"""

from __future__ import annotations

import math

from ..model.hopper import Hopper
from ..model.robot import Robot
from ..model.terrain import Terrain
from ..model.timeline import Push, StrideTimeline

__all__ = [
    "run_terrain",
    "applied_pushes",
    "refused_pushes",
    "rebuild_pushed",
    "STAMP_ROUNDING",
    "PUSH_ENERGY_TOL",
]

#: s, the rounding of a message stamp (to the ns)
STAMP_ROUNDING = 0.5e-9
#: J, the rebuilt push energy matches the sim's within this: the push's state is rebuilt
#: from stamps rounded to the ns, |dE| <= m |v + dv| g STAMP_ROUNDING (~2e-8 J at 4 kg, 5 m/s)
PUSH_ENERGY_TOL = 1e-7


def run_terrain(ev) -> tuple[Terrain | None, str | None]:
    """(the terrain of a run, a problem with it): its last /slip/terrain message at or
    before the run's first apex (or its first one, when all came later); (None, None) on
    flat ground (no message, or a flat profile at z = 0)."""
    if not ev.terrains:
        return None, None
    t0 = ev.apex.t[0] if len(ev.apex) else math.inf
    before = [m for m in ev.terrains if m[0] <= t0]
    t, points = before[-1] if before else ev.terrains[0]
    try:
        terrain = Terrain.from_profile(points)
    except ValueError as exc:
        return None, f"{exc} (message at t={t:.3f} s): the strides rebuilt on flat ground"
    if terrain.is_flat and terrain.base == 0.0:
        return None, None
    return terrain, None


def _int(value) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        return -1


def applied_pushes(ev) -> list[Push]:
    """The pushes of a run's "sim: push" OK reports as :class:`slip_ros.model.timeline.Push`
    records, in time order: ``requested`` is the report's ``stamp``, ``energy_change`` its
    ``energy_change_J`` (the sim's), ``timeline`` None.  One without a finite time, dvx or
    dvz is left out."""
    out = []
    for s in ev.statuses:
        if s.name != "sim: push" or s.level != 0:
            continue
        p = Push(
            requested=s.number("stamp"),
            time=s.number("time"),
            where=s.values.get("where", ""),
            dvx=s.number("dvx"),
            dvz=s.number("dvz"),
            stride=_int(s.values.get("stride")),
            x=s.number("x"),
            z=s.number("z"),
            vx=s.number("vx_before"),
            vz=s.number("vz_before"),
            energy_change=s.number("energy_change_J"),
        )
        if all(math.isfinite(v) for v in (p.time, p.dvx, p.dvz)):
            out.append(p)
    out.sort(key=lambda p: p.time)
    return out


def refused_pushes(ev) -> list[dict]:
    """The pushes the sim refused ("sim: push" WARN): t_s, stamp, dvx, dvz (as reported),
    reason."""
    return [
        {
            "t_s": s.t,
            "stamp": s.number("stamp"),
            "dvx": s.number("dvx"),
            "dvz": s.number("dvz"),
            "reason": s.values.get("reason", s.message),
        }
        for s in ev.statuses
        if s.name == "sim: push" and s.level == 1
    ]


def rebuild_pushed(
    robot: Robot,
    t: float,
    x: float,
    speed: float,
    height: float,
    angle: float,
    thrust: float,
    terrain: Terrain | None,
    pushes: list[Push],
) -> tuple[StrideTimeline, list[Push | None], list[str]]:
    """The stride from the apex at (t s, x m, speed m/s, height m) with touchdown angle
    (rad) and thrust (fraction of l0) over ``terrain`` (m, x of frame world; None: flat),
    the pushes applied at their reported times as the sim applies them.  Returns (the
    stride, the rebuilt Push record of each of ``pushes`` in their order, None for one
    not re-applied, problems); positions in the stride are from its start apex (add x).
    ValueError where the start apex or the angle is out of the model's range."""
    hop = Hopper(
        robot, speed, height, angle, time=t, terrain=None if terrain is None else terrain.shifted(x)
    )
    hop.step(angle, thrust=thrust)
    records, problems = [], []
    for p in pushes:
        # a push at the apex itself (stamp 0 while the sim waits there) may come up to half a
        # ns before the apex's stamp, which is rounded to the ns
        at = t if t - STAMP_ROUNDING <= p.time < t else p.time
        try:
            records.append(hop.push(p.dvx, p.dvz, at))
        except (ValueError, RuntimeError) as exc:
            records.append(None)
            problems.append(f"push at t={p.time:.6f} s not re-applied: {exc}")
    return hop.current, records, problems
