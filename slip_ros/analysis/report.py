"""Outputs of the analysis: the summary dict, CSV and JSON files, the text report.

JSON is strict (NaN written as null).  CSV: one row per stride, the columns of
:data:`slip_ros.analysis.stride_table.COLUMNS` (units in the names), floats in full
precision, empty where undefined.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from ..model.robot import Robot
from .events import BagEvents
from .stride_table import COLUMNS, StrideTable
from .targets import behavior_targets, energy_summary

__all__ = ["summary", "write_csv", "write_json", "json_members", "text_report", "clean"]


def clean(obj):
    """A JSON-safe copy: NaN/inf -> None, numpy scalars -> Python, tuples -> lists."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def summary(
    ev: BagEvents,
    table: StrideTable | None,
    robot: Robot,
    robot_source: str,
    implied: dict,
    warnings: list[str],
    errors: list[str],
    period_tol: float = 1e-4,
    recorded: list | None = None,
) -> dict:
    """What ``--json`` prints: counts, runs of the sim (restarts: where its time went
    back; resets: where a /sim/reset started a run), the apexes per topic they were taken
    from, strides, behaviours, switches, stretches, the largest residuals, the pushes
    applied (time, dv, energy) and refused, the energy (start, end, change = thrust work
    + push energy, per run, thrust range, per behaviour: :func:`.targets.energy_summary`),
    the behaviours' segments with their steady states and targets
    (:func:`.targets.behavior_targets`, apexes equal within period_tol), the robot
    (assumed, implied by the motion, ``recorded``: the bag's /slip/robot), the recovery
    flag, warnings and errors."""
    out = {
        "bag": ev.path,
        "truncated": ev.truncated,
        "recovered": ev.truncated,
        "recovery": ev.reason if ev.truncated else None,
        "duration_s": ev.end - ev.start,
        "topics": dict(sorted(ev.counts.items())),
        "runs": len(ev.split()),
        "restarts": list(ev.restarts),
        "resets": list(ev.resets),
        "apexes": {
            "/slip/apex_true": int(sum(ev.apex_true)),
            "/slip/apex": len(ev.apex) - int(sum(ev.apex_true)),
        },
        "pushes": [],
        "refused_pushes": [],
        "strides": 0,
        "strides_ok": 0,
        "outcomes": {},
        "behaviors": {},
        "switches": [],
        "stretches": [],
        "largest_residual": None,
        "energy": None,
        "behavior_targets": [],
        "robot": {
            "assumed": robot.to_dict(),
            "source": robot_source,
            "R": robot.R,
            "implied_by_bag": {k: (v.to_dict() if v else None) for k, v in implied.items()},
            "recorded": list(recorded or []),
        },
        "warnings": list(warnings),
        "errors": list(errors),
    }
    if table is not None:
        outcomes: dict[str, int] = {}
        for o in table.data["outcome"]:
            outcomes[o] = outcomes.get(o, 0) + 1
        out.update(
            strides=len(table),
            strides_ok=int(table.ok.sum()),
            outcomes=outcomes,
            behaviors=table.behavior_counts(),
            switches=table.switches,
            stretches=[s.to_dict() for s in table.stretches],
            largest_residual=table.max_residual(),
            pushes=table.pushes,
            refused_pushes=table.refused_pushes,
        )
        if len(table):
            out.update(
                energy=energy_summary(table), behavior_targets=behavior_targets(table, period_tol)
            )
    return clean(out)


def write_csv(table: StrideTable, path: Path) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(list(COLUMNS))
        for row in table.rows():
            w.writerow(
                [
                    ""
                    if isinstance(v, float) and not math.isfinite(v)
                    else (repr(v) if isinstance(v, float) else v)
                    for v in row.values()
                ]
            )
    return path


def json_members(table: StrideTable | None) -> str:
    """The members that follow the summary in :func:`write_json`'s document ("columns": the
    table's units and descriptions, "table": its rows), as the document's text, each
    preceded by its comma: made apart, e.g. while the figures are drawn."""
    columns = {name: {"unit": unit, "description": text} for name, (unit, text) in COLUMNS.items()}
    rows = table.rows() if table is not None else []
    # one level down in the document (indent 1): one more space after each line break
    # (a JSON text has no other: line breaks inside strings are written as \n)
    return "".join(
        f",\n {json.dumps(key)}: "
        + json.dumps(clean(value), indent=1, allow_nan=False).replace("\n", "\n ")
        for key, value in (("columns", columns), ("table", rows))
    )


