"""`slip-ros table build|show`: the planner's fixed-point lookup table."""

from __future__ import annotations

import json
from pathlib import Path

from ..planning.table import LookupTable, build_table
from ..resources import DEFAULT_TABLE, config_file
from .robot_args import (
    HelpFormatter,
    add_robot_args,
    check_output_file,
    fail,
    parser,
    print_json,
    robot_from_args,
)

__all__ = ["main"]


def main(argv=None, prog="slip-ros table") -> int:
    p = parser(prog, "Build or summarise a fixed-point lookup table.")
    sub = p.add_subparsers(dest="action", required=True)
    b = sub.add_parser(
        "build",
        help="compute a table for a robot",
        formatter_class=HelpFormatter,
        description="Compute a fixed-point lookup table for a robot (about a minute).",
    )
    b.add_argument(
        "--out",
        required=True,
        help="output .npz file, in an existing writable directory (refuses to overwrite unless "
        "--force)",
    )
    b.add_argument("--force", action="store_true", help="overwrite an existing file")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_robot_args(b)
    s = sub.add_parser(
        "show",
        help="summarise a table",
        formatter_class=HelpFormatter,
        description="Summarise a lookup table file.",
    )
    s.add_argument(
        "table", nargs="?", default=None, help=f"table file (default: the shipped {DEFAULT_TABLE})"
    )
    s.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    name = f"{prog} {args.action}"
    if args.action == "build":
        out = Path(args.out)
        try:
            check_output_file("--out", out, args.force)  # before the minute of work
            robot = robot_from_args(args)
        except ValueError as exc:
            return fail(name, str(exc))
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=1, unit="speed row", desc=f"table for R={robot.R:.1f}")

        def progress(done, total):
            bar.total = total
            bar.n = done
            bar.refresh()

        try:
            table = build_table(robot, progress=progress if bar else None)
        except ValueError as exc:
            return fail(name, str(exc))
        finally:
            if bar:
                bar.close()
        try:
            table.save(out)
        except OSError as exc:
            return fail(name, f"cannot write {out}: {exc.strerror or exc}")
        print(f"wrote {out}")
        return 0
    try:
        path = Path(args.table) if args.table else config_file(DEFAULT_TABLE)
        table = LookupTable.load(path)
    except (OSError, ValueError) as exc:
        return fail(name, str(exc))
    summary = {"file": str(path), **table.summary()}
    if args.json:
        print_json(summary)
    else:
        for k, v in summary.items():
            print(f"{k:>22}: {json.dumps(v) if isinstance(v, (dict, list)) else v}")
    return 0
