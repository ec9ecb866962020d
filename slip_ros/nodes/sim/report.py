"""The sim's reports on /diagnostics: the DiagnosticArray of one status, and the
per-stride status ("sim: stride": OK summary, or ERROR with the values explaining a
fault).  The OK summary carries the stride's thrust (fraction of l0) and the energy
change it gave, energy_change (J, next apex energy - start apex energy; 0 at thrust 0),
beside the next apex's energy energy_J = m*(g*z + vx^2/2) and the leg length at maximum
compression, min_leg_length (m), where the thrust acts.  Over a terrain it carries
ground_height (m, the ground the foot landed on; a stumble at a step's face: step_x,
step_height), and a stride a push acted in: pushes (how many), push_time, push_where,
push_dvx, push_dvz of the last, push_energy_change_J of all (J).  A commanded stride
names its command_topic; one of /slip/leg_trajectory also touchdown_after_apex_s (s from
the apex it answers) and its message says "(trajectory: /slip/leg_trajectory)"."""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ...model.hopper import StrideTimeline
from ..terrain_msg import set_stamp

__all__ = ["HARDWARE_ID", "fmt", "diagnostic_array", "stride_status"]

HARDWARE_ID = "slip_hopper"


def fmt(value) -> str:
    """KeyValue text: floats in full (round-trip) precision."""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def diagnostic_array(
    name: str, level: bytes, message: str, values: dict, t: float
) -> DiagnosticArray:
    """One status, stamped t s of sim time."""
    array = DiagnosticArray()
    set_stamp(array.header.stamp, t)
    array.status = [
        DiagnosticStatus(
            level=level,
            name=name,
            message=message,
            hardware_id=HARDWARE_ID,
            values=[KeyValue(key=k, value=fmt(v)) for k, v in values.items()],
        )
    ]
    return array


def stride_status(tl: StrideTimeline, source: dict) -> tuple[bytes, str, dict, float]:
    """(level, message, values, sim time) of the "sim: stride" status of a stepped stride;
    ``source`` is the command report of the stride (level OK = commanded, else the
    fallback's values)."""
    r = tl.robot
    commanded = source["level"] == DiagnosticStatus.OK
    values = {
        "stride": tl.index,
        "touchdown_angle": tl.angle,
        "touchdown_angle_deg": math.degrees(tl.angle),
        "angle_source": "command" if commanded else source["values"]["fallback"],
        "outcome": tl.outcome.label,
        "start_speed": tl.start.vx,
        "start_height": tl.start.z,
        "thrust": tl.thrust,
    }
    topic = source["values"].get("topic") if commanded else None
    if topic is not None:
        values["command_topic"] = topic
    if "touchdown_after_apex_s" in source["values"]:
        values["touchdown_after_apex_s"] = source["values"]["touchdown_after_apex_s"]
    via = f" (trajectory: {topic})" if "touchdown_after_apex_s" in source["values"] else ""
    if "ground_height" in tl.details:
        values["ground_height"] = tl.ground
    if tl.pushes:
        p = tl.pushes[-1]
        values.update(
            pushes=len(tl.pushes),
            push_time=p.time,
            push_where=p.where,
            push_dvx=p.dvx,
            push_dvz=p.dvz,
            push_energy_change_J=sum(q.energy_change for q in tl.pushes),
        )
    if tl.ok:
        a = tl.apex
        energy = r.mass * (r.gravity * a.z + 0.5 * a.vx * a.vx)
        values.update(
            apex_speed=a.vx,
            apex_height=a.z,
            apex_x=a.x,
            apex_time=a.time,
            liftoff_angle=tl.liftoff.leg_angle,
            stance_time=tl.liftoff.time - tl.touchdown.time,
            friction_ratio=tl.friction_ratio,
            cof=r.cof,
            energy_J=energy,
            energy_change=tl.energy_change,
            min_leg_length=(1.0 - tl.stride.max_compression) * r.leg_length,
        )
        return (
            DiagnosticStatus.OK,
            f"stride {tl.index} ok: apex {a.vx:.4f} m/s, {a.z:.4f} m{via}",
            values,
            a.time,
        )
    f = tl.failure
    values.update(
        fail_phase=f.phase,
        fail_time=f.time,
        fail_x=f.x,
        fail_z=f.z,
        fail_vx=f.vx,
        fail_vz=f.vz,
        **f.details,
    )
    return (
        DiagnosticStatus.ERROR,
        f"stride {tl.index} failed{via}: {f.describe()}",
        values,
        f.time,
    )