def write_json(
    info: dict, table: StrideTable | None, path: Path, members: str | None = None
) -> Path:
    """The summary ``info`` and the table (:func:`json_members`, given or made here) as one
    JSON document (indent 1, NaN as null) at ``path``."""
    if not info or {"columns", "table"} & set(info):
        raise ValueError(f"write_json: a summary without 'columns' and 'table', got {list(info)}")
    head = json.dumps(clean(info), indent=1, allow_nan=False)  # "{\n ...\n}"
    with open(path, "w", encoding="utf-8") as f:
        f.write(head[:-2] + (json_members(table) if members is None else members) + "\n}\n")
    return path


def _f(v, fmt: str, width: int) -> str:
    return (
        f"{'-':>{width}}"
        if v is None or (isinstance(v, float) and not math.isfinite(v))
        else f"{v:{fmt}}".rjust(width)
    )


def text_report(info: dict, table: StrideTable | None) -> str:
    """The human-readable report: the stride table, then the summary."""
    lines = []
    runs = info.get("runs", 1) > 1  # a run column where the sim restarted
    if table is not None and len(table):
        lines.append(
            (f"{'run':>3} " if runs else "")
            + f"{'stride':>6} {'t s':>8}  {'behaviour':<14} {'v0 m/s':>8} {'y0 m':>7} "
            f"{'E0 J':>9} {'td deg':>8} {'thrust':>7} {'lo deg':>8} {'stance s':>8} {'v1 m/s':>8} "
            f"{'y1 m':>7} {'dE J':>9} "
            f"{'CoF map':>7} {'CoF rec':>7} {'area':>4} {'per':>3}  {'outcome':<11} "
            f"{'res v m/s':>9} {'res y m':>9}"
        )
        for r in table.rows():
            lines.append(
                (f"{r['run']:>3} " if runs else "")
                + f"{r['stride']:>6} {_f(r['t_s'], '.3f', 8)}  {r['behavior']:<14} "
                f"{_f(r['speed_mps'], '+.4f', 8)} {_f(r['height_m'], '.4f', 7)} "
                f"{_f(r['energy_J'], '.4f', 9)} "
                f"{_f(r['touchdown_deg'], '+.3f', 8)} {_f(r['thrust'], '+.4f', 7)} "
                f"{_f(r['liftoff_deg'], '+.3f', 8)} "
                f"{_f(r['stance_time_s'], '.4f', 8)} {_f(r['next_speed_mps'], '+.4f', 8)} "
                f"{_f(r['next_height_m'], '.4f', 7)} {_f(r['energy_change_J'], '+.2e', 9)} "
                f"{_f(r['friction_model'], '.3f', 7)} "
                f"{_f(r['friction_measured'], '.3f', 7)} {r['area'] or '-':>4} "
                f"{_f(r['period'], '.0f', 3)}  {r['outcome']:<11} "
                f"{_f(r['residual_speed_mps'], '.1e', 9)} {_f(r['residual_height_m'], '.1e', 9)}"
                + (f"  {r['notes']}" if r["notes"] else "")
            )
        lines.append("")
    rb = info["robot"]
    a = rb["assumed"]
    lines.append(
        f"bag: {info['bag']} ({sum(info['topics'].values())} messages, "
        f"{info['duration_s']:.3f} s)"
        + (f"; RECOVERED: {info['recovery']}" if info["recovered"] else "")
    )
    lines.append(
        f"robot assumed ({rb['source']}): m={a['mass']:g} kg, k={a['stiffness']:g} N/m, "
        f"l0={a['leg_length']:g} m, g={a['gravity']:g} m/s^2, CoF={a['cof']:g} "
        f"(R={rb['R']:.4g})"
    )
    implied = {k: v for k, v in rb["implied_by_bag"].items() if v}
    if implied:
        lines.append(
            "robot implied by the bag: "
            + ", ".join(f"{k}={v['value']:.6g}" for k, v in implied.items())
        )
    if info["strides"]:
        outcomes = ", ".join(f"{v} {k}" for k, v in info["outcomes"].items())
        lines.append(f"strides: {info['strides']} ({outcomes})")
        src = info.get("apexes") or {}
        if src.get("/slip/apex_true"):
            lines.append(
                f"start apexes: {src['/slip/apex_true']} from /slip/apex_true (the "
                f"sim's true apex), {src['/slip/apex']} from /slip/apex"
            )
        lines.append("behaviours: " + ", ".join(f"{k} {v}" for k, v in info["behaviors"].items()))
        for s in info["switches"]:
            lines.append(
                f"  switch at stride {s['stride']} (t={s['t_s']:.3f} s): {s['from']} -> {s['to']}"
            )
        for s in info["stretches"]:
            ap = "; ".join(
                f"{p['speed_mps']:+.4f} m/s {p['height_m']:.4f} m" for p in s["period_apexes"]
            )
            lines.append(
                f"  strides {s['first_stride']:>3}-{s['last_stride']:<3} {s['behavior']:<14} "
                f"{s['periodicity']}" + (f" ({ap})" if ap else "")
            )
        lines += _push_lines(info)
        lines += _energy_lines(info)
        res = info["largest_residual"] or {}
        lines.append(
            "largest residual vs the stride map: "
            + ", ".join(
                f"{k.replace('residual_', '')}={v:.2e}"
                for k, v in res.items()
                if v is not None and not k.startswith("planner")
            )
        )
        planner = {k: v for k, v in res.items() if v is not None and k.startswith("planner")}
        if planner:
            lines.append(
                "largest residual vs the planner's prediction: "
                + ", ".join(
                    f"{k.replace('planner_residual_', '')}={v:.2e}" for k, v in planner.items()
                )
            )
    for w in info["warnings"]:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


