"""What the simulator publishes while a stride plays: its schedule and its messages.

``schedule`` lists the instants of (t_from, t_to] of a ``StrideTimeline`` (or
``Descent``) at which the sim publishes: state ticks at ``state_rate``, marker ticks at
``marker_rate`` (Hz of sim time, on the multiples of 1/rate) and the touchdown and
liftoff events, with the body and leg sampled at the ticks.  ``StreamPublisher`` turns
them into messages (the mapping: docs/ros-interface.md) and publishes
them.  It fills the same message objects each time: rclpy serializes a message during
``publish``, so an object is free again when the call returns, and one set of objects
serves the one thread that publishes the stream.

Markers (frame ``world``, namespace ``slip``): body sphere (id 0), leg line (1), foot
sphere (2, red in stance), ground under the body (3: a flat strip, or over a terrain
its profile, a LINE_STRIP 40 leg lengths wide centred on the body) and the trail: one line
segment per marker tick, from the body's previous marker position to the current one,
ids ``TRAIL_ID0 + k mod TRAIL_SEGMENTS``, so a viewer keeps the last TRAIL_SEGMENTS
segments (10 s at 30 Hz) while every array stays the same size.  The first array after
``reset_markers()`` starts with a DELETEALL.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np
from geometry_msgs.msg import Point, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from ...model.hopper import STANCE, Samples
from ...model.terrain import Terrain
from ..common import leg_quaternion
from ..terrain_msg import set_stamp, terrain_profile

__all__ = [
    "Stream",
    "schedule",
    "StreamPublisher",
    "STREAM_TOPICS",
    "OPTIONAL_TOPICS",
    "TRAIL_SEGMENTS",
    "TRAIL_ID0",
]

#: topics a StreamPublisher publishes on (its ``publishers`` mapping needs them all)
STREAM_TOPICS = (
    "/clock",
    "/slip/state",
    "/slip/leg",
    "/slip/ground_force",
    "/slip/markers",
    "/slip/apex",
    "/slip/touchdown",
    "/slip/liftoff",
)
#: topics it publishes on when the mapping has them (``event(..., topic=)``)
OPTIONAL_TOPICS = ("/slip/apex_true",)
#: half the width of the ground marker, leg lengths
GROUND_HALF_WIDTH = 20.0
TRAIL_SEGMENTS = 300
TRAIL_ID0 = 100
_EVENT, _STATE, _MARKER = 0, 1, 2  # order of items at the same instant


class Stream(NamedTuple):
    """The instants of a stride's stretch, in publishing order.

    items: (t s, kind, index into samples or the Event); samples: the body and leg at
    the tick times (None without ticks)."""

    items: list
    samples: Samples | None


def _ticks(
    rate: float, t_start: float, t_from: float, t_to: float, include_end: bool
) -> np.ndarray:
    if rate <= 0:
        return np.empty(0)
    k0 = math.floor(t_from * rate) + 1 if math.isfinite(t_from) else math.ceil(t_start * rate)
    t = np.arange(k0, math.floor(t_to * rate) + 1) / rate
    return t[(t > t_from) & (t >= t_start) & ((t <= t_to) if include_end else (t < t_to))]


def schedule(
    tl, t_from: float, t_to: float, include_end: bool, state_rate: float, marker_rate: float
) -> Stream:
    """State ticks, marker ticks and events of ``tl`` in (t_from, t_to] (or (t_from, t_to)
    without the end; t_from = -inf: from the timeline's start, or from its live_from, the
    push it restarts at).  A failed stride's stream ends with a state tick at the failure."""
    start = getattr(tl, "live_from", tl.t_start)
    state_t = _ticks(state_rate, start, t_from, t_to, include_end)
    marker_t = _ticks(marker_rate, start, t_from, t_to, include_end)
    if include_end and not tl.ok and t_to > t_from:
        state_t = np.append(state_t[state_t < t_to], t_to)  # the state at the failure
    events = [
        e
        for e in (tl.touchdown, tl.liftoff)
        if e is not None and t_from < e.time and (e.time <= t_to if include_end else e.time < t_to)
    ]
    all_t = np.union1d(state_t, marker_t)
    index = {t: i for i, t in enumerate(all_t.tolist())}
    items = (
        [(t, _STATE, index[t]) for t in state_t.tolist()]
        + [(t, _MARKER, index[t]) for t in marker_t.tolist()]
        + [(e.time, _EVENT, e) for e in events]
    )
    items.sort(key=lambda item: (item[0], item[1]))
    return Stream(items, tl.sample(all_t) if all_t.size else None)


