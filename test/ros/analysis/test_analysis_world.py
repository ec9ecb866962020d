"""`analyze` on bags recorded the way a user records them: the sim (lock-step, sim time),
the planner and the recorder as separate processes, and a driver node in this process
that does what a user does over DDS (pushes on /sim/push, `ros2 param set` through the
sim's parameter service, /sim/reset).

* A flat run with pushes (stamped, and stamp 0: "at the next flight") under the planner's
  hold_energy (thrust), then apex noise switched on (parameters) and /sim/reset: every
  stride is in the table, each from /slip/apex_true where there is one, else /slip/apex,
  counted; the reset starts a second run (sim time ran on); every pushed stride is rebuilt
  with its pushes (residuals at integration level), the pushes listed with their energy,
  and the energy adds up: change = thrust work + push energy, checked against the bag's
  apexes, the closed-form thrust work at the sim's reported l_min and m/2 (|v+dv|^2 - |v|^2)
  with v from the events around each push; a stamp-0 push is logged at its arrival (sim
  time) and the replay republishes it there, not at its start.
* A run over a steps file (planner run, no pushes, no noise): no robot mismatch, the robot
  the bag implies is the sim's, residuals at integration level, the ground under every
  touchdown the file's.

Integration level: the analysis re-runs each stride with the batch stride map (8th-order
fixed steps, apex values within about 1e-11 of a tight solve_ivp) and the sim ran it
with solve_ivp (rtol 1e-12): RESIDUAL_TOL = 1e-8 (m/s, m) bounds their difference with a
margin of 100 or more; a wrong ground (a step of 0.02 m) or a push left out gives 1e-3
and more.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from support.domains import quiet_domain_id
from support.markers import needs_rclpy
from support.processes import Process, ros_args
from support.recording import Recording, analyze_json
from support.robot import ROBOT
from support.waiting import wait_for

pytestmark = [pytest.mark.ros, needs_rclpy("the recording")]

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
M, K, L0, G = ROBOT.mass, ROBOT.stiffness, ROBOT.leg_length, ROBOT.gravity
RESIDUAL_TOL = 1e-8
#: stamped pushes (t s, dvx, dvz m/s), sent before the sim starts: in stride 1's descent,
#: then wherever the planner's strides have got to (lock-step: the same every run)
STAMPED = [(0.36, 0.12, 0.15), (1.05, -0.1, 0.1), (1.75, 0.05, -0.12)]
#: stamp-0 pushes, sent when the driver sees these apexes (0-based over the bag)
AT_NEXT_FLIGHT = {6: (-0.08, 0.12), 10: (0.06, -0.1), 24: (0.05, 0.1)}
RESET_AT = 15  # the driver switches apex noise on and resets at this apex
NOISE = (0.02, 0.004)  # m/s, m
AFTER_RESET = 20  # max_strides: counted from the reset
#: most touchdowns off the world's z = 0: the leg length z / cos(gamma) of a flat-ground
#: reading is off at most of them (and so the stiffness it implies)
STEPS = [[0.8, 0.02], [2.2, 0.04], [3.6, 0.02]]


class Driver:
    """A node in this process: /sim/push, the sim's parameters and /sim/reset over DDS, and
    a hook on each /slip/apex (run in a thread of its own)."""

    def __init__(self, domain: int):
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_srvs.srv import Trigger

        from slip_ros.nodes.common import SpinThread

        self._rclpy, self._Vector3Stamped, self._Odometry = rclpy, Vector3Stamped, Odometry
        self._Trigger = Trigger
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("world_driver", context=self.context)
        self.qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
        )
        self.push_pub = self.node.create_publisher(Vector3Stamped, "/sim/push", self.qos)
        self.params = AsyncParameterClient(self.node, "sim")
        self.reset = self.node.create_client(Trigger, "/sim/reset")
        self.apexes: list[float] = []  # stamps, in arrival order
        self.sent: list[dict] = []  # the stamp-0 pushes: apex index, its stamp
        self.errors: list[str] = []
        self.hook = None
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.node)
        self.spin = SpinThread(executor, "driver").start()

    def listen(self) -> None:
        """Subscribe /slip/apex (the sim's start gate counts it)."""
        self.node.create_subscription(self._Odometry, "/slip/apex", self._on_apex, self.qos)

    def _on_apex(self, msg) -> None:
        k = len(self.apexes)
        self.apexes.append(_stamp(msg))
        if self.hook is not None:
            threading.Thread(target=self._run_hook, args=(k,), daemon=True).start()

    def _run_hook(self, k: int) -> None:
        try:
            self.hook(k)
        except Exception as exc:  # reported by the test, not raised in the thread
            self.errors.append(f"apex {k}: {exc!r}")

    def push(self, t: float, dvx: float, dvz: float) -> None:
        msg = self._Vector3Stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
        msg.vector.x, msg.vector.z = float(dvx), float(dvz)
        self.push_pub.publish(msg)

    def set_parameters(self, **values) -> None:
        from rclpy.parameter import Parameter

        assert self.params.wait_for_services(10.0), "the sim's parameter services"
        future = self.params.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        wait_for(future.done, 20.0, "set_parameters")
        results = future.result().results
        assert all(r.successful for r in results), [r.reason for r in results]

    def call_reset(self) -> None:
        assert self.reset.wait_for_service(10.0), "/sim/reset"
        future = self.reset.call_async(self._Trigger.Request())
        wait_for(future.done, 20.0, "/sim/reset")
        assert future.result().success, future.result().message

    def close(self) -> None:
        self.spin.stop()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _analyze(bag, out):
    """analyze_json, and its text report (--no-plots) in OUT/text."""
    text = subprocess.run(
        [sys.executable, "-m", "slip_ros.cli", "analyze", str(bag), "--no-plots"]
        + ["--out", str(out / "text")],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    assert text.returncode == 0, text.stderr[-3000:]
    return {**analyze_json(bag, out, timeout=300), "text": text.stdout}


def _messages(bag, topics):
    """(topic, log time s, message) of the bag's messages on topics, in log time order,
    read with mcap + mcap_ros2 (not the analysis' reader)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(
            topics=topics, log_time_order=True
        ):
            out.append((channel.topic, message.log_time * 1e-9, msg))
    return out


def _stamp(msg) -> float:
    """s, as the analysis takes a stamp: (sec 1e9 + nanosec) / 1e9."""
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1e9


def _ns(t: float) -> int:
    """A time in s at a stamp's resolution, rounded as the sim stamps (a push applied at an
    apex has that apex's time and comes after it)."""
    return int(round(t * 1e9))


# ----------------------------------------------------------------------------------------
#: the sim's parameters in both runs: lock-step, few state samples, no markers
LOCKSTEP = dict(real_time_factor=0.0, state_rate=50.0, marker_rate=0.0, command_timeout=5.0)


@pytest.fixture(scope="module")
def pushed(tmp_path_factory):
    """The flat run: pushes, hold_energy, apex noise switched on at a /sim/reset."""
    domain = quiet_domain_id(160, 175)
    with Recording(tmp_path_factory.mktemp("pushed"), domain) as recording:
        driver = recording.attach(Driver(domain))
        wait_for(lambda: driver.push_pub.get_subscription_count() >= 1, 30, "the recorder")
        recording.start("planner", *ros_args(behavior="hold_energy", max_thrust=0.05))
        # the start gate: the recorder's, the planner's and the driver's /slip/apex
        sim = recording.start(
            "sim", *ros_args(**LOCKSTEP, max_strides=AFTER_RESET, wait_for_subscribers=3)
        )
        wait_for(lambda: driver.push_pub.get_subscription_count() >= 2, 30, "the sim's /sim/push")
        for t, dvx, dvz in STAMPED:
            driver.push(t, dvx, dvz)

        def hook(k):
            if k in AT_NEXT_FLIGHT:
                driver.sent.append({"apex": k, "apex_t": driver.apexes[k]})
                driver.push(0.0, *AT_NEXT_FLIGHT[k])
            if k == RESET_AT:
                driver.set_parameters(
                    apex_noise_speed=NOISE[0], apex_noise_height=NOISE[1], noise_seed=5
                )
                driver.call_reset()
                driver.reset_after = len(driver.apexes)

        driver.hook = hook
        time.sleep(0.5)  # the stamped pushes reach the sim
        driver.listen()
        assert sim.popen.wait(timeout=180) == 0, sim.output()[-3000:]
        time.sleep(0.5)  # the last messages reach the recorder
    assert not driver.errors, driver.errors
    return {
        "bag": recording.bag,
        "driver": driver,
        "env": recording.env,
        "tmp": recording.tmp,
        "analysis": _analyze(recording.bag, recording.tmp / "analysis"),
    }


@pytest.fixture(scope="module")
def steps(tmp_path_factory):
    """The run over a steps file: planner run, no pushes, no noise."""
    tmp = tmp_path_factory.mktemp("steps")
    path = tmp / "steps.yaml"
    path.write_text(f"steps: {STEPS}\n")
    with Recording(tmp, quiet_domain_id(160, 175)) as recording:
        recording.start("planner", *ros_args(max_thrust=0.05))
        time.sleep(1.0)  # the recorder and the planner up (the gate waits)
        sim = recording.start(
            "sim", *ros_args(**LOCKSTEP, terrain=path, max_strides=18, wait_for_subscribers=2)
        )
        assert sim.popen.wait(timeout=180) == 0, sim.output()[-3000:]
        time.sleep(0.5)
    return {"bag": recording.bag, "analysis": _analyze(recording.bag, tmp / "analysis")}


# ----------------------------------------------------------------------------------------
def test_every_stride_from_the_true_apex_where_there_is_one(pushed):
    """(a) Apex noise switched on mid-run: one stride per apex of the bag, the strides of
    before the noise kept, each start apex from /slip/apex_true where the bag has one at
    its stamp, else from /slip/apex, and how many of each said."""
    msgs = _messages(pushed["bag"], ["/slip/apex", "/slip/apex_true"])
    measured = [m for topic, _, m in msgs if topic == "/slip/apex"]
    true = {_stamp(m): m for topic, _, m in msgs if topic == "/slip/apex_true"}
    assert true and len(true) < len(measured)  # the noise came on mid-run
    s, rows = pushed["analysis"]["summary"], pushed["analysis"]["doc"]["table"]
    assert s["strides"] == len(rows) == len(measured)
    assert s["apexes"] == {"/slip/apex_true": len(true), "/slip/apex": len(measured) - len(true)}
    for row, m in zip(rows, sorted(measured, key=_stamp), strict=True):
        t = _stamp(m)
        assert row["t_s"] == t
        src = true.get(t, m)
        assert row["apex_topic"] == ("/slip/apex_true" if t in true else "/slip/apex")
        assert (row["speed_mps"], row["height_m"]) == (
            src.twist.twist.linear.x,
            src.pose.pose.position.z,
        )
    first_true = min(true)
    assert [r["t_s"] for r in rows if r["t_s"] < first_true]  # the strides before the noise
    assert all(r["apex_topic"] == "/slip/apex" for r in rows if r["t_s"] < first_true)
    text = pushed["analysis"]["text"]
    assert (
        f"start apexes: {len(true)} from /slip/apex_true (the sim's true apex), "
        f"{len(measured) - len(true)} from /slip/apex"
    ) in text, text[-3000:]
    # the noise did act: the measured apexes differ from the true ones
    dv = [
        m.twist.twist.linear.x - true[_stamp(m)].twist.twist.linear.x
        for m in measured
        if _stamp(m) in true
    ]
    assert np.std(dv) > 0.3 * NOISE[0]


def test_a_reset_while_sim_time_runs_on_starts_a_run(pushed):
    """(d) The /sim/reset (sim time going on): two runs, the second from the start apex at
    x = 0; no stride of one run stitched to an apex of the other; said once on stderr."""
    s, rows = pushed["analysis"]["summary"], pushed["analysis"]["doc"]["table"]
    assert s["runs"] == 2 and s["restarts"] == [] and len(s["resets"]) == 1, (
        s["runs"],
        s["resets"],
    )
    robot_msgs = [t for topic, t, _ in _messages(pushed["bag"], ["/slip/robot"])]
    assert len(robot_msgs) == 2  # at start and at the reset
    reset = s["resets"][0]
    run0, run1 = ([r for r in rows if r["run"] == k] for k in (0, 1))
    assert run1[0]["t_s"] == reset["t_s"] > robot_msgs[1] >= run0[-1]["t_s"]
    assert run1[0]["x_m"] == 0.0 and run0[-1]["x_m"] > 1.0
    assert (run1[0]["speed_mps"], run1[0]["height_m"]) == pytest.approx((1.0, 0.35), abs=1e-12)
    assert len(run1) == AFTER_RESET + 1 and len(run0) >= RESET_AT + 1
    assert all(r["outcome"] == "ok" for r in run0[:-1] + run1[:-1]), [r["outcome"] for r in rows]
    assert run0[-1]["outcome"] == "interrupted" and "reset" in run0[-1]["notes"]
    assert run1[-1]["outcome"] == "incomplete"
    said = [x for x in pushed["analysis"]["stderr"].splitlines() if "reset" in x and "warning" in x]
    assert len(said) == 1 and "2 runs analysed apart" in said[0], pushed["analysis"]["stderr"]


def _push_energy_from_events(report, apexes, liftoffs):
    """m/2 (|v + dv|^2 - |v|^2) with v at the push from the bag's events: ballistic from the
    apex before it (descending flight), the liftoff (at liftoff) or ballistic from the
    liftoff before it (rising flight)."""
    t, dvx, dvz = float(report["time"]), float(report["dvx"]), float(report["dvz"])
    lo = [m for m in liftoffs if _ns(_stamp(m)) <= _ns(t)]
    ap = [m for m in apexes if _ns(_stamp(m)) <= _ns(t)]
    if report["where"] == "at liftoff":
        vx, vz = lo[-1].twist.twist.linear.x, lo[-1].twist.twist.linear.z
    elif lo and _stamp(lo[-1]) > _stamp(ap[-1]):  # rising flight
        vx, vz = lo[-1].twist.twist.linear.x, lo[-1].twist.twist.linear.z - G * (t - _stamp(lo[-1]))
    else:  # descending flight (at the apex: vz = 0)
        vx, vz = ap[-1].twist.twist.linear.x, -G * (t - _stamp(ap[-1]))
    return 0.5 * M * ((vx + dvx) ** 2 - vx**2 + (vz + dvz) ** 2 - vz**2)


def test_pushed_strides_rebuilt_and_the_energy_adds_up(pushed):
    """(c) Every push the sim applied is listed (time, dv, energy); the pushed strides are
    rebuilt with them (ok, residuals at integration level); each stride's apex energy
    change (the bag's true apexes) = the thrust's work (closed form at the sim's l_min)
    + the pushes' energy from the events; the totals per run add up the same way."""
    bag = pushed["bag"]
    msgs = _messages(
        bag, ["/slip/apex", "/slip/apex_true", "/slip/liftoff", "/diagnostics", "/slip/leg_command"]
    )
    true = {_stamp(m): m for topic, _, m in msgs if topic == "/slip/apex_true"}
    apexes = sorted(
        (true.get(_stamp(m), m) for topic, _, m in msgs if topic == "/slip/apex"), key=_stamp
    )
    liftoffs = sorted((m for topic, _, m in msgs if topic == "/slip/liftoff"), key=_stamp)
    statuses = [s for topic, _, a in msgs if topic == "/diagnostics" for s in a.status]

    def values(s):
        return {kv.key: kv.value for kv in s.values}

    def level(s):
        return int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level)

    applied = [values(s) for s in statuses if s.name == "sim: push" and level(s) == 0]
    refused = [s.message for s in statuses if s.name == "sim: push" and level(s) != 0]
    assert not refused, refused
    assert len(applied) == len(STAMPED) + len(AT_NEXT_FLIGHT), applied
    assert {p["where"] for p in applied} >= {"flight", "at liftoff"}, [p["where"] for p in applied]
    s, rows = pushed["analysis"]["summary"], pushed["analysis"]["doc"]["table"]
    listed = s["pushes"]
    assert len(listed) == len(applied) and s["refused_pushes"] == []
    for p, rep in zip(listed, applied, strict=True):
        assert (p["time_s"], p["dvx_mps"], p["dvz_mps"], p["where"]) == (
            float(rep["time"]),
            float(rep["dvx"]),
            float(rep["dvz"]),
            rep["where"],
        )
        independent = _push_energy_from_events(rep, apexes, liftoffs)
        assert abs(independent) > 1e-3
        # v from stamps rounded to the ns: |dE| <= m |v + dv| g 1e-9 s ~ 4e-8 J
        assert p["energy_J"] == pytest.approx(independent, abs=1e-7), p
        assert rows[p["stride"]]["pushes"] >= 1
    assert sum(r["pushes"] for r in rows) == len(applied)
    # thrust work per stride, closed form at the sim's reported minimum leg length
    reports = [values(x) for x in statuses if x.name == "sim: stride" and level(x) == 0]

    def energy(m):
        return M * (G * m.pose.pose.position.z + 0.5 * m.twist.twist.linear.x**2)

    by_t = {_stamp(m): k for k, m in enumerate(apexes)}
    checked = 0
    for k, r in enumerate(rows[:-1]):
        if r["outcome"] != "ok":
            continue
        assert (
            abs(r["residual_speed_mps"]) < RESIDUAL_TOL
            and abs(r["residual_height_m"]) < RESIDUAL_TOL
        ), r
        u = r["thrust"]
        # the sim's stride report of this stride: the one whose apex_time is the next apex
        rep = [v for v in reports if abs(float(v["apex_time"]) - rows[k + 1]["t_s"]) < 1e-9]
        assert len(rep) == 1, k
        l_min = float(rep[0]["min_leg_length"])
        work = 0.5 * K * (max(0.0, L0 * (1 + u) - l_min) ** 2 - (L0 - l_min) ** 2)
        pushes = sum(
            _push_energy_from_events(p, apexes, liftoffs)
            for p in applied
            if _ns(r["t_s"]) <= _ns(float(p["time"])) < _ns(rows[k + 1]["t_s"])
        )
        change = energy(apexes[by_t[rows[k + 1]["t_s"]]]) - energy(apexes[by_t[r["t_s"]]])
        assert change == pytest.approx(work + pushes, abs=2e-7), (k, change, work, pushes)
        assert r["energy_change_J"] == pytest.approx(
            r["energy_change_model_J"] + r["push_energy_J"], abs=1e-8
        )
        checked += 1
    assert checked >= len(rows) - 3
    assert sum(1 for r in rows if r["thrust"] != 0) >= 3  # hold_energy pumped
    pushed_ok = [r for r in rows if r["pushes"] and r["outcome"] == "ok"]
    assert len(pushed_ok) == len({p["stride"] for p in listed})
    e = s["energy"]
    for run in e["per_run"]:
        mine = [r for r in rows if r["run"] == run["run"]]
        first, last = apexes[by_t[mine[0]["t_s"]]], apexes[by_t[mine[-1]["t_s"]]]
        assert run["chain_complete"]
        assert run["change_J"] == pytest.approx(energy(last) - energy(first), abs=1e-6)
        assert run["change_J"] == pytest.approx(
            run["thrust_work_J"] + run["push_energy_J"], abs=1e-7
        )
        assert abs(run["unexplained_J"]) < 1e-7
    assert e["push_energy_J"] == pytest.approx(sum(p["energy_J"] for p in listed), abs=1e-12)
    assert abs(e["unexplained_J"]) < 1e-7 and e["largest_energy_residual_J"] < 1e-8
    warnings = s["warnings"]
    assert not [w for w in warnings if "mismatch" in w or "large residuals" in w], warnings
    text = pushed["analysis"]["text"]
    assert f"pushes: {len(applied)} applied" in text and "at the next flight" in text, text[-3000:]
    assert "= thrust work" in text and "push energy" in text


def test_a_stamp_0_push_is_logged_at_its_arrival_and_replayed_there(pushed):
    """(e) A push stamped 0 is logged at the sim time it arrived (the recorder's clock for a
    message without a time of its own), not at t = 0; replay republishes it there."""
    bag, driver = pushed["bag"], pushed["driver"]
    msgs = _messages(bag, ["/sim/push", "/clock"])
    pushes = [(t, m) for topic, t, m in msgs if topic == "/sim/push"]
    at_zero = [(t, m) for t, m in pushes if _stamp(m) == 0.0]
    assert len(at_zero) == len(AT_NEXT_FLIGHT) == len(driver.sent)
    first_clock = min(t for topic, t, _ in msgs if topic == "/clock")
    for (t, _), sent in zip(at_zero, driver.sent, strict=True):
        # sent when the driver saw that apex: logged at or after its stamp, within the run
        assert t >= sent["apex_t"] > first_clock and t < sent["apex_t"] + 2.0, (t, sent)
    # replay: each stamp-0 push comes after the /clock of its log time, none at the start
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from slip_ros.nodes.common import SpinThread

    domain = quiet_domain_id(160, 175)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("replay_listener", context=context)
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    clock, got = [0.0], []
    node.create_subscription(
        Clock, "/clock", lambda m: clock.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec), qos
    )
    node.create_subscription(
        Vector3Stamped, "/sim/push", lambda m: got.append((clock[0], _stamp(m))), qos
    )
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    spin = SpinThread(ex, "replay_listener").start()
    env = dict(pushed["env"], ROS_DOMAIN_ID=str(domain))
    replay = Process(
        pushed["tmp"],
        "replay",
        *[str(bag), "--rate", "4.0", "--topics", "/clock", "/sim/push", "--wait-for-subscribers"],
        env=env,
    )
    try:
        wait_for(
            lambda: len(got) >= len(pushes) or replay.popen.poll() is not None,
            120,
            "the replayed pushes",
        )
        replay.popen.wait(timeout=60)
    finally:
        replay.stop(30.0)
        spin.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    zero = [c for c, stamp in got if stamp == 0.0]
    assert len(zero) == len(at_zero), (got, replay.output()[-2000:])
    clocks = sorted(t for topic, t, _ in msgs if topic == "/clock")
    for c, (t, _) in zip(zero, at_zero, strict=True):
        # after the bag's last /clock at or before its log time (the next one may race it)
        before = clocks[np.searchsorted(clocks, t, side="right") - 1]
        assert before - 0.1 <= c <= t + 0.1 and c > first_clock + 1.0, (c, t, before)


