"""The sim or the planner in its own process, as ``ros2 run`` starts it, with timing hooks.

    python bench/margin_nodes.py sim|planner OUT.json [--ros-args ...]

Runs ``slip_ros.nodes.sim.main`` / ``slip_ros.nodes.planner.main`` (the ``ros2 run``
entry points) after wrapping a few methods to note wall-clock times (``time.time()``, the
clock of DDS source and reception time stamps), and writes them to OUT.json when the
node's main returns (bench/bench_margin.py reads them):

sim      ``apex``: (stride, wall time the apex is published); ``commands``: (DDS source
         time stamp = the planner's publish, DDS reception time stamp, wall time of the
         callback) of each command; ``strides``: (stride, touchdown wall time, the
         command report's level, margin_s) of each real-time descent; ``cpu_s``, ``wall_s``
planner  ``apex``: wall time each /slip/apex callback starts; ``cpu_s``, ``wall_s``
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

OFFSET = time.time() - time.monotonic()  # time.monotonic() -> wall-clock time


def _stamps(info) -> tuple[float, float, float]:
    info = info or {}
    return (
        info.get("source_timestamp", 0) * 1e-9,
        info.get("received_timestamp", 0) * 1e-9,
        time.time(),
    )


def _hook_sim(log: dict) -> None:
    from slip_ros.nodes.sim.commands import CommandArbiter
    from slip_ros.nodes.sim.realtime import RealTimeDescent
    from slip_ros.nodes.sim.stepping import Stepper

    on_angle, on_leg = CommandArbiter.on_command, CommandArbiter.on_leg_command
    descent, apex = RealTimeDescent.run, Stepper.publish_apex

    def on_command(self, msg, info):
        log["commands"].append(_stamps(info))
        on_angle(self, msg, info)

    def on_leg_command(self, msg, info):
        log["commands"].append(_stamps(info))
        on_leg(self, msg, info)

    def publish_apex(self, open_window):
        log["apex"].append((self.hopper.index, time.time()))
        apex(self, open_window)

    def paced_descent(self, hopper, rule, rtf, *args):
        timeline, source = descent(self, hopper, rule, rtf, *args)
        wall0, sim0 = self.pacer.anchor
        td = (
            None
            if timeline.touchdown is None
            else OFFSET + wall0 + (timeline.touchdown.time - sim0) / rtf
        )
        values = source["values"]
        log["strides"].append(
            (
                values["stride"],
                td,
                int.from_bytes(source["level"], "little"),
                values.get("margin_s"),
            )
        )
        return timeline, source

    CommandArbiter.on_command, CommandArbiter.on_leg_command = on_command, on_leg_command
    RealTimeDescent.run = paced_descent
    Stepper.publish_apex = publish_apex


def _hook_planner(log: dict) -> None:
    from slip_ros.nodes.planner import Planner

    on_apex = Planner._on_apex

    def timed(self, msg):
        log["apex"].append(time.time())
        on_apex(self, msg)

    Planner._on_apex = timed


def main() -> int:
    which, out = sys.argv[1], Path(sys.argv[2])
    log = {"apex": [], "commands": [], "strides": []}
    (_hook_sim if which == "sim" else _hook_planner)(log)
    if which == "sim":
        from slip_ros.nodes.sim import main as node_main
    else:
        from slip_ros.nodes.planner import main as node_main
    t0 = time.monotonic()
    code = node_main(sys.argv[3:], prog=which)
    times = os.times()
    log.update(cpu_s=times.user + times.system, wall_s=time.monotonic() - t0, code=code)
    out.write_text(json.dumps(log))
    return code


if __name__ == "__main__":
    sys.exit(main())
