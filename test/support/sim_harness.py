"""The sim node in this process with a collector of everything it publishes and a
commander that answers its apexes, spun as in a one-process bringup."""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from slip_ros.nodes.common import SpinThread
from slip_ros.nodes.sim import SlipSim

from .messages import KEEP_ALL, stamp_clock, status_values, statuses
from .waiting import wait_for

TOPIC_TYPES = {
    "/clock": Clock,
    "/slip/state": Odometry,
    "/slip/apex": Odometry,
    "/slip/touchdown": Odometry,
    "/slip/liftoff": Odometry,
    "/slip/leg": JointState,
    "/slip/ground_force": WrenchStamped,
    "/slip/markers": MarkerArray,
    "/diagnostics": DiagnosticArray,
}


class Collector(Node):
    """Every message of TOPIC_TYPES: per topic, in arrival order, and when it arrived."""

    def __init__(self, context):
        super().__init__("collector", context=context)
        self.lock = threading.Lock()
        self.msgs = {t: [] for t in TOPIC_TYPES}
        self.log = []  # (topic, msg) in arrival order
        self.arrived = {t: [] for t in TOPIC_TYPES}  # wall time (monotonic s) of each message
        for topic, kind in TOPIC_TYPES.items():
            self.create_subscription(kind, topic, lambda m, t=topic: self._add(t, m), KEEP_ALL)

    def _add(self, topic, msg):
        with self.lock:
            self.msgs[topic].append(msg)
            self.arrived[topic].append(time.monotonic())
            self.log.append((topic, msg))

    def statuses(self, name=None, level=None):
        with self.lock:
            return statuses(list(self.msgs["/diagnostics"]), name, level)

    @staticmethod
    def values(status):
        return status_values(status)


class Commander(Node):
    """Answers every /slip/apex with policy(index, apex_msg) -> angle, or None (silence)."""

    def __init__(self, context, policy, delay=0.0):
        super().__init__("commander", context=context)
        self.policy, self.delay, self.count = policy, delay, 0
        self.pub = self.create_publisher(Float64, "/slip/touchdown_angle", KEEP_ALL)
        self.create_subscription(Odometry, "/slip/apex", self._on_apex, KEEP_ALL)

    def _on_apex(self, msg):
        value = self.policy(self.count, msg)
        self.count += 1
        if value is None:
            return
        if self.delay:
            threading.Timer(self.delay, lambda: self.pub.publish(Float64(data=value))).start()
        else:
            self.pub.publish(Float64(data=value))


class Harness:
    """sim + collector (+ commander) on one MultiThreadedExecutor, as in a one-process bringup."""

    def __init__(self, ctx, params, policy=None, delay=0.0):
        self.ctx = ctx
        params = {"real_time_factor": 0.0, **params}  # lock-step unless a test says otherwise
        self.sim = SlipSim(
            context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
        )
        self.rec = Collector(ctx)
        self.cmd = Commander(ctx, policy, delay) if policy else None
        self.extra = []
        self.closed = False
        self.ex = MultiThreadedExecutor(num_threads=4, context=ctx)
        for n in (self.sim, self.cmd):
            if n is not None:
                self.ex.add_node(n)
        self.rec_ex = SingleThreadedExecutor(context=ctx)  # the collector spins apart
        self.rec_ex.add_node(self.rec)
        self.threads = [SpinThread(e) for e in (self.ex, self.rec_ex)]
        for t in self.threads:
            t.start()
        wait_for(
            lambda: (
                self.sim._pubs["/slip/apex"].get_subscription_count() >= (2 if self.cmd else 1)
                and self.sim._pubs["/diagnostics"].get_subscription_count() >= 1
                and (self.cmd is None or self.sim._command_sub.get_publisher_count() >= 1)
            ),
            10.0,
            "discovery",
        )

    def extra_node(self, name):
        """A helper node on the executor, destroyed with the harness."""
        node = Node(name, context=self.ctx)
        self.ex.add_node(node)
        self.extra.append(node)
        return node

    def run(self, until=None, timeout=30.0):
        self.sim.start()
        wait_for(until or self.sim.done.is_set, timeout, "sim run")

    def settle(self, topic, count, timeout=5.0):
        wait_for(lambda: len(self.rec.msgs[topic]) >= count, timeout, f"{count} msgs on {topic}")

    def drain(self, timeout=60.0):
        """Wait until the collector has the sim's last /clock (every stream then is complete);
        a hang guard: at 5 kHz state under a loaded worker the collector lags by seconds."""
        last = self.sim.outputs.last_clock
        wait_for(
            lambda: (
                self.rec.msgs["/clock"] and stamp_clock(self.rec.msgs["/clock"][-1]) >= last - 1e-9
            ),
            timeout,
            f"/clock {last}: { ({k: len(v) for k, v in self.rec.msgs.items()}) }",
        )
        time.sleep(0.1)

    def close(self):
        if self.closed:
            return
        self.closed = True
        self.sim.stop()
        for t in self.threads:
            t.stop()
        for n in (self.cmd, self.rec, *self.extra):
            if n is not None:
                n.destroy_node()
        self.sim.close()
