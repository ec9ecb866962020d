"""Command-line options shared by the offline tools: the robot, the start apex, checks."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path

from ..model.robot import MAX_APEX_ENERGY, MAX_RELATIVE_STIFFNESS, PAPER_ROBOT, Robot

__all__ = [
    "add_robot_args",
    "robot_from_args",
    "add_apex_args",
    "check_apex_args",
    "parse_with_robot",
    "apex_robot",
    "JSON_HELP",
    "parser",
    "fail",
    "print_json",
    "check_angle",
    "check_count",
    "check_output_file",
    "APEX_LIMITS",
]

#: the --json help of the verbs that print a table
JSON_HELP = "print JSON instead of the table"

#: The apex limits of the stride maps, for help texts.
APEX_LIMITS = (
    f"0 < height and g*height + speed^2/2 <= {MAX_APEX_ENERGY:g} g*l0 "
    f"(paper robot: |speed| <= {PAPER_ROBOT.velocity_scale * math.sqrt(2 * MAX_APEX_ENERGY):.0f} "
    f"m/s, height <= {PAPER_ROBOT.leg_length * MAX_APEX_ENERGY:.0f} m)"
)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults appended to option help, once: not where the help already states its
    default, nor for options without one (None, False, '')."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (
            "default" in text.lower()
            or action.default in (None, False, "")
            or action.default is argparse.SUPPRESS
        ):
            return text
        return super()._get_help_string(action)


def add_robot_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        f"robot (the paper's unless given; R = k*l0/(m*g) at most {MAX_RELATIVE_STIFFNESS:g})"
    )
    g.add_argument("--mass", type=float, default=PAPER_ROBOT.mass, help="body mass, kg")
    g.add_argument(
        "--stiffness", type=float, default=PAPER_ROBOT.stiffness, help="leg stiffness, N/m"
    )
    g.add_argument(
        "--leg-length", type=float, default=PAPER_ROBOT.leg_length, help="leg rest length l0, m"
    )
    g.add_argument("--gravity", type=float, default=PAPER_ROBOT.gravity, help="gravity, m/s^2")
    g.add_argument(
        "--cof", type=float, default=PAPER_ROBOT.cof, help="toe-ground friction coefficient"
    )
    g.add_argument(
        "--max-thrust",
        type=float,
        default=PAPER_ROBOT.max_thrust,
        help="actuator limit of the per-stride rest-length change, a fraction of the leg length",
    )


def robot_from_args(args) -> Robot:
    return Robot(
        mass=args.mass,
        stiffness=args.stiffness,
        leg_length=args.leg_length,
        gravity=args.gravity,
        cof=args.cof,
        max_thrust=args.max_thrust,
    )


def add_apex_args(p: argparse.ArgumentParser, speed: float = 1.0, height: float = 0.35) -> None:
    p.add_argument("--speed", type=float, default=speed, help="apex horizontal speed, m/s (signed)")
    p.add_argument("--height", type=float, default=height, help=f"apex height, m; {APEX_LIMITS}")


def check_apex_args(robot: Robot, args) -> None:
    """--speed and --height against the limits of the stride maps (ValueError naming both)."""
    try:
        robot.check_apex(args.speed, args.height)
    except ValueError as exc:
        raise ValueError(f"--speed {args.speed:g} --height {args.height:g}: {exc}") from None


def parse_with_robot(p: argparse.ArgumentParser, argv, json_help: str = JSON_HELP):
    """Add --json and the robot's options (a verb's last options, in this order) to ``p``
    and parse ``argv``."""
    p.add_argument("--json", action="store_true", help=json_help)
    add_robot_args(p)
    return p.parse_args(argv)


def apex_robot(args) -> Robot:
    """The robot of the options, --speed and --height checked against its stride maps
    (ValueError naming them)."""
    robot = robot_from_args(args)
    check_apex_args(robot, args)
    return robot


def check_angle(name: str, deg: float) -> float:
    if not (math.isfinite(deg) and -90.0 < deg < 90.0):
        raise ValueError(
            f"{name} {deg:g}: a touchdown angle lies in (-90, 90) deg from the vertical"
        )
    return deg


def check_count(name: str, value: int, low: int, high: int, why: str) -> int:
    if not low <= value <= high:
        raise ValueError(f"{name} {value}: must be from {low} to {high} ({why})")
    return value


def check_output_file(name: str, path: Path, force: bool) -> None:
    """Before any work: the file can be written (its directory exists and is writable,
    it is not a directory, and it does not exist unless force)."""
    if path.is_dir():
        raise ValueError(f"{name} {path} is a directory; give a file name")
    if path.exists() and not force:
        raise ValueError(f"{path} exists; give --force to overwrite it")
    parent = path.parent
    if not parent.is_dir():
        raise ValueError(f"{name} {path}: directory {parent} does not exist")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{name} {path}: the file is not writable")
    try:  # the one sure test: create a file there
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".slip-ros-probe-"):
            pass
    except OSError as exc:
        raise ValueError(
            f"{name} {path}: cannot write in {parent} ({exc.strerror or exc})"
        ) from None


class Parser(argparse.ArgumentParser):
    """argparse with negative numbers in every float spelling taken as values
    (``--speed -1e3``, ``--angle -inf``), as newer Pythons' argparse does, so that they
    reach the range checks instead of failing as unknown options."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(
            r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$|^-(?:inf|infinity|nan)$", re.IGNORECASE
        )

    def error(self, message):
        """One line, not argparse's usage block: the bad argument and where to look."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    return Parser(prog=prog, description=description, formatter_class=HelpFormatter)


def fail(prog: str, message: str) -> int:
    """Print a one-line error and return the exit status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
