"""The robustness study's outputs: the per-configuration table, the CSV, the JSON (with
the settings) and the directory of all three with the survival figure."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict
from pathlib import Path

from ...planning.foothold import FOOT_MARGIN, LOOKAHEAD
from ...planning.policies import gain_to_deg_per_mps
from .plot import plot_survival
from .settings import NOISE_UNIT, PUSH_RATE, Row, StudySettings, disturbance

__all__ = [
    "CSV_COLUMNS",
    "format_table",
    "settings_dict",
    "write_csv",
    "study_json",
    "write_outputs",
]

CSV_COLUMNS = (
    "sweep",
    "policy",
    "terrain_known",
    "amplitude",
    "push",
    "noise",
    "runs",
    "strides",
    "survival",
    "median_strides",
    "speed_error",
    "energy_drift",
    "faults",
)


def _disturbance_text(row: Row) -> str:
    if row.sweep == "terrain":
        return f"+-{100 * row.amplitude:g} % l0"
    if row.sweep == "push":
        return f"{row.push:g} m/s"
    return f"x{row.noise:g}"


def _variant(row: Row) -> str:
    if row.policy in ("table", "table_thrust"):
        return f"{row.policy} ({'known' if row.terrain_known else 'blind'})"
    return row.policy


def format_table(rows: list[Row]) -> str:
    """The per-configuration table: survival, median strides to the first fault, speed
    error (m/s RMS over the surviving strides), energy drift (J RMS), first faults."""
    head = (
        f"{'sweep':<8} {'disturbance':>12}  {'policy':<22} {'survival':>8} {'median':>7} "
        f"{'speed err':>9} {'E drift':>8}  first faults"
    )
    units = f"{'':<8} {'':>12}  {'':<22} {'':>8} {'strides':>7} {'m/s RMS':>9} {'J RMS':>8}"
    out = [head, units, "-" * len(head)]
    last = None
    for r in rows:
        if last is not None and (r.sweep, disturbance(r)) != last:
            out.append("")
        last = (r.sweep, disturbance(r))
        by_count = sorted(r.faults.items(), key=lambda kv: -kv[1])
        faults = ", ".join(f"{k} {v}" for k, v in by_count) or "-"
        err = f"{r.speed_error:9.3f}" if math.isfinite(r.speed_error) else f"{'-':>9}"
        out.append(
            f"{r.sweep:<8} {_disturbance_text(r):>12}  {_variant(r):<22} "
            f"{100 * r.survival:7.1f}% {r.median_strides:7.0f} {err} "
            f"{r.energy_drift:8.3f}  {faults}"
        )
    return "\n".join(out)


def settings_dict(settings: StudySettings) -> dict:
    s = settings
    return {
        "robot": s.robot.to_dict(),
        "relative_stiffness": s.robot.R,
        "start_speed": s.speed,
        "start_height": s.height,
        "runs": s.runs,
        "strides": s.strides,
        "amplitudes": list(s.amplitudes),
        "pushes": list(s.pushes),
        "noise": list(s.noise),
        "terrain": s.terrain,
        "block_length": s.block_length,
        "seed": s.seed,
        "raibert_gain": s.raibert_gain,
        "raibert_gain_deg_per_mps": gain_to_deg_per_mps(s.raibert_gain, s.robot.velocity_scale),
        "retraction_rate": s.retraction_rate,
        "retraction_apex_deg": (
            None if s.retraction_apex is None else math.degrees(s.retraction_apex)
        ),
        "retraction_gain": s.retraction_gain,
        "retraction_rate_deg_per_s": (
            math.degrees(s.retraction_rate) / math.sqrt(s.robot.leg_length / s.robot.gravity)
        ),
        "deadbeat_speed": s.deadbeat_speed,
        "deadbeat_height": s.deadbeat_height,
        "deadbeat_speed_mps": s.deadbeat_speed * s.robot.velocity_scale,
        "deadbeat_height_m": s.deadbeat_height * s.robot.leg_length,
        "variants": [list(v) for v in s.variants],
        "push_rate": PUSH_RATE,
        "noise_unit": {
            "speed_mps": NOISE_UNIT[0],
            "height_m": NOISE_UNIT[1],
            "angle_deg": math.degrees(NOISE_UNIT[2]),
        },
        "foot_margin": FOOT_MARGIN,
        "lookahead": LOOKAHEAD,
        "units": "amplitude and block_length in l0, push in m/s, noise in levels of "
        "noise_unit, speed_error m/s RMS, energy_drift J RMS (deadbeat: from its own nominal "
        "apex, deadbeat_speed sqrt(g l0) and deadbeat_height l0)",
    }


def write_csv(rows: list[Row], path: Path) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            d = asdict(r)
            d["faults"] = ";".join(f"{k}={v}" for k, v in sorted(r.faults.items()))
            w.writerow([d[c] for c in CSV_COLUMNS])
    return path


def study_json(settings: StudySettings, rows: list[Row], seconds: float | None = None) -> dict:
    out = {"settings": settings_dict(settings), "results": [r.json_row() for r in rows]}
    if seconds is not None:
        out["seconds"] = round(seconds, 2)
    return out


def write_outputs(
    settings: StudySettings, rows: list[Row], out_dir, seconds: float | None = None
) -> list[Path]:
    """robustness.png, .csv and .json in ``out_dir`` (made if missing); their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_survival(settings, rows, out / "robustness.png"),
        write_csv(rows, out / "robustness.csv"),
    ]
    with open(out / "robustness.json", "w") as fh:
        json.dump(study_json(settings, rows, seconds), fh, indent=2, allow_nan=False)
        fh.write("\n")
    paths.append(out / "robustness.json")
    return paths
