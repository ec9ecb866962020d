"""What the robustness study runs and what it reports: its settings, sweeps and fault
codes (:class:`StudySettings`) and one configuration's result (:class:`Row`).

Units: SI at the interface (m/s, m; amplitudes and block length in l0, noise in levels of
NOISE_UNIT); the policies' constants are planning.policies' (non-dimensional).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ...model.outcome import Outcome
from ...model.robot import PAPER_ROBOT, Robot
from ...planning.policies import (
    DEADBEAT_HEIGHT,
    DEADBEAT_SPEED,
    RAIBERT_GAIN,
    RETRACTION_APEX,
    RETRACTION_GAIN,
    RETRACTION_RATE,
)
from ...planning.policies import FAULT_LABELS as POLICY_FAULTS

__all__ = [
    "StudySettings",
    "Row",
    "VARIANTS",
    "DEFAULT_AMPLITUDES",
    "DEFAULT_PUSHES",
    "DEFAULT_NOISE",
    "DEFAULT_BLOCK_LENGTH",
    "NOISE_UNIT",
    "PUSH_RATE",
    "TERRAINS",
    "LEVELS_AHEAD",
    "FAULT_STEP_FACE",
    "FAULT_LABELS",
    "disturbance",
]

#: (policy, terrain known): the policies without a height input have only the blind form
VARIANTS = (
    ("fixed", False),
    ("mirror", False),
    ("raibert", False),
    ("table", True),
    ("table", False),
    ("table_thrust", True),
    ("table_thrust", False),
    ("retraction", False),
    ("deadbeat", False),
)
DEFAULT_AMPLITUDES = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4)
DEFAULT_PUSHES = (0.1, 0.2, 0.3, 0.5)  # m/s
DEFAULT_NOISE = (0.5, 1.0, 2.0, 4.0)  # levels of NOISE_UNIT
DEFAULT_BLOCK_LENGTH = 0.5  # l0
#: standard deviations at noise level 1: apex speed (m/s), apex height (m), touchdown angle (rad)
NOISE_UNIT = (0.02, 0.002, math.radians(0.5))
#: probability of a push per stride
PUSH_RATE = 0.1
#: terrain kinds: random blocks along x (step faces in the foot's way), or a new random level
#: per stride (no faces: the ground changes between strides, as in Wu & Geyer 2013)
TERRAINS = ("blocks", "levels")
#: levels terrain, table_thrust known: target apex above the highest of this many next levels
LEVELS_AHEAD = 3
#: fault codes beyond the stride outcomes
FAULT_STEP_FACE = 102  # a stumble: the descending foot meets a step's face
FAULT_LABELS = {**{int(o): o.label for o in Outcome}, **POLICY_FAULTS, FAULT_STEP_FACE: "step_face"}


@dataclass(frozen=True)
class StudySettings:
    """What the study runs (SI at the interface: m/s, m; amplitudes and block length in l0)."""

    robot: Robot = PAPER_ROBOT
    speed: float = 1.0  # start apex and v_ref, m/s
    height: float = 0.35  # start apex and y_ref, m
    runs: int = 200
    strides: int = 1000
    amplitudes: tuple = DEFAULT_AMPLITUDES  # fractions of l0
    pushes: tuple = DEFAULT_PUSHES  # m/s
    noise: tuple = DEFAULT_NOISE  # levels of NOISE_UNIT
    block_length: float = DEFAULT_BLOCK_LENGTH
    terrain: str = "blocks"  # "blocks" or "levels" (TERRAINS)
    seed: int = 0
    raibert_gain: float = RAIBERT_GAIN
    retraction_rate: float = RETRACTION_RATE  # rad per sqrt(l0/g)
    #: leg angle at the apex (rad); None: the one whose flat-ground touchdown from the start
    #: apex is its fixed-point angle gamma* (gamma* + omega t_fall)
    retraction_apex: float | None = RETRACTION_APEX
    #: speed feedback on the apex angle, rad per sqrt(g l0) (0: pure retraction)
    retraction_gain: float = RETRACTION_GAIN
    #: the deadbeat policy's nominal apex: speed (sqrt(g l0)) and height (l0); its runs
    #: start there
    deadbeat_speed: float = DEADBEAT_SPEED
    deadbeat_height: float = DEADBEAT_HEIGHT
    variants: tuple = VARIANTS

    def configs(self) -> list:
        """(sweep, policy, terrain_known, amplitude, push, noise) of every configuration: the
        terrain sweep for every variant; the push and noise sweeps (flat ground, where known
        and blind coincide) for the known form of the table policies and the others."""
        out = []
        for a in self.amplitudes:
            out += [("terrain", p, k, float(a), 0.0, 0.0) for p, k in self.variants]
        flat = [
            (p, k)
            for p, k in self.variants
            if k or p not in ("table", "table_thrust") or (p, True) not in self.variants
        ]
        for s in self.pushes:
            out += [("push", p, k, 0.0, float(s), 0.0) for p, k in flat]
        for n in self.noise:
            out += [("noise", p, k, 0.0, 0.0, float(n)) for p, k in flat]
        return out


@dataclass
class Row:
    """One configuration's result (SI; amplitude a fraction of l0)."""

    sweep: str
    policy: str
    terrain_known: bool
    amplitude: float
    push: float  # m/s
    noise: float  # level of NOISE_UNIT
    runs: int
    strides: int
    survival: float  # fraction of runs with no fault in all strides
    median_strides: float  # strides completed before the first fault (strides if none)
    speed_error: float  # m/s RMS of apex speed - v_ref over the surviving strides
    energy_drift: float  # J, RMS over runs of the apex energy change (z = 0) to the end
    faults: dict = field(default_factory=dict)  # first-fault label -> runs
    strides_done: int = 0  # strides simulated over all runs (the faulting ones included)

    def json_row(self) -> dict:
        return {
            "policy": self.policy,
            "terrain_known": self.terrain_known,
            "amplitude": self.amplitude,
            "survival": self.survival,
            "median_strides": self.median_strides,
            "speed_error": _finite(self.speed_error),
            "sweep": self.sweep,
            "push": self.push,
            "noise": self.noise,
            "energy_drift": _finite(self.energy_drift),
            "runs": self.runs,
            "strides": self.strides,
            "faults": self.faults,
            "strides_done": self.strides_done,
        }


def _finite(x):
    return float(x) if math.isfinite(x) else None


def disturbance(row: Row) -> float:
    """The size of the row's swept disturbance (amplitude l0, push m/s or noise level)."""
    return {"terrain": row.amplitude, "push": row.push, "noise": row.noise}[row.sweep]
