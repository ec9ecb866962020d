"""The planner over known terrain, over DDS: sim (a steps file, lock-step) and planner in
separate processes.  The planner reads /slip/terrain and plans each stride as the
robustness study's known-terrain policies do (planning.on_terrain): hold_energy aims the
start energy above the highest ground ahead; its answers, diagnostics and predictions
give every height as world z with the ground beside it, and the numbers agree with the
sim's (a target_height above the ground settles there).  Blind (use_terrain false) the
planner takes every apex height above z = 0."""

import re
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402

pytestmark = pytest.mark.ros

M, G = 4.0, 9.81
U_MAX = 0.05
STEPS = "steps: [[0.8, 0.02], [2.0, 0.0], [3.2, -0.02]]\n"


class Grounds:
    """The sim's per-stride report (the ground under the touchdown foot, the thrust, the
    next apex), the planner's requests (their values) and warnings; apexes and predictions
    with their stamps (sim time s, x, speed, z)."""

    def __init__(self, node):
        self.lock = threading.Lock()
        self.strides, self.requests, self.warnings = [], [], []
        self.apexes, self.predictions = [], []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 1000)
        node.create_subscription(
            Odometry, "/slip/apex", lambda m: self._odometry(self.apexes, m), 1000
        )
        node.create_subscription(
            Odometry, "/slip/prediction", lambda m: self._odometry(self.predictions, m), 1000
        )

    def _odometry(self, log, m):
        with self.lock:
            log.append(
                (
                    m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                    m.pose.pose.position.x,
                    m.twist.twist.linear.x,
                    m.pose.pose.position.z,
                )
            )

    def _on(self, msg):
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            with self.lock:
                if s.name == "sim: stride":
                    self.strides.append(values)
                elif s.name == "planner: request":
                    self.requests.append((s.message, values))
                elif s.name.startswith("planner") and ord(s.level) > 0:
                    self.warnings.append((s.name, s.message))


@pytest.fixture
def world(tmp_path):
    probe = Probe()
    grounds = Grounds(probe.node)
    started = []

    def start(*planner_args, terrain=STEPS, strides=16):
        path = tmp_path / f"steps-{len(started)}.yaml"
        path.write_text(terrain)
        sim = Process(
            tmp_path,
            "sim",
            *ros_args(
                real_time_factor=0.0,
                state_rate=20.0,
                marker_rate=0.0,
                command_timeout=3.0,
                terrain=path,
                max_strides=strides,
                wait_for_subscribers=3,  # planner, probe, Grounds (apex)
            ),
        )
        planner = Process(tmp_path, "planner", *ros_args(max_thrust=U_MAX), *planner_args)
        started.extend((planner, sim))
        return sim, planner

    try:
        yield probe, grounds, start
    finally:
        stopped = stop_all(started)
        probe.close()
        check_exits(stopped, killed_ok=True)


def _ahead(x):
    """The highest ground of STEPS over [x, x + 3 l0] (m): the ground hold_energy aims above."""
    steps = [(0.8, 0.02), (2.0, 0.0), (3.2, -0.02)]
    under = [h for e, h in steps if e <= x][-1] if any(e <= x for e, _ in steps) else 0.0
    return max([under] + [h for e, h in steps if x < e <= x + 3.0 * 0.275])


def test_run_and_hold_energy_over_known_steps(world):
    """hold_energy over known steps is the robustness study's table_thrust: each stride's
    next apex energy is the start energy above the highest ground within 3 l0 ahead of its
    apex (computed here from the file), pumped before the step up, dumped after the steps
    down, at the start speed."""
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
    e0 = 0.35 + 1.0 / (2 * G)
    x, targets = 0.0, []
    for s in strides:
        v, z = float(s["apex_speed"]), float(s["apex_height"])
        targets.append(_ahead(x))
        assert abs(z + v * v / (2 * G) - (e0 + targets[-1])) < 1e-3, (s, x, targets[-1])
        assert abs(v - 1.0) < 2e-3, s
        x = float(s["apex_x"])
    assert {0.02, 0.0, -0.02} <= set(targets), targets
    for s, t, before in zip(strides, targets, [0.0] + targets, strict=False):
        if t != before:  # the target moved: the thrust follows it
            assert (float(s["thrust"]) > 0) == (t > before), (s, t, before)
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
    assert all(
        s["outcome"] == "ok" and abs(float(s["apex_speed"]) - 1.0) < 0.25 for s in strides
    ), strides