class StreamPublisher:
    """Publishes a stride's stream with reused message objects (module docstring).

    publishers: topic -> rclpy Publisher for every topic of STREAM_TOPICS (and those of
    OPTIONAL_TOPICS it may publish on); leg_length: m, the scale of the markers; terrain:
    the ground (m; None: flat), drawn as the ground marker.  ``last_clock`` is the last
    /clock published (s; -inf before the first): /clock only moves forward.
    """

    def __init__(self, publishers: dict, leg_length: float, terrain: Terrain | None = None):
        missing = [t for t in STREAM_TOPICS if t not in publishers]
        if missing:
            raise KeyError(f"StreamPublisher needs publishers on {missing}")
        self._pub = {
            t: publishers[t].publish for t in STREAM_TOPICS + OPTIONAL_TOPICS if t in publishers
        }
        self.last_clock = -math.inf
        self._clock = Clock()
        self._odom = Odometry()
        self._odom.header.frame_id, self._odom.child_frame_id = "world", "body"
        self._event = Odometry()
        self._event.header.frame_id, self._event.child_frame_id = "world", "body"
        self._leg = JointState(name=["leg_angle", "leg_length"])
        self._force = WrenchStamped()
        self._force.header.frame_id = "world"
        self._markers = MarkerArray()
        r0 = leg_length
        self._body = self._marker(0, Marker.SPHERE, (0.1, 0.4, 0.9, 1.0), (0.25 * r0,) * 3)
        self._leg_line = self._marker(
            1, Marker.LINE_LIST, (0.2, 0.2, 0.2, 1.0), (0.03 * r0, 0.0, 0.0)
        )
        self._foot = self._marker(2, Marker.SPHERE, (0.5, 0.5, 0.5, 1.0), (0.08 * r0,) * 3)
        self._terrain = None if terrain is None or terrain.is_flat else terrain
        self._half_width = GROUND_HALF_WIDTH * r0
        if self._terrain is None:
            self._ground = self._marker(
                3,
                Marker.CUBE,
                (0.45, 0.6, 0.35, 1.0),
                (2 * GROUND_HALF_WIDTH * r0, 4.0 * r0, 0.02 * r0),
            )
            self._ground.pose.position.z = -0.01 * r0
        else:
            self._ground = self._marker(
                3, Marker.LINE_STRIP, (0.45, 0.6, 0.35, 1.0), (0.02 * r0, 0.0, 0.0)
            )
        self._segment = self._marker(
            TRAIL_ID0, Marker.LINE_LIST, (0.1, 0.4, 0.9, 0.5), (0.01 * r0, 0.0, 0.0)
        )
        self._clear = Marker(ns="slip", action=Marker.DELETEALL)
        self._clear.header.frame_id = "world"
        self.reset_markers()

    @staticmethod
    def _marker(mid: int, kind: int, rgba, scale) -> Marker:
        m = Marker(ns="slip", id=mid, type=kind, action=Marker.ADD)
        m.header.frame_id = "world"
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color.r, m.color.g, m.color.b, m.color.a = rgba
        return m

    def reset_markers(self) -> None:
        """A new run: the next marker array clears the old ones and starts a new trail."""
        self._trail_k = 0
        self._trail_last: tuple[float, float] | None = None
        self._cleared = False

    # -- publishing -----------------------------------------------------------------------
    def clock(self, t: float) -> None:
        """/clock = t s, unless the clock is already there or past it."""
        if t > self.last_clock:
            set_stamp(self._clock.clock, t)
            self._pub["/clock"](self._clock)
            self.last_clock = t

    def event(self, e, orientation: bool, topic: str | None = None) -> None:
        """An Event (model.hopper) on /slip/<kind> (or ``topic``); orientation: the leg
        frame as pose orientation (touchdown, liftoff), else identity (apex)."""
        m = self._event
        set_stamp(m.header.stamp, e.time)
        p, v, q = m.pose.pose.position, m.twist.twist.linear, m.pose.pose.orientation
        p.x, p.z, v.x, v.z = float(e.x), float(e.z), float(e.vx), float(e.vz)
        if orientation:
            leg = leg_quaternion(e.leg_angle)
            q.y, q.w = leg.y, leg.w
        else:
            q.y, q.w = 0.0, 1.0
        self._pub[topic or f"/slip/{e.kind}"](m)

    def emit(self, stream: Stream, before: Callable[[float], bool] | None = None) -> bool:
        """Publish the stream's items in order, each after /clock at its instant.
        ``before(t)``, if given, runs before each item; False stops (returns False)."""
        s = stream.samples
        if s is not None:
            cols = (
                s.t.tolist(),
                s.x.tolist(),
                s.z.tolist(),
                s.vx.tolist(),
                s.vz.tolist(),
                (s.phase == STANCE).tolist(),
                s.leg_angle.tolist(),
                s.leg_angle_rate.tolist(),
                s.leg_length.tolist(),
                s.leg_rate.tolist(),
                s.spring_force.tolist(),
                s.ground_force_x.tolist(),
                s.ground_force_z.tolist(),
            )
        for t, kind, what in stream.items:
            if before is not None and not before(t):
                return False
            self.clock(t)
            if kind == _STATE:
                self._state(t, *(c[what] for c in cols[1:]))
            elif kind == _MARKER:
                self._marker_array(t, *(c[what] for c in cols[1:3] + cols[5:7] + cols[8:9]))
            else:
                self.event(what, orientation=True)
        return True

    def _state(
        self, t, x, z, vx, vz, stance, gamma, gamma_rate, length, length_rate, spring, fx, fz
    ) -> None:
        m = self._odom
        set_stamp(m.header.stamp, t)
        p, v = m.pose.pose.position, m.twist.twist.linear
        p.x, p.z, v.x, v.z = x, z, vx, vz
        self._pub["/slip/state"](m)
        leg = self._leg
        leg.header.stamp = m.header.stamp
        leg.position = [gamma, length]
        leg.velocity = [gamma_rate, length_rate]
        leg.effort = [0.0, spring]
        self._pub["/slip/leg"](leg)
        if stance:
            w = self._force
            w.header.stamp = m.header.stamp
            w.wrench.force.x, w.wrench.force.z = fx, fz
            self._pub["/slip/ground_force"](w)

    def _marker_array(self, t, x, z, stance, gamma, length) -> None:
        foot_x, foot_z = x + length * math.sin(gamma), z - length * math.cos(gamma)
        body, foot = self._body, self._foot
        markers = [self._clear] if not self._cleared else []
        for m in (body, self._leg_line, foot, self._ground, self._segment, self._clear):
            set_stamp(m.header.stamp, t)
        body.pose.position.x, body.pose.position.z = x, z
        self._leg_line.points = [Point(x=x, z=z), Point(x=foot_x, z=foot_z)]
        foot.pose.position.x, foot.pose.position.z = foot_x, foot_z
        foot.color.r, foot.color.g, foot.color.b = (0.9, 0.2, 0.1) if stance else (0.5, 0.5, 0.5)
        if self._terrain is None:
            self._ground.pose.position.x = x
        else:
            half = self._half_width
            self._ground.points = [
                Point(x=px, z=pz) for px, pz in terrain_profile(self._terrain, x - half, x + half)
            ]
        markers += [body, self._leg_line, foot, self._ground]
        if self._trail_last is not None:
            seg = self._segment
            seg.id = TRAIL_ID0 + self._trail_k % TRAIL_SEGMENTS
            seg.points = [Point(x=self._trail_last[0], z=self._trail_last[1]), Point(x=x, z=z)]
            markers.append(seg)
            self._trail_k += 1
        self._trail_last = (x, z)
        self._markers.markers = markers
        self._pub["/slip/markers"](self._markers)
        self._cleared = True
