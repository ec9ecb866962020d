"""The sim's world over real DDS, the sim in its own process in lock-step
(``-p real_time_factor:=0.0``): terrain (steps file, random blocks), pushes on /sim/push,
Gaussian noise on the apex and the applied angle, and the default run unchanged.

Physics is checked against independent computation: the energy m g z + m v^2/2 with the
world datum (conserved over the steps), each stride's next apex against a world-frame
solve_ivp with the foot on the file's ground, a push's energy against
m/2 (|v + dv|^2 - |v|^2) with v from the events around it, the noise against numpy's
default_rng draws in the documented order."""

import contextlib
import math
import os
import signal
import subprocess
import threading
import time
from itertools import pairwise

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from support.domains import quiet_domain_id  # noqa: E402
from support.messages import (  # noqa: E402
    KEEP_ALL,
    LATCHED,
    leg_angle,
    stamp,
    status_values,
    statuses,
)
from support.processes import node_command, run_node  # noqa: E402
from support.reference import world_stride  # noqa: E402
from support.robot import ROBOT, fixed_point  # noqa: E402
from support.waiting import wait_for  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from slip_ros.nodes.common import SpinThread  # noqa: E402

pytestmark = pytest.mark.ros

M, K, L0, G = ROBOT.mass, ROBOT.stiffness, ROBOT.leg_length, ROBOT.gravity
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
TOPICS = {
    "/slip/apex_true": Odometry,
    "/slip/touchdown": Odometry,
    "/slip/liftoff": Odometry,
    "/slip/markers": MarkerArray,
    "/diagnostics": DiagnosticArray,
}
#: steps the mirror rule from the fixed point lands on cleanly (each edge passed in a rising
#: flight), then a 0.25 m wall whose face the descending foot of stride 13 meets
STEPS = [[0.555, 0.03], [1.078, -0.02], [1.734, 0.01], [2.33, 0.04], [2.811, 0.0]]
WALL = [3.87, 0.25]


def energy(apex):
    return M * (G * apex.pose.pose.position.z + 0.5 * apex.twist.twist.linear.x**2)


def ground_at(steps, x):
    """The ground (m) of a steps list at x: the height of the last step at or before x."""
    h = 0.0
    for sx, sh in steps:
        if x >= sx:
            h = sh
    return h


def reference_apex(vx, z, gamma, ground):
    """The next apex (vx m/s, z m) from an apex by the tests' world-frame integration
    (reference.py): closed-form fall to touchdown at ground + l0 cos(gamma), stance with
    the foot pinned at (foot x, ground) (solve_ivp), ballistic rise."""
    ref = world_stride(vx, z, gamma, ground, k_over_m=K / M, leg_length=L0, gravity=G)
    return ref.apex_speed, ref.apex_height


class Listener(Node):
    """Everything the tests read from the sim, a /sim/push publisher, and a hook per apex."""

    def __init__(self, context):
        super().__init__("world_listener", context=context)
        self.lock = threading.Lock()
        self.msgs = {t: [] for t in (*TOPICS, "/slip/apex", "/slip/terrain")}
        self.on_apex = None
        for topic, kind in TOPICS.items():
            self.create_subscription(kind, topic, lambda m, t=topic: self._add(t, m), KEEP_ALL)
        self.create_subscription(
            Path, "/slip/terrain", lambda m: self._add("/slip/terrain", m), LATCHED
        )
        self.push_pub = self.create_publisher(Vector3Stamped, "/sim/push", KEEP_ALL)
        self.apex_sub = None

    def _add(self, topic, msg):
        with self.lock:
            self.msgs[topic].append(msg)
        if topic == "/slip/apex" and self.on_apex is not None:
            self.on_apex(len(self.msgs[topic]) - 1, msg)

    def listen_apex(self):
        """Subscribe /slip/apex last: the sim's start gate (wait_for_subscribers=1) opens."""
        self.apex_sub = self.create_subscription(
            Odometry, "/slip/apex", lambda m: self._add("/slip/apex", m), KEEP_ALL
        )

    def push(self, t, dvx, dvz, y=0.0, frame=""):
        msg = Vector3Stamped()
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
        msg.vector.x, msg.vector.y, msg.vector.z = float(dvx), float(y), float(dvz)
        self.push_pub.publish(msg)

    def statuses(self, name=None, level=None):
        with self.lock:
            return statuses(list(self.msgs["/diagnostics"]), name, level)

    @staticmethod
    def values(status):
        return status_values(status)


