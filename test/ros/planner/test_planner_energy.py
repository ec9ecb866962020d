"""The planner's energy behaviours over DDS: sim and planner in separate processes (lock-step),
requests by service call, the thrust on /slip/leg_command.

What is checked against independent computation: the apexes the sim publishes (its own
integration) settle on the requested (speed, height) with period 1 after the thrust strides;
every thrust stride changes the apex energy m g z + m v^2/2 by the closed form
1/2 k [(l0 (1 + u) - l_min)^2 - (l0 - l_min)^2] with u from the planner's /slip/leg_command and
l_min from the sim's report; |u| stays within max_thrust; a target the limit cannot reach is
refused with the reason and changes nothing; the planner answers every call and stays up.
"""

import math
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402

pytestmark = pytest.mark.ros

M, K, L0, G = 4.0, 12000.0, 0.275, 9.81  # the paper's robot (the sim's defaults)
U_MAX = 0.05
SIM_ARGS = (
    "-p",
    "real_time_factor:=0.0",
    "-p",
    "state_rate:=20.0",
    "-p",
    "marker_rate:=0.0",
    "-p",
    "command_timeout:=3.0",
)


class Legs:
    """/slip/leg_command (stamp -> thrust) and the sim's per-stride report (min_leg_length)."""

    def __init__(self, node):
        self.lock = threading.Lock()
        self.thrusts, self.strides = [], []
        node.create_subscription(JointState, "/slip/leg_command", self._on_leg, 1000)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 1000)

    def _on_leg(self, msg):
        given = dict(zip(msg.name, msg.position, strict=True))
        with self.lock:
            self.thrusts.append(given["leg_length"] / L0 - 1.0)

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name == "sim: stride":
                values = {kv.key: kv.value for kv in s.values}
                with self.lock:
                    self.strides.append(values)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    probe = Probe()
    legs = Legs(probe.node)
    tmp = tmp_path_factory.mktemp("energy")
    sim = Process(tmp, "sim", "--ros-args", *SIM_ARGS)
    planner = Process(tmp, "planner", *ros_args(max_thrust=U_MAX))
    try:
        planner.wait_output("[planner]: table ")
        probe.wait_apexes(3, timeout=60)
        yield probe, legs, sim, planner
    finally:
        stopped = stop_all((planner, sim))
        probe.close()
        check_exits(stopped)


def _ask(probe, planner, behaviour, success, timeout=30.0):
    """Call /planner/<behaviour>; a busy refusal (a sequence under way) is asked again."""
    deadline = time.monotonic() + timeout
    while True:
        reply = probe.call(f"/planner/{behaviour}", timeout=20.0)
        assert planner.popen.poll() is None, planner.output()[-3000:]
        if reply.success or "(busy)" not in reply.message or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert reply.success is success, reply.message
    assert reply.message and "\n" not in reply.message
    return reply.message


def _settles(probe, start, speed, height, within, repeat=5):
    """The apexes after index ``start`` reach (speed, height) within ``within`` strides of
    now (lock-step: the sim runs on while a service call travels) and stay there
    ``repeat`` strides (period 1); the index of the first such apex."""
    within += len(probe.apexes) - start
    apexes = probe.wait_apexes(start + within + repeat, timeout=90)
    for i in range(start, start + within + 1):
        run = apexes[i : i + repeat]
        if all(abs(v - speed) <= 1e-3 and abs(z - height) <= 1e-3 for _, v, z in run):
            return i
    pytest.fail(
        f"no steady apex at ({speed:+.3f} m/s, {height:.3f} m) within {within} strides: "
        f"{[(round(v, 4), round(z, 4)) for _, v, z in apexes[start : start + within + repeat]]}"
    )


def _energy(v, z):
    return M * G * z + 0.5 * M * v * v