#: behaviour segments listed one line each in the text report (all of them in the JSON)
MAX_SEGMENT_LINES = 40


def _u_range(lo, hi) -> str:
    if lo is None or (lo == 0 and hi == 0):
        return "no thrust"
    return f"thrust {lo:+.4f}" if lo == hi else f"thrust {lo:+.4f}..{hi:+.4f}"


def _apex_text(a) -> str:
    return f"{a['speed_mps']:+.4f} m/s {a['height_m']:.4f} m"


#: pushes listed one line each in the text report (all of them in the JSON)
MAX_PUSH_LINES = 40


def _push_lines(info: dict) -> list[str]:
    """The pushes the sim applied (time, where, dv, energy) and refused, as text lines."""
    pushes, refused = info.get("pushes") or [], info.get("refused_pushes") or []
    if not (pushes or refused):
        return []
    total = sum(p["energy_J"] for p in pushes if p["energy_J"] is not None)
    lines = [
        f"pushes: {len(pushes)} applied (energy {total:+.6g} J in all), {len(refused)} refused"
    ]
    runs = info.get("runs", 1) > 1
    for p in pushes[:MAX_PUSH_LINES]:
        asked = "at the next flight" if p["stamp_s"] == 0 else f"stamped {p['stamp_s']:.6f} s"
        lines.append(
            f"  t={p['time_s']:.6f} s "
            + (f"run {p['run']} " if runs else "")
            + f"stride {p['stride']} {p['where']} ({asked}): dv=({p['dvx_mps']:+.4g}, "
            f"{p['dvz_mps']:+.4g}) m/s, energy {_f(p['energy_J'], '+.6g', 0)} J"
        )
    if len(pushes) > MAX_PUSH_LINES:
        lines.append(f"  ... {len(pushes) - MAX_PUSH_LINES} more pushes in analysis.json")
    for p in refused[:MAX_PUSH_LINES]:
        lines.append(f"  refused at t={p['t_s']:.6f} s: {p['reason']}")
    return lines


