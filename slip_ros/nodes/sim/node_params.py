"""The sim's parameters on its node: declared (every double takes an integer literal too),
checked when set (nodes.sim.params.refusal), and read: the stride's Settings, the
world's noise, and the hopper the robot and start parameters describe."""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from ...model.hopper import Hopper, fixed_point_angle
from ...model.robot import ROBOT_PARAMETERS, Robot
from ..common import accept_integer_literals, declare_robot_parameters
from .params import DESCRIPTORS, DOUBLE_PARAMS, ROBOT_NOTE, WORLD_PARAMS, Settings, refusal
from .world import check_start_apex, parse_terrain

__all__ = ["NodeParameters"]


class NodeParameters:
    """Declares the sim's parameters on ``node`` and answers for them.

    ``touchdown_angle`` follows the start apex (its 1st-order fixed point, recomputed at
    each reset) until it is given: by an override at start or a set later
    (``angle_auto``).  Declaring raises rclpy's ParameterException for a value or type
    refused (the main prints common.parameter_error_text).
    """

    def __init__(self, node):
        self._node = node
        self._fixed_points: dict = {}
        self._internal_set = False
        self.angle_auto = False
        node.add_on_set_parameters_callback(self._on_set)
        declare_robot_parameters(node, ROBOT_NOTE)
        accept_integer_literals(node, DOUBLE_PARAMS)
        for name, (default, descriptor) in DESCRIPTORS.items():
            if name != "touchdown_angle":
                node.declare_parameter(name, default, descriptor)
        # computed only when no override (command line, parameter file,
        # parameter_overrides) gives it; rclpy keeps the overrides there until declared
        auto = "touchdown_angle" not in node._parameter_overrides
        default = (
            self._fixed_point(self.robot(), self.value("speed"), self.value("height"))
            if auto
            else 0.0
        )
        node.declare_parameter("touchdown_angle", default, DESCRIPTORS["touchdown_angle"][1])
        self.angle_auto = auto

    def value(self, name: str):
        """The parameter's current value."""
        return self._node.get_parameter(name).value

    def settings(self) -> Settings:
        """What the next stride reads (Settings)."""
        return Settings.read(self.value)

    def noise(self) -> tuple[int, float, float, float]:
        """(noise_seed, apex_noise_speed m/s, apex_noise_height m, angle_noise rad)."""
        return (
            int(self.value("noise_seed")),
            float(self.value("apex_noise_speed")),
            float(self.value("apex_noise_height")),
            float(self.value("angle_noise")),
        )

    def robot(self) -> Robot:
        return Robot(
            **{name: float(self.value(name)) for name in ROBOT_PARAMETERS},
            max_thrust=float(self.value("max_thrust")),
        )

    def new_hopper(self, t: float) -> Hopper:
        """A hopper of the robot, start and terrain parameters at sim time t s (ValueError
        if they do not make one: the fixed point, the start apex inside the ground)."""
        robot = self.robot()
        speed, height = float(self.value("speed")), float(self.value("height"))
        if self.angle_auto:
            angle = self._fixed_point(robot, speed, height)
            if angle != self.value("touchdown_angle"):
                self._internal_set = True
                try:
                    self._node.set_parameters([Parameter("touchdown_angle", value=angle)])
                finally:
                    self._internal_set = False
        else:
            angle = float(self.value("touchdown_angle"))
        terrain = parse_terrain(self.value("terrain"), robot.leg_length)
        reason = check_start_apex(terrain, height)
        if reason:
            raise ValueError(reason)
        return Hopper(robot, speed, height, angle, time=t, terrain=terrain)

    def _fixed_point(self, robot: Robot, speed: float, height: float) -> float:
        key = (tuple(robot.to_dict().values()), speed, height)
        if key not in self._fixed_points:
            try:
                self._fixed_points[key] = fixed_point_angle(robot, speed, height)
            except ValueError as exc:
                raise ValueError(f"{exc}: give the parameter touchdown_angle") from exc
        return self._fixed_points[key]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        try:
            current = {
                name: self.value(name) for name in WORLD_PARAMS if self._node.has_parameter(name)
            }
            reason = refusal(((p.name, p.value) for p in params), current)
        except Exception as exc:  # noqa: BLE001 - a check that fails refuses, the sim runs on
            names = ", ".join(f"{p.name}={p.value!r}"[:200] for p in params)
            why = f"{names}: the check failed ({type(exc).__name__}: {exc})"
            return SetParametersResult(successful=False, reason=why)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        if any(p.name == "touchdown_angle" for p in params) and not self._internal_set:
            self.angle_auto = False
        return SetParametersResult(successful=True)