NUMBER = r"([+-]?\d+\.\d+)"
HEIGHT = rf"{NUMBER} m world z \({NUMBER} m above the ground at {NUMBER} m\)"


def test_heights_over_a_terrain_name_their_datum_and_agree(world):
    """Over a step up of 2 cm (ground 0.02 m from x = 0.5 m on), ``height`` with
    target_height 0.42: the answer names every height's datum (world z, and the ground it
    is above beside it) and its numbers agree with each other and with the sim (the apex
    it is planned from); the "planner: request" status gives world z and the grounds; the
    hopper settles 0.42 m above the ground (0.44 m world z); every /slip/prediction is the
    next apex's world z."""
    probe, grounds, start = world
    sim, planner = start("-p", "target_height:=0.42", terrain="steps: [[0.5, 0.02]]\n", strides=0)
    planner.wait_output("terrain from /slip/terrain", timeout=60)
    probe.wait_for(lambda: len(probe.apexes) > 6, 60, "strides on the raised ground")
    deadline = time.monotonic() + 30
    while not (reply := probe.call("/planner/height")).success:
        assert "busy" in reply.message and time.monotonic() < deadline, reply.message
    # the lock-step sim runs on while the request is answered: stop it once 8 more strides
    # are in (the plan's stride and the settled ones after it), 24 in all, and as many
    # predictions
    with grounds.lock:
        enough = max(len(grounds.strides) + 8, 24)

    def done():
        with grounds.lock:
            return min(len(grounds.strides), len(grounds.predictions)) >= enough

    probe.wait_for(done, 60, "strides and predictions after the plan")
    assert sim.stop() == 0, sim.output()[-2000:]
    m = re.search(
        rf"next apex {NUMBER} m/s at {HEIGHT}.* from the next apex "
        rf"\({NUMBER} m/s, {HEIGHT}\)$",
        reply.message,
    )
    assert m, reply.message
    z1, h1, g1, v0, z0, h0, g0 = (float(q) for q in m.groups()[1:4] + m.groups()[4:])
    assert g1 == 0.02 and g0 == 0.02, reply.message
    assert abs(z1 - h1 - g1) < 2e-4 and abs(z0 - h0 - g0) < 2e-4, reply.message
    with grounds.lock:
        apexes, strides = list(grounds.apexes), list(grounds.strides)
        requests = list(grounds.requests)
        predictions, warnings = list(grounds.predictions), list(grounds.warnings)
    assert not warnings, warnings
    message, values = requests[-1]
    assert message == reply.message and values["height_datum"] == "world z", values
    assert float(values["from_ground"]) == 0.02 and float(values["target_ground"]) == 0.02, values
    assert abs(float(values["target_height"]) - 0.44) < 1e-3, values  # 0.42 above 0.02
    planned_from = [
        a
        for a in apexes
        if abs(a[3] - float(values["from_height"])) < 1e-6  # .9g
        and abs(a[2] - float(values["from_speed"])) < 1e-6
    ]
    assert planned_from and abs(planned_from[0][3] - z0) < 1e-4, (values, apexes)
    # the strides from the apex it was planned from on
    last = [s for s in strides if float(s["apex_time"]) > planned_from[-1][0] + 1e-9]
    assert len(last) >= 5, (len(last), planned_from[-1], len(strides))
    assert all(float(s["ground_height"]) == 0.02 for s in last), last
    assert all(abs(float(s["apex_height"]) - 0.44) < 1e-3 for s in last), last  # world z
    times = [a[0] for a in apexes]
    checked = 0
    for t, x, v, z in predictions:  # stamped with the apex it was made at
        if t in times and times.index(t) + 1 < len(apexes):
            nxt = apexes[times.index(t) + 1]
            assert abs(nxt[3] - z) < 1e-6 and abs(nxt[2] - v) < 1e-6, (t, z, nxt)
            assert abs(nxt[1] - x) < 1e-6, (t, x, nxt)
            checked += 1
    assert checked >= 20, (checked, len(predictions))
