"""The robot parameters the recorded motion implies, to check the robot assumed.

The bags carry no parameter record, but the motion pins most parameters down exactly:

    leg_length  (z - G) / cos(gamma) at every touchdown (the leg touches down at rest
                length), G the height of the ground the foot lands on in the stride
                rebuilt over the run's terrain (0 on flat ground; the table's ground_m)
    gravity     vz^2 / (2 (z_apex - z)) from each liftoff to the next apex (ballistic
                flight; not across a push the sim reports)
    stiffness   F / (l0 - l) over the /slip/leg samples while the leg shortens (linear
                spring; the rest length is l0 until the maximum compression, where a
                thrust changes it, so only the samples before it count: those whose next
                sample is shorter)
    mass        energy_J / (g z + v^2 / 2) of the sim's per-stride OK reports on /diagnostics
    cof         the ``cof`` value of those reports

Each estimate is the median over its samples, with the samples' spread (max - min),
pooled over the runs of a bag (a sim restarted during the recording).

The sim also publishes its robot on /slip/robot (JSON, latched: at start and after every
reset); :func:`recorded_robots` reads what the bag holds of it and
:func:`recorded_mismatches` compares it with the robot assumed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from ..model.robot import ROBOT_PARAMETERS, ROBOT_UNITS, Robot
from .events import BagEvents
from .world import applied_pushes

__all__ = [
    "Estimate",
    "implied_robot",
    "robot_mismatches",
    "recorded_robots",
    "recorded_mismatches",
]


@dataclass(frozen=True)
class Estimate:
    """A parameter estimate: value (median), samples, spread (max - min), source text."""

    value: float
    samples: int
    spread: float
    source: str

    def to_dict(self) -> dict:
        return {
            "value": self.value,
            "samples": self.samples,
            "spread": self.spread,
            "source": self.source,
        }


def _estimate(values, source: str) -> Estimate | None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    return Estimate(float(np.median(v)), int(v.size), float(v.max() - v.min()), source)


def _gravity_samples(ev: BagEvents) -> np.ndarray:
    """vz^2 / (2 rise) from each liftoff to the next apex of one run."""
    LO, A = ev.liftoff, ev.apex
    if not (len(LO) and len(A)):
        return np.empty(0)
    i = np.searchsorted(A.t, LO.t, side="right")
    has = i < len(A)
    i = i[has]
    rise = A.z[i] - LO.z[has]
    same = np.abs(A.vx[i] - LO.vx[has]) <= 1e-6 * (1 + np.abs(LO.vx[has]))
    use = same & (rise > 1e-4)
    pushed = np.sort([p.time for p in applied_pushes(ev)])
    if pushed.size:  # a push in the flight (or at its liftoff) ends the ballistic arc
        first = np.append(pushed, np.inf)[np.searchsorted(pushed, LO.t[has], side="left")]
        use &= ~(first <= A.t[i])
    with np.errstate(divide="ignore", invalid="ignore"):
        return LO.vz[has][use] ** 2 / (2.0 * rise[use])


def implied_robot(ev: BagEvents, fallback: Robot, table=None) -> dict:
    """Parameter name -> Estimate (or None where the bag cannot tell).  ``fallback``
    supplies l0 and g to the stiffness and mass estimates where the bag gives none;
    ``table`` (the bag's StrideTable) the ground under each touchdown (without one:
    every touchdown on flat ground at z = 0)."""
    out: dict[str, Estimate | None] = {}
    if table is not None:
        z, ground = table.column("touchdown_z_m"), table.column("ground_m")
        angle = np.radians(table.column("touchdown_deg"))
        source = "(touchdown height - ground under the foot) / cos(angle)"
    else:
        z, ground, angle = ev.touchdown.z, 0.0, ev.touchdown.angle
        source = "touchdown height / cos(angle)"
    with np.errstate(divide="ignore", invalid="ignore"):
        out["leg_length"] = _estimate((z - ground) / np.cos(angle), source)
    out["gravity"] = _estimate(
        np.concatenate([_gravity_samples(r) for r in ev.split()]), "liftoff -> apex flight"
    )
    l0 = out["leg_length"].value if out["leg_length"] else fallback.leg_length
    grav = out["gravity"].value if out["gravity"] else fallback.gravity
    compression = l0 - ev.leg_length
    shortening = np.zeros(compression.size, dtype=bool)
    shortening[:-1] = ev.leg_length[1:] < ev.leg_length[:-1]  # before the maximum compression
    use = (compression > 1e-6 * l0) & shortening
    with np.errstate(divide="ignore", invalid="ignore"):
        out["stiffness"] = _estimate(
            ev.spring_force[use] / compression[use], "/slip/leg spring force / compression"
        )
    mass, cof = [], []
    for s in ev.statuses:
        if s.name == "sim: stride" and s.level == 0:
            e, z, v = s.number("energy_J"), s.number("apex_height"), s.number("apex_speed")
            if math.isfinite(e) and math.isfinite(z):
                mass.append(e / (grav * z + 0.5 * v * v))
            cof.append(s.number("cof"))
    out["mass"] = _estimate(mass, "stride reports: energy / (g z + v^2/2)")
    out["cof"] = _estimate(cof, "stride reports")
    return {name: out[name] for name in ROBOT_PARAMETERS}


def robot_mismatches(implied: dict, robot: Robot, rtol: float = 1e-6) -> list[str]:
    """One warning per parameter where the bag's value differs from the robot assumed."""
    out = []
    for name in ROBOT_PARAMETERS:
        est = implied.get(name)
        if est is None:
            continue
        assumed = getattr(robot, name)
        if not math.isclose(est.value, assumed, rel_tol=rtol, abs_tol=1e-12):
            unit = f" {ROBOT_UNITS[name]}" if ROBOT_UNITS[name] else ""
            out.append(
                f"robot mismatch: the bag implies {name} = {est.value:.6g}{unit} "
                f"({est.source}, {est.samples} samples), the analysis assumes "
                f"{assumed:g}{unit}"
            )
    return out


def recorded_robots(ev: BagEvents) -> list[dict]:
    """The distinct robots of the bag's /slip/robot messages, in time order (dicts of the
    JSON: mass kg, stiffness N/m, leg_length m, gravity m/s^2, cof, max_thrust), each
    with ``t_s``, its first time; a message that is not such JSON is left out."""
    out, seen = [], set()
    for t, text in ev.robots:
        try:
            doc = json.loads(text)
            values = {k: float(doc[k]) for k in ROBOT_PARAMETERS}
            if "max_thrust" in doc:
                values["max_thrust"] = float(doc["max_thrust"])
        except (ValueError, TypeError, KeyError):
            continue
        key = tuple(sorted(values.items()))
        if key not in seen:
            seen.add(key)
            out.append(dict(values, t_s=float(t)))
    return out


def recorded_mismatches(recorded: list[dict], robot: Robot, rtol: float = 1e-9) -> list[str]:
    """One warning per recorded robot whose parameters differ from the robot assumed."""
    out = []
    for r in recorded:
        differ = [
            f"{k} = {r[k]:g}{' ' + ROBOT_UNITS[k] if ROBOT_UNITS[k] else ''} "
            f"(assumed {getattr(robot, k):g})"
            for k in (*ROBOT_PARAMETERS, "max_thrust")
            if k in r and not math.isclose(r[k], getattr(robot, k), rel_tol=rtol, abs_tol=1e-12)
        ]
        if differ:
            out.append(
                f"robot mismatch: /slip/robot at t={r['t_s']:.3f} s says " + ", ".join(differ)
            )
    return out
