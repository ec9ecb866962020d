"""The sim's world: terrain, pushes and noise, all off by default (the default run is the
paper's: flat rigid ground, no push, exact state and actuation).

Parameters (like the robot's, they take effect at /sim/reset; see nodes.sim_params):

* ``terrain`` (string): ``''`` flat ground at z = 0; ``random:AMPLITUDE,BLOCK_LENGTH,SEED``
  with optional ``,LENGTH[,START]`` (m, m, integer, m, m; LENGTH default 200 m, START
  default 0): blocks of BLOCK_LENGTH from x = START over LENGTH, each at a height drawn
  uniformly from [-AMPLITUDE, AMPLITUDE] (model.terrain.Terrain.random_blocks: numpy's
  default generator seeded with SEED), flat (0) before and after; anything else is the
  path of a YAML file ``steps: [[x, height], ...]`` (m: the ground is at ``height`` from
  ``x`` on, 0 before the first step).  x is measured from the start apex (x = 0 of frame
  world at every reset); heights are above the world datum, the flat ground's z = 0.
  Every number is bounded by what the robot can meet, in its leg lengths l0
  (model.terrain: heights within +-5 l0, step x within +-1e4 l0, pieces at least
  0.01 l0, at most 20000 steps, SEED in [0, 2^32 - 1]), and the start apex must be above
  the ground under it; anything else is refused when set (the reason names the value
  and the bound) and at the reset that would take it.
* ``apex_noise_speed`` (m/s), ``apex_noise_height`` (m), ``angle_noise`` (rad): standard
  deviations of Gaussian noise; ``noise_seed`` (integer).  At every apex the sim draws
  three standard normals (n_speed, n_height, n_angle) from numpy's default generator
  seeded with noise_seed at start and at each /sim/reset (an on_fault reset goes on with
  the sequence), and always three, so that a seed gives the same draws whichever
  deviations are set.  The apex on /slip/apex gets vx + apex_noise_speed*n_speed and
  z + apex_noise_height*n_height (x and the stamp stay true); the stride from that apex
  touches down at the angle the sim applies (the command, or the fallback) plus
  angle_noise*n_angle.

Which topic carries what.  /slip/apex is the apex as measured: what the planner (any
controller) is given, noisy when apex noise is set, so a controller meets the noise
without a change.  The true state is on /slip/state (always), on /slip/apex_true (the true
apex, published just before each /slip/apex, only while apex noise is set: the default
run publishes nothing new) and in the "sim: stride" report (apex values).  The touchdown
on /slip/touchdown is the one that happened: its angle is the applied angle with its
noise; "sim: command" reports the commanded (or fallback) angle as applied_angle and,
with angle noise, angle_noise and the actuated angle.  A bag then holds both.

/slip/terrain (nav_msgs/Path, reliable, transient-local): the ground profile at start
and after every reset once a terrain is set (a run on flat ground that never had one
publishes none: no message means flat ground at z = 0), stamped with the sim time of the
start apex, frame world: poses at (x, 0, z), orientation identity, each step as two
poses at its x (the height before it, then after it), from 20 leg lengths before the
first step (or x = 0) to 20 after the last (beyond them the ground keeps the end
heights).  Flat ground (a reset back to terrain ''): two poses at z = 0.
``nodes.terrain_msg`` makes it and turns it back into a Terrain.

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

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..model.hopper import Event, StrideTimeline
from ..model.terrain import BOUNDS, MAX_SEED, Terrain
from .terrain_msg import terrain_message

__all__ = ["parse_terrain", "check_start_apex", "ApexNoise", "check_push",
           "World", "MAX_PUSH", "RANDOM_LENGTH", "TERRAIN_SYNTAX"]

#: the largest |dvx|, |dvz| (m/s) a /sim/push may give
MAX_PUSH = 10.0
#: m, the default LENGTH of a random terrain
RANDOM_LENGTH = 200.0
TERRAIN_SYNTAX = ("'' (flat), a YAML file path (steps: [[x, height], ...], m), or "
                  "random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] (m, m, integer, m, m); "
                  f"bounds in leg lengths l0: {BOUNDS}")


def parse_terrain(spec: str, leg_length: float) -> Terrain | None:
    """The terrain of a ``terrain`` parameter (module docstring; m) for a robot of rest
    length ``leg_length`` (m): None for '' (flat ground, the paper's); ValueError with the
    value and the reason otherwise, also for a number beyond the bounds (model.terrain:
    BOUNDS, in leg lengths l0)."""
    if not isinstance(spec, str):
        raise ValueError(f"terrain must be a string: {TERRAIN_SYNTAX}; got {spec!r}")
    text = spec.strip()
    if not text:
        return None
    if not text.startswith("random:"):
        terrain = Terrain.from_yaml(text)
        try:
            return terrain.check_bounds(leg_length, " m")
        except ValueError as exc:
            raise ValueError(f"terrain file {text}: {_reason(exc, leg_length)}") from None
    parts = [p.strip() for p in text[len("random:"):].split(",")]
    if not 3 <= len(parts) <= 5:
        raise ValueError(f"terrain {spec!r}: expected random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] "
                         f"(m, m, integer, m, m), got {len(parts)} values")
    names = ("AMPLITUDE", "BLOCK_LENGTH", "SEED", "LENGTH", "START")
    values = []
    for name, part in zip(names, parts):
        try:
            if name == "SEED":
                if not (part.isdigit() and len(part) <= 10 and int(part) <= MAX_SEED):
                    raise ValueError
                values.append(int(part))
            else:
                values.append(float(part))
        except ValueError:
            kind = f"an integer in [0, {MAX_SEED}]" if name == "SEED" else "a number (m)"
            raise ValueError(f"terrain {spec!r}: {name} must be {kind}, "
                             f"got {part[:40]!r}") from None
    amplitude, block, seed, *rest = values
    length = rest[0] if rest else RANDOM_LENGTH
    start = rest[1] if len(rest) > 1 else 0.0
    try:
        return Terrain.random_blocks(amplitude, block, length, seed, start,
                                     leg_length=leg_length, unit=" m")
    except ValueError as exc:
        raise ValueError(f"terrain {spec!r}: {_reason(exc, leg_length)}") from None


def _reason(exc: ValueError, leg_length: float) -> str:
    """A model.terrain error without its 'terrain' prefix, with the leg length its bound
    is relative to."""
    text = str(exc)
    for prefix in ("terrain: ", "terrain "):
        text = text.removeprefix(prefix)
    return text + (f" (leg_length l0 = {leg_length:g} m)" if " l0" in text else "")


def check_start_apex(terrain: Terrain | None, height: float) -> str | None:
    """Why a start apex at ``height`` (m) above the datum cannot start over ``terrain``
    (m): the ground under it (x = 0) is at or above it; None if it can."""
    ground = 0.0 if terrain is None else float(terrain.height(0.0))
    if height > ground:
        return None
    return (f"the start apex height {height:.6g} m is inside the ground: the terrain is at "
            f"{ground:.6g} m under it (x = 0); the start apex must be above the ground")


class ApexNoise:
    """Gaussian noise of the apex and touchdown angle (module docstring): ``draw()`` the
    three standard normals of the next apex, scaled: (speed m/s, height m, angle rad)."""

    def __init__(self, seed: int, speed: float, height: float, angle: float):
        self.seed, self.speed, self.height, self.angle = int(seed), float(speed), float(height), float(angle)
        self._rng = np.random.default_rng(self.seed)

    @property
    def on_apex(self) -> bool:
        return self.speed > 0 or self.height > 0

    @property
    def on_angle(self) -> bool:
        return self.angle > 0

    def draw(self) -> tuple[float, float, float]:
        n = self._rng.standard_normal(3)
        return self.speed * float(n[0]), self.height * float(n[1]), self.angle * float(n[2])


def check_push(msg: Vector3Stamped) -> tuple[float, float, float, str | None]:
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
            return t, v.x, v.z, f"{name} = {value:.6g} m/s is beyond the bound |{name}| <= {MAX_PUSH:g} m/s"
    if msg.header.frame_id not in ("", "world"):
        return t, v.x, v.z, f"header.frame_id must be 'world' or empty, got {msg.header.frame_id!r}"
    return t, float(v.x), float(v.z), None


class World:
    """The world half of :class:`slip_ros.nodes.sim.SlipSim` (a mixin): the terrain topic,
    the noise of the apex and of the applied angle, and the pushes.

    The node provides ``_cv``, ``_hopper``, ``_stream``, ``_last_clock``, ``_p(name)``,
    ``_diagnose(...)`` and ``_msg_class``; :meth:`_init_world` sets up the rest."""

    def _init_world(self, msg_class) -> None:
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._terrain_pub = self.create_publisher(msg_class("/slip/terrain"), "slip/terrain", latched)
        self._terrain_published = False          # once a terrain was set, every reset publishes
        self._push_inbox: deque = deque()
        self._pushes: list = []                  # accepted, not yet applied: (time or None, dvx, dvz)
        self._noise: ApexNoise | None = None
        self._angle_offset = 0.0                 # angle noise of the stride from the last apex, rad
        self._held: float | None = None          # the last applied (commanded or fallback) angle
        self._push_sub = self.create_subscription(
            Vector3Stamped, "sim/push", self._on_push,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    # -- parameters -> the world of a run -------------------------------------------------
    def _world_terrain(self) -> Terrain | None:
        return parse_terrain(self._p("terrain"), float(self._p("leg_length")))

    def _new_noise(self) -> None:
        """The noise of the parameters, its sequence from noise_seed (start, /sim/reset)."""
        self._noise = ApexNoise(self._p("noise_seed"), self._p("apex_noise_speed"),
                                self._p("apex_noise_height"), self._p("angle_noise"))

    def _renew_noise_deviations(self) -> None:
        """An on_fault reset: the deviations re-read, the sequence goes on."""
        if self._noise is None:
            self._new_noise()
            return
        n = self._noise
        n.speed, n.height, n.angle = (float(self._p(k)) for k in
                                      ("apex_noise_speed", "apex_noise_height", "angle_noise"))

    def _publish_terrain(self) -> None:
        """/slip/terrain at start and reset: while a terrain is set, or after one was."""
        hop = self._hopper
        if hop.terrain is None and not self._terrain_published:
            return
        self._terrain_pub.publish(terrain_message(hop.terrain, hop.robot.leg_length, hop.time))
        self._terrain_published = True

    # -- noise ----------------------------------------------------------------------------
    def _publish_apex_event(self, apex: Event) -> None:
        """The apex on /slip/apex (measured) and, with apex noise, /slip/apex_true; draws
        the angle noise of the stride from it."""
        noise = self._noise
        if noise is None or not (noise.on_apex or noise.on_angle):
            self._angle_offset = 0.0
            self._stream.event(apex, orientation=False)
            return
        dv, dz, da = noise.draw()
        self._angle_offset = da
        if noise.on_apex:
            self._stream.event(apex, orientation=False, topic="/slip/apex_true")
            apex = Event(apex.kind, apex.stride, apex.time, apex.x, apex.z + dz, apex.vx + dv,
                         apex.vz, apex.leg_angle)
        self._stream.event(apex, orientation=False)

    @property
    def _angle_noisy(self) -> bool:
        return self._noise is not None and self._noise.on_angle

    def _actuate(self, angle: float) -> float:
        """The angle the leg takes for an applied angle (rad): with its noise."""
        return angle + self._angle_offset if self._angle_noisy else angle

    def _preview(self, angle: float, thrust: float = 0.0) -> StrideTimeline:
        return self._hopper.preview(self._actuate(angle), thrust, actuated=self._angle_noisy)

    def _descent(self, angle: float):
        return self._hopper.descent(self._actuate(angle), actuated=self._angle_noisy)

    def _fallback_angle(self, rule: str) -> float:
        """The fallback's angle; 'hold' holds the last applied angle (without its noise)."""
        if rule == "hold" and self._held is not None:
            return self._held
        return self._hopper.fallback_angle(rule)

    def _noise_values(self, values: dict, angle: float) -> dict:
        """A command report's values, with the angle noise when it is set."""
        if self._angle_noisy:
            values.update(angle_noise=self._angle_offset, actuated_angle=self._actuate(angle))
        return values

    # -- pushes ---------------------------------------------------------------------------
    def _on_push(self, msg) -> None:
        with self._cv:
            self._push_inbox.append(msg)
            self._cv.notify_all()

    def _now(self) -> float:
        t = self._last_clock
        return t if math.isfinite(t) else self._hopper.time

    def _refuse_push(self, reason: str, values: dict, t: float) -> None:
        self._diagnose("sim: push", DiagnosticStatus.WARN, f"push refused: {reason}",
                       {**values, "reason": reason}, t)

    def _intake_pushes(self) -> None:
        """Validate what arrived on /sim/push (stepping thread): refused ones reported,
        accepted ones pending."""
        with self._cv:
            inbox = list(self._push_inbox)
            self._push_inbox.clear()
        now = self._now()
        for msg in inbox:
            t, dvx, dvz, reason = check_push(msg)
            values = {"stamp": t, "dvx": msg.vector.x, "dvz": msg.vector.z}
            if reason is None and t != 0.0 and t < now:
                reason = f"the stamp t={t:.9g} s is in the past: the sim is at t={now:.9g} s"
            if reason:
                self._refuse_push(reason, values, now)
                continue
            self._pushes.append((None if t == 0.0 else t, dvx, dvz))
        self._pushes.sort(key=lambda p: -math.inf if p[0] is None else p[0])

    def _push_due(self, t_next: float) -> bool:
        """True if a push acts before the stream item at t_next."""
        if self._push_inbox:
            self._intake_pushes()
        return bool(self._pushes) and (self._pushes[0][0] is None or self._pushes[0][0] < t_next)

    def _drop_pushes(self, why: str) -> None:
        """Refuse every push not applied yet (the sim halts)."""
        self._intake_pushes()
        for t, dvx, dvz in self._pushes:
            self._refuse_push(why, {"stamp": 0.0 if t is None else t, "dvx": dvx, "dvz": dvz}, self._now())
        self._pushes.clear()

    def _apply_pushes(self, t_next: float, angle: float | None = None) -> bool:
        """Apply the pushes due before t_next (``angle``: the leg angle in effect of a
        descent not decided yet).  True if one was applied."""
        applied = False
        while self._push_due(t_next):
            t_req, dvx, dvz = self._pushes.pop(0)
            t = self._now() if t_req is None else t_req
            values = {"stamp": 0.0 if t_req is None else t_req, "dvx": dvx, "dvz": dvz}
            try:
                p = self._hopper.push(dvx, dvz, t, angle=angle)
            except (ValueError, RuntimeError) as exc:
                self._refuse_push(f"not applied: {exc}", values, t)
                continue
            applied = True
            self._report_push(p, values)
        return applied

    def _report_push(self, p, values: dict) -> None:
        m = self._hopper.robot.mass
        vx2, vz2 = p.vx + p.dvx, p.vz + p.dvz
        values.update(time=p.time, where=p.where, stride=p.stride, x=p.x, z=p.z, vx_before=p.vx,
                      vz_before=p.vz, vx_after=vx2, vz_after=vz2,
                      energy_before_J=m * (self._hopper.robot.gravity * p.z + 0.5 * (p.vx ** 2 + p.vz ** 2)),
                      energy_change_J=p.energy_change)
        self._diagnose("sim: push", DiagnosticStatus.OK,
                       f"push applied {'in flight' if p.where == 'flight' else p.where} at t={p.time:.6f} s: "
                       f"dvx={p.dvx:.6g} m/s, dvz={p.dvz:.6g} m/s, energy {p.energy_change:+.6g} J",
                       values, p.time)
