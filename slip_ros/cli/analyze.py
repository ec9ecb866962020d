"""`analyze`: offline analysis of a recorded bag (directory or .mcap), without ROS.

Reconstructs every stride from the sim's events (apex -> touchdown -> liftoff -> apex)
into a table (behaviour in force, the command that applied and its thrust, touchdown/
liftoff angles, apex speed, height and energy, the energy change, stance time, friction
ratios, outcome, Fig. 7 area, periodicity, residuals against the stride map re-run here
at the stride's thrust and against the planner's /slip/prediction), lists the behaviour
switches, the periodicity of each stretch, the energy (start, end, change per behaviour,
thrust range) and for each behaviour segment where its strides settle (steady state,
period, whether the behaviour's final apex is on it), and writes strides.csv,
analysis.json and PNG plots (path, apexes, energy, Fig. 7 map) to --out (default:
BAG_analysis next to the bag); on Linux the bag is read in a worker process while the
stance kernel loads here, and the worker goes on to draw the plots
(slip_ros.analysis.plot_worker).

The robot is not recorded in the bag: give it with --mass ... (default: the paper's
robot) or take it from the motion with --robot-from-bag; the parameters the motion
implies, and the sim's /slip/robot where recorded, are always checked against the robot
assumed.  A truncated bag (writer killed) is analysed as far as it was recovered; an
unreadable metadata.yaml is reported and the bag read from its .mcap files.  A sim
restarted during the recording (its time going back) is reported and each of its runs
analysed apart (column ``run``; stride numbers count on over the bag), as is each run a
/sim/reset starts while sim time runs on (the sim re-publishes /slip/robot after a
reset).  Each stride is rebuilt on the ground its foot lands on (the run's
/slip/terrain) and with the pushes the sim reports applying ("sim: push"), which are
listed with their energy; the energy balance (change = thrust work + push energy, datum
the world's z = 0) is given per run; each start apex is /slip/apex_true's where the bag
has one at its stamp, else /slip/apex's.  A bag of a robot in a namespace
(/robot1/slip/apex, ...) is analysed as one without; a bag holding several robots needs
--namespace.  Only the topics the analysis uses are read, their fields taken straight
from the CDR bytes (--decoder numpy; rclpy and mcap_ros2 decode every message,
slower).  Problems are printed one line each on stderr.
Exit status: 0 when something was analysed (strides; or, without /slip/apex, the body
path and the robot the motion implies), 1 when the bag was read but holds nothing to
analyse, 2 when it cannot be read or the options are bad.
"""

from __future__ import annotations

import functools
import gc
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

# what reading the bag needs; the rest of the analysis is imported in _analyze, after the
# worker's fork, while the worker reads
from ..analysis.events import DECODERS, EVENT_TOPICS, read_events
from ..analysis.plot_worker import PlotWorker, load_stance_kernel
from ..bag import BagError, BagReader
from ..bag.robots import robot_reader
from ..model.robot import PAPER_ROBOT, ROBOT_PARAMETERS, Robot
from .robot_args import add_robot_args, check_count, fail, parser, print_json, robot_from_args

if TYPE_CHECKING:
    from ..analysis.stride_table import StrideTable

__all__ = ["main", "default_output"]

#: allocations between the cyclic garbage collector's youngest-generation runs, in a run
GC_THRESHOLD = 50_000


def default_output(bag: Path) -> Path:
    """BAG_analysis beside the bag (directory DIR -> DIR_analysis, FILE.mcap -> FILE_analysis)."""
    bag = Path(bag)
    name = bag.name if bag.is_dir() else bag.stem
    return bag.parent / f"{name or 'bag'}_analysis"


def _strip_ros_args(argv: list[str]) -> list[str]:
    """Drop ``--ros-args ... [--]`` sections (a launch file may append them)."""
    out, skipping = [], False
    for a in argv:
        if a == "--ros-args":
            skipping = True
        elif skipping and a == "--":
            skipping = False
        elif not skipping:
            out.append(a)
    return out


def _table(ev, robot: Robot, period_tol: float) -> StrideTable:
    """The bag's strides, run by run, for ``robot``."""
    from ..analysis.stride_table import StrideTable
    from ..analysis.strides import reconstruct

    return StrideTable.concat([reconstruct(run, robot, period_tol) for run in ev.split()])


