"""`slip-ros robustness`: the Monte Carlo robustness study (studies.robustness) of every
touchdown policy on random terrain, under pushes and with noise; a table, or JSON, and
with --out the figure, CSV and JSON."""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from pathlib import Path

from .robot_args import (
    JSON_HELP,
    add_apex_args,
    add_robot_args,
    check_apex_args,
    check_count,
    fail,
    parser,
    print_json,
    robot_from_args,
)

__all__ = [
    "main",
    "parse_list",
    "MAX_RUNS",
    "MAX_STRIDES",
    "MAX_RUN_STRIDES",
    "MAX_WORK",
    "MAX_VALUES",
]

MAX_RUNS = 5000
MAX_STRIDES = 10000
#: runs x strides of one configuration: 10 times the default 200 x 1000
MAX_RUN_STRIDES = 2_000_000
#: strides of the whole study (configurations x runs x strides): the default is 1.9e7,
#: some 1.5 minutes on 2 cores; 1e8 is about 8 minutes
MAX_WORK = 100_000_000
MAX_VALUES = 20
MAX_AMPLITUDE = 0.5  # l0
#: the deadbeat policy's nominal apex: speeds (m/s) and heights (l0) --deadbeat-* take
DEADBEAT_SPEEDS_MPS = (1.0, 5.0)
DEADBEAT_HEIGHTS_L0 = (1.5, 4.0)
MAX_PUSH = 3.0  # m/s
MAX_NOISE = 50.0  # levels
BLOCK_LENGTHS = (0.05, 20.0)  # l0


def _cpus() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def parse_list(
    name: str,
    text: str,
    low: float,
    high: float,
    what: str,
    allow_low: bool = True,
    allow_empty: bool = False,
) -> tuple:
    """'A1,A2,...' -> sorted unique floats in [low, high] (low excluded unless allow_low);
    '' -> () when allow_empty.  ValueError naming the value and the range."""
    text = text.strip()
    if not text:
        if allow_empty:
            return ()
        raise ValueError(f"{name} is empty: give comma-separated {what}")
    values = []
    for part in text.split(","):
        try:
            x = float(part)
        except ValueError:
            raise ValueError(
                f"{name} {part.strip()!r}: not a number (comma-separated {what})"
            ) from None
        ok = math.isfinite(x) and (low <= x if allow_low else low < x) and x <= high
        if not ok:
            rng = f"[{low:g}, {high:g}]" if allow_low else f"({low:g}, {high:g}]"
            raise ValueError(f"{name} {part.strip()}: each value must lie in {rng} ({what})")
        values.append(x)
    values = sorted(set(values))
    if len(values) > MAX_VALUES:
        raise ValueError(f"{name}: {len(values)} values, at most {MAX_VALUES}")
    return tuple(values)