@pytest.fixture(scope="module")
def domain():
    return quiet_domain_id(220, 229)


class SimRun:
    """The sim in its own process (own session, killed with its group) and a listener."""

    def __init__(self, domain, params, log):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.lis = Listener(self.context)
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.lis)
        self.spin = SpinThread(self.ex).start()
        args = {"real_time_factor": 0.0, "wait_for_subscribers": 1, **params}
        cmd = node_command("sim", "--ros-args")
        for k, v in args.items():
            cmd += ["-p", f"{k}:={v}"]
        self.log, self.closed = log, False
        self._out = open(log, "wb")
        self.proc = subprocess.Popen(
            cmd,
            env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
            stdin=subprocess.DEVNULL,
            stdout=self._out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        subs = [s for s in self.lis.subscriptions]
        wait_for(
            lambda: (
                self.proc.poll() is not None
                or (
                    all(s.get_publisher_count() >= 1 for s in subs)
                    and self.lis.push_pub.get_subscription_count() >= 1
                )
            ),
            30,
            "the sim's topics",
        )
        assert self.proc.poll() is None, self.output()

    def start(self):
        self.lis.listen_apex()

    def output(self):
        self._out.flush()
        return self.log.read_text(errors="replace")

    def wait_exit(self, timeout=60):
        self.proc.wait(timeout=timeout)
        time.sleep(0.3)  # what is still in flight
        return self.proc.returncode

    def close(self):
        if self.closed:
            return
        self.closed = True
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self._out.close()
        self.spin.stop()
        self.lis.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def sim_run(domain, tmp_path):
    runs = []

    def make(params, name="sim"):
        run = SimRun(domain, params, tmp_path / f"{name}.log")
        runs.append(run)
        return run

    yield make
    for run in runs:
        run.close()


# ----------------------------------------------------------------------------------------
def test_steps_file_energy_apexes_and_a_face_stumble(sim_run, tmp_path):
    """Over a steps file (mirror fallback): every touchdown foot stands on the file's ground;
    m g z + m v^2/2 (datum z = 0) is the same at every apex; each next apex is the
    world-frame integration's on that ground; the terrain message and the markers show the
    file's profile; stride 13's foot meets the wall's face: a stumble naming the step."""
    path = tmp_path / "steps.yaml"
    steps = STEPS + [WALL]
    path.write_text(f"steps: {steps}\n")
    run = sim_run(
        {"terrain": str(path), "command_timeout": 0.01, "max_strides": 30, "on_fault": "stop"}
    )
    run.start()
    lis = run.lis
    wait_for(lambda: lis.statuses("sim: stride", ERROR), 60, "the wall's stumble")
    time.sleep(0.3)
    apex, td = lis.msgs["/slip/apex"], lis.msgs["/slip/touchdown"]
    ok = lis.statuses("sim: stride", OK)
    n = len(ok)
    assert n == 13 and len(apex) == n + 1 and len(td) == n, run.output()
    # the terrain message: the file's profile from 20 l0 before x = 0 to 20 l0 after the wall
    (terrain,) = lis.msgs["/slip/terrain"]
    pts = [(p.pose.position.x, p.pose.position.z) for p in terrain.poses]
    expected = [(-20 * L0, 0.0)]
    before = 0.0
    for x, h in steps:
        expected += [(x, before), (x, h)]
        before = h
    expected.append((WALL[0] + 20 * L0, WALL[1]))
    assert np.allclose(pts, expected, rtol=0, atol=1e-12) and terrain.header.frame_id == "world"
    from slip_ros.nodes.terrain_msg import terrain_from_message

    back = terrain_from_message(terrain)
    assert back.edges.tolist() == [s[0] for s in steps] and back.heights.tolist() == [
        s[1] for s in steps
    ]
    # each stride: the foot on the file's ground, the next apex by the world-frame integration
    e0 = energy(apex[0])
    grounds = []
    for k in range(n):
        gamma = leg_angle(td[k].pose.pose.orientation)
        foot_x = td[k].pose.pose.position.x + L0 * math.sin(gamma)
        ground = ground_at(steps, foot_x)
        assert td[k].pose.pose.position.z - L0 * math.cos(gamma) == pytest.approx(ground, abs=1e-12)
        assert float(lis.values(ok[k])["ground_height"]) == ground
        a, b = apex[k], apex[k + 1]
        v_ref, z_ref = reference_apex(a.twist.twist.linear.x, a.pose.pose.position.z, gamma, ground)
        assert (b.twist.twist.linear.x, b.pose.pose.position.z) == pytest.approx(
            (v_ref, z_ref), abs=1e-8
        )
        assert energy(b) == pytest.approx(e0, abs=1e-9)
        grounds.append(ground)
    assert set(grounds) == {0.0, 0.03, -0.02, 0.01, 0.04}
    print(
        f"\n{n} strides over {len(STEPS)} steps: energy {e0:.9f} J, spread "
        f"{max(abs(energy(a) - e0) for a in apex):.2e} J"
    )
    # the stumble: the foot at the wall's x, below its top, at the fault
    err = lis.values(lis.statuses("sim: stride", ERROR)[0])
    assert err["outcome"] == "stumble" and err["fail_phase"] == "flight"
    assert (float(err["step_x"]), float(err["step_height"]), float(err["ground_height"])) == tuple(
        WALL
    ) + (0.0,)
    gamma = float(err["touchdown_angle"])
    assert float(err["fail_x"]) + L0 * math.sin(gamma) == pytest.approx(WALL[0], abs=1e-9)
    assert 0.0 < float(err["fail_z"]) - L0 * math.cos(gamma) < WALL[1]
    last = apex[-1]
    t_f = float(err["fail_time"]) - stamp(last)
    assert float(err["fail_x"]) == pytest.approx(
        last.pose.pose.position.x + last.twist.twist.linear.x * t_f, abs=1e-9
    )
    assert float(err["fail_z"]) == pytest.approx(
        last.pose.pose.position.z - 0.5 * G * t_f**2, abs=1e-9
    )
    # the ground marker: the profile around the body
    arrays = lis.msgs["/slip/markers"]
    grounds_drawn = [m for a in arrays for m in a.markers if m.id == 3]
    assert grounds_drawn and all(m.type == Marker.LINE_STRIP for m in grounds_drawn)
    body = [m for m in arrays[-1].markers if m.id == 0][0].pose.position.x
    strip = grounds_drawn[-1].points
    assert (strip[0].x, strip[-1].x) == pytest.approx((body - 20 * L0, body + 20 * L0), abs=1e-12)
    for p, q in pairwise(strip):
        if p.x != q.x:  # a level piece: the file's height there
            assert p.z == q.z == ground_at(steps, 0.5 * (p.x + q.x))


def test_pushes_over_dds_change_the_energy_by_half_m_dv(sim_run):
    """Bad pushes refused one line each, nothing applied; then a push in a descending flight
    (stride 3), one in a stance (stride 6: at its liftoff), one stamped 0 while the sim
    waits at apex 9 (at that apex), one in a rising flight (stride 12), one stamped in the
    past: each applied one changes the apex energy by m/2 (|v + dv|^2 - |v|^2), v from the
    apex or liftoff before it; every other stride keeps it.  The test answers every apex
    with the mirror angle (-previous liftoff angle) 50 ms after any push of that apex,
    so the sim, waiting for the command, has the push before its stride starts."""
    from std_msgs.msg import Float64

    run = sim_run(
        {"command_timeout": 5.0, "max_strides": 16, "state_rate": 50.0, "marker_rate": 0.0}
    )
    lis = run.lis
    command = lis.create_publisher(Float64, "/slip/touchdown_angle", KEEP_ALL)
    wait_for(lambda: command.get_subscription_count() >= 1, 10, "the sim's command subscription")
    bad = [
        ((1.0, math.nan, 0.0), {}, "vector.x (dvx) is NaN"),
        ((1.0, 0.0, math.inf), {}, "vector.z (dvz) is infinite"),
        ((1.0, 10.5, 0.0), {}, "beyond the bound |dvx| <= 10 m/s"),
        ((1.0, 0.1, 0.0), {"y": 0.1}, "vector.y must be 0"),
        ((1.0, 0.1, 0.0), {"frame": "map"}, "frame_id must be 'world'"),
    ]
    for args, kw, _ in bad:
        lis.push(*args, **kw)
    plan = {3: (0.03, 0.1, 0.15), 6: (0.15, -0.1, 0.1), 9: (None, 0.05, 0.2), 12: (0.25, 0.0, -0.2)}
    sent = {}
    gamma0 = fixed_point()

    def answer(k, msg):
        if k in plan:
            dt, dvx, dvz = plan[k]
            sent[k] = 0.0 if dt is None else stamp(msg) + dt
            lis.push(sent[k], dvx, dvz)
        elif k == 14:
            lis.push(stamp(lis.msgs["/slip/apex"][2]), 0.1, 0.0)  # in the past
        if k > 0:
            wait_for(lambda: len(lis.msgs["/slip/liftoff"]) >= k, 5.0, f"liftoff {k - 1}")
        time.sleep(0.05)
        angle = (
            gamma0 if k == 0 else -leg_angle(lis.msgs["/slip/liftoff"][k - 1].pose.pose.orientation)
        )
        command.publish(Float64(data=angle))

    def on_apex(k, msg):
        threading.Thread(target=answer, args=(k, msg), daemon=True).start()

    lis.on_apex = on_apex
    time.sleep(0.3)
    run.start()
    assert run.wait_exit(60) == 0, run.output()
    apex, lo = lis.msgs["/slip/apex"], lis.msgs["/slip/liftoff"]
    assert len(apex) == 17 and not lis.statuses("sim: stride", ERROR), run.output()
    assert len(lis.statuses("sim: command", OK)) == 16 and not lis.statuses("sim: command", WARN)
    refused = lis.statuses("sim: push", WARN)
    assert len(refused) == 6
    for s, (_, _, words) in zip(refused, bad, strict=False):
        assert words in s.message and "\n" not in s.message, s.message
    assert "in the past" in refused[-1].message and "\n" not in refused[-1].message
    applied = lis.statuses("sim: push", OK)
    assert [lis.values(s)["where"] for s in applied] == ["flight", "at liftoff", "flight", "flight"]
    E = [energy(a) for a in apex]
    changes = {}
    for (k, (_, dvx, dvz)), s in zip(plan.items(), applied, strict=True):
        v = lis.values(s)
        t = float(v["time"])
        a = apex[k]
        if k == 3:  # descending flight: ballistic from apex 3
            assert t == pytest.approx(sent[k], abs=1e-9)
            vx, vz = a.twist.twist.linear.x, -G * (t - stamp(a))
        elif k == 6:  # in stance: at its liftoff
            assert t == pytest.approx(stamp(lo[6]), abs=1e-9) and float(
                v["stamp"]
            ) == pytest.approx(sent[k])
            vx, vz = lo[6].twist.twist.linear.x, lo[6].twist.twist.linear.z
        elif k == 9:  # stamped 0: now, at the apex the sim waits at
            assert t == pytest.approx(stamp(a), abs=1e-9) and float(v["stamp"]) == 0.0
            vx, vz = a.twist.twist.linear.x, 0.0
        else:  # rising flight: ballistic from liftoff 12
            assert t == pytest.approx(sent[k], abs=1e-9) and stamp(lo[12]) < t < stamp(apex[13])
            vx, vz = (
                lo[12].twist.twist.linear.x,
                lo[12].twist.twist.linear.z - G * (t - stamp(lo[12])),
            )
        expected = 0.5 * M * ((vx + dvx) ** 2 - vx**2 + (vz + dvz) ** 2 - vz**2)
        # v at the push from stamps rounded to the ns: |dE| <= m |v + dv| g 1e-9 s ~ 4e-8 J
        assert abs(expected) > 0.05
        assert E[k + 1] - E[k] == pytest.approx(expected, abs=1e-7), k
        assert float(v["energy_change_J"]) == pytest.approx(expected, abs=1e-7)
        assert float(v["energy_change_J"]) == pytest.approx(E[k + 1] - E[k], abs=1e-9)
        changes[k] = expected
        report = lis.values(
            [s for s in lis.statuses("sim: stride", OK) if lis.values(s)["stride"] == str(k)][0]
        )
        assert report["push_where"] == v["where"] and float(report["push_dvz"]) == dvz
    for k in range(16):
        if k not in plan:
            assert E[k + 1] == pytest.approx(E[k], abs=1e-9), k
    print("\npush energy changes (J):", {k: round(c, 9) for k, c in changes.items()})
    from slip_ros.topics import DEFAULT_RECORD_TOPICS
    from slip_ros.topics import TOPICS as ALL

    assert (
        "/sim/push" in DEFAULT_RECORD_TOPICS
        and ALL["/sim/push"] == "geometry_msgs/msg/Vector3Stamped"
    )


def test_apex_noise_is_seeded_and_the_true_state_unchanged(sim_run):
    """200 strides at the fixed point (mirror fallback) with apex noise (0.05 m/s, 0.01 m, seed
    7): /slip/apex - /slip/apex_true is exactly 0.05 n_speed, 0.01 n_height of
    default_rng(7).standard_normal((n, 3)); their sample deviations are the configured ones;
    the true apex stays at the fixed point, x and stamps are true."""
    n = 200
    run = sim_run(
        {
            "command_timeout": 0.005,
            "max_strides": n,
            "state_rate": 10.0,
            "marker_rate": 0.0,
            "apex_noise_speed": 0.05,
            "apex_noise_height": 0.01,
            "noise_seed": 7,
        }
    )
    run.start()
    assert run.wait_exit(90) == 0, run.output()
    lis = run.lis
    meas, true = lis.msgs["/slip/apex"], lis.msgs["/slip/apex_true"]
    assert len(meas) == len(true) == n + 1
    z = np.random.default_rng(7).standard_normal((n + 1, 3))
    dv = np.array(
        [m.twist.twist.linear.x - t.twist.twist.linear.x for m, t in zip(meas, true, strict=True)]
    )
    dz = np.array(
        [m.pose.pose.position.z - t.pose.pose.position.z for m, t in zip(meas, true, strict=True)]
    )
    assert np.allclose(dv, 0.05 * z[:, 0], rtol=0, atol=1e-12) and np.allclose(
        dz, 0.01 * z[:, 1], rtol=0, atol=1e-12
    )
    assert all(
        stamp(m) == stamp(t) and m.pose.pose.position.x == t.pose.pose.position.x
        for m, t in zip(meas, true, strict=True)
    )
    print(
        f"\napex noise over {n + 1} apexes: speed std {dv.std(ddof=1):.5f} m/s (0.05),"
        f" mean {dv.mean():+.5f}; "
        f"height std {dz.std(ddof=1):.5f} m (0.01), mean {dz.mean():+.5f}"
    )
    assert dv.std(ddof=1) == pytest.approx(0.05, rel=0.15) and dz.std(ddof=1) == pytest.approx(
        0.01, rel=0.15
    )
    assert abs(dv.mean()) < 4 * 0.05 / math.sqrt(n) and abs(dz.mean()) < 4 * 0.01 / math.sqrt(n)
    for t in true:
        assert t.twist.twist.linear.x == pytest.approx(
            1.0, abs=1e-6
        ) and t.pose.pose.position.z == pytest.approx(0.35, abs=1e-6)
    ok = lis.statuses("sim: stride", OK)
    assert len(ok) == n and all(
        float(lis.values(s)["start_speed"]) == pytest.approx(1.0, abs=1e-6) for s in ok
    )


def test_angle_noise_is_seeded_and_reproducible(sim_run):
    """angle_noise 0.003 rad, seed 11, mirror fallback: each touchdown angle is the mirror of
    the previous liftoff plus 0.003 n_angle (default_rng(11), third column); the energy
    is conserved while the apexes wander; a second process with the same seed touches
    down at the same angles; /slip/apex_true stays silent (no apex noise)."""
    n, gamma = 30, fixed_point()
    runs = []
    for i in range(2):
        run = sim_run(
            {
                "command_timeout": 0.005,
                "max_strides": n,
                "state_rate": 10.0,
                "marker_rate": 0.0,
                "angle_noise": 0.003,
                "noise_seed": 11,
            },
            name=f"angle{i}",
        )
        run.start()
        assert run.wait_exit(60) == 0, run.output()
        lis = run.lis
        td, lo, apex = (
            lis.msgs["/slip/touchdown"],
            lis.msgs["/slip/liftoff"],
            lis.msgs["/slip/apex"],
        )
        assert len(td) == n and not lis.msgs["/slip/apex_true"]
        z = np.random.default_rng(11).standard_normal((n + 1, 3))[:, 2]
        for k in range(n):
            mirror = gamma if k == 0 else -leg_angle(lo[k - 1].pose.pose.orientation)
            assert leg_angle(td[k].pose.pose.orientation) == pytest.approx(
                mirror + 0.003 * z[k], abs=1e-9
            ), k
        commands = [
            lis.values(s)
            for s in lis.statuses("sim: command", WARN)
            if s.message.startswith("fallback")
        ]
        assert [float(c["angle_noise"]) for c in commands] == pytest.approx(
            list(0.003 * z[:n]), abs=1e-15
        )
        e = [energy(a) for a in apex]
        assert max(e) - min(e) < 1e-8
        speeds = [a.twist.twist.linear.x for a in apex]
        assert max(speeds) - min(speeds) > 1e-3  # the noise did act
        runs.append([leg_angle(m.pose.pose.orientation) for m in td])
        run.close()  # its listener gone: the next sim waits for its own
    assert runs[0] == runs[1]


def test_defaults_unchanged_parameters_refused_and_terrain_at_reset(sim_run, tmp_path):
    """The default run: no /slip/apex_true, no /slip/terrain, no push report, the old report
    keys, the flat ground cube; bad world parameters refused in one line; a terrain set
    takes effect at /sim/reset (/slip/terrain, a strip marker), and a reset back to flat
    ground publishes the flat profile."""
    run = sim_run({"command_timeout": 0.01, "state_rate": 20.0})
    lis = run.lis
    run.start()
    wait_for(lambda: len(lis.msgs["/slip/apex"]) >= 6, 30, "6 apexes")
    assert (
        not lis.msgs["/slip/apex_true"]
        and not lis.msgs["/slip/terrain"]
        and not lis.statuses("sim: push")
    )
    stride_keys = {
        "stride",
        "touchdown_angle",
        "touchdown_angle_deg",
        "angle_source",
        "outcome",
        "start_speed",
        "start_height",
        "thrust",
        "apex_speed",
        "apex_height",
        "apex_x",
        "apex_time",
        "liftoff_angle",
        "stance_time",
        "friction_ratio",
        "cof",
        "energy_J",
        "energy_change",
        "min_leg_length",
    }
    command_keys = {
        "stride",
        "reason",
        "fallback",
        "applied_angle",
        "applied_angle_deg",
        "applied_thrust",
    }
    assert all(set(lis.values(s)) == stride_keys for s in lis.statuses("sim: stride"))
    assert all(set(lis.values(s)) == command_keys for s in lis.statuses("sim: command"))
    assert {s.name for s in lis.statuses()} == {"sim: stride", "sim: command"}
    for a in lis.msgs["/slip/apex"]:
        assert a.twist.twist.linear.x == pytest.approx(
            1.0, abs=1e-6
        ) and a.pose.pose.position.z == pytest.approx(0.35, abs=1e-6)
    grounds = [m for a in lis.msgs["/slip/markers"] for m in a.markers if m.id == 3]
    assert grounds and all(m.type == Marker.CUBE for m in grounds)

    # parameters over DDS
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(lis, "sim")
    assert client.wait_for_services(10.0)
    decreasing = tmp_path / "decreasing.yaml"
    decreasing.write_text("steps: [[1.0, 0.1], [0.5, 0.2]]\n")
    cases = [
        ("terrain", "/no/such/terrain.yaml", "No such file"),
        ("terrain", "random:0.1,0.2", "expected random:AMPLITUDE,BLOCK_LENGTH,SEED"),
        ("terrain", "random:-0.1,0.2,3", "amplitude must be finite and non-negative"),
        ("terrain", "random:0.1,0,3", "block_length must be positive"),
        ("terrain", "random:0.1,0.2,x", "SEED must be an integer"),
        ("terrain", str(decreasing), "must increase"),
        ("apex_noise_speed", -0.1, ""),
        ("apex_noise_height", math.nan, "apex_noise_height"),
        ("angle_noise", 0.6, ""),
        ("noise_seed", -1, ""),
    ]

    def set_params(params):
        future = client.set_parameters(params)
        wait_for(future.done, 10.0, "set_parameters over DDS")
        return future.result().results

    for (name, value, words), result in zip(
        cases, set_params([Parameter(n, value=v) for n, v, _ in cases]), strict=True
    ):
        assert not result.successful and words in result.reason and "\n" not in result.reason, (
            name,
            value,
            result.reason,
        )
        print(f"{name}={value!r}: {result.reason}")
    # a terrain takes effect at the reset: then a new /slip/terrain and the strip
    path = tmp_path / "one_step.yaml"
    path.write_text("steps: [[0.4, 0.02]]\n")
    assert all(r.successful for r in set_params([Parameter("terrain", value=str(path))]))
    time.sleep(0.3)
    assert not lis.msgs["/slip/terrain"]
    reset = lis.create_client(Trigger, "/sim/reset")
    assert reset.wait_for_service(10.0)

    def do_reset():
        future = reset.call_async(Trigger.Request())
        wait_for(future.done, 10.0, "/sim/reset")
        assert future.result().success, future.result().message

    do_reset()
    wait_for(lambda: len(lis.msgs["/slip/terrain"]) == 1, 10.0, "/slip/terrain after the reset")
    pts = [(p.pose.position.x, p.pose.position.z) for p in lis.msgs["/slip/terrain"][0].poses]
    assert np.allclose(
        pts, [(-20 * L0, 0.0), (0.4, 0.0), (0.4, 0.02), (0.4 + 20 * L0, 0.02)], rtol=0, atol=1e-12
    )
    # markers stamped from the reset on: the listener may still take older ones after the
    # terrain message (each topic has its own queue)
    t_reset = stamp(lis.msgs["/slip/terrain"][0])
    wait_for(
        lambda: sum(stamp(a.markers[-1]) >= t_reset for a in list(lis.msgs["/slip/markers"])) > 20,
        10.0,
        "markers after the reset",
    )
    assert [m for m in lis.msgs["/slip/markers"][-1].markers if m.id == 3][
        0
    ].type == Marker.LINE_STRIP
    # back to flat ground: the flat profile, so that a late joiner does not keep the step
    assert all(r.successful for r in set_params([Parameter("terrain", value="")]))
    do_reset()
    wait_for(
        lambda: len(lis.msgs["/slip/terrain"]) == 2, 10.0, "the flat /slip/terrain after the reset"
    )
    flat = lis.msgs["/slip/terrain"][1]
    assert [(p.pose.position.x, p.pose.position.z) for p in flat.poses] == [
        (-20 * L0, 0.0),
        (20 * L0, 0.0),
    ]


def test_random_terrain_and_a_bad_terrain_at_start(sim_run, domain, tmp_path):
    """random:0.02,0.15,5,6 is Terrain.random_blocks(0.02, 0.15, 6, 5) on /slip/terrain and
    under the feet; a bad terrain at start: exit 2 with a one-line error."""
    from slip_ros.model.terrain import Terrain
    from slip_ros.nodes.terrain_msg import terrain_from_message

    run = sim_run(
        {
            "terrain": "random:0.02,0.15,5,6",
            "command_timeout": 0.01,
            "max_strides": 8,
            "on_fault": "stop",
            "marker_rate": 0.0,
        }
    )
    run.start()
    wait_for(
        lambda: len(run.lis.statuses("sim: stride")) >= 8 or run.lis.statuses("sim: stride", ERROR),
        30,
        "strides",
    )
    expected = Terrain.random_blocks(0.02, 0.15, 6.0, 5)
    got = terrain_from_message(run.lis.msgs["/slip/terrain"][0])
    assert (
        got.edges.tolist() == expected.edges.tolist()
        and got.heights.tolist() == expected.heights.tolist()
    )
    for s in run.lis.statuses("sim: stride", OK):
        v = run.lis.values(s)
        assert float(v["ground_height"]) in expected.heights.tolist() + [0.0]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    done = run_node(
        "sim", "--ros-args", "-p", "terrain:=random:1,2", env=env, start_new_session=True
    )
    err = (done.stdout + done.stderr).strip()
    assert (
        done.returncode == 2
        and len(err.splitlines()) == 1
        and "expected random:" in err
        and "Traceback" not in err
    ), err


def test_real_time_push_in_the_descent_before_the_stride_is_decided(sim_run):
    """Real time (the stride decided at touchdown): a push stamped in stride 1's descent
    moves its apex while the descent plays; /slip/state follows the pushed arc in closed
    form from the push to the touchdown, the energy changes by m/2 (|v + dv|^2 - |v|^2)."""
    run = sim_run(
        {"real_time_factor": 1.0, "max_strides": 3, "state_rate": 200.0, "marker_rate": 0.0}
    )
    lis = run.lis
    states = []
    lis.create_subscription(Odometry, "/slip/state", states.append, KEEP_ALL)
    wait_for(lambda: lis.count_publishers("/slip/state") >= 1, 10, "/slip/state")
    t_p, dvx, dvz = 0.36, 0.1, 0.3
    lis.push(t_p, dvx, dvz)
    time.sleep(0.3)
    run.start()
    assert run.wait_exit(30) == 0, run.output()
    apex, td = lis.msgs["/slip/apex"], lis.msgs["/slip/touchdown"]
    assert len(apex) == 4 and stamp(apex[1]) < t_p < stamp(td[1])
    (s,) = lis.statuses("sim: push", OK)
    v = lis.values(s)
    assert v["where"] == "flight" and float(v["time"]) == pytest.approx(t_p, abs=1e-9)
    vx, vz = apex[1].twist.twist.linear.x, -G * (t_p - stamp(apex[1]))
    expected = 0.5 * M * ((vx + dvx) ** 2 - vx**2 + (vz + dvz) ** 2 - vz**2)
    assert energy(apex[2]) - energy(apex[1]) == pytest.approx(expected, abs=1e-7)
    x_p = apex[1].pose.pose.position.x + vx * (t_p - stamp(apex[1]))
    z_p = apex[1].pose.pose.position.z - 0.5 * G * (t_p - stamp(apex[1])) ** 2
    after = [m for m in states if t_p < stamp(m) < stamp(td[1])]
    assert len(after) >= 5
    for m in after:
        d = stamp(m) - t_p
        assert m.pose.pose.position.x == pytest.approx(x_p + (vx + dvx) * d, abs=1e-9)
        assert m.pose.pose.position.z == pytest.approx(
            z_p + (vz + dvz) * d - 0.5 * G * d * d, abs=1e-9
        )
    report = lis.values(
        [r for r in lis.statuses("sim: stride", OK) if lis.values(r)["stride"] == "1"][0]
    )
    assert report["pushes"] == "1" and float(report["push_energy_change_J"]) == pytest.approx(
        expected, abs=1e-7
    )
