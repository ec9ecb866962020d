"""`slip-ros demo`: the bringup as fast as possible, driven by real service calls.

A client node in the same process calls the planner's behaviour services in the order of
the script, each followed by a number of strides, and prints a line per stride
(behaviour, apex speed and height, touchdown angle).  Everything is recorded; the bag's
path is printed at the end.  Script syntax: ``behavior[=value]:strides,...``; a value
sets the behaviour's planner parameter before the call (speed, target: target_speed m/s;
height: target_height m; jump: jump_height m; reverse: reverse_speed m/s; shuttle:
shuttle_speed m/s; clear_obstacle: obstacle_height m).  The default runs the paper's
behaviours, then with the thrust speeds up to 2 m/s, climbs to 0.45 m and slows back
down to 1 m/s at 0.35 m:
``run:6,jump:5,run:5,clear_obstacle:5,run:5,reverse:5,run:6,shuttle:6,run:4,``
``speed=2.0:6,height=0.45:5,speed=1.0:5,height=0.35:5,run:4``.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
import threading
import time
from collections import deque

from ..topics import BEHAVIORS
from .robot_args import fail, parser

__all__ = [
    "main",
    "parse_script",
    "DEFAULT_SCRIPT",
    "MAX_STEP_STRIDES",
    "SCRIPT_PARAMETERS",
    "BEHAVIOR_TIMEOUT",
]

#: s of wall time the demo waits at most for the planner's latched /slip/behavior once its
#: client spins (it arrives within a few ms; the guard ends a hang with one line)
BEHAVIOR_TIMEOUT = 30.0
#: Most strides one script item waits for (the demo runs as fast as possible, about
#: 50 strides/s: 10000 strides are a few minutes; the bag grows by about 10 KB a stride).
MAX_STEP_STRIDES = 10_000
DEFAULT_SCRIPT = (
    "run:6,jump:5,run:5,clear_obstacle:5,run:5,reverse:5,run:6,shuttle:6,run:4,"
    "speed=2.0:6,height=0.45:5,speed=1.0:5,height=0.35:5,run:4"
)
#: behaviour -> the planner parameter a script value sets
SCRIPT_PARAMETERS = {
    "speed": "target_speed",
    "target": "target_speed",
    "height": "target_height",
    "jump": "jump_height",
    "reverse": "reverse_speed",
    "shuttle": "shuttle_speed",
    "clear_obstacle": "obstacle_height",
}


def parse_script(text: str) -> list[tuple[str, int, tuple[str, float] | None]]:
    """'run:5,speed=2.0:3' -> [('run', 5, None), ('speed', 3, ('target_speed', 2.0))];
    ValueError naming the bad item."""
    steps = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        head, _, count = item.partition(":")
        name, eq, value = head.partition("=")
        if name not in BEHAVIORS:
            raise ValueError(
                f"script item {item!r}: unknown behaviour {name!r} (one of {', '.join(BEHAVIORS)})"
            )
        setting = None
        if eq:
            if name not in SCRIPT_PARAMETERS:
                raise ValueError(
                    f"script item {item!r}: {name} takes no value (values go with "
                    f"{', '.join(SCRIPT_PARAMETERS)})"
                )
            try:
                number = float(value)
            except ValueError:
                raise ValueError(f"script item {item!r}: value {value!r} is not a number") from None
            if not math.isfinite(number):
                raise ValueError(f"script item {item!r}: value {value!r} is not finite")
            setting = (SCRIPT_PARAMETERS[name], number)
        try:
            n = int(count) if count else 5
        except ValueError:
            raise ValueError(
                f"script item {item!r}: stride count {count!r} is not an integer"
            ) from None
        if not 1 <= n <= MAX_STEP_STRIDES:
            raise ValueError(
                f"script item {item!r}: stride count must be from 1 to {MAX_STEP_STRIDES}"
            )
        steps.append((name, n, setting))
    if not steps:
        raise ValueError("the script is empty")
    return steps


class _Client:
    """Service calls and the live stride print-out, over DDS like any other node."""

    def __init__(self, node, quiet: bool):
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        from ..nodes.common import event_qos, leg_angle_from_quaternion

        self.node = node
        self.quiet = quiet
        self.leg_length = None  # m, of the bringup's robot (for the thrust)
        self.cv = threading.Condition()
        self.apexes = 0
        self.behavior = "?"
        self.behavior_known = threading.Event()
        self.recent = deque(maxlen=8)  # (sim time, speed, height, index) of recent apexes
        self._angle = leg_angle_from_quaternion
        self.clients = {b: node.create_client(Trigger, f"planner/{b}") for b in BEHAVIORS}
        self._req = Trigger.Request
        self._params = None
        node.create_subscription(Odometry, "slip/apex", self._on_apex, event_qos())
        node.create_subscription(Odometry, "slip/touchdown", self._on_touchdown, event_qos())
        from sensor_msgs.msg import JointState

        self.thrusts = {}  # apex sim time (stamp of /slip/leg_command) -> thrust
        node.create_subscription(JointState, "slip/leg_command", self._on_leg_command, event_qos())
        node.create_subscription(
            String,
            "slip/behavior",
            self._on_behavior,
            QoSProfile(
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            ),
        )

    def _on_leg_command(self, msg):
        # a malformed command (fewer positions than names) is the sim's to refuse: shown as far
        # as it goes
        given = dict(zip(msg.name, msg.position, strict=False))
        if "leg_length" in given and self.leg_length:
            with self.cv:
                self.thrusts[round(self._time(msg), 6)] = (
                    given["leg_length"] / self.leg_length - 1.0
                )

    def _on_behavior(self, msg):
        self.behavior = msg.data
        self.behavior_known.set()

    @staticmethod
    def _time(msg) -> float:
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def _on_apex(self, msg):
        with self.cv:
            # stride k starts at the k-th apex (0 = the first), as `slip-ros analyze` numbers them
            self.recent.append(
                (self._time(msg), msg.twist.twist.linear.x, msg.pose.pose.position.z, self.apexes)
            )
            self.apexes += 1
            self.cv.notify_all()

    def _on_touchdown(self, msg):
        t_td = self._time(msg)
        with self.cv:
            before = [a for a in self.recent if a[0] < t_td]
        if self.quiet or not before:
            return
        t, v, z, index = before[-1]
        with self.cv:
            thrust = self.thrusts.pop(round(t, 6), 0.0)
        print(
            f"stride {index:4d}  t={t:8.3f} s  {self.behavior:<15} apex {v:+7.4f} m/s "
            f"{z:7.4f} m   touchdown {math.degrees(self._angle(msg.pose.pose.orientation)):+8.3f} "
            f"deg   thrust {thrust:+.4f}",
            flush=True,
        )

    def wait_behavior(self, timeout: float) -> bool:
        """Until the latched /slip/behavior has arrived (True) or timeout s pass (False);
        the client node must be spinning."""
        return self.behavior_known.wait(timeout)

    def wait_apexes(self, count: int, timeout: float) -> bool:
        """Until ``count`` apexes have been seen in all (True) or timeout s pass (False)."""
        with self.cv:
            return self.cv.wait_for(lambda: self.apexes >= count, timeout)

    def set_parameter(self, name: str, value: float, timeout: float = 10.0) -> str | None:
        """Set a planner parameter over DDS (as `ros2 param set`); the refusal's reason, or None."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        if self._params is None:
            self._params = AsyncParameterClient(self.node, "planner")
        if not self._params.wait_for_services(timeout_sec=timeout):
            raise RuntimeError("the planner's parameter services are not available")
        future = self._params.set_parameters([Parameter(name, value=float(value))])
        done = threading.Event()
        future.add_done_callback(lambda f: done.set())
        if not done.wait(timeout):
            raise RuntimeError(f"setting {name} on the planner did not answer within {timeout} s")
        result = future.result().results[0]
        return None if result.successful else result.reason

    def call(self, behavior: str, timeout: float = 10.0):
        client = self.clients[behavior]
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f"service /planner/{behavior} not available")
        future = client.call_async(self._req())
        done = threading.Event()
        future.add_done_callback(lambda f: done.set())
        if not done.wait(timeout):
            raise RuntimeError(f"/planner/{behavior} did not answer within {timeout} s")
        return future.result()