def _read(opts):
    """The bag's events, its robot's namespace and its metadata's error, and None; or
    None and why the bag cannot be read (as main reports it)."""
    try:
        reader = BagReader(opts.bag, without_metadata=True)
        reader, namespace = robot_reader(reader, opts.namespace)  # /robot1/slip/... as /slip/...
        ev = read_events(reader, opts.decoder)
    except (BagError, ValueError) as exc:
        return None, str(exc)
    except Exception as exc:  # an unreadable file the reader did not anticipate
        return None, f"{opts.bag}: cannot read the bag ({type(exc).__name__}: {exc})"
    return (ev, namespace, reader.metadata_error), None


def _plot_jobs(ev, table, tables, analysed: bool, out_dir: Path, opts) -> tuple[list, str | None]:
    """The figures to draw, as :class:`PlotWorker` jobs keyed by their ``outputs`` name:
    the path (one per run of a restarted sim), and with strides the apexes, the energy
    and the Fig. 7 map, its map computed here (the stance kernel is loaded here); and why
    the map cannot be made (then it is not among the jobs), or None."""
    jobs, refused = [], None
    if len(ev.split()) > 1:  # one path figure per run: each run keeps its own times
        offset = 0
        for run, part in zip(ev.split(), tables, strict=True):
            if part is not None:
                part.data["stride"] = part.column("stride") + offset  # as in the table
                offset += len(part)
            path = out_dir / f"path_run{run.run}.png"
            jobs.append(
                (f"path_plot_run{run.run}", "plot_path", (run, part, path), {"run": run.run})
            )
    else:
        jobs.append(("path_plot", "plot_path", (ev, table, out_dir / "path.png"), {}))
    if analysed:
        jobs.append(("apex_plot", "plot_apexes", (table, out_dir / "apexes.png"), {}))
        jobs.append(("energy_plot", "plot_energy", (table, out_dir / "energy.png"), {}))
        from ..analysis.map_data import map_data

        try:
            data = map_data(table, opts.map_grid, opts.obstacle_height)
        except ValueError as exc:  # e.g. a start apex the map cannot be made for
            refused = str(exc)
        else:
            args = (table, out_dir / "behavior_map.png")
            jobs.append(("map_plot", "plot_map", args, {"data": data}))
    return jobs, refused


def positive(text: str) -> float:
    """argparse type: a positive finite float."""
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(text)
    return value


def _parser(prog: str):
    p = parser(
        prog,
        "Offline analysis of a recorded slip_ros bag (directory or .mcap), without "
        "ROS: per-stride table, behaviours, energy and thrust, periodicity, targets, "
        "residuals, plots.",
    )
    p.add_argument("bag", help="bag directory (with metadata.yaml) or a single .mcap file")
    p.add_argument(
        "--out", default=None, help="output directory (default: BAG_analysis beside the bag)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--no-plots", action="store_true", help="write CSV and JSON only")
    add_robot_args(p)
    p.add_argument(
        "--robot-from-bag",
        action="store_true",
        help="use the robot the recorded motion implies instead of --mass ... "
        "(needs touchdowns, flights, /slip/leg and the sim's stride reports)",
    )
    p.add_argument(
        "--period-tol",
        type=positive,
        default=1e-4,
        help="apexes equal within this (m/s and m) for periodicity, the steady "
        "states of the behaviours and the Fig. 7 lines",
    )
    p.add_argument(
        "--warn-residual",
        type=positive,
        default=1e-5,
        help="warn when a stride map residual exceeds this (m/s or m)",
    )
    p.add_argument("--map-grid", type=int, default=120, help="Fig. 7 map points per axis")
    p.add_argument(
        "--obstacle-height",
        type=positive,
        default=0.1,
        help="obstacle height of the map's dark green line, m",
    )
    p.add_argument(
        "--namespace",
        default=None,
        metavar="NS",
        help="the robot to analyse, by its namespace (/robot1; / for none): needed "
        "when the bag holds several; default: the bag's only one",
    )
    p.add_argument(
        "--decoder",
        choices=DECODERS,
        default="numpy",
        help="how messages are decoded: numpy (the fields used, straight from the "
        "CDR bytes; default), rclpy or mcap_ros2 (every message, slower)",
    )
    return p


