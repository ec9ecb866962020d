"""`slip-ros fixed-point`: the 1st-order fixed-point touchdown angle(s) of an apex."""

from __future__ import annotations

import math

import numpy as np

from ..planning.fixed_points import DEFAULT_ANGLES, fixed_points
from .robot_args import add_apex_args, apex_robot, fail, parse_with_robot, parser, print_json

__all__ = ["main"]


def main(argv=None, prog="slip-ros fixed-point") -> int:
    p = parser(
        prog,
        "1st-order fixed points: touchdown angles whose next apex equals this apex "
        "(searched over -80..80 deg; friction checked after detection).",
    )
    add_apex_args(p)
    args = parse_with_robot(p, argv, "print JSON (key 'angles', deg)")
    try:
        robot = apex_robot(args)
        fp = fixed_points(
            args.speed / robot.velocity_scale, args.height / robot.leg_length, robot.R
        )
    except ValueError as exc:
        return fail(prog, str(exc))
    order = np.argsort(fp.angle)
    rows = [
        {
            "angle": math.degrees(fp.angle[i]),
            "liftoff_angle": math.degrees(fp.liftoff_angle[i]),
            "friction_ratio": float(fp.friction_ratio[i]),
            "feasible": bool(fp.friction_ratio[i] <= robot.cof),
        }
        for i in order
    ]
    if args.json:
        print_json(
            {
                "speed": args.speed,
                "height": args.height,
                "robot": robot.to_dict(),
                "relative_stiffness": robot.R,
                "angles": [r["angle"] for r in rows],
                "fixed_points": rows,
                "searched_deg": [math.degrees(DEFAULT_ANGLES[0]), math.degrees(DEFAULT_ANGLES[-1])],
            }
        )
        return 0 if rows else 1
    print(f"robot: {robot.describe()}; apex {args.speed:g} m/s, {args.height:g} m")
    if not rows:
        print("no 1st-order fixed point in -80..80 deg")
        return 1
    for r in rows:
        print(
            f"touchdown {r['angle']:+.4f} deg  liftoff {r['liftoff_angle']:+.4f} deg  "
            f"CoF needed {r['friction_ratio']:.3f}  {'feasible' if r['feasible'] else 'slips'} at "
            f"CoF {robot.cof:g}"
        )
    return 0
