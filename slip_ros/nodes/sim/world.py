"""The sim's world: terrain, noise and pushes, all off by default (the default run is the
paper's: flat rigid ground, no push, exact state and actuation).

Parameters (like the robot's, they take effect at /sim/reset; see nodes.sim.params):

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
  angle_noise*n_angle (a /slip/leg_trajectory's leg: its angle plus that all flight).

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
nodes.terrain_msg makes it and turns it back into a Terrain.

Pushes (/sim/push) are described in nodes.sim.pushes.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...model.flight import ScheduleSI
from ...model.hopper import Descent, Event, Hopper, StrideTimeline
from ...model.terrain import BOUNDS, MAX_SEED, Terrain
from ..terrain_msg import terrain_message

__all__ = [
    "parse_terrain",
    "check_start_apex",
    "ApexNoise",
    "World",
    "RANDOM_LENGTH",
    "TERRAIN_SYNTAX",
]

#: m, the default LENGTH of a random terrain
RANDOM_LENGTH = 200.0
TERRAIN_SYNTAX = (
    "'' (flat), a YAML file path (steps: [[x, height], ...], m), or "
    "random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] (m, m, integer, m, m); "
    f"bounds in leg lengths l0: {BOUNDS}"
)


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
    parts = [p.strip() for p in text[len("random:") :].split(",")]
    if not 3 <= len(parts) <= 5:
        raise ValueError(
            f"terrain {spec!r}: expected "
            "random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] "
            f"(m, m, integer, m, m), got {len(parts)} values"
        )
    names = ("AMPLITUDE", "BLOCK_LENGTH", "SEED", "LENGTH", "START")
    values = []
    for name, part in zip(names, parts, strict=False):  # parts: 3 to 5
        try:
            if name == "SEED":
                if not (part.isdigit() and len(part) <= 10 and int(part) <= MAX_SEED):
                    raise ValueError
                values.append(int(part))
            else:
                values.append(float(part))
        except ValueError:
            kind = f"an integer in [0, {MAX_SEED}]" if name == "SEED" else "a number (m)"
            raise ValueError(
                f"terrain {spec!r}: {name} must be {kind}, got {part[:40]!r}"
            ) from None
    amplitude, block, seed, *rest = values
    length = rest[0] if rest else RANDOM_LENGTH
    start = rest[1] if len(rest) > 1 else 0.0
    try:
        return Terrain.random_blocks(
            amplitude, block, length, seed, start, leg_length=leg_length, unit=" m"
        )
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
    return (
        f"the start apex height {height:.6g} m is inside the ground: the terrain is at "
        f"{ground:.6g} m under it (x = 0); the start apex must be above the ground"
    )


class ApexNoise:
    """Gaussian noise of the apex and touchdown angle (module docstring): ``draw()`` the
    three standard normals of the next apex, scaled: (speed m/s, height m, angle rad)."""

    def __init__(self, seed: int, speed: float, height: float, angle: float):
        self.seed, self.speed = int(seed), float(speed)
        self.height, self.angle = float(height), float(angle)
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


class World:
    """The world of the sim's runs: the /slip/terrain messages and the noise of the apex
    and of the applied angle (module docstring).  ``publish_terrain`` publishes a
    /slip/terrain message (nav_msgs/Path).

    The noise sequence starts at :meth:`new_noise` (start, /sim/reset) and goes on across
    :meth:`renew_deviations` (an on_fault reset); :meth:`measure` draws the next apex's.
    """

    def __init__(self, publish_terrain: Callable[[object], None]):
        self._publish_terrain = publish_terrain
        self._terrain_published = False  # once a terrain was set, every reset publishes
        self.noise: ApexNoise | None = None
        self.angle_offset = 0.0  # angle noise of the stride from the last apex, rad

    # -- the world of a run: at start and at /sim/reset -----------------------------------
    def new_noise(self, seed: int, speed: float, height: float, angle: float) -> None:
        """The noise of a run, its sequence from ``seed`` (start, /sim/reset)."""
        self.noise = ApexNoise(seed, speed, height, angle)

    def renew_deviations(self, seed: int, speed: float, height: float, angle: float) -> None:
        """An on_fault reset: the deviations re-read, the sequence goes on (``seed`` is
        used only if there is no sequence yet)."""
        if self.noise is None:
            self.new_noise(seed, speed, height, angle)
            return
        self.noise.speed, self.noise.height, self.noise.angle = (
            float(speed),
            float(height),
            float(angle),
        )

    def publish_terrain(self, hopper: Hopper) -> bool:
        """/slip/terrain of the hopper's ground, stamped at its time, while a terrain is set
        or after one was (start, reset).  True if published."""
        if hopper.terrain is None and not self._terrain_published:
            return False
        self._publish_terrain(terrain_message(hopper.terrain, hopper.robot.leg_length, hopper.time))
        self._terrain_published = True
        return True

    # -- noise ----------------------------------------------------------------------------
    def measure(self, apex: Event) -> tuple[Event | None, Event]:
        """(the true apex for /slip/apex_true or None without apex noise, the apex as
        measured for /slip/apex); draws the angle noise of the stride from it."""
        noise = self.noise
        if noise is None or not (noise.on_apex or noise.on_angle):
            self.angle_offset = 0.0
            return None, apex
        dv, dz, da = noise.draw()
        self.angle_offset = da
        if not noise.on_apex:
            return None, apex
        measured = Event(
            apex.kind,
            apex.stride,
            apex.time,
            apex.x,
            apex.z + dz,
            apex.vx + dv,
            apex.vz,
            apex.leg_angle,
        )
        return apex, measured

    @property
    def angle_noisy(self) -> bool:
        return self.noise is not None and self.noise.on_angle

    def actuate(self, angle: float) -> float:
        """The angle the leg takes for an applied angle (rad): with its noise."""
        return angle + self.angle_offset if self.angle_noisy else angle

    def preview(self, hopper: Hopper, angle: float, thrust: float = 0.0) -> StrideTimeline:
        """The hopper's stride from its apex at the applied ``angle`` (rad) and ``thrust``."""
        return hopper.preview(self.actuate(angle), thrust, actuated=self.angle_noisy)

    def descent(self, hopper: Hopper, angle: float) -> Descent:
        """The hopper's descent from its apex with the leg at the applied ``angle`` (rad)."""
        return hopper.descent(self.actuate(angle), actuated=self.angle_noisy)

    @property
    def schedule_offset(self) -> float:
        """The angle noise a scheduled leg takes all flight (rad; 0 without angle noise)."""
        return self.angle_offset if self.angle_noisy else 0.0

    def preview_schedule(self, hopper: Hopper, schedule: ScheduleSI) -> StrideTimeline:
        """The hopper's stride from its apex with the leg on ``schedule`` (with its noise)."""
        return hopper.preview_schedule(schedule, self.schedule_offset)

    def schedule_descent(self, hopper: Hopper, schedule: ScheduleSI) -> Descent:
        """The hopper's descent from its apex with the leg on ``schedule`` (with its noise)."""
        return hopper.schedule_descent(schedule, self.schedule_offset)

    def noise_values(self, values: dict, angle: float) -> dict:
        """A command report's values, with the angle noise when it is set."""
        if self.angle_noisy:
            values.update(angle_noise=self.angle_offset, actuated_angle=self.actuate(angle))
        return values