def main(args=None, prog=None) -> int:
    prog = prog or "analyze"
    argv = _strip_ros_args(list(sys.argv[1:] if args is None else args))
    opts = _parser(prog).parse_args(argv)
    try:
        check_count(
            "--map-grid",
            opts.map_grid,
            10,
            1000,
            "points per axis of the Fig. 7 map; 1000 x 1000 strides is about 200 MB",
        )
    except ValueError as exc:
        return fail(prog, str(exc))
    try:
        robot = robot_from_args(opts)
    except ValueError as exc:
        return fail(prog, f"bad robot: {exc}")
    source = (
        "the paper's robot (defaults)" if robot.same_as(PAPER_ROBOT) else "from the command line"
    )

    # the reading, the strides and matplotlib make millions of small objects: at the
    # default threshold (700) the cyclic collector ran some 500 times, 8 % of the run
    threshold = gc.get_threshold()
    gc.set_threshold(GC_THRESHOLD, *threshold[1:])
    # the worker starts now: it reads the bag while the stance kernel loads here, then
    # (with plots) loads matplotlib while the strides are rebuilt
    worker = PlotWorker(read=functools.partial(_read, opts), plots=not opts.no_plots)
    try:
        return _analyze(prog, opts, robot, source, worker)
    finally:
        worker.close()
        gc.set_threshold(*threshold)


