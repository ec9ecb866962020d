"""`slip-ros table2`: the paper's Table II, printed values beside the analytic and numerical maps.

Two strides from each start apex, mirror rule at the next touchdowns (gamma_td,n+1 =
-gamma_lo,n).  SI units: m/s, m, deg, s, rad/s.
"""

from __future__ import annotations

import math

from ..model.analytic import TABLE_II_COLUMNS, TABLE_II_ROWS, table_ii
from .robot_args import fail, parse_with_robot, parser, print_json, robot_from_args

__all__ = ["main", "format_table"]

_SOURCES = (
    ("paper", "paper"),
    ("analytic", "analytic"),
    ("analytic_energy", "analytic+E"),
    ("numeric", "numeric"),
)
_WIDTH = 12


def _cell(value, digits: int) -> str:
    text = "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"
    return f"{text:>{_WIDTH}}"


def _digits(key: str, unit: str) -> int:
    """The paper prints 3 decimals (2 for angles); computed values get one more."""
    return (2 if unit == "deg" else 3) + (key != "paper")


def format_table(table: dict) -> str:
    """One block per Table II column: rows as in the paper, one column per source."""
    lines = []
    for name, col in table.items():
        speed, height, angle = col["start"]
        lines.append(f"{name}: start {speed:g} m/s, {height:g} m, touchdown {angle:g} deg")
        head = f"{'':6} {'variable':18}" + "".join(f"{label:>{_WIDTH}}" for _, label in _SOURCES)
        lines += [head, "-" * len(head)]
        previous = None
        for i, (apex, var, unit) in enumerate(TABLE_II_ROWS):
            tag = apex if apex != previous else ""
            previous = apex
            lines.append(
                f"{tag:6} {var + ' (' + unit + ')':18}"
                + "".join(
                    _cell(None if col[key] is None else col[key][i], _digits(key, unit))
                    for key, _ in _SOURCES
                )
            )
        lines.append("")
    lines.append(
        "paper: printed values; analytic: stance approximation (Geyer et al. 2005) with the "
        "liftoff velocity from its derivatives;\nanalytic+E: same, horizontal liftoff "
        "speed from energy conservation; numeric: the stride map (stride.stride)."
    )
    return "\n".join(lines)


def _json_value(v):
    return None if v is None or not math.isfinite(v) else v


def main(argv=None, prog="slip-ros table2") -> int:
    p = parser(
        prog,
        "The paper's Table II: two strides by the analytic stance approximation "
        "and by the numerical stride map, beside the paper's printed values.",
    )
    args = parse_with_robot(p, argv)
    try:
        robot = robot_from_args(args)
        table = table_ii(robot)
    except ValueError as exc:
        return fail(prog, str(exc))
    if args.json:
        rows = [{"apex": a, "variable": v, "unit": u} for a, v, u in TABLE_II_ROWS]
        print_json(
            {
                "robot": robot.to_dict(),
                "relative_stiffness": robot.R,
                "rows": rows,
                "columns": {
                    name: {
                        "start": dict(
                            zip(("speed", "height", "touchdown_angle"), col["start"], strict=True)
                        ),
                        **{
                            key: (None if col[key] is None else [_json_value(v) for v in col[key]])
                            for key, _ in _SOURCES
                        },
                    }
                    for name, col in table.items()
                },
            }
        )
    else:
        print(f"robot: {robot.describe()}")
        if table[next(iter(TABLE_II_COLUMNS))]["paper"] is None:
            print("(not the paper's robot: its printed values are not shown)")
        print(format_table(table))
    return 0