def main(argv=None, prog="slip-ros demo") -> int:
    p = parser(prog, __doc__.split("\n\n")[0])
    p.add_argument("--script", default=DEFAULT_SCRIPT, help="behaviour:strides,... (see above)")
    p.add_argument(
        "--output", default="", help="bag directory (default ./slip_YYYY_MM_DD-HH_MM_SS)"
    )
    p.add_argument("--quiet", action="store_true", help="no per-stride lines")
    p.add_argument("ros_args", nargs="*", help="after --ros-args: ROS parameters for the nodes")
    argv = list(sys.argv[1:] if argv is None else argv)
    ros = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = p.parse_args(argv[: len(argv) - len(ros)])
    try:
        script = parse_script(args.script)
    except ValueError as exc:
        return fail(prog, str(exc))

    from ..model.stride import preload_integrator
    from ..nodes.planner import kernel

    kernel.start()  # the planner's compiled stance loads while rclpy and the nodes start
    preload_integrator()  # and the sim's stride integrator, scipy.integrate

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from ..nodes.bringup import Bringup, ros_argv
    from ..nodes.common import SpinThread
    from ..nodes.dds_profile import use_sim_profile

    extra = ["--ros-args", "-p", f"output:={args.output}"] if args.output else []
    use_sim_profile()  # fast lock-step with subscribers in other processes too
    rclpy.init(args=ros_argv(prog, ros + extra), signal_handler_options=SignalHandlerOptions.NO)
    bringup = None
    client_spin = None
    status = 0
    try:
        try:
            bringup = Bringup()
        except (ValueError, FileNotFoundError, RuntimeError) as exc:
            return fail(prog, str(exc))
        client_node = Node("demo")
        client = _Client(client_node, args.quiet)
        client.leg_length = bringup.sim.get_parameter("leg_length").value
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda signum, frame: bringup.stop.set())
        # the client spins before the sim starts: the planner's latched behaviour reaches
        # it first, and the first stride lines name it
        executor = SingleThreadedExecutor()
        executor.add_node(client_node)
        client_spin = SpinThread(executor, name="executor-demo").start()
        if not client.wait_behavior(BEHAVIOR_TIMEOUT):
            raise RuntimeError(
                f"the planner's /slip/behavior did not arrive within {BEHAVIOR_TIMEOUT:g} s"
            )
        t0 = time.monotonic()
        bringup.start()
        if not client.wait_apexes(1, 30.0):
            raise RuntimeError("no apex from the sim within 30 s")
        for behavior, strides, setting in script:
            if bringup.ended:
                break
            if setting is not None:
                refused = client.set_parameter(*setting)
                if refused:
                    print(f"-- {setting[0]} := {setting[1]:g}: REFUSED: {refused}", flush=True)
            reply = client.call(behavior, timeout=30.0)
            print(
                f"-- /planner/{behavior}: {'ok' if reply.success else 'REFUSED'}: {reply.message}",
                flush=True,
            )
            target = client.apexes + strides
            while not client.wait_apexes(target, 0.5):
                if bringup.ended:
                    break
        summary = bringup.close()
        wall = time.monotonic() - t0
        if bringup.sim.error is not None:
            status = 1
        if summary is not None:
            print(
                f"\n{client.apexes} strides in {wall:.1f} s wall; bag: {summary.path} "
                f"({summary.message_count} messages on {len(summary.message_counts)} topics)"
            )
            print(f"analyse it with: slip-ros analyze {summary.path}")
    except RuntimeError as exc:
        status = fail(prog, str(exc))
    finally:
        if bringup is not None:
            bringup.close()
        if client_spin is not None:
            client_spin.stop(timeout=5.0)
            client_node.destroy_node()
        rclpy.try_shutdown()
        # the interpreter's exit collects every object left: numba's object graph of the
        # loaded kernel alone took 0.4 s; frozen, the exit skips it (nothing is left open)
        gc.freeze()
    return status
