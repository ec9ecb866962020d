"""`slip-ros simulate`: strides from a start apex under a touchdown policy, as a table or JSON."""

from __future__ import annotations

import math

from ..model.simulate import MAX_STRIDES, simulate_si
from ..planning.policies import DEADBEAT_HEIGHT, DEADBEAT_SPEED, Reference, scalar_policy
from .robot_args import (
    add_apex_args,
    apex_robot,
    check_angle,
    check_count,
    fail,
    parse_with_robot,
    parser,
    print_json,
)

__all__ = ["main", "format_table"]

_COLUMNS = [
    ("stride", "stride", "{:d}"),
    ("td angle", "touchdown_angle", "{:+.3f}"),
    ("lo angle", "liftoff_angle", "{:+.3f}"),
    ("stance s", "stance_time", "{:.4f}"),
    ("flight s", "flight_time", "{:.4f}"),
    ("apex m/s", "apex_speed", "{:+.4f}"),
    ("apex m", "apex_height", "{:.4f}"),
    ("apex x m", "apex_x", "{:.4f}"),
    ("CoF need", "friction_ratio", "{:.3f}"),
    ("thrust", "thrust", "{:+.4f}"),
    ("dE J", "energy_change", "{:+.4f}"),
    ("ground m", "ground_height", "{:+.4f}"),
    ("E J", "energy", "{:.4f}"),
    ("outcome", "outcome", "{}"),
]


def format_table(records: list[dict]) -> str:
    """Fixed-width per-stride table (angles deg, SI units)."""
    head = "  ".join(f"{name:>9}" for name, _, _ in _COLUMNS)
    rows = [head, "-" * len(head)]
    for r in records:
        cells = []
        for _, key, fmt in _COLUMNS:
            value = r.get(key)
            cells.append(f"{'-' if value is None else fmt.format(value):>9}")
        rows.append("  ".join(cells))
    return "\n".join(rows)


#: the largest push (m/s) a --push may give: beyond it the apex leaves the stride maps' limits
MAX_PUSH = 100.0


def _push(text: str) -> tuple[float, float, float]:
    """'T,DVX,DVZ' -> (s, m/s, m/s); ValueError naming the value and the reason."""
    parts = text.split(",")
    try:
        t, dvx, dvz = (float(p) for p in parts)
    except ValueError:
        raise ValueError(
            f"--push {text!r}: expected T,DVX,DVZ (s, m/s, m/s), three numbers"
        ) from None
    if not (t >= 0 and t < 1e6):
        raise ValueError(f"--push {text!r}: the time must lie in [0, 1e6) s, got {t!r}")
    for name, value in (("DVX", dvx), ("DVZ", dvz)):
        if not abs(value) <= MAX_PUSH:
            raise ValueError(
                f"--push {text!r}: {name} must be finite and at most {MAX_PUSH:g} m/s in size, "
                f"got {value!r}"
            )
    return t, dvx, dvz