def main(argv=None, prog="slip-ros robustness") -> int:
    from ..studies.robustness import (
        DEADBEAT_HEIGHT,
        DEADBEAT_SPEED,
        DEFAULT_AMPLITUDES,
        DEFAULT_BLOCK_LENGTH,
        DEFAULT_NOISE,
        DEFAULT_PUSHES,
        NOISE_UNIT,
        PUSH_RATE,
        RAIBERT_GAIN,
        RETRACTION_APEX,
        RETRACTION_RATE,
        TERRAINS,
        VARIANTS,
    )

    cpus = _cpus()
    p = parser(
        prog,
        "Monte Carlo robustness study on the batch stride map: N runs x S strides per policy "
        "(fixed, mirror, raibert, table, table_thrust, retraction, deadbeat; the table ones with "
        "terrain known and blind) on random block terrain, under pushes and with noise. A run "
        "ends at its first fault. Prints survival, median strides to the first fault, speed "
        "error and energy drift.",
    )
    names = list(dict.fromkeys(p for p, _ in VARIANTS))
    p.add_argument(
        "--policies",
        default=",".join(names),
        help=f"comma-separated policies to run, of {', '.join(names)} (default: all; the table "
        "ones with terrain known and blind)",
    )
    p.add_argument("--runs", type=int, default=200, help=f"runs per configuration, 1 to {MAX_RUNS}")
    p.add_argument(
        "--strides",
        type=int,
        default=1000,
        help=f"strides per run, 1 to {MAX_STRIDES} (runs x strides at most {MAX_RUN_STRIDES:.0e})",
    )
    p.add_argument(
        "--amplitudes",
        default=",".join(f"{a:g}" for a in DEFAULT_AMPLITUDES),
        help=f"random-terrain amplitudes, fractions of l0 (block heights uniform in +-A), each in "
        f"[0, {MAX_AMPLITUDE:g}]",
    )
    p.add_argument(
        "--block-length",
        type=float,
        default=DEFAULT_BLOCK_LENGTH,
        help=f"length of the terrain blocks, fraction of l0, {BLOCK_LENGTHS[0]:g} to "
        f"{BLOCK_LENGTHS[1]:g} (0.5: shorter than a stride, ~1.1 l0, so every touchdown meets a "
        "new height)",
    )
    p.add_argument(
        "--terrain",
        choices=TERRAINS,
        default="blocks",
        help="blocks: random blocks along x, a foot meeting a step's face stumbles; levels: a new "
        "random flat level every stride, no faces (the ground changes of Wu & Geyer 2013)",
    )
    p.add_argument(
        "--pushes",
        default=",".join(f"{a:g}" for a in DEFAULT_PUSHES),
        help=f"push sizes, m/s, each in (0, {MAX_PUSH:g}] ('' for none): flat ground, a push in a "
        f"random sagittal direction after the apex with probability {PUSH_RATE:g} per stride",
    )
    p.add_argument(
        "--noise",
        default=",".join(f"{a:g}" for a in DEFAULT_NOISE),
        help=f"noise levels, each in (0, {MAX_NOISE:g}] ('' for none): flat ground, Gaussian "
        f"noise of level x ({NOISE_UNIT[0]:g} m/s, {1000 * NOISE_UNIT[1]:g} mm) on the apex the "
        f"policy is given and level x {math.degrees(NOISE_UNIT[2]):g} deg on the touchdown angle",
    )
    p.add_argument(
        "--raibert-gain",
        type=float,
        default=None,
        help=f"raibert gain k, deg of touchdown angle per m/s of speed error, 0 to 100 (default "
        f"{RAIBERT_GAIN:g} rad per sqrt(g l0), 10.4 deg per m/s for the paper's robot)",
    )
    p.add_argument(
        "--retraction-rate",
        type=float,
        default=None,
        help=f"retraction policy: the leg's backward rotation in flight, deg/s, 0 to 2000 (default "
        f"{RETRACTION_RATE:g} rad per sqrt(l0/g), 171 deg/s for the paper's robot)",
    )
    p.add_argument(
        "--retraction-apex",
        type=float,
        default=None,
        help="retraction policy: the leg angle at the apex, deg from the vertical, -50 to 50 "
        "(default: the angle whose flat-ground touchdown from the start apex is its fixed-point "
        "angle)",
    )
    p.add_argument(
        "--deadbeat-speed",
        type=float,
        default=None,
        help=f"deadbeat policy: its nominal apex speed, m/s, {DEADBEAT_SPEEDS_MPS[0]:g} to "
        f"{DEADBEAT_SPEEDS_MPS[1]:g} (default {DEADBEAT_SPEED:g} sqrt(g l0), 1.97 m/s for the "
        "paper's robot); its runs start there",
    )
    p.add_argument(
        "--deadbeat-height",
        type=float,
        default=None,
        help=f"deadbeat policy: its nominal apex height, m, above {DEADBEAT_HEIGHTS_L0[0]:g} and "
        f"at most {DEADBEAT_HEIGHTS_L0[1]:g} leg lengths (default {DEADBEAT_HEIGHT:g} l0, "
        "0.6875 m for the paper's robot)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the terrain, pushes and noise, 0 to 2^63-1"
    )
    add_apex_args(p)
    p.add_argument(
        "--table",
        default=None,
        help="lookup table file (default: the shipped one; for another robot one is built, ~15 s)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=min(2, cpus),
        help=f"processes, 1 to {cpus} (this machine's cores); the results do not depend on it",
    )
    p.add_argument(
        "--out", default=None, help="directory for robustness.png, robustness.csv, robustness.json"
    )
    p.add_argument("--json", action="store_true", help=JSON_HELP)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_robot_args(p)
    args = p.parse_args(argv)

    from ..studies.robustness import (
        StudySettings,
        format_table,
        run_parallel,
        study_json,
        write_outputs,
    )

    try:
        robot = robot_from_args(args)
        check_count("--runs", args.runs, 1, MAX_RUNS, "runs are simulated together, ~1 KB each")
        check_count("--strides", args.strides, 1, MAX_STRIDES, "strides per run")
        if args.runs * args.strides > MAX_RUN_STRIDES:
            raise ValueError(
                f"--runs {args.runs} x --strides {args.strides} = {args.runs * args.strides} "
                f"strides per configuration, at most {MAX_RUN_STRIDES}"
            )
        check_count("--seed", args.seed, 0, 2**63 - 1, "numpy's seed")
        check_count("--jobs", args.jobs, 1, cpus, "processes, at most one per core")
        amplitudes = parse_list(
            "--amplitudes", args.amplitudes, 0.0, MAX_AMPLITUDE, "fractions of l0"
        )
        pushes = parse_list(
            "--pushes", args.pushes, 0.0, MAX_PUSH, "m/s", allow_low=False, allow_empty=True
        )
        noise = parse_list(
            "--noise", args.noise, 0.0, MAX_NOISE, "levels", allow_low=False, allow_empty=True
        )
        if not (
            math.isfinite(args.block_length)
            and BLOCK_LENGTHS[0] <= args.block_length <= BLOCK_LENGTHS[1]
        ):
            raise ValueError(
                f"--block-length {args.block_length:g}: must lie in [{BLOCK_LENGTHS[0]:g}, "
                f"{BLOCK_LENGTHS[1]:g}] (fraction of l0)"
            )
        gain = RAIBERT_GAIN
        if args.raibert_gain is not None:
            if not (math.isfinite(args.raibert_gain) and 0 <= args.raibert_gain <= 100):
                raise ValueError(
                    f"--raibert-gain {args.raibert_gain:g}: must lie in [0, 100] deg per m/s"
                )
            gain = math.radians(args.raibert_gain) * robot.velocity_scale
        rate = RETRACTION_RATE
        if args.retraction_rate is not None:
            if not (math.isfinite(args.retraction_rate) and 0 <= args.retraction_rate <= 2000):
                raise ValueError(
                    f"--retraction-rate {args.retraction_rate:g}: must lie in [0, 2000] deg/s"
                )
            rate = math.radians(args.retraction_rate) * math.sqrt(robot.leg_length / robot.gravity)
        apex = RETRACTION_APEX
        if args.retraction_apex is not None:
            if not (math.isfinite(args.retraction_apex) and -50 <= args.retraction_apex <= 50):
                raise ValueError(
                    f"--retraction-apex {args.retraction_apex:g}: must lie in [-50, 50] deg"
                )
            apex = math.radians(args.retraction_apex)
        variants = _variants(args.policies, VARIANTS)
        db_speed = DEADBEAT_SPEED
        if args.deadbeat_speed is not None:
            lo, hi = DEADBEAT_SPEEDS_MPS
            if not (math.isfinite(args.deadbeat_speed) and lo <= args.deadbeat_speed <= hi):
                raise ValueError(
                    f"--deadbeat-speed {args.deadbeat_speed:g}: must lie in [{lo:g}, {hi:g}] m/s"
                )
            db_speed = args.deadbeat_speed / robot.velocity_scale
        db_height = DEADBEAT_HEIGHT
        if args.deadbeat_height is not None:
            y = args.deadbeat_height / robot.leg_length
            lo, hi = DEADBEAT_HEIGHTS_L0
            if not (math.isfinite(y) and lo < y <= hi):
                raise ValueError(
                    f"--deadbeat-height {args.deadbeat_height:g}: must lie in "
                    f"({lo * robot.leg_length:g}, {hi * robot.leg_length:g}] m ({lo:g} to {hi:g} "
                    "leg lengths)"
                )
            db_height = y
        check_apex_args(robot, args)
        if not args.speed > 0:
            raise ValueError(
                f"--speed {args.speed:g}: the study runs forwards, give a positive speed"
            )
        if not args.height > robot.leg_length:
            raise ValueError(
                f"--height {args.height:g}: the start apex must be above the leg length "
                f"{robot.leg_length:g} m"
            )
        settings = StudySettings(
            robot=robot,
            speed=args.speed,
            height=args.height,
            runs=args.runs,
            strides=args.strides,
            amplitudes=amplitudes,
            pushes=pushes,
            noise=noise,
            block_length=args.block_length,
            terrain=args.terrain,
            seed=args.seed,
            raibert_gain=gain,
            retraction_rate=rate,
            retraction_apex=apex,
            deadbeat_speed=db_speed,
            deadbeat_height=db_height,
            variants=variants,
        )
        work = len(settings.configs()) * args.runs * args.strides
        if work > MAX_WORK:
            raise ValueError(
                f"{len(settings.configs())} configurations x {args.runs} runs x {args.strides} "
                f"strides = {work:.3g} strides, at most {MAX_WORK:.0e} (fewer runs, strides or "
                "sweep values)"
            )
        out = Path(args.out) if args.out else None
        if out is not None:  # before the minute of work
            if out.exists() and not out.is_dir():
                raise ValueError(f"--out {out}: exists and is not a directory")
            where = out if out.is_dir() else out.parent
            if not where.is_dir():
                raise ValueError(f"--out {out}: directory {where} does not exist")
            if not os.access(where, os.W_OK | os.X_OK):
                raise ValueError(f"--out {out}: {where} is not writable")
        table = _table(args, robot)
    except (OSError, ValueError) as exc:
        return fail(prog, str(exc))

    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        tqdm.monitor_interval = 0  # no monitor thread: the study forks workers
        bar = tqdm(
            total=args.strides * args.jobs,
            unit=" strides",
            desc="robustness study",
            mininterval=0.5,
            leave=False,
        )

    def progress(done, total, alive):
        if bar is not None:
            bar.total = total
            bar.set_postfix_str(f"{alive} runs alive", refresh=False)
            bar.update(done - bar.n)

    t0 = time.perf_counter()
    try:
        rows = run_parallel(settings, table, args.jobs, progress)
    except (RuntimeError, ValueError) as exc:
        return fail(prog, str(exc))
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    written = []
    if out is not None:
        try:
            written = write_outputs(settings, rows, out, seconds)
        except OSError as exc:
            return fail(prog, f"--out {out}: {exc.strerror or exc}")
    if args.json:
        print_json(study_json(settings, rows, seconds))
        return 0
    ground = (
        f"blocks {args.block_length:g} l0 long"
        if args.terrain == "blocks"
        else "a new level every stride"
    )
    print(
        f"robot: {robot.describe()}; start apex {args.speed:g} m/s, {args.height:g} m; "
        f"{args.runs} runs x {args.strides} strides per configuration; terrain: {ground}; seed "
        f"{args.seed}"
    )
    print(format_table(rows))
    total = sum(r.strides_done for r in rows)
    print(
        f"{len(rows)} configurations, {total} strides in {seconds:.1f} s ({total / seconds:,.0f} "
        f"strides/s, {args.jobs} process{'es' if args.jobs > 1 else ''})"
    )
    for path in written:
        print(f"wrote {path}")
    return 0


