"""The planner over known terrain, over DDS: sim (a steps file, lock-step) and planner in
separate processes.  The planner reads /slip/terrain and plans each stride above the ground
its foot lands on: in run the apex energy with the world datum is conserved over the steps
(the SLIP is conservative on any level); in hold_energy the energy above the ground the
foot lands on is restored after a step up (thrust > 0) and after a step down (thrust < 0).
Blind (use_terrain false) the planner takes every apex height above z = 0."""
import threading

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from test_planner_process import Probe, Process, domain  # noqa: E402,F401  (domain: autouse fixture)

M, G = 4.0, 9.81
U_MAX = 0.05
STEPS = "steps: [[0.8, 0.02], [2.0, 0.0], [3.2, -0.02]]\n"


class Grounds:
    """The sim's per-stride report: the ground under the touchdown foot and the thrust."""

    def __init__(self, node):
        self.lock = threading.Lock()
        self.strides = []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 1000)

    def _on(self, msg):
        for s in msg.status:
            if s.name == "sim: stride":
                values = {kv.key: kv.value for kv in s.values}
                with self.lock:
                    self.strides.append(values)


@pytest.fixture
def world(tmp_path):
    steps = tmp_path / "steps.yaml"
    steps.write_text(STEPS)
    probe = Probe()
    grounds = Grounds(probe.node)
    started = []

    def start(*planner_args):
        sim = Process(tmp_path, "sim", "--ros-args", "-p", "real_time_factor:=0.0", "-p", "state_rate:=20.0",
                      "-p", "marker_rate:=0.0", "-p", "command_timeout:=3.0", "-p", f"terrain:={steps}",
                      "-p", "max_strides:=16", "-p", "wait_for_subscribers:=2")   # the planner and the probe
        planner = Process(tmp_path, "planner", "--ros-args", "-p", f"max_thrust:={U_MAX}", *planner_args)
        started.extend((planner, sim))
        return sim, planner
    try:
        yield probe, grounds, start
    finally:
        codes = [(p, p.stop()) for p in started]
        probe.close()
        for p, code in codes:
            out = p.output()
            assert "Traceback" not in out, out[-3000:]
            assert code in (0, None) or p.popen.returncode == 0, out[-3000:]


def test_run_and_hold_energy_over_known_steps(world):
    probe, grounds, start = world
    sim, planner = start("-p", "behavior:=hold_energy")
    planner.wait_output("terrain from /slip/terrain", timeout=60)
    sim.popen.wait(90)
    out = sim.output()
    assert "max_strides=16 reached" in out, out[-2000:]
    apexes = list(probe.apexes)
    with grounds.lock:
        strides = list(grounds.strides)
    levels = [float(s["ground_height"]) for s in strides if "ground_height" in s]
    assert {0.0, 0.02, -0.02} <= set(levels), levels
    assert [s["angle_source"] for s in strides] == ["command"] * len(strides), strides
    # the energy above the ground each stride landed on, back at the start's after each step
    e0 = 0.35 + 1.0 / (2 * G)
    for s in strides[1:]:
        g = float(s.get("ground_height", 0.0))
        v, z = float(s["apex_speed"]), float(s["apex_height"])
        assert abs((z - g) + v * v / (2 * G) - e0) < 2e-3, (s, e0)
    thrust = {float(s.get("ground_height", 0.0)): float(s["thrust"]) for s in strides if float(s["thrust"]) != 0.0}
    assert thrust[0.02] > 0 and thrust[-0.02] < 0, thrust
    assert len(apexes) >= 16


def test_blind_planner_does_not_read_the_terrain(world):
    probe, grounds, start = world
    sim, planner = start("-p", "use_terrain:=false")
    sim.popen.wait(90)
    assert "terrain from /slip/terrain" not in planner.output()
    with grounds.lock:
        strides = list(grounds.strides)
    # run without terrain: conservative, the energy with the world datum stays the start's
    e0 = M * G * 0.35 + 0.5 * M * 1.0
    for s in strides:
        if s.get("outcome", "ok") == "ok" and "apex_speed" in s:
            v, z = float(s["apex_speed"]), float(s["apex_height"])
            assert abs(M * G * z + 0.5 * M * v * v - e0) < 1e-6


def test_blind_raibert_planner_over_the_steps(world):
    """-p use_terrain:=false -p blind_policy:=raibert: the planner commands every stride over
    the steps without reading the terrain, and the run stays near its start speed."""
    probe, grounds, start = world
    sim, planner = start("-p", "use_terrain:=false", "-p", "blind_policy:=raibert")
    sim.popen.wait(90)
    assert "max_strides=16 reached" in sim.output(), sim.output()[-2000:]
    with grounds.lock:
        strides = list(grounds.strides)
    assert [s["angle_source"] for s in strides] == ["command"] * len(strides), strides
    assert {float(s.get("ground_height", 0.0)) for s in strides} >= {0.02, -0.02}
    assert all(s["outcome"] == "ok" and abs(float(s["apex_speed"]) - 1.0) < 0.25 for s in strides), strides