def main(argv=None, prog="slip-ros simulate") -> int:
    p = parser(prog, "Simulate SLIP strides from an apex with a touchdown policy.")
    add_apex_args(p)
    p.add_argument(
        "--angle",
        type=float,
        default=None,
        help="touchdown angle of the first stride, deg from the vertical, in (-90, 90) "
        "(default: the 1st-order fixed point of the start apex)",
    )
    p.add_argument(
        "--policy",
        choices=["fixed", "mirror", "deadbeat"],
        default="fixed",
        help="fixed: same angle every stride; mirror: next touchdown = -liftoff angle; "
        "deadbeat: the time-based deadbeat schedule (blind; its own angle and thrust, from "
        "the apex speed and the touchdown time, back to its nominal apex "
        f"{DEADBEAT_SPEED:g} sqrt(g l0), {DEADBEAT_HEIGHT:g} l0)",
    )
    p.add_argument(
        "--thrust",
        type=float,
        default=0.0,
        help="rest-length change at maximum compression every stride, a fraction of the leg "
        "length, |thrust| <= --max-thrust (> 0 pumps energy in, < 0 takes it out)",
    )
    p.add_argument("--strides", type=int, default=6, help=f"number of strides, 1 to {MAX_STRIDES}")
    p.add_argument(
        "--terrain",
        default=None,
        metavar="FILE",
        help="YAML file 'steps: [[x, height], ...]' (m): the ground is at height from x on, 0 "
        "before the first step; x from the start apex (default: flat ground)",
    )
    p.add_argument(
        "--push",
        action="append",
        default=[],
        metavar="T,DVX,DVZ",
        help="a velocity change DVX, DVZ (m/s) at sim time T (s, from the start apex), in "
        "flight or at the liftoff after it; may repeat",
    )
    args = parse_with_robot(p, argv)
    try:
        robot = apex_robot(args)
        check_count(
            "--strides",
            args.strides,
            1,
            MAX_STRIDES,
            "a few ms of integration and about 1 KB of output each",
        )
        if args.angle is not None:
            check_angle("--angle", args.angle)
        robot.check_thrust(args.thrust, "--thrust")
        if args.policy == "deadbeat" and args.thrust != 0.0:
            raise ValueError(
                f"--thrust {args.thrust:g}: policy deadbeat chooses its own thrust at each "
                "touchdown; give no --thrust"
            )
        if args.policy == "deadbeat" and args.angle is not None:
            raise ValueError(
                f"--angle {args.angle:g}: policy deadbeat chooses its own touchdown angle; "
                "give no --angle"
            )
        terrain = None
        if args.terrain is not None:
            from ..model.terrain import Terrain

            terrain = Terrain.from_yaml(args.terrain).check_bounds(robot.leg_length, " m")
        pushes = [_push(text) for text in args.push]
        angle = args.angle
        if args.policy == "deadbeat":
            policy = scalar_policy(
                "deadbeat",
                Reference(
                    angle=0.0,
                    deadbeat_speed=DEADBEAT_SPEED,
                    deadbeat_height=DEADBEAT_HEIGHT,
                    R=robot.R,
                    cof=robot.cof,
                    max_thrust=robot.max_thrust,
                ),
            )
            angle = math.degrees(policy(0, args.speed / robot.velocity_scale, 0.0, None))
        else:
            if angle is None:
                from ..planning.fixed_points import fixed_point_angles_si

                angles = fixed_point_angles_si(robot, args.speed, args.height)
                if not angles:
                    raise ValueError(
                        f"no 1st-order fixed point at {args.speed} m/s, {args.height} m; "
                        "give --angle"
                    )
                angle = min(angles, key=abs)
            policy = scalar_policy(args.policy, Reference(angle=math.radians(angle)))
        records = simulate_si(
            robot,
            args.speed,
            args.height,
            angle,
            policy,
            args.strides,
            args.thrust,
            terrain,
            pushes,
        )
    except ValueError as exc:
        return fail(prog, str(exc))
    if args.json:
        print_json(
            {
                "robot": robot.to_dict(),
                "relative_stiffness": robot.R,
                "start": {"speed": args.speed, "height": args.height, "touchdown_angle": angle},
                "policy": args.policy,
                "thrust": args.thrust,
                "terrain": args.terrain,
                "pushes": [{"time": t, "dvx": dx, "dvz": dz} for t, dx, dz in pushes],
                "strides": records,
            }
        )
    else:
        print(f"robot: {robot.describe()}")
        if args.policy == "deadbeat":
            d = policy.design
            print(
                f"start apex: {args.speed:g} m/s, {args.height:g} m; policy deadbeat: nominal "
                f"apex {d.speed * robot.velocity_scale:.4g} m/s, "
                f"{d.height * robot.leg_length:.4g} m, design range "
                f"{d.low[0] * robot.leg_length:+.4g} .. {d.high[0] * robot.leg_length:+.4g} m "
                "of ground change; the angle and thrust where the foot meets the ground"
            )
        else:
            print(
                f"start apex: {args.speed:g} m/s, {args.height:g} m; first touchdown "
                f"{angle:.4f} deg; policy {args.policy}; thrust {args.thrust:g} l0 every stride"
            )
        print(format_table(records))
    return 0 if records[-1]["outcome"] == "ok" else 1
