"""Table II: two strides by the analytic stance approximation beside the numerical stride
map and the paper's values, as CSV (long form) and Markdown."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ...model.analytic import TABLE_II_ROWS, table_ii
from ...model.robot import Robot

__all__ = ["write_table_ii"]


def write_table_ii(robot: Robot, csv_path: Path, md_path: Path) -> list[Path]:
    """Table II (two strides, mirror rule) as CSV (long form) and Markdown (one table per
    column)."""
    table = table_ii(robot)
    sources = ("paper", "analytic", "analytic_energy", "numeric")
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "apex", "variable", "unit", *sources])
        for name, col in table.items():
            for i, (apex, var, unit) in enumerate(TABLE_II_ROWS):
                w.writerow([name, apex, var, unit, *(_csv_value(col[k], i) for k in sources)])
    lines = [
        "# Table II: two-cycle SLIP calculations",
        "",
        f"Robot: {robot.describe()}. Mirror rule at the next touchdown "
        "($\\gamma_{td,n+1} = -\\gamma_{lo,n}$).",
        "",
        "- **paper**: the values printed in the paper (its analytic calculation);",
        "- **analytic**: the analytic stance approximation (Geyer et al. 2005), liftoff velocity "
        "from the differentiated formulas;",
        "- **analytic (E)**: the same, horizontal liftoff speed from energy conservation;",
        "- **numeric**: the numerical stride map (tight DOP853 integration).",
        "",
    ]
    for name, col in table.items():
        speed, height, angle = col["start"]
        lines += [
            f"## {name}: start {speed:g} m/s, {height:g} m, {angle:g} deg",
            "",
            "| apex | variable | paper | analytic | analytic (E) | numeric |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for i, (apex, var, unit) in enumerate(TABLE_II_ROWS):
            digits = 2 if unit == "deg" else 3
            cells = [_md_value(col[k], i, digits + (k != "paper")) for k in sources]
            lines.append(f"| {apex} | {var} ({unit}) | " + " | ".join(cells) + " |")
        lines.append("")
    md_path.write_text("\n".join(lines))
    return [csv_path, md_path]


def _csv_value(values, i):
    if values is None or not math.isfinite(values[i]):
        return ""
    return repr(float(values[i]))


def _md_value(values, i, digits):
    if values is None or not math.isfinite(values[i]):
        return "–"
    return f"{values[i]:.{digits}f}"
