"""The sim's stepping thread: the hopper stride by stride, from each apex (published, its
command window opened) through the decided stride's stream to its report; resets, faults,
the start gate, max_strides.

One stride: the apex and its window (nodes.sim.commands), the command (lock-step: waited
for up to command_timeout; real time: nodes.sim.realtime), the step, the stream played
(paced in real time; in lock-step after the previous stride's acknowledgements,
nodes.sim.pacing), pushes applied where they are due (nodes.sim.pushes), the "sim: stride"
report (nodes.sim.report) and on_fault.
"""

from __future__ import annotations

import math
import threading
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus

from ...model.hopper import StrideTimeline
from .commands import CommandArbiter, trajectory_source
from .control import Control, Interrupted
from .node_params import NodeParameters
from .outputs import Outputs
from .pacing import LockstepPacer, RealTimePacer
from .params import Settings
from .pushes import Pushes
from .realtime import RealTimeDescent
from .report import stride_status
from .stream import schedule
from .world import World

__all__ = ["Stepper", "RESET_QUIET"]

RESET_QUIET = 0.1  # s of wall time between a reset and the next apex


class Stepper:
    """Steps the hopper in its own thread (:meth:`start`, :meth:`stop`, :meth:`reset`).

    It is handed the node's ``parameters`` (read at every stride and at reset), the
    ``outputs`` it publishes on, the ``world``, the ``pushes`` and the command ``arbiter``,
    the ``control`` it waits on, the start ``gate`` (common.StartGate, or None), the
    node's ``logger``, the name of the reset service (for the fault's message) and
    ``context_ok()`` (False while ROS shuts down: a failure then is not reported).
    ``hopper`` is the run's hopper; ``done`` is set when max_strides is reached (or the
    thread failed: ``error``), ``faulted`` while halted after a fault (on_fault = stop).
    """

    def __init__(
        self,
        *,
        parameters: NodeParameters,
        outputs: Outputs,
        world: World,
        pushes: Pushes,
        arbiter: CommandArbiter,
        control: Control,
        gate,
        logger,
        reset_service: str,
        context_ok: Callable[[], bool],
    ):
        self._parameters, self._outputs, self._world = parameters, outputs, world
        self._pushes, self._arbiter, self._control = pushes, arbiter, control
        self._gate, self._logger = gate, logger
        self._reset_service, self._context_ok = reset_service, context_ok
        self.done = threading.Event()
        self.faulted = threading.Event()
        self.error: BaseException | None = None
        self.strides = 0  # strides stepped since start/reset
        self._thread: threading.Thread | None = None
        self.pacer = RealTimePacer()
        self.lockstep = LockstepPacer(outputs.paced, report=self._pace_late)
        self.descent = RealTimeDescent(arbiter, world, pushes, self.pacer)
        self.hopper = parameters.new_hopper(0.0)
        world.new_noise(*parameters.noise())
        self._new_run()
        outputs.publish_robot(self.hopper.robot)
        world.publish_terrain(self.hopper)

    # -- control (any thread) -------------------------------------------------------------
    def start(self) -> None:
        """Start (or resume) stepping in the stepper's own thread."""
        if self._thread is not None and self._thread.is_alive():
            return
        with self._control.cv:
            self._control.stop_requested = False
        self.pacer.restart()  # real-time pacing restarts from now
        self._thread = threading.Thread(target=self._run, name="slip_sim", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop stepping and join the thread (the state is kept; start() resumes)."""
        thread = self._thread
        if thread is None:
            return
        self._control.request_stop()
        thread.join(timeout)
        if thread.is_alive():
            raise RuntimeError(f"the sim thread did not stop within {timeout} s")
        self._thread = None

    def reset(self, timeout: float = 10.0) -> tuple[bool, str]:
        """Back to the start apex (robot/start parameters re-read).  (success, message)."""
        thread = self._thread
        if thread is None or not thread.is_alive():
            return self._do_reset()
        request = self._control.request_reset()
        if not request.done.wait(timeout):
            return False, f"the sim thread did not take the reset within {timeout} s"
        return request.ok, request.message

    def now(self) -> float:
        """The sim time the sim is at (s): the last /clock, or the hopper's before it."""
        t = self._outputs.last_clock
        return t if math.isfinite(t) else self.hopper.time

    # -- runs -----------------------------------------------------------------------------
    def _new_run(self) -> None:
        self._apex_published = False
        self._outputs.new_stream(self.hopper.robot.leg_length, self.hopper.terrain)
        self.pacer.restart()
        self._fault_diag: tuple | None = None
        self._pending = None  # (timeline, source) stepped, not yet all published
        self._arbiter.held = None  # the fallback 'hold' holds the start angle again

    def _do_reset(self, keep_count: bool = False) -> tuple[bool, str]:
        t = self.hopper.time
        last = self._outputs.last_clock
        if math.isfinite(last):
            # the restart takes the next state tick: strictly after all that was published
            rate = float(self._parameters.value("state_rate"))
            t = max(t, (math.floor(last * rate + 1e-9) + 1) / rate)
        try:
            hopper = self._parameters.new_hopper(t)
        except ValueError as exc:
            message = f"reset refused: {exc}"
            self._logger.error(message)
            return False, message
        self.hopper = hopper
        if keep_count:  # an on_fault reset: the noise sequence goes on
            self._world.renew_deviations(*self._parameters.noise())
        else:
            self._world.new_noise(*self._parameters.noise())
        self._new_run()
        self._outputs.publish_robot(hopper.robot)
        self._world.publish_terrain(hopper)
        if not keep_count:
            self.strides = 0
            self.done.clear()
        self.faulted.clear()
        message = (
            f"reset to the start apex at t={t:.6f} s: {hopper.start_speed:g} m/s, "
            f"{hopper.start_height:g} m, touchdown {hopper.start_angle:.6f} rad"
        )
        self._logger.info(message)
        return True, message

    # -- the thread -----------------------------------------------------------------------
    def _run(self) -> None:
        control = self._control
        try:
            while True:
                with control.cv:
                    if control.stop_requested:
                        return
                    request = control.take_reset()
                if request is not None:
                    request.ok, request.message = self._do_reset()
                    request.done.set()
                    # commands are unstamped: one sent for the apex before the reset may
                    # still be on its way; it is dropped (and reported) as stale instead of
                    # applied to the first stride after the reset
                    control.wait_for_stop(RESET_QUIET)
                    continue
                try:
                    self._iterate()
                except Interrupted:
                    continue
        except BaseException as exc:  # noqa: BLE001 - reported, then the thread ends
            if not self._context_ok():
                return  # shutting down: publishing fails, nothing to report
            self.error = exc
            self._logger.fatal(f"sim thread failed: {exc!r}")
            try:
                self._outputs.diagnose(
                    "sim: stride",
                    DiagnosticStatus.ERROR,
                    f"sim thread failed: {exc!r}",
                    {},
                    self.hopper.time,
                )
            finally:
                self.done.set()

    def _idle(self, timeout: float) -> None:
        with self._control.cv:
            self._control.check()
            self._control.cv.wait(timeout)
            self._control.check()

    def _open_start_gate(self) -> None:
        """Hold the start back until the expected subscribers matched (or the gate's timeout)."""
        gate = self._gate
        while True:
            with self._control.cv:
                self._control.check()
                outcome = gate.poll()
                if outcome is not None:
                    break
                self._control.cv.wait(0.01)
        self._gate = None
        apex = self._outputs.pubs["/slip/apex"]
        matched, wanted = gate.matched(apex), gate.wanted[apex]
        if outcome == "matched":
            self._logger.info(
                f"start: {matched} subscribers of {apex.topic_name} matched "
                f"after {gate.waited:.2f} s"
            )
            return
        message = (
            f"start: {matched} of wait_for_subscribers={wanted} subscribers of "
            f"{apex.topic_name} matched within {gate.timeout:g} s; starting anyway (what "
            "is published before a subscriber matches does not reach it)"
        )
        self._logger.warning(message)
        self._outputs.diagnose(
            "sim: start",
            DiagnosticStatus.WARN,
            message,
            {"wait_for_subscribers": wanted, "matched": matched, "waited_s": gate.waited},
            self.hopper.time,
        )

    def _iterate(self) -> None:
        if self._gate is not None:
            self._open_start_gate()
        hop = self.hopper
        if self.faulted.is_set():
            self._pushes.drop("the sim is halted after a fault (/sim/reset restarts it)", self.now)
            self._idle(1.0)
            if self._fault_diag is not None:  # keep the fault visible while halted
                self._outputs.diagnose(*self._fault_diag)
            return
        if self.done.is_set():
            self._pushes.drop("the sim is done (max_strides reached)", self.now)
            self._idle(1.0)
            return
        s = self._parameters.settings()
        if self._pending is not None:
            self._finish_stride(s)
            return
        finished = s.max_strides > 0 and self.strides >= s.max_strides
        if not self._apex_published:
            self.publish_apex(open_window=not finished)
        if finished:
            if s.real_time_factor == 0:
                self.lockstep.wait()
            self._logger.info(f"max_strides={s.max_strides} reached at t={hop.time:.6f} s")
            self.done.set()
            return
        if s.real_time_factor > 0:
            timeline, source = self.descent.run(
                hop,
                s.fallback,
                s.real_time_factor,
                self._outputs.last_clock,
                lambda descent: self.play(descent, False, s, on_command=True),
                self.now,
            )
            self._report_command(source)
        else:
            timeline, source = self._lockstep_command(s)
            self.pacer.restart()
        self._arbiter.held = source["values"]["applied_angle"]
        self._pending = (hop.step(timeline.angle, timeline, timeline.thrust), source)
        self.strides += 1
        self._apex_published = False
        self._finish_stride(s)

    def publish_apex(self, open_window: bool) -> None:
        """Report commands that missed their window, open the next one, publish the apex
        (as measured and, with apex noise, true: nodes.sim.world)."""
        hop, stream = self.hopper, self._outputs.stream
        self._arbiter.open_window(open_window, hop.index, hop.time)
        self._apex_published = True
        apex = hop.apex
        stream.clock(apex.time)
        true, measured = self._world.measure(apex)
        if true is not None:
            stream.event(true, orientation=False, topic="/slip/apex_true")
        stream.event(measured, orientation=False)

    def _lockstep_command(self, s: Settings) -> tuple[StrideTimeline, dict]:
        """Lock-step: the stride of the command waited for, or of the fallback."""
        hop = self.hopper
        choice = self._arbiter.lockstep(s.command_timeout, hop.robot, hop.index, hop.time)
        if choice.applied is not None and choice.applied[2].schedule is not None:
            c = choice.applied[2]  # a trajectory: the stride its schedule meets
            timeline = self._world.preview_schedule(hop, c.schedule)
            source = trajectory_source(timeline, c, hop, self._world.schedule_offset)
            self._report_command(source)
            return timeline, source
        angle, thrust, source = self._arbiter.lockstep_decision(
            choice, hop, s.fallback, s.command_timeout
        )
        if choice.applied is None:
            self._report_command(source)
            return self._world.preview(hop, angle), source
        timeline = self._world.preview(hop, angle, thrust)
        self._report_command(source)
        return timeline, source

    def _report_command(self, source: dict) -> None:
        """The stride's "sim: command" report, with the angle noise when it is set."""
        values = self._world.noise_values(source["values"], source["values"]["applied_angle"])
        self._outputs.diagnose(
            "sim: command", source["level"], source["message"], values, self.hopper.time
        )

    def _finish_stride(self, s: Settings) -> None:
        """Publish the rest of the stepped stride (resumed here after stop()/start()).

        In lock-step the previous stride's messages must be acknowledged first
        (nodes.sim.pacing): the wait overlaps the apex, the command and the stepping."""
        timeline, source = self._pending
        if s.real_time_factor == 0:
            self.lockstep.wait()
        while True:
            reached, push_at = self.play(timeline, True, s)
            if reached:
                break
            self._pushes.apply(self.hopper, push_at, self.now)  # the stride re-planned
            timeline = self.hopper.current
            self._pending = (timeline, source)
        self._pending = None
        self._stride_report(timeline, source, s.on_fault)

    def play(
        self, tl, include_end: bool, s: Settings, on_command: bool = False
    ) -> tuple[bool, float | None]:
        """Publish a StrideTimeline's (or Descent's) stream from the last /clock on to its
        end (``include_end``: the end too); paced when s.real_time_factor > 0.

        (True, None) at its end; (False, t) if a push is due before the item at t s;
        (False, None) if a command of the open window waits (``on_command``: real time)."""
        stream = schedule(
            tl, self._outputs.last_clock, tl.t_end, include_end, s.state_rate, s.marker_rate
        )
        stopped = [None]

        def push_due(t: float) -> bool:
            if self._pushes.due(t, self.now):
                stopped[0] = t
                return True
            return False

        def unless_interrupted(t: float) -> bool:
            self._control.check()
            return not push_due(t)

        def paced(t: float) -> bool:
            def interrupted() -> bool:
                self._control.check()
                return push_due(t) or (on_command and self._arbiter.waiting())

            return self.pacer.wait_until(
                t,
                rtf,
                max(self._outputs.last_clock, self.hopper.time),
                self._control.cv,
                interrupted,
            )

        rtf = s.real_time_factor
        reached = self._outputs.stream.emit(stream, paced if rtf > 0 else unless_interrupted)
        return reached, stopped[0]

    def _pace_late(self, topics: list[str], waited: float) -> None:
        message = (
            f"lock-step: subscribers of {', '.join(topics)} did not acknowledge within "
            f"{waited:.3g} s; going on (a subscriber that does not acknowledge may miss "
            "messages)"
        )
        self._logger.warn(message, throttle_duration_sec=5.0)
        self._outputs.diagnose(
            "sim: pacing",
            DiagnosticStatus.WARN,
            message,
            {"topics": " ".join(topics), "waited_s": waited, "stride": self.hopper.index},
            self.hopper.time,
        )

    def _stride_report(self, tl: StrideTimeline, source: dict, on_fault: str) -> None:
        """OK summary of a stride, or ERROR for a fault (then on_fault)."""
        level, message, values, t = stride_status(tl, source)
        if level == DiagnosticStatus.OK:
            self._outputs.diagnose("sim: stride", level, message, values, t)
            return
        reset = on_fault == "reset"
        message += (
            ": on_fault=reset, restarting from the start apex"
            if reset
            else f": the sim is halted (on_fault=stop); {self._reset_service} "
            "restarts it from the start apex"
        )
        self._logger.error(message)
        self._fault_diag = ("sim: stride", level, message, values, t)
        self._outputs.diagnose(*self._fault_diag)
        if reset:
            ok, _ = self._do_reset(keep_count=True)
            if not ok:
                self.faulted.set()
        else:
            self.faulted.set()
