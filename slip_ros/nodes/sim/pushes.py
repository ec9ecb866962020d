"""The sim's pushes: what arrives on /sim/push, checked, held until due, and applied.

/sim/push (geometry_msgs/Vector3Stamped): vector.x, vector.z = dvx, dvz (m/s; vector.y
must be 0: the motion is planar; header.frame_id '' or 'world'), header.stamp = the sim
time to apply it at, or 0 = at the next flight phase (now if the hopper is in flight,
else at the liftoff ending its stance).  A push acts as model.simulate applies pushes (see
model.hopper: in the descending flight the stride restarts from the new ballistic arc's
apex with the same touchdown angle and thrust; in stance at its liftoff; in the rising
flight the next apex moves).  Refused, with the reason on /diagnostics ("sim: push",
WARN) and nothing applied: a NaN or infinite value, |dvx| or |dvz| above MAX_PUSH m/s, a
non-zero y, another frame, a stamp before the sim time when the sim takes the push, one
whose stance fails before its liftoff, and pushes still pending when the sim halts.
Applied: "sim: push" OK, stamped at the time it acted, with the values, where
('flight' or 'at liftoff'), the body's velocity before and after and the energy change
m/2 (|v + dv|^2 - |v|^2) (J).  A stamped push waits (in sim time, across resets) until
the sim reaches it.  A push in the rising flight that leaves the body falling puts the
next apex (the new arc's) before the push: /slip/apex then carries that apex with its
earlier stamp, after the /clock of the push (/clock itself only moves forward).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus

from ...model.hopper import Hopper

__all__ = ["check_push", "Pushes", "MAX_PUSH"]

#: the largest |dvx|, |dvz| (m/s) a /sim/push may give
MAX_PUSH = 10.0


def check_push(msg) -> tuple[float, float, float, str | None]:
    """(stamp s, dvx, dvz, None) of a /sim/push message, or (.., .., .., why it is refused);
    the time in the past is checked where the sim takes the push."""
    v = msg.vector
    t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    for name, value in (("vector.x (dvx)", v.x), ("vector.z (dvz)", v.z), ("vector.y", v.y)):
        if math.isnan(value):
            return t, v.x, v.z, f"{name} is NaN"
        if math.isinf(value):
            return t, v.x, v.z, f"{name} is infinite ({value})"
    if v.y != 0.0:
        return t, v.x, v.z, f"vector.y must be 0 (the motion is in the x-z plane), got {v.y!r}"
    for name, value in (("dvx", v.x), ("dvz", v.z)):
        if abs(value) > MAX_PUSH:
            return (
                t,
                v.x,
                v.z,
                (f"{name} = {value:.6g} m/s is beyond the bound |{name}| <= {MAX_PUSH:g} m/s"),
            )
    if msg.header.frame_id not in ("", "world"):
        return t, v.x, v.z, f"header.frame_id must be 'world' or empty, got {msg.header.frame_id!r}"
    return t, float(v.x), float(v.z), None


class Pushes:
    """The pushes of /sim/push (module docstring): ``on_push`` (an executor thread) hands a
    message to the stepping thread and notifies ``control.cv``; the stepping thread checks
    them (:meth:`due`), applies them to its hopper or refuses them.  Each verdict goes to
    ``diagnose(name, level, message, values, t)``; ``now()`` is the sim time the sim is at
    (s) when it takes a push (a stamp before it is refused).  Pending pushes wait across
    resets."""

    def __init__(self, control, diagnose: Callable[..., None]):
        self._control = control
        self._diagnose = diagnose
        self._inbox: deque = deque()
        self.pending: list = []  # accepted, not yet applied: (time s or None, dvx, dvz)

    def on_push(self, msg) -> None:
        """A /sim/push message (executor thread)."""
        with self._control.cv:
            self._inbox.append(msg)
            self._control.cv.notify_all()

    def due(self, t_next: float, now: Callable[[], float]) -> bool:
        """True if a push acts before the stream item at t_next (s)."""
        if self._inbox:
            self._intake(now())
        return bool(self.pending) and (self.pending[0][0] is None or self.pending[0][0] < t_next)

    def drop(self, why: str, now: Callable[[], float]) -> None:
        """Refuse every push not applied yet (the sim halts)."""
        self._intake(now())
        for t, dvx, dvz in self.pending:
            self._refuse(why, {"stamp": 0.0 if t is None else t, "dvx": dvx, "dvz": dvz}, now())
        self.pending.clear()

    def apply(
        self, hopper: Hopper, t_next: float, now: Callable[[], float], angle: float | None = None
    ) -> bool:
        """Apply to ``hopper`` the pushes due before t_next (``angle``: the leg angle in
        effect of a descent not decided yet, rad).  True if one was applied."""
        applied = False
        while self.due(t_next, now):
            t_req, dvx, dvz = self.pending.pop(0)
            t = now() if t_req is None else t_req
            values = {"stamp": 0.0 if t_req is None else t_req, "dvx": dvx, "dvz": dvz}
            try:
                p = hopper.push(dvx, dvz, t, angle=angle)
            except (ValueError, RuntimeError) as exc:
                self._refuse(f"not applied: {exc}", values, t)
                continue
            applied = True
            self._report(hopper, p, values)
        return applied

    def _intake(self, now: float) -> None:
        """Check what arrived: refused ones reported, accepted ones pending, in time order."""
        with self._control.cv:
            inbox = list(self._inbox)
            self._inbox.clear()
        for msg in inbox:
            t, dvx, dvz, reason = check_push(msg)
            values = {"stamp": t, "dvx": msg.vector.x, "dvz": msg.vector.z}
            if reason is None and t != 0.0 and t < now:
                reason = f"the stamp t={t:.9g} s is in the past: the sim is at t={now:.9g} s"
            if reason:
                self._refuse(reason, values, now)
                continue
            self.pending.append((None if t == 0.0 else t, dvx, dvz))
        self.pending.sort(key=lambda p: -math.inf if p[0] is None else p[0])

    def _refuse(self, reason: str, values: dict, t: float) -> None:
        self._diagnose(
            "sim: push",
            DiagnosticStatus.WARN,
            f"push refused: {reason}",
            {**values, "reason": reason},
            t,
        )

    def _report(self, hopper: Hopper, p, values: dict) -> None:
        robot = hopper.robot
        vx2, vz2 = p.vx + p.dvx, p.vz + p.dvz
        energy = robot.mass * (robot.gravity * p.z + 0.5 * (p.vx**2 + p.vz**2))
        values.update(
            time=p.time,
            where=p.where,
            stride=p.stride,
            x=p.x,
            z=p.z,
            vx_before=p.vx,
            vz_before=p.vz,
            vx_after=vx2,
            vz_after=vz2,
            energy_before_J=energy,
            energy_change_J=p.energy_change,
        )
        where = "in flight" if p.where == "flight" else p.where
        self._diagnose(
            "sim: push",
            DiagnosticStatus.OK,
            f"push applied {where} at t={p.time:.6f} s: dvx={p.dvx:.6g} m/s, "
            f"dvz={p.dvz:.6g} m/s, energy {p.energy_change:+.6g} J",
            values,
            p.time,
        )