def _energy_lines(info: dict) -> list[str]:
    """The energy and the behaviours' targets as text lines."""
    e = info.get("energy")
    if not e:
        return []
    lines = []
    change = "-" if e["change_J"] is None else f"{e['change_J']:+.6g} J"
    balance = (
        ""
        if e["change_J"] is None
        else f" = thrust work {_f(e['thrust_work_J'], '+.6g', 0)} J + push energy "
        f"{_f(e['push_energy_J'], '+.6g', 0)} J ({_f(e['unexplained_J'], '+.2e', 0)} J "
        "unexplained)"
    )
    lines.append(
        f"energy: {e['start_J']:.6g} J at the first apex, {e['end_J']:.6g} J at the last; "
        f"change over the successful strides {change}{balance}; "
        f"{e['thrust_strides']} stride(s) with thrust"
        + ("" if not e["thrust_strides"] else f" ({_u_range(e['thrust_min'], e['thrust_max'])})")
        + (
            ""
            if e["largest_energy_residual_J"] is None
            else f"; largest |energy change - thrust work - push energy| of a stride "
            f"{e['largest_energy_residual_J']:.2e} J"
        )
    )
    per_run = e["per_run"] if len(e["per_run"]) > 1 or e["pushes"] else []
    for r in per_run[:MAX_SEGMENT_LINES]:
        if r["change_J"] is None:
            continue
        lines.append(
            f"  run {r['run']}: {r['start_J']:.6g} J at its first apex, {r['end_J']:.6g} J at its "
            f"last; over its {r['strides_ok']} successful strides {r['change_J']:+.6g} J = thrust "
            f"work {_f(r['thrust_work_J'], '+.6g', 0)} J + push energy "
            f"{_f(r['push_energy_J'], '+.6g', 0)} J ({_f(r['unexplained_J'], '+.2e', 0)} J "
            "unexplained)"
            + (
                ""
                if r["chain_complete"]
                else "; strides not ok between them: last - first differs from the change"
            )
        )
    if len(per_run) > MAX_SEGMENT_LINES:
        lines.append(f"  ... {len(per_run) - MAX_SEGMENT_LINES} more runs in analysis.json")
    lines.append(f"  energy datum: {e['datum']}")
    lines.append(
        "energy change per behaviour: "
        + ", ".join(
            f"{b} {'-' if v['energy_change_J'] is None else format(v['energy_change_J'], '+.6g')} "
            f"J ({v['strides']} strides"
            + (
                f", {v['thrust_strides']} with {_u_range(v['thrust_min'], v['thrust_max'])}"
                if v["thrust_strides"]
                else ""
            )
            + ")"
            for b, v in e["per_behavior"].items()
        )
    )
    segs = info.get("behavior_targets") or []
    if segs:
        lines.append("behaviours, their energy and where they settle:")
    for g in segs[:MAX_SEGMENT_LINES]:
        head = (
            f"  strides {g['first_stride']:>3}-{g['last_stride']:<3} {g['behavior']:<12} "
            f"{g['strides']} stride(s), {_u_range(g['thrust_min'], g['thrust_max'])}, energy "
            f"{g['energy_start_J']:.4f} -> "
            + ("-" if g["energy_end_J"] is None else f"{g['energy_end_J']:.4f} J")
            + ("" if g["energy_change_J"] is None else f" ({g['energy_change_J']:+.4g} J)")
        )
        parts = [head]
        if g["final_apex"]:
            parts.append(f"final apex {_apex_text(g['final_apex'])}")
        if g.get("top"):
            parts.append(f"top {_apex_text(g['top'])} at stride {g['top']['stride']}")
        if g.get("back_to_start"):
            b = g["back_to_start"]
            parts.append(
                f"back to its start apex within {abs(b['speed_mps']):.1e} m/s, "
                f"{abs(b['height_m']):.1e} m"
            )
        if g.get("energy_drift_J") is not None:
            parts.append(f"energy held within {g['energy_drift_J']:.2e} J")
        st = g["steady"]
        if st:
            ap = "; ".join(_apex_text(a) for a in st["apexes"])
            period = f"period {st['period']}, repeated {st['repeats']}x"
            if st["strides_to_settle"] == 0 and not st["in_next_behavior"]:
                parts.append(f"periodic from its first stride ({ap}; {period})")
            else:
                where = " (in the behaviour after it)" if st["in_next_behavior"] else ""
                parts.append(
                    f"settled after {st['strides_to_settle']} stride(s) at {ap}{where}, {period}: "
                    + (
                        "target reached (the final apex is the settled one)"
                        if g["reached"]
                        else "the final apex is not on it"
                        if g["reached"] is False
                        else "final apex unknown"
                    )
                )
        else:
            parts.append("no steady state in the recording")
        pred = g["prediction_of_final_apex"]
        if pred:
            parts.append(
                f"planner predicted the final apex within {abs(pred['residual_speed_mps']):.1e} "
                f"m/s, {abs(pred['residual_height_m']):.1e} m"
            )
        lines.append("; ".join(parts))
    if len(segs) > MAX_SEGMENT_LINES:
        lines.append(
            f"  ... {len(segs) - MAX_SEGMENT_LINES} more behaviour segments in analysis.json"
        )
    return lines