def test_speed_height_jump_and_refusals(world):
    probe, legs, sim, planner = world
    # run at the start apex first: the planner is commanding
    _ask(probe, planner, "run", True)
    # /planner/speed: 1.0 -> 2.0 m/s at the start height, with thrust, then held (run)
    assert probe.set_param("planner", "target_speed", 2.0).successful
    with legs.lock:
        n_thrust = len(legs.thrusts)
    mark = len(probe.apexes)
    message = _ask(probe, planner, "speed", True)
    assert "energy stride" in message and "then run" in message, message
    first = _settles(probe, mark, 2.0, 0.35, within=8)
    # the thrust strides: within the limit, pumping (the energy goes up by 1/2 m (2^2 - 1^2))
    with legs.lock:
        thrusts = legs.thrusts[n_thrust:]
    assert thrusts and all(abs(u) <= U_MAX + 1e-12 for u in thrusts), thrusts
    assert max(thrusts) > 0.0
    apexes = probe.apexes
    gain = _energy(*apexes[first][1:]) - _energy(*apexes[mark - 1][1:])
    assert abs(gain - 0.5 * M * (2.0**2 - 1.0**2)) < 0.05, gain  # J
    assert probe.get_params("planner", "behavior")["behavior"][1] == "run"

    # each thrust stride's energy change against the closed form (u sent, l_min reported)
    with legs.lock:
        reports = [s for s in legs.strides if float(s.get("thrust", "0")) != 0.0]
    assert reports, "the sim reported no thrust stride"
    for s in reports:
        u, lmin = float(s["thrust"]), float(s["min_leg_length"])
        closed = 0.5 * K * ((L0 * (1 + u) - lmin) ** 2 - (L0 - lmin) ** 2)
        assert abs(float(s["energy_change"]) - closed) <= 1e-6 * max(1.0, abs(closed)), s

    # /planner/height: 0.45 m at 2.0 m/s
    assert probe.set_param("planner", "target_height", 0.45).successful
    mark = len(probe.apexes)
    _ask(probe, planner, "height", True)
    _settles(probe, mark, 2.0, 0.45, within=8)

    # refusal after success: no thrust allowed -> actuator_limit, nothing changes
    assert probe.set_param("planner", "max_thrust", 0.0).successful
    assert probe.set_param("planner", "target_speed", 1.0).successful
    message = _ask(probe, planner, "speed", False)
    assert "actuator_limit" in message and "still run" in message, message
    mark = len(probe.apexes)
    _settles(probe, mark, 2.0, 0.45, within=0)  # still running where it was
    # success after the refusal: the limit back, dumping to 1.0 m/s at 0.45 m
    assert probe.set_param("planner", "max_thrust", U_MAX).successful
    mark = len(probe.apexes)
    _ask(probe, planner, "speed", True)
    _settles(probe, mark, 1.0, 0.45, within=8)
    with legs.lock:
        assert min(legs.thrusts) < 0.0  # energy dumped on the way

    # the energy-aware jump: a 0 m/s top at 0.50 m, back to (1.0, 0.45), then run
    assert probe.set_param("planner", "jump_height", 0.50).successful
    mark = len(probe.apexes)
    message = _ask(probe, planner, "jump", True)
    assert "energy strides, then run" in message, message
    window = len(probe.apexes) - mark + 10
    apexes = probe.wait_apexes(mark + window, timeout=60)
    tops = [
        i
        for i in range(mark, mark + window)
        if abs(apexes[i][1]) < 1e-3 and abs(apexes[i][2] - 0.50) < 1e-3
    ]
    assert tops, [(round(v, 4), round(z, 4)) for _, v, z in apexes[mark : mark + window]]
    _settles(probe, tops[0] + 1, 1.0, 0.45, within=6)
    assert probe.set_param("planner", "jump_height", 0.0).successful

    # a target outside the table: refused with the reason, in one line
    assert probe.set_param("planner", "target_height", 0.9).successful
    message = _ask(probe, planner, "height", False)
    assert "outside_table" in message, message
    assert sim.popen.poll() is None and planner.popen.poll() is None


def test_reverse_to_another_speed_and_hold_energy(world):
    probe, legs, sim, planner = world
    assert probe.set_param("planner", "reverse_speed", 1.5).successful
    apex = probe.wait_apexes(len(probe.apexes) + 1)[-1]
    height = apex[2]
    mark = len(probe.apexes)
    _ask(probe, planner, "reverse", True)
    _settles(probe, mark, -1.5, height, within=8)
    assert probe.set_param("planner", "reverse_speed", 0.0).successful
    # hold_energy: the energy stays where it is, stride by stride (conservative sim: thrust ~0)
    mark = len(probe.apexes)
    _ask(probe, planner, "hold_energy", True)
    apexes = probe.wait_apexes(mark + 8)
    energies = [_energy(v, z) for _, v, z in apexes[mark : mark + 8]]
    assert max(energies) - min(energies) < 1e-3, energies
    assert probe.get_params("planner", "behavior")["behavior"][1] == "hold_energy"
    _ask(probe, planner, "run", True)
    assert math.isfinite(height)


def test_the_sims_thrust_limit_bounds_the_planner(world):
    """The sim's max_thrust (on /slip/robot, at its reset) limits the planner's commands
    below the planner's own max_thrust; the request is then refused, and a request is
    recorded as a `planner: request` status with its target."""
    probe, legs, sim, planner = world

    def robot_statuses():
        return sum(st[1] == "planner: robot" for d in probe.diagnostics for st in d)

    def reset_sim():
        """/sim/reset, then the planner's status on the /slip/robot it publishes."""
        with probe.cv:
            seen = robot_statuses()
        assert probe.call("/sim/reset").success
        probe.wait_for(lambda: robot_statuses() > seen, 30, "the planner's planner: robot status")
        probe.wait_apexes(len(probe.apexes) + 3)

    assert probe.set_param("sim", "max_thrust", 0.0).successful
    reset_sim()
    assert probe.set_param("planner", "target_speed", 2.0).successful
    message = _ask(probe, planner, "speed", False)
    assert "actuator_limit" in message and "u_max 0" in message, message
    assert probe.set_param("sim", "max_thrust", U_MAX).successful
    reset_sim()
    mark = len(probe.apexes)
    _ask(probe, planner, "speed", True)
    _settles(probe, mark, 2.0, 0.35, within=8)
    with probe.cv:
        requests = [st for d in probe.diagnostics for st in d if st[1] == "planner: request"]
    assert requests, "no planner: request status"
