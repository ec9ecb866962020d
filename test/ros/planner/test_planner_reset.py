"""A /sim/reset is a new run for the planner, over DDS (sim and planner in separate
processes, lock-step): started with ``behavior:=hold_energy``, raised to a higher energy
(height) and held there (hold_energy), then /sim/reset: the planner says so ("planner:
reset" on /diagnostics and in its log), drops what it had planned and takes up its start
behaviour again from the new run's first apex -- hold_energy anchored at the reset's
energy, not the energy it held before (which it would pump the hopper back to)."""

import time

import pytest

rclpy = pytest.importorskip("rclpy")
from std_msgs.msg import String  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402

pytestmark = pytest.mark.ros

M, G = 4.0, 9.81
E_START = M * G * 0.35 + 0.5 * M * 1.0**2  # the sim's start apex, J (15.73)


def _energy(apex):
    x, v, z = apex
    return M * G * z + 0.5 * M * v * v


def _call(probe, service, timeout=30.0):
    """Call until accepted (a request while a sequence is under way is refused: busy; right
    after a reset: no apex of the new run yet)."""
    deadline = time.monotonic() + timeout
    while not (reply := probe.call(service)).success:
        assert "busy" in reply.message or "no apex" in reply.message, reply.message
        assert time.monotonic() < deadline, reply.message
        time.sleep(0.05)
    return reply


def test_reset_is_a_new_run_back_to_the_start_behaviour(tmp_path):
    probe = Probe()
    behaviors = []
    probe.node.create_subscription(
        String, "/slip/behavior", lambda m: behaviors.append(m.data), 100
    )
    planner = Process(
        tmp_path,
        "planner",
        *ros_args(behavior="hold_energy", max_thrust=0.05, target_height=0.42),
    )
    sim = Process(
        tmp_path,
        "sim",
        *ros_args(
            real_time_factor=0.0,
            state_rate=10.0,
            marker_rate=0.0,
            command_timeout=5.0,
            wait_for_subscribers=2,  # the planner and the probe
        ),
    )
    try:
        probe.wait_apexes(3, timeout=60)
        _call(probe, "/planner/height")
        probe.wait_for(lambda: abs(probe.apexes[-1][2] - 0.42) < 1e-3, 60, "the apex at 0.42 m")
        _call(probe, "/planner/hold_energy")
        k = len(probe.apexes)
        held = probe.wait_apexes(k + 6)[k + 2 :]
        e_held = _energy(held[-1])
        assert e_held > E_START + 2.0 and all(abs(_energy(a) - e_held) < 1e-3 for a in held), held
        with probe.cv:
            mark = len(probe.diagnostics)
        assert probe.call("/sim/reset").success

        def statuses():
            return [s for d in probe.diagnostics[mark:] for s in d]

        probe.wait_for(
            lambda: any(s[1] == "planner: reset" for s in statuses()),
            30,
            "a 'planner: reset' status",
        )
        said = [s for s in statuses() if s[1] == "planner: reset"]
        assert len(said) == 1 and said[0][0] == 0, said  # OK, once
        assert "back to the start behaviour hold_energy" in said[0][2], said
        assert "the plan of hold_energy is dropped" in said[0][2], said
        planner.wait_output("new run (the sim was reset", timeout=10)
        probe.wait_for(
            lambda: any(a[0] == 0.0 for a in probe.apexes[k:]), 30, "the start apex again"
        )
        start = next(i for i in range(k, len(probe.apexes)) if probe.apexes[i][0] == 0.0)
        after = probe.wait_apexes(start + 25)[start : start + 25]
        # the energy after the reset stays the reset's: hold_energy anchored at the new start
        assert all(abs(_energy(a) - E_START) < 1e-3 for a in after), [_energy(a) for a in after]
        assert all(abs(a[1] - 1.0) < 1e-3 and abs(a[2] - 0.35) < 1e-3 for a in after), after
        assert probe.get_params("planner", "behavior")["behavior"][1] == "hold_energy"
        assert behaviors[-1] == "hold_energy", behaviors
        with probe.cv:
            warned = [s for s in statuses() if s[0] > 0 and s[1].startswith("planner")]
        assert not warned, warned
    finally:
        stopped = stop_all((sim, planner))
        probe.close()
    check_exits(stopped)
