"""Replay node: republish a recorded bag with its original timing.

Messages are published serialized (the recorded CDR bytes, never re-encoded) in
log-time order; message ``k`` goes out at wall time
``t_start + (log_time_k - log_time_first) / rate``.  ``start_offset`` (s) skips the
first seconds of the bag, ``loop`` starts over at the end, ``topics`` selects
topics (default: all).

``/clock``: if the bag has ``/clock`` and it is replayed, the recorded clock
messages are republished as they are; otherwise the node generates ``/clock`` from
the log times (bags recorded by slip_ros carry simulation time there): one tick
before every message with a newer log time, and ticks at ``clock_frequency`` Hz
(bag time, interpolated) while waiting between messages.  Nodes with
``use_sim_time:=true`` then follow the replayed time.  Topics keep their recorded
names: a bag of a robot in namespace /robot1 is replayed on /robot1/slip/..., its clock
is /robot1/clock (generated there when not replayed).

Discovery: the first message waits until the graph has been quiet for ``delay`` s
(default 0.5): nothing newly discovered, and every subscription on a replayed topic (of
its type, with a compatible QoS) matched by the topic's publisher; while it shows no
subscriber of any replayed topic, until DISCOVERY_ANNOUNCEMENT (3.5) s after the node
started, by when a participant that was up before has announced itself (Fast DDS's
announcement period is 3 s).  What a publisher sends before it matched a subscriber
never reaches it, reliable or not, and a fixed delay was too short on a loaded machine:
a subscriber up before the replay missed its first apexes.  ``delay`` 0 starts at
once; ``wait_for_subscribers`` waits for a subscriber on every topic.

QoS: each topic is offered as its publishers offered it when it was recorded
(:mod:`.replay_qos`).

The process ends after the last message (unless ``loop``), once subscribers have
acknowledged it (up to 5 s).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    QoSProfile,
    ReliabilityPolicy,
)
from rosgraph_msgs.msg import Clock

from slip_ros.bag import BagReader
from slip_ros.nodes.common import accept_integer_literals
from slip_ros.nodes.recorder import message_class
from slip_ros.nodes.replay_qos import can_match, publisher_qos
from slip_ros.nodes.run import NodeRun, run_node
from slip_ros.topics import in_namespace, robot_namespaces

__all__ = ["Replay", "main", "publisher_qos"]

CLOCK_TOPIC = "/clock"
_ACK_TIMEOUT_S = 5.0
_DOUBLE_PARAMETERS = ("rate", "start_offset", "delay", "clock_frequency")
#: s of wall time the discovery wait goes on at most after ``delay`` (then a warning)
DISCOVERY_TIMEOUT = 10.0
#: s of wall time from the node's start within which a participant that was up before it
#: has announced itself (Fast DDS's default announcement period, 3 s, and a margin): while
#: the graph shows no subscriber of any replayed topic, the first message waits that long
DISCOVERY_ANNOUNCEMENT = 3.5


class Replay(Node):
    """Republish a bag; parameters: bag, rate, start_offset, loop, topics, delay,
    wait_for_subscribers, clock, clock_frequency (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("replay", **kwargs)
        self._created = time.monotonic()  # the discovery of the others starts here
        self.add_on_set_parameters_callback(self._on_set_parameters)
        accept_integer_literals(self, _DOUBLE_PARAMETERS)
        ro = {"read_only": True}
        self.declare_parameter(
            "bag",
            "",
            ParameterDescriptor(description="bag directory or .mcap file to replay", **ro),
        )
        self.declare_parameter(
            "rate",
            1.0,
            ParameterDescriptor(
                description="replay speed factor (2.0: twice as fast)",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1000.0)],
                **ro,
            ),
        )
        self.declare_parameter(
            "start_offset",
            0.0,
            ParameterDescriptor(
                description="skip this much of the beginning of the bag, s (log time)",
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)],
                **ro,
            ),
        )
        self.declare_parameter(
            "loop", False, ParameterDescriptor(description="start over at the end of the bag", **ro)
        )
        self.declare_parameter(
            "topics",
            [""],
            ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY,
                description="topics to replay; empty: all",
                **ro,
            ),
        )
        self.declare_parameter(
            "delay",
            0.5,
            ParameterDescriptor(
                description="discovery: the first message waits until the graph has been quiet "
                "(nothing new, every subscriber matched) this long, s",
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)],
                **ro,
            ),
        )
        self.declare_parameter(
            "wait_for_subscribers",
            False,
            ParameterDescriptor(
                description="before starting, wait (up to 30 s) until every topic has a subscriber",
                **ro,
            ),
        )
        self.declare_parameter(
            "clock",
            True,
            ParameterDescriptor(
                description="generate /clock from log times when the bag's /clock is not replayed",
                **ro,
            ),
        )
        self.declare_parameter(
            "clock_frequency",
            100.0,
            ParameterDescriptor(
                description="generated /clock ticks between messages, Hz of bag time",
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=10000.0)],
                **ro,
            ),
        )

        path = self.get_parameter("bag").value
        if not path:
            raise ValueError("parameter 'bag' is required (the bag directory or .mcap file)")
        self.reader = BagReader(path)
        if self.reader.truncated:
            self.get_logger().warning(f"replaying a recovered bag: {self.reader.reason}")
        wanted = [t for t in self.get_parameter("topics").value if t]
        unknown = sorted(set(wanted) - set(self.reader.topics))
        if unknown:
            raise ValueError(
                f"topic(s) {', '.join(unknown)} not in bag {path} (it has "
                f"{', '.join(sorted(self.reader.topics))})"
            )
        self.rate = self.get_parameter("rate").value
        self.loop = self.get_parameter("loop").value
        self.delay = self.get_parameter("delay").value
        self.clock_period_ns = int(1e9 / self.get_parameter("clock_frequency").value)
        names = wanted or sorted(self.reader.topics)
        self.publishers_by_topic = {}
        self._offers = {}  # topic -> (publisher, type, QoS): the discovery wait
        for name in names:
            info = self.reader.topics[name]
            try:
                cls = message_class(info.type)
            except (ImportError, ValueError) as exc:
                if wanted:
                    raise
                self.get_logger().warning(f"not replaying {name}: {exc}")
                continue
            qos, warning = publisher_qos(name, info.offered_qos_profiles)
            if warning:
                self.get_logger().warning(warning)
            self.publishers_by_topic[name] = self.create_publisher(cls, name, qos)
            self._offers[name] = (self.publishers_by_topic[name], info.type, qos)
        # a bag of one namespaced robot (/robot1/slip/...): its clock is /robot1/clock
        robots = robot_namespaces(self.reader.topics)
        self.clock_topic = in_namespace(CLOCK_TOPIC, robots[0]) if len(robots) == 1 else CLOCK_TOPIC
        self.generate_clock = (
            self.get_parameter("clock").value and self.clock_topic not in self.publishers_by_topic
        )
        self._clock_pub = None
        if self.generate_clock:
            clock_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            self._clock_pub = self.create_publisher(Clock, self.clock_topic, clock_qos)
            self._offers[self.clock_topic] = (self._clock_pub, "rosgraph_msgs/msg/Clock", clock_qos)
        start = self.reader.start_ns + int(round(self.get_parameter("start_offset").value * 1e9))
        self.start_ns = start
        self.published = {name: 0 for name in self.publishers_by_topic}
        self.clock_ticks = 0
        self.done = threading.Event()
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        self.get_logger().info(
            f"replaying {len(self.publishers_by_topic)} topic(s) of {path} "
            f"({self.reader.message_count} messages, {self.reader.duration_ns * 1e-9:.3f} s) "
            f"at rate {self.rate}"
            + (", looping" if self.loop else "")
            + (f", generating {self.clock_topic}" if self.generate_clock else "")
        )
        self._wait_for_subscribers = self.get_parameter("wait_for_subscribers").value

    # -- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, params):
        for p in params:
            if p.name == "topics":
                for t in p.value:
                    if t and not t.startswith("/"):
                        return SetParametersResult(
                            successful=False, reason=f"topics: {t!r} is not an absolute name"
                        )
        return SetParametersResult(successful=True)

    # -- playback -----------------------------------------------------------------------
    def start(self) -> None:
        """Start publishing (in a background thread)."""
        self._thread.start()

    def stop(self) -> None:
        """Stop publishing and wait for the thread; idempotent."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _publish_clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self._clock_pub.publish(msg)
        self.clock_ticks += 1

    def _sleep_until(self, wall_t0: float, bag_t0: int, target_ns: int, last_clock_ns: int) -> int:
        """Sleep until bag time ``target_ns``; generated clock ticks meanwhile.  Returns the
        last published clock time."""
        while not self._stop.is_set():
            now_bag = bag_t0 + int((time.monotonic() - wall_t0) * self.rate * 1e9)
            if now_bag >= target_ns:
                return last_clock_ns
            wake = target_ns
            if self.generate_clock:
                next_tick = last_clock_ns + self.clock_period_ns
                if next_tick <= now_bag:
                    last_clock_ns = now_bag
                    self._publish_clock(now_bag)
                    next_tick = now_bag + self.clock_period_ns
                wake = min(wake, next_tick)
            time.sleep(max(0.0, min((wake - now_bag) / (self.rate * 1e9), 0.1)))
        return last_clock_ns

    def _discovered(self) -> tuple:
        """What the graph shows now: the node names, and per replayed topic (and the
        generated clock) the subscriptions that can match its publisher (same type,
        compatible QoS) and how many of them it has matched."""
        seen = []
        for name, (pub, kind, qos) in self._offers.items():
            can = sum(
                1
                for info in self.get_subscriptions_info_by_topic(name)
                if info.topic_type == kind and can_match(qos, info.qos_profile)
            )
            seen.append((name, can, pub.get_subscription_count()))
        nodes = tuple(sorted(self.get_node_names_and_namespaces()))
        return nodes, tuple(seen)

    def _wait_for_discovery(self) -> None:
        """Hold the first message back until the graph has been quiet for ``delay`` s:
        nothing new discovered and every subscription it shows on a replayed topic matched
        by its publisher (what is published before a publisher matched a subscriber never
        reaches it, reliable or not); while it shows no subscriber at all, until
        DISCOVERY_ANNOUNCEMENT s after the node started.  At most DISCOVERY_TIMEOUT s after
        the delay, then a warning.  With ``wait_for_subscribers``, first every topic needs
        a subscriber.  ``delay`` 0: no wait but for the subscriptions already seen."""
        if self._wait_for_subscribers:
            deadline = time.monotonic() + 30.0
            while not self._stop.is_set() and time.monotonic() < deadline:
                if all(p.get_subscription_count() > 0 for p in self.publishers_by_topic.values()):
                    break
                time.sleep(0.02)
            else:
                if not self._stop.is_set():
                    missing = [
                        n
                        for n, p in self.publishers_by_topic.items()
                        if p.get_subscription_count() == 0
                    ]
                    self.get_logger().warning(f"no subscriber after 30 s on {', '.join(missing)}")
        start = time.monotonic()
        deadline = start + self.delay + DISCOVERY_TIMEOUT
        last, quiet_since = None, start
        while not self._stop.is_set():
            now = time.monotonic()
            state = self._discovered()
            if state != last:
                last, quiet_since = state, now
            matched = all(n >= can for _, can, n in state[1])
            # no subscriber seen yet: one that was up before may still announce itself
            alone = self.delay > 0 and not any(can for _, can, _ in state[1])
            announced = not alone or now - self._created >= DISCOVERY_ANNOUNCEMENT
            if (
                matched
                and announced
                and now - quiet_since >= self.delay
                and now - start >= self.delay
            ):
                break
            if now >= deadline:
                late = [f"{name} ({n} of {can})" for name, can, n in state[1] if n < can]
                self.get_logger().warning(
                    f"discovery still going on after {now - start:.1f} s"
                    + (f", subscribers not matched yet: {', '.join(late)}" if late else "")
                    + "; replaying anyway (a subscriber matched late misses what came before)"
                )
                break
            time.sleep(0.02)
        subscribers = sum(n for _, _, n in (last or ((), ()))[1])
        self.get_logger().info(
            f"discovery: {subscribers} matched subscription(s) after "
            f"{time.monotonic() - start:.2f} s; replaying"
        )

    def _run(self) -> None:
        try:
            self._wait_for_discovery()
            topics = list(self.publishers_by_topic)
            while not self._stop.is_set():
                wall_t0 = time.monotonic()
                last_clock = self.start_ns - self.clock_period_ns
                for m in self.reader.messages(topics, start_ns=self.start_ns):
                    last_clock = self._sleep_until(
                        wall_t0, self.start_ns, m.log_time_ns, last_clock
                    )
                    if self._stop.is_set():
                        break
                    if self.generate_clock and m.log_time_ns > last_clock:
                        self._publish_clock(m.log_time_ns)
                        last_clock = m.log_time_ns
                    self.publishers_by_topic[m.topic].publish(m.data)
                    self.published[m.topic] += 1
                if not self.loop:
                    break
            for pub in self.publishers_by_topic.values():
                pub.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT_S))
        except BaseException as exc:  # reported by main / the owner
            self.error = exc
            self.get_logger().error(f"replay failed: {exc}")
        finally:
            self.done.set()

    def destroy_node(self):
        self.stop()
        super().destroy_node()


def _parse(argv: list[str], prog: str | None) -> list[Parameter]:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Republish a rosbag2 MCAP bag with its original timing "
        "(and /clock). ROS arguments go after --ros-args.",
    )
    parser.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--rate", type=float, default=None, help="speed factor (default 1)")
    parser.add_argument(
        "--start-offset",
        type=float,
        default=None,
        metavar="S",
        help="skip the first S seconds of the bag",
    )
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    parser.add_argument(
        "--delay",
        type=float,
        default=None,
        metavar="S",
        help="discovery: the graph quiet this long before the first message "
        "(default 0.5 s; 0: at once)",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="wait until every topic has a subscriber before starting",
    )
    parser.add_argument(
        "--no-clock",
        action="store_true",
        help="do not generate /clock when the bag's /clock is not replayed",
    )
    parser.add_argument(
        "--clock-frequency",
        type=float,
        default=None,
        metavar="HZ",
        help="generated /clock rate between messages (default 100 Hz)",
    )
    ns = parser.parse_args(argv)
    params = [Parameter("bag", value=ns.bag)]
    for name, value in (
        ("rate", ns.rate),
        ("start_offset", ns.start_offset),
        ("topics", ns.topics),
        ("delay", ns.delay),
        ("clock_frequency", ns.clock_frequency),
    ):
        if value is not None:
            params.append(Parameter(name, value=value))
    if ns.loop:
        params.append(Parameter("loop", value=True))
    if ns.wait_for_subscribers:
        params.append(Parameter("wait_for_subscribers", value=True))
    if ns.no_clock:
        params.append(Parameter("clock", value=False))
    return params


def main(args=None, prog=None) -> int:
    """Replay until the bag's end (exit 0), SIGINT/SIGTERM (0), a failure while replaying
    (1) or a refused start (2: a bad bag or parameter)."""

    def build(overrides) -> NodeRun:
        node = Replay(parameter_overrides=overrides)

        def finish() -> int:
            try:
                node.stop()
                total = sum(node.published.values())
                node.get_logger().info(
                    f"published {total} message(s)"
                    + (f" and {node.clock_ticks} /clock tick(s)" if node.generate_clock else "")
                )
                return 1 if node.error is not None else 0
            finally:
                node.destroy_node()

        return NodeRun(node, start=node.start, finished=node.done.is_set, finish=finish)

    # a bad bag, rclpy's parameter exceptions (range, type): one line, exit 2
    return run_node(
        prog or "replay",
        args,
        build,
        parse=lambda own, _prog: _parse(own, prog),
        refused=(Exception,),
    )


if __name__ == "__main__":
    sys.exit(main())
