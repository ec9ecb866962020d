"""The planner's commands for an apex, without ROS: the behaviour's step over the lookup
table (over the known terrain: the robustness study's step), memoised, and the next
apex predicted by the scalar stride map the sim integrates."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace

from ...model.robot import Robot
from ...model.stride import stride
from ...model.terrain import Terrain, TerrainGround
from ...planning.behaviors import Command, SequencerState, step
from ...planning.on_terrain import step_on_terrain
from ...planning.table import LookupTable

__all__ = ["Plans", "MEMO_QUANTUM", "MEMO_SIZE"]

#: commands are memoised on the apex quantised to this (m/s and m)
MEMO_QUANTUM = 1e-9
#: commands memoised at most (the oldest dropped first)
MEMO_SIZE = 256


class Plans:
    """Plan strides with ``table`` for ``robot`` (the planner's robot parameters: the
    scales of the predictions), above the known terrain if any (m; None: flat at 0);
    ``deadbeat`` (a planning.policies.Deadbeat, or None): the run rule's blind policy
    (behaviors.step) where no terrain is known."""

    def __init__(self, table: LookupTable, robot: Robot, deadbeat=None):
        self.table = table
        self.deadbeat = deadbeat
        self.velocity_scale, self.leg_length = robot.velocity_scale, robot.leg_length
        self.terrain: Terrain | None = None
        self._ground: TerrainGround | None = None  # the terrain in l0, for the study's step
        self._memo: OrderedDict = OrderedDict()

    def set_terrain(self, terrain: Terrain | None) -> Terrain | None:
        """Plan over ``terrain`` from now on (flat ground at z = 0 is no terrain); the
        memoised commands are dropped.  Returns the terrain kept (None: flat at 0)."""
        flat = terrain is None or terrain.is_flat and terrain.base == 0.0
        self.terrain = None if flat else terrain
        self._ground = (
            None
            if self.terrain is None
            else TerrainGround(self.terrain.scaled(1.0 / self.leg_length))
        )
        self._memo.clear()
        return self.terrain

    def clear(self) -> None:
        """Drop the memoised commands (a new run)."""
        self._memo.clear()

    def ground_under(self, x: float) -> float:
        """The ground height (m) under x: 0 without a terrain."""
        return 0.0 if self.terrain is None else float(self.terrain.height(x))

    def plan(
        self,
        state: SequencerState,
        speed: float,
        height: float,
        liftoff,
        x: float = 0.0,
        stance: float = 0.0,
    ):
        """behaviors.step (over the known terrain: on_terrain.step_on_terrain, the stance
        ground m the datum of a behaviour's reference apex) -> (command, state after, the
        apex (speed, height, x) it was computed for, the ground height m its foot lands
        on), memoised on the apex quantised to MEMO_QUANTUM: in steady running (and
        shuttling) the same apexes recur, and so do their commands.  PlanError: no
        command for this apex."""

        def q(v):
            return None if v is None else round(v / MEMO_QUANTUM)

        terrain = self.terrain
        key = (
            state,
            q(speed),
            q(height),
            q(liftoff) if state.rule() == "mirror" else None,
            None if terrain is None else (id(terrain), q(x), q(stance)),
        )
        if key in self._memo:
            self._memo.move_to_end(key)
            return self._memo[key]
        if terrain is None:
            planned = step(self.table, state, speed, height, liftoff, deadbeat=self.deadbeat)
            result = (*planned, (speed, height, x), 0.0)
        else:
            known = replace(state, raibert_gain=0.0)  # the terrain known: the table's angles
            command, after, ground = step_on_terrain(
                self.table, known, speed, height, x, liftoff, self._ground, stance
            )
            result = (command, after, (speed, height, x), ground)
        self._memo[key] = result
        if len(self._memo) > MEMO_SIZE:
            self._memo.popitem(last=False)
        return result

    def predict(self, speed: float, height: float, x: float, command: Command, ground: float):
        """The apex after the stride ``command`` from the apex (speed m/s, height m world
        z, x m), its foot landing on ``ground`` (m), by the scalar stride map: ((speed
        m/s, height m, liftoff angle rad, x m, ground m), dx m), or (None, the stride's
        outcome) when the stride fails."""
        vs, l0 = self.velocity_scale, self.leg_length
        nxt = stride(
            speed / vs,
            height / l0,
            command.angle,
            self.table.robot.R,
            thrust=command.thrust,
            ground=ground / l0,
        )
        if not nxt.ok:
            return None, nxt.outcome.label
        dx = nxt.apex_x * l0
        return (nxt.apex_speed * vs, nxt.apex_height * l0, nxt.liftoff_angle, x + dx, ground), dx
