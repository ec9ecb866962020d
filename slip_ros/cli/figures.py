"""`slip-ros figures`: the paper's Figs. 2-10 as PNG, Table II as CSV and Markdown, and the
energy figure (energy.png, energy.csv: strides the energy planner needs to each target apex)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from .robot_args import APEX_LIMITS, add_robot_args, check_count, fail, parser, robot_from_args

__all__ = ["main", "MAX_GRID", "MAX_ENERGY_GRID"]

#: Fig. 7 evaluates grid^2 strides at once (about 200 bytes each): 1000 is 10^6 strides,
#: some 200 MB and a minute of work.
MAX_GRID = 1000
#: the energy figure plans energy_grid^2 transitions, ~0.07 s each on one core: 60 is
#: 3600 plans, some 4 minutes on one core.
MAX_ENERGY_GRID = 60
DEFAULT_ENERGY_GRID = 25


def _cpus() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def main(argv=None, prog="slip-ros figures") -> int:
    from ..studies.figures import FIGURES

    p = parser(
        prog,
        "Reproduce the paper's figures (fig2 ... fig10 .png) and Table II "
        "(table2.csv, table2.md) for a robot, and the energy figure (energy.png, energy.csv).",
    )
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument(
        "--only",
        default=None,
        help=f"comma-separated subset of {','.join(FIGURES)} (numbers like 2,7 also work)",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=300,
        help="Fig. 7 resolution: grid points per axis (speed and touchdown angle), 10 to "
        f"{MAX_GRID}",
    )
    p.add_argument(
        "--energy-grid",
        type=int,
        default=DEFAULT_ENERGY_GRID,
        help="energy figure resolution: target points per axis (speed -2.5..4 m/s, height "
        f"0.30..0.55 m), 3 to {MAX_ENERGY_GRID}; 25 takes ~35 s on 2 cores",
    )
    cpus = _cpus()
    p.add_argument(
        "--jobs",
        type=int,
        default=min(2, cpus),
        help=f"worker processes of the energy figure's plans, 1 to {cpus} (this machine's cores)",
    )
    p.add_argument(
        "--table",
        default=None,
        help="lookup table file of the energy figure (default: the shipped table; for another "
        "robot one is built first, some 15 s)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--height",
        type=float,
        default=0.35,
        help=f"start apex height, m: above the leg length; {APEX_LIMITS}",
    )
    p.add_argument(
        "--obstacle-height",
        type=float,
        default=0.1,
        help="obstacle height of Fig. 7's obstacle clearance line, m (positive)",
    )
    add_robot_args(p)
    args = p.parse_args(argv)
    from ..studies.figures import FigureSettings, check_energy, make_figures, parse_only

    try:
        robot = robot_from_args(args)
        check_count(
            "--grid", args.grid, 10, MAX_GRID, "Fig. 7 holds grid^2 strides in memory at once"
        )
        check_count(
            "--energy-grid",
            args.energy_grid,
            3,
            MAX_ENERGY_GRID,
            "the energy figure plans energy-grid^2 transitions, ~0.07 s each",
        )
        check_count("--jobs", args.jobs, 1, cpus, "worker processes, at most one per core")
        if args.table is not None and not Path(args.table).is_file():
            raise ValueError(f"--table {args.table}: no such file")
        try:
            robot.check_apex(0.0, args.height)
        except ValueError as exc:
            raise ValueError(f"--height {args.height:g}: {exc}") from None
        only = parse_only(args.only)
        settings = FigureSettings(
            robot=robot,
            height=args.height,
            obstacle_height=args.obstacle_height,
            grid=args.grid,
            energy_grid=args.energy_grid,
            table=args.table,
            jobs=args.jobs,
        )
        if "energy" in only:  # before the other figures' work
            try:
                check_energy(settings)
            except OSError as exc:
                raise ValueError(
                    f"lookup table {args.table or '(shipped)'}: {exc.strerror or exc}"
                ) from None
            except ValueError as exc:
                raise ValueError(f"{exc}; leave the energy figure out with --only") from None
    except ValueError as exc:
        return fail(prog, str(exc))

    bars = {}

    def progress(stage, done, total):
        if args.no_progress:
            return
        bar = bars.get(stage)
        if bar is None:
            from tqdm import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: the energy plans fork workers
            desc = {"energy": "energy figure: plans", "table": f"lookup table for R={robot.R:.1f}"}[
                stage
            ]
            bar = bars[stage] = tqdm(
                total=total,
                unit=" plans" if stage == "energy" else " speed rows",
                desc=desc,
                mininterval=0.5,
                leave=False,
            )
        bar.update(done - bar.n)  # drawn at most every 0.5 s
        if done >= total:
            bar.close()

    def log(name, paths, seconds):
        print(f"{name:>7}  {seconds:6.2f} s  " + "  ".join(str(x) for x in paths), flush=True)

    t0 = time.perf_counter()
    try:
        written = make_figures(settings, args.out, only, log, progress)
    except (OSError, ValueError) as exc:
        return fail(prog, str(exc))
    finally:
        for bar in bars.values():
            bar.close()
    print(f"wrote {len(written)} files in {time.perf_counter() - t0:.1f} s")
    return 0
