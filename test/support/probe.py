"""A probe node in this process that drives nodes over DDS: service calls, parameters,
the apexes, commands and diagnostics they publish."""

import threading

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from slip_ros.nodes.common import SpinThread


class Probe:
    """A node in this process, spun in a thread: apexes, commands, diagnostics; service
    calls and parameter get/set over DDS (what `ros2 service call` / `ros2 param` do)."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("planner_process_probe", context=self.context)
        self.cv = threading.Condition()
        self.apexes, self.commands, self.diagnostics = [], [], []
        self.node.create_subscription(
            Odometry,
            "/slip/apex",
            self._on(
                self.apexes,
                lambda m: (m.pose.pose.position.x, m.twist.twist.linear.x, m.pose.pose.position.z),
            ),
            1000,
        )
        self.node.create_subscription(
            Float64, "/slip/touchdown_angle", self._on(self.commands, lambda m: m.data), 1000
        )
        self.node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            self._on(
                self.diagnostics, lambda m: [(ord(s.level), s.name, s.message) for s in m.status]
            ),
            1000,
        )  # level: a byte
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spin = SpinThread(self.executor).start()

    def _on(self, log, convert):
        def callback(msg):
            with self.cv:
                log.append(convert(msg))
                self.cv.notify_all()

        return callback

    def wait_for(self, predicate, timeout, what):
        with self.cv:
            assert self.cv.wait_for(predicate, timeout), f"{what} within {timeout} s"

    def wait_apexes(self, count, timeout=30.0):
        self.wait_for(lambda: len(self.apexes) >= count, timeout, f"{count} apexes")
        with self.cv:
            return list(self.apexes)

    def _call(self, srv_type, name, request, timeout):
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=30.0), f"{name} not available"
            future = client.call_async(request)
            done = threading.Event()
            future.add_done_callback(lambda f: done.set())
            assert done.wait(timeout), f"{name} did not answer within {timeout} s"
            return future.result()
        finally:
            self.node.destroy_client(client)

    def call(self, service, timeout=10.0):
        return self._call(Trigger, service, Trigger.Request(), timeout)

    def get_params(self, node, *names):
        """{name: (type, value)} as `ros2 param get` reads them."""
        reply = self._call(
            GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=list(names)), 10.0
        )
        out = {}
        for name, v in zip(names, reply.values, strict=True):
            value = {
                ParameterType.PARAMETER_DOUBLE: v.double_value,
                ParameterType.PARAMETER_INTEGER: v.integer_value,
                ParameterType.PARAMETER_STRING: v.string_value,
            }.get(v.type)
            out[name] = (v.type, value)
        return out

    def set_param(self, node, name, value):
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )
        return self._call(SetParameters, f"/{node}/set_parameters", request, 10.0).results[0]

    def close(self):
        self.spin.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