def test_steps_bag_no_robot_mismatch_and_residuals_at_integration_level(steps):
    """(b) Over a steps file: the strides rebuilt on the ground under each stance, so the
    residuals stay at integration level, the robot the bag implies is the sim's (leg
    length from touchdown height above that ground), no mismatch and no "another robot";
    each stride's ground is the file's under the touchdown foot."""
    s, rows = steps["analysis"]["summary"], steps["analysis"]["doc"]["table"]
    warnings = s["warnings"]
    assert not [w for w in warnings if "mismatch" in w or "another robot" in w], warnings
    res = s["largest_residual"]
    assert res["residual_speed_mps"] < RESIDUAL_TOL and res["residual_height_m"] < RESIDUAL_TOL, res
    assert res["residual_x_m"] < RESIDUAL_TOL, res
    implied = s["robot"]["implied_by_bag"]
    assert implied["leg_length"]["value"] == pytest.approx(L0, rel=1e-12)
    assert implied["stiffness"]["value"] == pytest.approx(K, rel=1e-9)
    assert implied["gravity"]["value"] == pytest.approx(G, rel=1e-9)
    assert implied["mass"]["value"] == pytest.approx(M, rel=1e-9)
    msgs = _messages(steps["bag"], ["/slip/touchdown"])
    grounds = set()
    for (_, _, td), row in zip(
        msgs, [r for r in rows if r["touchdown_deg"] is not None], strict=True
    ):
        gamma = -2.0 * math.atan2(td.pose.pose.orientation.y, td.pose.pose.orientation.w)
        foot = td.pose.pose.position.x + L0 * math.sin(gamma)
        level = [h for x, h in STEPS if foot >= x][-1] if foot >= STEPS[0][0] else 0.0
        assert row["ground_m"] == level and row["touchdown_z_m"] == td.pose.pose.position.z
        grounds.add(level)
    assert grounds == {0.0, 0.02, 0.04}, grounds
    assert sum(1 for r in rows if r["ground_m"] not in (0.0, None)) > len(rows) / 2
    assert s["outcomes"] == {"ok": len(rows) - 1, "incomplete": 1}, s["outcomes"]