def _analyze(prog: str, opts, robot: Robot, source: str, worker: PlotWorker) -> int:
    """main() after the options: read (``worker``), rebuild, report, draw."""
    from ..analysis.report import json_members, summary, text_report, write_csv, write_json
    from ..analysis.robot import (
        implied_robot,
        recorded_mismatches,
        recorded_robots,
        robot_mismatches,
    )
    from ..analysis.stride_table import StrideTable
    from ..analysis.strides import reconstruct

    if worker.forked:  # while the worker reads: the strides and the map need it
        load_stance_kernel()
    read, failure = worker.read()
    if failure is not None:
        return fail(prog, failure)
    ev, namespace, metadata_error = read

    errors: list[str] = []
    warnings: list[str] = list(ev.warnings)
    if metadata_error:
        errors.append(f"{metadata_error}; analysing the .mcap file(s) without it")
    for said in [
        w for w in ev.warnings if w.startswith(("the sim restarted", "the sim was reset"))
    ]:
        print(f"{prog}: warning: {ev.path}: {said}", file=sys.stderr)
    if ev.truncated:
        warnings.insert(0, f"truncated bag, analysed what was recovered: {ev.reason}")
        print(
            f"{prog}: warning: {ev.path}: truncated bag, analysed what was recovered ({ev.reason})",
            file=sys.stderr,
        )
    table = None
    tables = [None] * len(ev.split())
    strides_made = "/slip/apex" in ev.types and ev.has("/slip/apex")
    if opts.robot_from_bag:  # the robot first, from the strides on their own ground
        implied = implied_robot(
            ev, robot, _table(ev, robot, opts.period_tol) if strides_made else None
        )
        missing = [k for k in ROBOT_PARAMETERS if implied[k] is None]
        if missing:
            return fail(
                prog,
                f"{ev.path}: --robot-from-bag: the bag does not determine "
                f"{', '.join(missing)} (give them with the robot options instead)",
            )
        try:
            robot = Robot(**{k: implied[k].value for k in ROBOT_PARAMETERS})
        except ValueError as exc:
            return fail(prog, f"{ev.path}: --robot-from-bag: {exc}")
        source = "implied by the bag"
    recorded = recorded_robots(ev)
    warnings += recorded_mismatches(recorded, robot)
    missing = [t for t in EVENT_TOPICS if t not in ev.types]
    empty = [t for t in EVENT_TOPICS if t in ev.types and not ev.has(t)]
    topics = ", ".join(sorted(ev.counts)) or "none"
    if "/slip/apex" in missing or "/slip/apex" in empty:
        what = "no topic" if "/slip/apex" in missing else "no messages on"
        errors.append(
            f"{ev.path}: {what} /slip/apex in the bag (has {topics}): cannot reconstruct strides"
        )
    else:
        if missing:
            errors.append(
                f"{ev.path}: no topic {', '.join(missing)} in the bag (has {topics}): "
                "stride outcomes, angles and residuals unknown"
            )
        tables = [reconstruct(run, robot, opts.period_tol) for run in ev.split()]
        table = StrideTable.concat(tables)
        res = table.max_residual()
        big = [
            f"{k.replace('residual_', '').replace('_mps', '').replace('_m', '')} "
            f"{v:.3g} {'m/s' if k.endswith('mps') else 'm'}"
            for k, v in res.items()
            if v is not None and not k.startswith("planner") and v > opts.warn_residual
        ]
        if not opts.robot_from_bag:  # the robot the strides rebuilt on their ground imply
            implied = implied_robot(ev, robot, table)
        if big:
            warnings.append(
                f"large residuals against the stride map ({', '.join(big)} > "
                f"{opts.warn_residual:g}): the bag was probably recorded with "
                f"another robot than {robot.describe()}"
            )
        for r in table.rows():
            if r["outcome"] not in ("ok", "incomplete", "unknown"):
                run = f"run {r['run']}, " if len(ev.split()) > 1 else ""
                warnings.append(
                    f"stride {r['stride']} ({run}t={r['t_s']:.3f} s): {r['outcome']}"
                    + (f": {r['notes']}" if r["notes"] else "")
                )
        if table.commands_from_reports:
            warnings.append(
                f"{table.commands_from_reports} stride(s): the command the sim reports "
                "applying is not among the recorded command messages of the stride's "
                "window (not recorded, or a /slip/leg_command stamped with another time "
                "than the apex it answers): angle and thrust taken from the sim's report"
            )
        if "unknown" in table.behavior_counts():
            warnings.append("no /slip/behavior before some strides: their behaviour is unknown")

    if not opts.robot_from_bag:
        if table is None:
            implied = implied_robot(ev, robot)
        warnings += robot_mismatches(implied, robot)
    out_dir = Path(opts.out) if opts.out else default_output(Path(opts.bag))
    written: dict[str, str] = {}
    analysed = table is not None and len(table) > 0
    # without strides, the path and the implied robot are still something analysed
    anything = analysed or len(ev.state) > 0 or any(v is not None for v in implied.values())
    if anything:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return fail(prog, f"cannot create the output directory {out_dir}: {exc}")
    if analysed:
        written["csv"] = str(out_dir / "strides.csv")  # written while the figures are drawn
    plots = not opts.no_plots and (analysed or len(ev.state) > 0)
    if plots:
        jobs, map_refused = _plot_jobs(ev, table, tables, analysed, out_dir, opts)
        worker.draw(jobs)
    # while the figures are drawn: the CSV, the summary, the report and the JSON's table
    if analysed:
        write_csv(table, out_dir / "strides.csv")
    info = summary(ev, table, robot, source, implied, warnings, errors, opts.period_tol, recorded)
    info["namespace"] = namespace
    report = None if opts.json else text_report(info, table)
    members = json_members(table) if anything else None
    if plots:
        for (key, _, args, _), (_, value, refused) in zip(jobs, worker.results(), strict=True):
            if refused is None:
                written[key] = str(value)
            else:
                what = "Fig. 7 map" if key == "map_plot" else Path(args[-1]).name
                errors.append(f"{what} not drawn: {refused}")
        if map_refused is not None:  # e.g. a start apex the map cannot be made for
            errors.append(f"Fig. 7 map not drawn: {map_refused}")
        info["errors"] = list(errors)  # the report shows none of them
    if anything:
        written["json"] = str(out_dir / "analysis.json")
        info["outputs"] = written
        write_json(info, table, out_dir / "analysis.json", members)
    else:
        info["outputs"] = {}

    for e in errors:
        print(f"{prog}: error: {e}", file=sys.stderr)
    if opts.json:
        print_json(info)
    else:
        if namespace != "/":
            print(f"robot: namespace {namespace} (topics {namespace}/slip/...)")
        print(report)
        if written:
            print("wrote: " + ", ".join(written.values()))
    return 0 if anything else 1


if __name__ == "__main__":
    sys.exit(main())
