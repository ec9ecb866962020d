"""Command-line options shared by the offline tools: the robot and the start apex."""
from __future__ import annotations

import argparse
import json
import sys

from ..model.robot import PAPER_ROBOT, Robot

__all__ = ["add_robot_args", "robot_from_args", "add_apex_args", "parser", "fail", "print_json"]


def add_robot_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("robot (defaults: the paper's robot)")
    g.add_argument("--mass", type=float, default=PAPER_ROBOT.mass, help="body mass, kg (default %(default)s)")
    g.add_argument("--stiffness", type=float, default=PAPER_ROBOT.stiffness, help="leg stiffness, N/m (default %(default)s)")
    g.add_argument("--leg-length", type=float, default=PAPER_ROBOT.leg_length, help="leg rest length l0, m (default %(default)s)")
    g.add_argument("--gravity", type=float, default=PAPER_ROBOT.gravity, help="gravity, m/s^2 (default %(default)s)")
    g.add_argument("--cof", type=float, default=PAPER_ROBOT.cof, help="toe-ground friction coefficient (default %(default)s)")


def robot_from_args(args) -> Robot:
    return Robot(mass=args.mass, stiffness=args.stiffness, leg_length=args.leg_length,
                 gravity=args.gravity, cof=args.cof)


def add_apex_args(p: argparse.ArgumentParser, speed: float = 1.0, height: float = 0.35) -> None:
    p.add_argument("--speed", type=float, default=speed, help="apex horizontal speed, m/s (default %(default)s)")
    p.add_argument("--height", type=float, default=height, help="apex height, m (default %(default)s)")


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=prog, description=description,
                                   formatter_class=argparse.ArgumentDefaultsHelpFormatter)


def fail(prog: str, message: str) -> int:
    """Print a one-line error and return the exit status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