def _variants(text: str, variants: tuple) -> tuple:
    """--policies 'a,b' -> the study's variants of those policies, in the study's order."""
    names = list(dict.fromkeys(p for p, _ in variants))
    want = [part.strip() for part in text.split(",") if part.strip()]
    if not want:
        raise ValueError(f"--policies is empty: give comma-separated names of {', '.join(names)}")
    for name in want:
        if name not in names:
            raise ValueError(f"--policies {name!r}: not one of {', '.join(names)}")
    return tuple(v for v in variants if v[0] in want)


def _table(args, robot):
    """The lookup table for the robot: --table, else the shipped one, else built (~15 s)."""
    from ..planning.table import LookupTable, build_table
    from ..resources import DEFAULT_TABLE, config_file

    if args.table is not None:
        if not Path(args.table).is_file():
            raise ValueError(f"--table {args.table}: no such file")
        table = LookupTable.load(args.table)
        table.check_robot(replace(robot, max_thrust=table.robot.max_thrust))
        return table
    table = LookupTable.load(str(config_file(DEFAULT_TABLE)))
    if table.robot.same_as(replace(robot, max_thrust=table.robot.max_thrust)):
        return table
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(
            total=1, unit=" speed rows", desc=f"lookup table for R={robot.R:.1f}", leave=False
        )

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    try:
        return build_table(
            replace(robot, max_thrust=table.robot.max_thrust), progress=progress if bar else None
        )
    finally:
        if bar is not None:
            bar.close()
