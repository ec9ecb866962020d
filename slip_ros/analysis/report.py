"""Outputs of the analysis: the summary dict, CSV and JSON files, the text report.

JSON is strict (NaN written as null).  CSV: one row per stride, the columns of
:data:`slip_ros.analysis.strides.COLUMNS` (units in the names), floats in full
precision, empty where undefined.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from ..model.robot import Robot
from .events import BagEvents
from .strides import COLUMNS, StrideTable

__all__ = ["summary", "write_csv", "write_json", "text_report", "clean"]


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


def summary(ev: BagEvents, table: StrideTable | None, robot: Robot, robot_source: str,
            implied: dict, warnings: list[str], errors: list[str]) -> dict:
    """What ``--json`` prints: counts, runs of the sim (restarts: where its time went
    back), strides, behaviours, switches, stretches, the largest residuals, the robot,
    the recovery flag, warnings and errors."""
    out = {
        "bag": ev.path,
        "truncated": ev.truncated,
        "recovered": ev.truncated,
        "recovery": ev.reason if ev.truncated else None,
        "duration_s": ev.end - ev.start,
        "topics": dict(sorted(ev.counts.items())),
        "runs": len(ev.split()),
        "restarts": list(ev.restarts),
        "strides": 0, "strides_ok": 0, "outcomes": {}, "behaviors": {}, "switches": [],
        "stretches": [], "largest_residual": None,
        "robot": {"assumed": robot.to_dict(), "source": robot_source, "R": robot.R,
                  "implied_by_bag": {k: (v.to_dict() if v else None) for k, v in implied.items()}},
        "warnings": list(warnings),
        "errors": list(errors),
    }
    if table is not None:
        outcomes: dict[str, int] = {}
        for o in table.data["outcome"]:
            outcomes[o] = outcomes.get(o, 0) + 1
        out.update(strides=len(table), strides_ok=int(table.ok.sum()), outcomes=outcomes,
                   behaviors=table.behavior_counts(), switches=table.switches,
                   stretches=[s.to_dict() for s in table.stretches],
                   largest_residual=table.max_residual())
    return clean(out)


def write_csv(table: StrideTable, path: Path) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(list(COLUMNS))
        for row in table.rows():
            w.writerow(["" if isinstance(v, float) and not math.isfinite(v) else
                        (repr(v) if isinstance(v, float) else v) for v in row.values()])
    return path


def write_json(info: dict, table: StrideTable | None, path: Path) -> Path:
    doc = dict(info)
    doc["columns"] = {name: {"unit": unit, "description": text}
                      for name, (unit, text) in COLUMNS.items()}
    doc["table"] = table.rows() if table is not None else []
    with open(path, "w", encoding="utf-8") as f:
        json.dump(clean(doc), f, indent=1, allow_nan=False)
        f.write("\n")
    return path


def _f(v, fmt: str, width: int) -> str:
    return f"{'-':>{width}}" if v is None or (isinstance(v, float) and not math.isfinite(v)) \
        else f"{v:{fmt}}".rjust(width)


def text_report(info: dict, table: StrideTable | None) -> str:
    """The human-readable report: the stride table, then the summary."""
    lines = []
    runs = info.get("runs", 1) > 1                        # a run column where the sim restarted
    if table is not None and len(table):
        lines.append((f"{'run':>3} " if runs else "") + f"{'stride':>6} {'t s':>8}  {'behaviour':<14} {'v0 m/s':>8} {'y0 m':>7} "
                     f"{'td deg':>8} {'lo deg':>8} {'stance s':>8} {'v1 m/s':>8} {'y1 m':>7} "
                     f"{'CoF map':>7} {'CoF rec':>7} {'area':>4} {'per':>3}  {'outcome':<11} "
                     f"{'res v m/s':>9} {'res y m':>9}")
        for r in table.rows():
            lines.append(
                (f"{r['run']:>3} " if runs else "") + f"{r['stride']:>6} {_f(r['t_s'], '.3f', 8)}  {r['behavior']:<14} "
                f"{_f(r['speed_mps'], '+.4f', 8)} {_f(r['height_m'], '.4f', 7)} "
                f"{_f(r['touchdown_deg'], '+.3f', 8)} {_f(r['liftoff_deg'], '+.3f', 8)} "
                f"{_f(r['stance_time_s'], '.4f', 8)} {_f(r['next_speed_mps'], '+.4f', 8)} "
                f"{_f(r['next_height_m'], '.4f', 7)} {_f(r['friction_model'], '.3f', 7)} "
                f"{_f(r['friction_measured'], '.3f', 7)} {r['area'] or '-':>4} "
                f"{_f(r['period'], '.0f', 3)}  {r['outcome']:<11} "
                f"{_f(r['residual_speed_mps'], '.1e', 9)} {_f(r['residual_height_m'], '.1e', 9)}"
                + (f"  {r['notes']}" if r['notes'] else ""))
        lines.append("")
    rb = info["robot"]
    a = rb["assumed"]
    lines.append(f"bag: {info['bag']} ({sum(info['topics'].values())} messages, "
                 f"{info['duration_s']:.3f} s)" + (f"; RECOVERED: {info['recovery']}"
                                                   if info["recovered"] else ""))
    lines.append(f"robot assumed ({rb['source']}): m={a['mass']:g} kg, k={a['stiffness']:g} N/m, "
                 f"l0={a['leg_length']:g} m, g={a['gravity']:g} m/s^2, CoF={a['cof']:g} "
                 f"(R={rb['R']:.4g})")
    implied = {k: v for k, v in rb["implied_by_bag"].items() if v}
    if implied:
        lines.append("robot implied by the bag: " + ", ".join(
            f"{k}={v['value']:.6g}" for k, v in implied.items()))
    if info["strides"]:
        outcomes = ", ".join(f"{v} {k}" for k, v in info["outcomes"].items())
        lines.append(f"strides: {info['strides']} ({outcomes})")
        lines.append("behaviours: " + ", ".join(f"{k} {v}" for k, v in info["behaviors"].items()))
        for s in info["switches"]:
            lines.append(f"  switch at stride {s['stride']} (t={s['t_s']:.3f} s): {s['from']} -> {s['to']}")
        for s in info["stretches"]:
            ap = "; ".join(f"{p['speed_mps']:+.4f} m/s {p['height_m']:.4f} m" for p in s["period_apexes"])
            lines.append(f"  strides {s['first_stride']:>3}-{s['last_stride']:<3} {s['behavior']:<14} "
                         f"{s['periodicity']}" + (f" ({ap})" if ap else ""))
        res = info["largest_residual"] or {}
        lines.append("largest residual vs the stride map: " + ", ".join(
            f"{k.replace('residual_', '')}={v:.2e}" for k, v in res.items()
            if v is not None and not k.startswith("planner")))
        planner = {k: v for k, v in res.items() if v is not None and k.startswith("planner")}
        if planner:
            lines.append("largest residual vs the planner's prediction: " + ", ".join(
                f"{k.replace('planner_residual_', '')}={v:.2e}" for k, v in planner.items()))
    for w in info["warnings"]:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
