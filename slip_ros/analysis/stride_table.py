"""The per-stride table of a bag: its columns (unit, description) and the StrideTable that
holds them with the behaviour switches, the classified stretches and the pushes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..model.robot import Robot

__all__ = ["COLUMNS", "FLOAT_COLUMNS", "StrideTable", "UNKNOWN_BEHAVIOR"]

#: the behaviour of the strides before the bag's first /slip/behavior message
UNKNOWN_BEHAVIOR = "unknown"

#: column -> (unit, description), in table order
COLUMNS = {
    "stride": ("", "stride number in the bag (0 = first recorded apex; counts on over runs)"),
    "run": ("", "run of the sim the stride belongs to (0; +1 at each sim restart in the bag)"),
    "t_s": ("s", "sim time of the start apex"),
    "apex_topic": (
        "",
        "topic of the start apex: /slip/apex_true (the sim's true apex, while "
        "apex noise is set) where the bag has one at its stamp, else /slip/apex",
    ),
    "behavior": ("", "behaviour in force (from /slip/behavior)"),
    "x_m": ("m", "start apex position"),
    "speed_mps": ("m/s", "start apex horizontal speed"),
    "height_m": ("m", "start apex height"),
    "energy_J": (
        "J",
        "start apex energy m g z + m vx^2 / 2 (datum: the world's z = 0, the "
        "flat ground; over a terrain too)",
    ),
    "command_deg": (
        "deg",
        "touchdown angle of the command that applied (/slip/touchdown_angle "
        "or /slip/leg_command); without one, the first command of the window",
    ),
    "thrust": (
        "",
        "rest-length change at maximum compression, fraction of l0, of the command "
        "that applied (/slip/leg_command: leg_length / l0 - 1; 0 for "
        "/slip/touchdown_angle and for the fallback)",
    ),
    "command_topic": ("", "topic of the command that applied ('' = none: the fallback)"),
    "angle_source": ("", "how the sim chose the angle (command, fallback mirror/hold)"),
    "touchdown_deg": ("deg", "touchdown angle (/slip/touchdown)"),
    "touchdown_z_m": ("m", "body height at touchdown (/slip/touchdown)"),
    "ground_m": (
        "m",
        "height of the ground the foot lands on in the stride rebuilt (the run's "
        "/slip/terrain; 0 on flat ground); NaN: it meets a step's face",
    ),
    "liftoff_deg": ("deg", "liftoff angle (/slip/liftoff)"),
    "stance_time_s": ("s", "liftoff time - touchdown time"),
    "next_speed_mps": ("m/s", "end apex horizontal speed"),
    "next_height_m": ("m", "end apex height"),
    "energy_change_J": (
        "J",
        "end apex energy - start apex energy (the thrust's work + the "
        "pushes' energy; the ground height does not enter: the stance is "
        "conservative on any level)",
    ),
    "energy_change_model_J": (
        "J",
        "the thrust's work in the stride rebuilt (over its ground, "
        "with its pushes): k/2 [max(0, l0(1+u) - l_min)^2 - "
        "(l0 - l_min)^2]",
    ),
    "pushes": ("", "pushes the sim applied in the stride ('sim: push' reports)"),
    "push_energy_J": (
        "J",
        "their energy, m/2 (|v + dv|^2 - |v|^2) with v the rebuilt stride's velocity at each push",
    ),
    "friction_model": ("", "stride map's max |Fx|/Fz in stance (the CoF it needs)"),
    "friction_measured": ("", "max |Fx|/Fz over the recorded /slip/ground_force stance samples"),
    "outcome": ("", "ok, the sim's fault, incomplete, interrupted or unknown"),
    "area": (
        "",
        "Fig. 7 area of the stride: 1, 2, 3, on a border 2/3 or 1/2, 0 = failed; "
        "empty for a stride with thrust (the map is the conservative one)",
    ),
    "line": (
        "",
        "Fig. 7 line the stride lies on: first_order, zero_mean, point_reach; "
        "empty for a stride with thrust",
    ),
    "period": (
        "",
        "1: next apex = start apex; 2: apex after next = start apex (apexes in "
        "speed and height, so with thrust the energy must come back too)",
    ),
    "residual_speed_mps": (
        "m/s",
        "recorded - stride map next apex speed (the stride rebuilt "
        "over its ground, with its pushes)",
    ),
    "residual_height_m": ("m", "recorded - stride map next apex height"),
    "residual_x_m": ("m", "recorded - stride map apex-to-apex distance"),
    "planner_residual_speed_mps": ("m/s", "recorded - planner-predicted next apex speed"),
    "planner_residual_height_m": ("m", "recorded - planner-predicted next apex height"),
    "notes": ("", "fault messages, refused or late commands"),
}
#: the columns of floats (NaN where not defined)
FLOAT_COLUMNS = [
    c
    for c in COLUMNS
    if c
    not in (
        "stride",
        "run",
        "behavior",
        "angle_source",
        "apex_topic",
        "pushes",
        "command_topic",
        "outcome",
        "area",
        "line",
        "period",
        "notes",
    )
]


@dataclass
class StrideTable:
    """The per-stride table (``data``: column -> numpy array or list, COLUMNS order),
    the behaviour switches and the classified stretches, for the robot assumed."""

    robot: Robot
    data: dict
    switches: list = field(default_factory=list)  # dicts: stride, t, from, to
    stretches: list = field(default_factory=list)  # classify.Stretch
    model_next_speed: np.ndarray | None = None  # m/s, the stride map's next apex
    model_next_height: np.ndarray | None = None  # m
    #: strides whose applied command (the sim's report) is not among the recorded
    #: messages of their window: angle and thrust from the report
    commands_from_reports: int = 0
    #: the pushes the sim applied (dicts: stride, run, time_s, stamp_s, where, dvx_mps,
    #: dvz_mps, energy_J rebuilt, energy_reported_J the sim's) and those it refused
    #: (dicts: run, t_s, stamp, dvx, dvz, reason)
    pushes: list = field(default_factory=list)
    refused_pushes: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.data["stride"])

    @property
    def ok(self) -> np.ndarray:
        return np.array([o == "ok" for o in self.data["outcome"]], dtype=bool)

    def column(self, name: str) -> np.ndarray:
        return np.asarray(self.data[name])

    def rows(self) -> list[dict]:
        """One dict per stride (floats; NaN where not defined)."""
        return [{c: _py(self.data[c][i]) for c in COLUMNS} for i in range(len(self))]

    def behavior_counts(self) -> dict:
        out: dict[str, int] = {}
        for b in self.data["behavior"]:
            out[b] = out.get(b, 0) + 1
        return out

    @classmethod
    def concat(cls, tables: list) -> "StrideTable":
        """The tables of a bag's runs one after the other (strides renumbered over the
        bag; switches and stretches moved along)."""
        if len(tables) == 1:
            return tables[0]
        data, switches, parts, offset = {}, [], [], 0
        for c in COLUMNS:
            values = [t.data[c] for t in tables]
            data[c] = (
                np.concatenate(values)
                if all(isinstance(v, np.ndarray) for v in values)
                else [x for v in values for x in v]
            )
        pushes = []
        for t in tables:
            pushes += [dict(p, stride=p["stride"] + offset) for p in t.pushes]
            switches += [dict(s, stride=s["stride"] + offset) for s in t.switches]
            parts += [
                dataclasses.replace(p, first=p.first + offset, last=p.last + offset)
                for p in t.stretches
            ]
            offset += len(t)
        data["stride"] = np.arange(offset)
        return cls(
            robot=tables[0].robot,
            data=data,
            switches=switches,
            stretches=parts,
            model_next_speed=np.concatenate([t.model_next_speed for t in tables]),
            model_next_height=np.concatenate([t.model_next_height for t in tables]),
            commands_from_reports=sum(t.commands_from_reports for t in tables),
            pushes=pushes,
            refused_pushes=[p for t in tables for p in t.refused_pushes],
        )

    def max_residual(self) -> dict:
        """Largest |residual| of speed (m/s), height (m), x (m), over the ok strides; and
        the planner's, where predictions were recorded (None when there is nothing)."""
        out = {}
        for key in (
            "residual_speed_mps",
            "residual_height_m",
            "residual_x_m",
            "planner_residual_speed_mps",
            "planner_residual_height_m",
        ):
            a = np.abs(self.column(key).astype(float))
            a = a[np.isfinite(a)]
            out[key] = float(a.max()) if a.size else None
        return out


def _py(v):
    if isinstance(v, (np.floating, float)):
        return float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    return v
