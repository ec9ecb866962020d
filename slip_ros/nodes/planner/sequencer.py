"""The planner's stride loop without ROS: the behaviour of the coming stride, the command
of each apex, the requests, the sim's robot and the start of every run.

The planner plans one stride ahead: after each command it predicts the next apex from
the apex as it arrived and computes that apex's command, so at the apex it only checks
the apex against the prediction and publishes.  What it publishes and says goes to its
:class:`Sink` (the node's :class:`~.outputs.Outputs`), its log lines to a logger.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

from ...planning.behaviors import SEQUENCES, Command, SequencerState, busy_reason, describe_behavior
from ...planning.table import PlanError
from ...topics import BEHAVIORS
from .heights import Heights
from .plans import MEMO_QUANTUM, Plans
from .runs import Runs
from .settings import Settings

__all__ = ["Apex", "Sink", "Sequencer", "SEND_TOLERANCE", "OK", "WARN", "ERROR"]

#: an apex this close to the prediction (m/s and m) gets the command planned ahead at once
SEND_TOLERANCE = 1e-6
#: the levels of a diagnostic (diagnostic_msgs/DiagnosticStatus OK, WARN, ERROR)
OK, WARN, ERROR = "ok", "warn", "error"


@dataclass(frozen=True)
class Apex:
    """One apex of the sim: speed (m/s), height (m world z), x (m); ``stamp`` (its sim
    time, as the message had it) and ``frame_id`` go out with the prediction;
    ``received``: time.perf_counter() at its arrival (the command's latency)."""

    speed: float
    height: float
    x: float
    stamp: object = None
    frame_id: str = ""
    received: float = 0.0


class Sink(Protocol):
    """Where the planner's outputs go."""

    def at(self, stamp) -> None:
        """Stamp what follows with this apex's sim time."""

    def behavior(self, label: str) -> None:
        """The behaviour of the stride about to be commanded (said when it changes)."""

    def command(self, command: Command) -> None:
        """The command of this apex."""

    def prediction(self, apex: Apex, angle: float, dx: float, speed: float, height: float) -> None:
        """The next apex predicted: x + dx (m), speed (m/s), height (m world z)."""

    def diagnose(self, level: str, name: str, message: str, values: dict, behavior: str) -> None:
        """One status on /diagnostics (``behavior``: the behaviour of the coming stride)."""


class Sequencer:
    """The behaviour of the coming stride and the command of each apex.

    ``settings``: the parameters as a behaviour's state; ``plans``: the table's commands;
    ``runs``: when a new run begins; ``out``: the outputs; ``log``: a logger (info,
    warning, error); ``follow(label)``: the parameter ``behavior`` follows the coming
    stride's behaviour; ``start``: the behaviour given at start (every run begins with
    it, planned from the first apex it can be planned from).  Every method takes the
    lock (callbacks may come from several threads).
    """

    def __init__(
        self,
        settings: Settings,
        plans: Plans,
        runs: Runs,
        out: Sink,
        log,
        follow: Callable[[str], None],
        start: str,
    ):
        self.settings, self.plans, self.runs, self.out, self.log = settings, plans, runs, out, log
        self.follow = follow
        self.heights = Heights(lambda: self.plans.terrain is not None)
        self.lock = threading.RLock()
        self.state = settings.new_state("run")
        self.start_behavior = start  # every new run (a reset) begins with it
        # planned at the first apex it can be planned from
        self.start_request = None if start == "run" else start
        self.start_refusal = None  # the last reason the start request could not be planned
        self.robot_problem = None  # why nothing is commanded (the sim's robot)
        # the next apex: (speed, height, liftoff angle, x, stance ground)
        self.next = None
        self.ahead = None  # (command, state after, apex, ground) planned for next
        # m: the ground of the stance before the coming apex (None: unknown)
        self.stance_ground = 0.0
        self.last_liftoff = None
        self.latencies: list[float] = []  # s, apex received -> command published
        self.commands = 0

    def set_state(self, state: SequencerState) -> None:
        """The state of the coming stride; the parameter ``behavior`` follows it."""
        self.state = state
        self.follow(state.label)

    def diagnose(self, level: str, name: str, message: str, values: dict) -> None:
        """One status on /diagnostics, with the behaviour of the coming stride."""
        self.out.diagnose(level, name, message, values, self.state.label)

    # --- requests ------------------------------------------------------------------------
    def request(self, behavior: str) -> tuple[bool, str]:
        """Switch behaviour for the next stride; (False, reason) leaves everything as it was."""
        if behavior not in SEQUENCES:
            return False, f"unknown behaviour {behavior!r}; one of {', '.join(BEHAVIORS)}"
        with self.lock:
            if self.robot_problem is not None:
                return False, f"{behavior} refused (robot_mismatch): {self.robot_problem}"
            if self.next is None:
                since = " since its reset" if self.runs.since_reset else ""
                return False, (
                    f"{behavior}: no apex received from the sim yet{since}, nothing to plan from"
                )
            busy = busy_reason(self.state)
            if busy is not None:
                return False, f"{behavior} refused (busy): {busy}; still {self.state.label}"
            new = self.settings.new_state(behavior)
            speed, height, liftoff, x, stance = self.next
            try:
                planned = self.plans.plan(new, speed, height, liftoff, x, stance)
            except PlanError as exc:
                return False, f"{behavior} refused ({exc.reason}): {exc}; still {self.state.label}"
            self.ahead = planned
            self.start_request = None
            self.set_state(new)
            command, after, ground = planned[0], planned[1], planned[3]
            form = describe_behavior(behavior)
            final, n = command.plan, 1
            if new.energy_form:  # the whole plan: this stride and the ones after it
                rest = after.plan if after.behavior == new.behavior else ()
                n, final = 1 + len(rest), (rest[-1] if rest else command.plan)
                form = (
                    f"{n} energy stride{'s' if n > 1 else ''}, then {after.steady_label}"
                    if behavior != "hold_energy"
                    else "hold_energy every stride"
                )
            message = (
                f"{self.heights.describe(command.plan, ground)} [{form}] from the next apex "
                f"({speed:+.4f} m/s, {self.heights.text(height, stance)})"
            )
            # recorded with the run: what was asked, and the apex the plan ends on (world z)
            self.diagnose(
                OK,
                "planner: request",
                message,
                {
                    "request": behavior,
                    "strides": str(n),
                    "from_speed": f"{speed:.9g}",
                    "from_height": f"{height:.9g}",
                    "target_speed": f"{final.next_speed:.9g}",
                    "target_height": f"{final.next_height + ground:.9g}",
                    "max_thrust": f"{new.u_max:.9g}",
                    **self.heights.datum(from_ground=stance, target_ground=ground),
                },
            )
            return True, message

    # --- the sim's robot, the terrain, the liftoff -----------------------------------------
    def on_robot(self, problem: str | None, limit: float | None, text: str) -> None:
        """The sim's robot (/slip/robot ``text``): ``problem`` why the table cannot command
        it (None: it can), ``limit`` the sim's max_thrust (None: not given)."""
        with self.lock:
            why = self.runs.robot()
            if why is not None:
                self.new_run(why)
            if limit is not None or problem is None:
                self.settings.sim_max_thrust = limit
            before, self.robot_problem = self.robot_problem, problem
            if problem is None:
                if before is not None:
                    self.log.info(
                        "the sim's robot matches the lookup table again: "
                        "commanding from the next apex"
                    )
                self.diagnose(
                    OK,
                    "planner: robot",
                    f"the sim's robot is the lookup table's: {self.plans.table.robot.describe()}",
                    {"sim_robot": text},
                )
                return
            self.next = self.ahead = None
            if self.state.in_sequence:  # planned for apexes that will not come
                self.set_state(self.settings.new_state("run"))
            if problem != before:
                self.log.error(problem)
            self.diagnose(ERROR, "planner: robot", problem, {"sim_robot": text})

    def on_terrain(self, terrain):
        """Plan over ``terrain`` (model.terrain.Terrain, m; None: flat at 0) from now on;
        returns the terrain kept (None: flat at 0)."""
        with self.lock:
            kept = self.plans.set_terrain(terrain)
            self.ahead = None  # planned for the ground as it was
        return kept

    def on_liftoff(self, angle: float) -> None:
        """The leg angle (rad) at the last liftoff: the mirror rule's input."""
        with self.lock:
            self.last_liftoff = angle

    # --- a new run -------------------------------------------------------------------------
    def new_run(self, why: str) -> None:
        """A new run (a /sim/reset): what was planned is dropped and the behaviour given at
        start is taken up again from the run's first apex it can be planned from; said in
        the log and on /diagnostics ("planner: reset")."""
        self.next = self.ahead = None
        self.plans.clear()
        self.last_liftoff = None
        self.stance_ground = 0.0  # the run starts above the world datum
        before = self.state.label
        start = self.start_behavior
        self.start_request = None if start == "run" else start
        self.start_refusal = None
        self.state = self.settings.new_state("run")  # until the start behaviour can be planned
        self.follow(start)
        self.out.behavior(start)
        message = (
            f"new run ({why}): the plan of {before} is dropped; back to the start behaviour "
            f"{start}, planned from the run's first apex"
        )
        self.log.info(message)
        self.diagnose(
            OK, "planner: reset", message, {"dropped_behavior": before, "start_behavior": start}
        )

    # --- the stride loop -------------------------------------------------------------------
    def on_apex(self, apex: Apex) -> None:
        """Command this apex (the command planned ahead if the apex is the one predicted),
        then predict the next apex and plan its command."""
        speed, height, x = apex.speed, apex.height, apex.x
        with self.lock:
            why = self.runs.apex(x)
            if why is not None:
                self.new_run(why)
            self.out.at(apex.stamp)
            ahead, self.ahead = self.ahead, None
            if self.robot_problem is not None:
                self.next = None
                self.diagnose(ERROR, "planner: robot", self.robot_problem, self._apex_values(apex))
                return
            stance = self._stance(x)
            planned = None
            if self.start_request is not None:
                planned = self._plan_start(apex, stance)
            if planned is None and ahead is not None and self._matches(speed, height):
                planned = ahead
            if planned is None:
                try:
                    planned = self.plans.plan(
                        self.state, speed, height, self.last_liftoff, x, stance
                    )
                except PlanError as exc:
                    message = f"no command for this apex ({exc.reason}): {exc}"
                    if self.state.in_sequence:  # nothing left to plan it from: back to run
                        message += f"; the {self.state.label} sequence is abandoned, back to run"
                        self.set_state(self.settings.new_state("run"))
                    self._report(apex, message)
                    self.next = None
                    self.stance_ground = None  # the sim's fallback lands where it lands
                    return
            command, after, planned_for, ground = planned
            self.out.behavior(command.behavior)
            self.out.command(command)
            self.latencies.append(time.perf_counter() - apex.received)
            self.commands += 1
            self.set_state(after)
            self.last_liftoff = None
            self.stance_ground = ground
            # Predict the next apex.  When this apex is where the command was planned for
            # (to MEMO_QUANTUM), the plan's own prediction holds; otherwise (a command
            # planned ahead for an apex up to SEND_TOLERANCE away, a reset, ...) predict it
            # from the apex as it is, with the scalar stride map the sim integrates.
            # Heights of a plan are above the ground its foot lands on (0 without terrain).
            if (
                abs(planned_for[0] - speed) <= MEMO_QUANTUM
                and abs(planned_for[1] - height) <= MEMO_QUANTUM
                and (self.plans.terrain is None or abs(planned_for[2] - x) <= MEMO_QUANTUM)
            ):
                dx = command.plan.next_x
                self.next = (
                    command.plan.next_speed,
                    command.plan.next_height + ground,
                    command.plan.liftoff_angle,
                    x + dx,
                    ground,
                )
            else:
                nxt, dx = self.plans.predict(speed, height, x, command, ground)
                if nxt is None:
                    angle = math.degrees(command.angle)
                    self._report(apex, f"the stride commanded at {angle:+.3f} deg ends in {dx}")
                    self.next = self.ahead = None
                    return
                self.next = nxt
            self.out.prediction(apex, command.angle, dx, self.next[0], self.next[1])
            try:
                self.ahead = self.plans.plan(after, *self.next)
            except PlanError:
                self.ahead = None  # planned (and reported) at the apex itself

    def _plan_start(self, apex: Apex, stance: float):
        """The start-up behaviour planned from this apex, or None (reported) if it cannot be."""
        behavior = self.start_request
        speed, height = apex.speed, apex.height
        try:
            planned = self.plans.plan(
                self.settings.new_state(behavior), speed, height, self.last_liftoff, apex.x, stance
            )
        except PlanError as exc:
            if exc.reason != self.start_refusal:
                self.start_refusal = exc.reason
                self._report(
                    apex,
                    f"behavior {behavior} (set at start) cannot be planned from "
                    f"this apex ({exc.reason}): {exc}; running {self.state.label}, "
                    "trying again at each apex",
                )
            return None
        self.start_request = None
        self.log.info(
            f"behavior {behavior} (set at start) from the apex ({speed:+.4f} m/s, "
            f"{self.heights.text(height, stance)}): "
            f"{self.heights.describe(planned[0].plan, planned[3])}"
        )
        return planned

    def _stance(self, x: float) -> float:
        """The ground (m) of the stance before the apex at x: the one the last command's
        foot landed on; unknown (a stride without the planner's command): the ground under x."""
        if self.stance_ground is not None:
            return self.stance_ground
        return self.plans.ground_under(x)

    def _matches(self, speed: float, height: float) -> bool:
        return (
            self.next is not None
            and abs(speed - self.next[0]) <= SEND_TOLERANCE
            and abs(height - self.next[1]) <= SEND_TOLERANCE
        )

    def _apex_values(self, apex: Apex) -> dict:
        return {
            "apex_speed": f"{apex.speed:.9g}",
            "apex_height": f"{apex.height:.9g}",
            **self.heights.datum(apex_ground=self.stance_ground),
        }

    def _report(self, apex: Apex, message: str) -> None:
        """A stride without its planned command: WARN in the log and on /diagnostics."""
        self.log.warning(message)
        self.diagnose(WARN, "planner: command", message, self._apex_values(apex))
