"""The planner's settings without ROS: its parameters read as the state of a behaviour
(:class:`Settings`), the thrust limit, and the sim's robot on /slip/robot checked against
the lookup table's (:func:`robot_problem`)."""

from __future__ import annotations

import json
from typing import Callable, Iterable

from ...model.robot import MAX_THRUST, ROBOT_PARAMETERS, Robot
from ...planning.behaviors import SequencerState
from ...planning.policies import gain_from_deg_per_mps

__all__ = ["Settings", "sim_robot", "robot_problem"]


class Settings:
    """A behaviour's state from the parameters as they are now.

    ``value(name)``: a parameter's current value (the behaviour parameters can be set
    while running: each request reads them again); ``behavior_params``: the names a
    behaviour reads (``max_thrust`` among them, taken as :attr:`max_thrust`).
    """

    def __init__(self, value: Callable[[str], object], behavior_params: Iterable[str]):
        self.value = value
        self.behavior_params = tuple(behavior_params)
        self.sim_max_thrust: float | None = None  # the sim's actuator limit (/slip/robot), l0

    @property
    def max_thrust(self) -> float:
        """The thrust limit of the energy strides: the parameter, and the sim's if smaller."""
        own = self.value("max_thrust")
        return own if self.sim_max_thrust is None else min(own, self.sim_max_thrust)

    def new_state(self, behavior: str) -> SequencerState:
        """The state that begins ``behavior`` with the parameters' values."""
        values = {name: self.value(name) for name in self.behavior_params if name != "max_thrust"}
        raibert = self.value("blind_policy") == "raibert"
        return SequencerState(
            behavior,
            **values,
            u_max=self.max_thrust,
            max_strides=self.value("max_transition_strides"),
            raibert_gain=gain_from_deg_per_mps(  # deg/(m/s) -> rad/sqrt(g l0)
                self.value("raibert_gain"),
                Robot(**{k: self.value(k) for k in ROBOT_PARAMETERS}).velocity_scale,
            )
            if raibert
            else 0.0,
        )


def sim_robot(text: str) -> tuple[Robot, float | None]:
    """The robot and max_thrust (None if absent) of a /slip/robot message (JSON); ValueError
    or TypeError when it cannot be read."""
    values = json.loads(text)
    allowed = {*ROBOT_PARAMETERS, "max_thrust"}
    if not (isinstance(values, dict) and set(ROBOT_PARAMETERS) <= set(values) <= allowed):
        raise ValueError(
            f"expected a JSON object with {', '.join(ROBOT_PARAMETERS)} (and max_thrust)"
        )
    robot = Robot(**{k: float(values[k]) for k in ROBOT_PARAMETERS})
    limit = values.get("max_thrust")
    if limit is not None:
        limit = float(limit)
        if not 0.0 <= limit <= MAX_THRUST:
            raise ValueError(f"max_thrust {limit!r} is outside [0, {MAX_THRUST:g}]")
    return robot, limit


def robot_problem(table: Robot, text: str) -> tuple[str | None, float | None]:
    """(why the robot on /slip/robot cannot be commanded with a table for ``table``, or
    None; the sim's max_thrust, or None when it is not given or cannot be read)."""
    try:
        sim, limit = sim_robot(text)
    except (ValueError, TypeError) as exc:
        return (
            f"the sim's robot on /slip/robot cannot be read ({exc}: {text[:200]!r}); "
            f"the lookup table is for {table.describe()}: no commands until it can"
        ), None
    if table.same_as(sim):
        return None, limit
    return (
        f"the sim's robot ({sim.describe()}) is not the lookup table's ({table.describe()}): "
        "no commands until the sim is reset with the table's robot (or the planner started "
        "with a table for this one: slip-ros table build)"
    ), limit
