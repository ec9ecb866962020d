"""Reconstruct the strides of a recorded run from the sim's events.

Stride k runs from apex k (``/slip/apex``) over its touchdown and liftoff to apex k+1.
Its window is [t_k, t_(k+1)): the first touchdown after t_k and the first liftoff after
that touchdown, both before t_(k+1), belong to it; so do its commands
(``/slip/touchdown_angle``, thrust 0, and ``/slip/leg_command``, the thrust
u = leg_length / l0 - 1) and the first planner prediction (``/slip/prediction``) in the
window.  The command that applied is the one the sim reports applying ("sim: command"
OK: topic, angle, rest length), found among the window's messages (else taken from the
report, and noted), or without reports the first valid message of the window (the
sim's lock-step rule); its thrust is cross-checked with the sim's "sim: stride" report.
See :func:`.applied_commands.applied_commands`.

Energy (J, datum the world's z = 0, over a terrain too): E = m g z + m vx^2 / 2 at each
apex, for the robot assumed; energy_change_J = E(apex k+1) - E(apex k) for a successful
stride, beside the thrust's work in the stride rebuilt, k/2 [max(0, l0(1+u) - l_min)^2 -
(l0 - l_min)^2], and the pushes' energy: change = thrust work + push energy (the stance
is conservative on any level, so the ground height does not enter).

Behaviour: the planner publishes ``/slip/behavior`` at the apex whose stride starts
the new behaviour (beside that stride's command), so a behaviour message recorded in
the window of stride k names the behaviour of stride k and of the strides after it,
until the next message; messages recorded before the first apex name the first stride.

Outcome of stride k:
    <fault>      the sim's ERROR status ("sim: ...", its ``outcome`` value, e.g. slip)
                 at a time inside the window;
    ok           touchdown, liftoff and apex k+1 recorded, and apex k+1 continues the
                 flight from that liftoff (same vx, ahead in the direction of motion,
                 not below the liftoff height);
    incomplete   events missing because the recording ends inside the stride;
    interrupted  events missing or apex k+1 does not continue the stride (a reset);
    unknown      /slip/touchdown or /slip/liftoff was not recorded at all.

The stride map is re-run here (``slip_ros.model.batch.stride_batch``, all strides in
one call) from each recorded start apex, touchdown angle and thrust, the foot on the
ground it meets over the run's terrain (``model.terrain.touchdown_ground``, as the sim;
column ground_m); a stride the sim reports pushes in is rebuilt with them instead
(:func:`.world.rebuild_pushed`: model.hopper, as the sim applies them), the pushes
assigned by the sim's stride counter (matched with the command reports) or else by
time; residual = recorded next apex - the rebuilt stride's (SI).  A stride whose apex
k+1 follows a push after its liftoff continues the flight from that push.  Friction
ratio: the map's max |F_x|/F_z of the stance, and the same over the recorded
/slip/ground_force samples of the stance.

Fig. 7 area and line are those of the conservative map (the energy stays on its curve):
a stride with thrust (u != 0) gets neither (empty).  The period compares apexes in speed
and height, so a stride with thrust has period 1 only if its energy change is below the
tolerance.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.batch import stride_batch
from ..model.outcome import Outcome
from ..model.robot import MAX_THRUST, Robot
from ..model.terrain import touchdown_ground
from .applied_commands import applied_commands
from .classify import area_label, fig7_area, fig7_line, stretches, stride_periods
from .events import BagEvents
from .stride_table import COLUMNS, FLOAT_COLUMNS, UNKNOWN_BEHAVIOR, StrideTable
from .windows import first_in, window_of
from .world import PUSH_ENERGY_TOL, applied_pushes, rebuild_pushed, refused_pushes, run_terrain

__all__ = ["reconstruct"]

#: relative/absolute tolerance of the flight continuity check (vx in m/s, x and z in m)
CONTINUITY_TOL = 1e-6


def reconstruct(ev: BagEvents, robot: Robot, period_tol: float = 1e-4) -> StrideTable:
    """The stride table of a bag's events, for ``robot``; period_tol in m/s and m."""
    A, TD, LO = ev.apex, ev.touchdown, ev.liftoff
    n = len(A)

    def nan():
        return np.full(n, np.nan)

    t_next = np.append(A.t[1:], np.inf)
    d = {c: nan() for c in FLOAT_COLUMNS}
    d["stride"] = np.arange(n)
    d["run"] = np.full(n, ev.run)
    d["t_s"], d["x_m"], d["speed_mps"], d["height_m"] = (
        A.t.copy(),
        A.x.copy(),
        A.vx.copy(),
        A.z.copy(),
    )
    notes: list[list[str]] = [[] for _ in range(n)]

    # events of each window
    i_td = first_in(TD.t, A.t, t_next)
    has_td = i_td >= 0
    td_t = np.where(has_td, TD.t[np.maximum(i_td, 0)] if len(TD) else np.nan, np.nan)
    i_lo = first_in(LO.t, np.where(has_td, td_t, np.inf), t_next, closed_hi=True)
    has_lo = i_lo >= 0
    if len(TD):
        d["touchdown_deg"][has_td] = np.degrees(TD.angle[i_td[has_td]])
        d["touchdown_z_m"][has_td] = TD.z[i_td[has_td]]
    is_true = np.asarray(ev.apex_true, bool)
    d["apex_topic"] = [
        "/slip/apex_true" if t else "/slip/apex"
        for t in (is_true if is_true.size == n else np.zeros(n, bool))
    ]
    if len(LO):
        lo = i_lo[has_lo]
        d["liftoff_deg"][has_lo] = np.degrees(LO.angle[lo])
        d["stance_time_s"][has_lo] = LO.t[lo] - td_t[has_lo]
    has_next = np.arange(n) + 1 < n
    d["next_speed_mps"][:-1] = A.vx[1:] if n else []
    d["next_height_m"][:-1] = A.z[1:] if n else []

    # faults, the sim's reports of each stride's command and thrust, notes (diagnostics)
    source = [""] * n
    faults: dict[int, str] = {}
    fault_text: dict[int, list[str]] = {}
    applied: dict[int, dict] = {}  # window -> values of the sim's "command applied"
    fell_back: set[int] = set()  # windows where the sim reports its fallback
    reported_thrust = nan()  # the sim's "sim: stride" thrust of each stride
    reported_ground = nan()  # and the ground it landed on (over a terrain)
    hopper_index: dict[int, int] = {}  # window -> the sim's stride counter (command reports)
    for s in ev.statuses:
        if s.name == "sim: stride" and s.level == 0:
            # stamped at the stride's end apex: the stride is the last one starting before
            k = int(np.searchsorted(A.t, s.t, side="left")) - 1 if n else -1
            if k >= 0:
                reported_thrust[k] = s.number("thrust")
                reported_ground[k] = s.number("ground_height")
            continue
        when = s.number("fail_time")
        when = s.t if not math.isfinite(when) else when
        k = int(window_of([when], A.t)[0]) if n else -1
        if s.name == "sim: command" and "applied_angle" in s.values and k >= 0:
            hopper_index.setdefault(k, _int(s.values.get("stride")))
        if s.name == "sim: command" and s.level == 0 and k >= 0:
            applied.setdefault(k, s.values)
        elif s.name == "sim: command" and "fallback" in s.values and k >= 0:
            fell_back.add(k)
        if s.level >= 2 and s.name.startswith("sim"):
            if k < 0:
                continue
            faults.setdefault(k, s.values.get("outcome", "error"))
            texts = fault_text.setdefault(k, [])
            if s.message not in texts:
                texts.append(s.message)
        elif s.name == "sim: command" and k >= 0:
            if s.level == 0 and not source[k]:
                source[k] = "command"
            elif s.level == 1:
                if "fallback" in s.values:
                    source[k] = f"fallback {s.values['fallback']}"
                if s.message.startswith("late command") and k > 0:
                    k -= 1  # reported at the apex after its stride
                reason = s.values.get("reason", "")
                notes[k].append(
                    f"sim: {s.message}"
                    + (f" ({reason})" if reason and reason not in s.message else "")
                )
        elif s.level >= 1 and s.name.startswith("planner") and k >= 0:
            notes[k].append(f"planner: {s.message}")
    for k, texts in fault_text.items():
        notes[k] = texts + notes[k]

    # the pushes the sim applied, each in the stride the sim applied it in (its counter,
    # matched with the command reports of the windows; else the window of its time)
    pushes_of: dict[int, list] = {}
    window_of_index = {i: k for k, i in sorted(hopper_index.items(), reverse=True) if i >= 0}
    for p in applied_pushes(ev):
        k = window_of_index.get(p.stride, int(window_of([p.time], A.t)[0]) if n else -1)
        if 0 <= k < n:
            pushes_of.setdefault(k, []).append(p)
    d["pushes"] = np.array([len(pushes_of.get(k, ())) for k in range(n)])

    # does apex k+1 continue the flight from the liftoff of stride k (or from the last push
    # after it)?
    cont = np.zeros(n, dtype=bool)
    full = has_td & has_lo & has_next
    if full.any():
        k = np.flatnonzero(full)
        lo = i_lo[k]
        vx_lo, x_lo, z_lo = LO.vx[lo].copy(), LO.x[lo].copy(), LO.z[lo].copy()
        for j, kk in enumerate(k):
            after = [p for p in pushes_of.get(kk, ()) if p.time >= LO.t[lo[j]]]
            if after:
                vx_lo[j], x_lo[j], z_lo[j] = after[-1].vx + after[-1].dvx, after[-1].x, after[-1].z
        vx1, x1, z1 = A.vx[k + 1], A.x[k + 1], A.z[k + 1]
        tol = CONTINUITY_TOL
        same_v = np.abs(vx1 - vx_lo) <= tol * (1.0 + np.abs(vx_lo))
        ahead = (x1 - x_lo) * np.sign(vx_lo) >= -tol * (1.0 + np.abs(x_lo))
        above = z1 >= z_lo - tol
        cont[k] = same_v & ahead & above

    # outcome
    covered = min((track.t[-1] for track in (A, TD, LO) if len(track)), default=-np.inf)
    unrecorded = [t for t in ("/slip/touchdown", "/slip/liftoff") if t not in ev.types]
    outcome = []
    for k in range(n):
        if unrecorded and k not in faults:
            outcome.append("unknown")  # the bag cannot tell
        elif k in faults:
            outcome.append(str(faults[k]))
        elif full[k] and cont[k]:
            outcome.append("ok")
        elif t_next[k] > covered or not has_next[k]:
            outcome.append("incomplete")
        else:
            outcome.append("interrupted")
    if n and outcome[-1] == "incomplete" and ev.reset_at is not None:
        outcome[-1] = "interrupted"
        notes[-1].append(
            f"the sim was reset at t={ev.reset_at:.6f} s (/sim/reset, or its "
            "on_fault reset): the next run starts from its start apex"
        )
    d["outcome"] = outcome
    ok = np.array([o == "ok" for o in outcome], dtype=bool)
    for c in ("next_speed_mps", "next_height_m"):
        d[c][~ok] = np.nan

    # the command that applied and its thrust
    cmd_deg, thrust, topic, from_reports = applied_commands(ev, A, robot, applied, fell_back, notes)
    d["command_deg"], d["thrust"] = cmd_deg, thrust
    differs = np.isfinite(reported_thrust) & ~(np.abs(thrust - reported_thrust) <= 1e-9)
    for k in np.flatnonzero(differs):
        notes[k].append(
            f"thrust {thrust[k]:+.9g} from the command, the sim reports {reported_thrust[k]:+.9g}"
        )

    # apex energies (J, datum the ground)
    d["energy_J"] = robot.mass * (robot.gravity * A.z + 0.5 * A.vx * A.vx)
    d["energy_change_J"][:-1] = d["energy_J"][1:] - d["energy_J"][:-1]
    d["energy_change_J"][~ok] = np.nan

    # behaviour of each stride
    label = [None] * n
    for tb, name in ev.behaviors:
        k = max(int(window_of([tb], A.t)[0]), 0) if n else -1
        if k >= 0:
            label[k] = name
    current = UNKNOWN_BEHAVIOR
    for k in range(n):
        current = label[k] if label[k] is not None else current
        label[k] = current
    d["behavior"] = label
    switches = [
        {"stride": k, "t_s": float(A.t[k]), "from": label[k - 1], "to": label[k]}
        for k in range(1, n)
        if label[k] != label[k - 1]
    ]

    # stride map from each start apex and touchdown angle (the command where no touchdown),
    # the foot on the ground it meets (the run's terrain: touchdown_ground, as the sim)
    angle = np.radians(
        np.where(np.isfinite(d["touchdown_deg"]), d["touchdown_deg"], d["command_deg"])
    )
    vs, l0 = robot.velocity_scale, robot.leg_length
    valid = (
        np.isfinite(angle)
        & (np.abs(angle) < 0.5 * np.pi)
        & np.isfinite(A.vx)
        & np.isfinite(A.z)
        & (np.abs(thrust) <= MAX_THRUST)
    )
    ground = np.where(valid, 0.0, np.nan)  # l0
    terrain, problem = run_terrain(ev)
    if problem and n:
        notes[0].append(problem)
    if terrain is not None and valid.any():
        v = np.flatnonzero(valid)
        ground[v] = touchdown_ground(
            terrain.scaled(1.0 / l0), A.x[v] / l0, A.z[v] / l0, A.vx[v] / vs, angle[v]
        )
    d["ground_m"] = ground * l0
    pushed = np.array([k in pushes_of for k in range(n)], dtype=bool)
    face = valid & ~pushed & np.isnan(ground)
    for k in np.flatnonzero(face & ok):
        notes[k].append(
            "over the terrain the foot meets a step's face (a stumble), "
            "the sim reached the next apex"
        )
    valid &= ~pushed
    batch = valid & ~face & (A.z > ground * l0)
    model_v, model_z = nan(), nan()
    if batch.any():
        v = np.flatnonzero(batch)
        b = stride_batch(
            A.vx[v] / vs,
            A.z[v] / l0,
            angle[v],
            robot.R,
            thrust=thrust[v],
            ground=ground[v] if terrain is not None else 0.0,
        )
        d["friction_model"][v] = b.friction_ratio
        d["energy_change_model_J"][v] = b.energy_change * (robot.mass * robot.gravity * l0)
        d["push_energy_J"][v] = 0.0
        model_v[v] = b.apex_speed * vs
        model_z[v] = b.apex_height * l0
        fine = ok[v] & (b.outcome == Outcome.OK)
        k = v[fine]
        d["residual_speed_mps"][k] = A.vx[k + 1] - model_v[k]
        d["residual_height_m"][k] = A.z[k + 1] - model_z[k]
        d["residual_x_m"][k] = (A.x[k + 1] - A.x[k]) - b.apex_x[fine] * l0
        for j, kk in enumerate(v):
            o = Outcome(int(b.outcome[j]))
            if o != Outcome.OK and outcome[kk] == "ok":
                notes[kk].append(f"stride map predicts {o.label}, the sim reached the next apex")
            elif math.isfinite(b.friction_ratio[j]) and b.friction_ratio[j] > robot.cof:
                notes[kk].append(
                    f"needs CoF {b.friction_ratio[j]:.3f} > {robot.cof:g} of the assumed robot"
                )
    # pushed strides: rebuilt with their pushes (model.hopper, as the sim applies them)
    push_rows = []
    for k in sorted(pushes_of):
        ps = pushes_of[k]
        rows = [
            {
                "stride": k,
                "time_s": p.time,
                "stamp_s": p.requested,
                "where": p.where,
                "dvx_mps": p.dvx,
                "dvz_mps": p.dvz,
                "energy_J": math.nan,
                "energy_reported_J": p.energy_change,
            }
            for p in ps
        ]
        push_rows += rows
        if not (np.isfinite(angle[k]) and np.abs(angle[k]) < 0.5 * np.pi):
            notes[k].append("pushed stride not rebuilt: no touchdown angle")
            continue
        try:
            tl, records, problems = rebuild_pushed(
                robot,
                A.t[k],
                A.x[k],
                A.vx[k],
                A.z[k],
                float(angle[k]),
                float(thrust[k]),
                terrain,
                ps,
            )
        except ValueError as exc:
            notes[k].append(f"pushed stride not rebuilt: {exc}")
            continue
        notes[k] += problems
        for row, rec in zip(rows, records, strict=True):
            if rec is None:
                continue  # not re-applied: named in problems
            row["energy_J"] = rec.energy_change
            if not abs(rec.energy_change - row["energy_reported_J"]) <= PUSH_ENERGY_TOL:
                notes[k].append(
                    f"push at t={rec.time:.6f} s: energy {rec.energy_change:+.9g} J "
                    f"rebuilt, the sim reports {row['energy_reported_J']:+.9g} J"
                )
        d["ground_m"][k] = tl.ground
        d["push_energy_J"][k] = sum(r.energy_change for r in records if r is not None)
        d["friction_model"][k] = tl.friction_ratio
        d["energy_change_model_J"][k] = tl.energy_change if tl.liftoff is not None else math.nan
        if tl.ok:
            model_v[k], model_z[k] = tl.apex.vx, tl.apex.z
            if ok[k]:
                d["residual_speed_mps"][k] = A.vx[k + 1] - tl.apex.vx
                d["residual_height_m"][k] = A.z[k + 1] - tl.apex.z
                d["residual_x_m"][k] = (A.x[k + 1] - A.x[k]) - tl.apex.x
        elif outcome[k] == "ok":
            notes[k].append(
                f"rebuilt with its pushes the stride ends in {tl.outcome.label}, "
                "the sim reached the next apex"
            )
    differs = np.isfinite(reported_ground) & ~(np.abs(d["ground_m"] - reported_ground) <= 1e-12)
    for k in np.flatnonzero(differs):
        notes[k].append(
            f"ground {d['ground_m'][k]:.9g} m rebuilt, the sim reports {reported_ground[k]:.9g} m"
        )

    # measured friction ratio over the stance samples
    if ev.force_t.size:
        for k in np.flatnonzero(has_td & has_lo):
            lo_t = LO.t[i_lo[k]]
            a, b_ = np.searchsorted(ev.force_t, [td_t[k], lo_t], side="left")
            b_ = np.searchsorted(ev.force_t, lo_t, side="right")
            fx, fz = ev.force_x[a:b_], ev.force_z[a:b_]
            pos = fz > 0
            if pos.any():
                d["friction_measured"][k] = float(np.max(np.abs(fx[pos]) / fz[pos]))

    # the planner's own prediction
    P = ev.prediction
    if len(P):
        i_p = first_in(P.t, A.t, t_next, closed_lo=True)
        k = np.flatnonzero((i_p >= 0) & ok)
        d["planner_residual_speed_mps"][k] = A.vx[k + 1] - P.vx[i_p[k]]
        d["planner_residual_height_m"][k] = A.z[k + 1] - P.z[i_p[k]]

    # classification
    start = np.column_stack((A.vx, A.z))
    end = np.column_stack((d["next_speed_mps"], d["next_height_m"]))
    area = fig7_area(A.vx, d["next_speed_mps"])
    fault = np.array(
        [o not in ("ok", "incomplete", "interrupted", "unknown") for o in outcome], dtype=bool
    )
    area[fault] = 0
    conservative = thrust == 0  # the Fig. 7 map is the conservative stride map's
    area[~conservative & ~fault] = np.nan
    line = [
        name if o and c else ""
        for name, o, c in zip(
            fig7_line(A.vx, d["next_speed_mps"], period_tol), ok, conservative, strict=True
        )
    ]
    d["area"] = [area_label(a, name) for a, name in zip(area, line, strict=True)]
    d["line"] = line
    period = stride_periods(start, end, ok, period_tol).astype(float)
    period[~ok] = np.nan
    period[period == 0] = np.nan
    d["period"] = [int(p) if np.isfinite(p) else math.nan for p in period]
    d["angle_source"] = source
    d["command_topic"] = topic
    d["notes"] = ["; ".join(x) for x in notes]
    t_end = np.where(ok, t_next, np.nan)
    parts = stretches(label, ok, start, end, A.t, t_end, period_tol)
    data = {c: d[c] for c in COLUMNS}
    for row in push_rows:
        row["run"] = ev.run
    refused = [dict(p, run=ev.run) for p in refused_pushes(ev)]
    return StrideTable(
        robot=robot,
        data=data,
        switches=switches,
        stretches=parts,
        model_next_speed=model_v,
        model_next_height=model_z,
        commands_from_reports=from_reports,
        pushes=push_rows,
        refused_pushes=refused,
    )


def _int(value) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        return -1
