"""`slip-ros figures`: the paper's Figs. 2-10 as PNG and Table II as CSV and Markdown."""
from __future__ import annotations

import time

from .robot_args import APEX_LIMITS, add_robot_args, check_count, fail, parser, robot_from_args

__all__ = ["main", "MAX_GRID"]

#: Fig. 7 evaluates grid^2 strides at once (about 200 bytes each): 1000 is 10^6 strides,
#: some 200 MB and a minute of work.
MAX_GRID = 1000


def main(argv=None, prog="slip-ros figures") -> int:
    from ..figures import FIGURES
    p = parser(prog, "Reproduce the paper's figures (fig2 ... fig10 .png) and Table II "
                     "(table2.csv, table2.md) for a robot.")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--only", default=None,
                   help=f"comma-separated subset of {','.join(FIGURES)} (numbers like 2,7 also work)")
    p.add_argument("--grid", type=int, default=300,
                   help=f"Fig. 7 resolution: grid points per axis (speed and touchdown angle), 10 to {MAX_GRID}")
    p.add_argument("--height", type=float, default=0.35,
                   help=f"start apex height, m: above the leg length; {APEX_LIMITS}")
    p.add_argument("--obstacle-height", type=float, default=0.1,
                   help="obstacle height of Fig. 7's obstacle clearance line, m (positive)")
    add_robot_args(p)
    args = p.parse_args(argv)
    from ..figures import FigureSettings, make_figures, parse_only
    try:
        robot = robot_from_args(args)
        check_count("--grid", args.grid, 10, MAX_GRID, "Fig. 7 holds grid^2 strides in memory at once")
        try:
            robot.check_apex(0.0, args.height)
        except ValueError as exc:
            raise ValueError(f"--height {args.height:g}: {exc}") from None
        only = parse_only(args.only)
        settings = FigureSettings(robot=robot, height=args.height,
                                  obstacle_height=args.obstacle_height, grid=args.grid)
    except ValueError as exc:
        return fail(prog, str(exc))

    def log(name, paths, seconds):
        print(f"{name:>7}  {seconds:6.2f} s  " + "  ".join(str(x) for x in paths), flush=True)

    t0 = time.perf_counter()
    try:
        written = make_figures(settings, args.out, only, log)
    except (OSError, ValueError) as exc:
        return fail(prog, str(exc))
    print(f"wrote {len(written)} files in {time.perf_counter() - t0:.1f} s")
    return 0
