"""`analyze` on a bag recorded with apex noise: the sim (lock-step, its fallback rule every
stride) and the recorder as separate processes.  /slip/apex carries the measured, noisy
apex and /slip/apex_true the true one; the strides are rebuilt from the true one, so the
residuals against the stride map stay at integration level while the measured apex
differs by the noise."""

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from support.domains import quiet_domain_id  # noqa: E402
from support.processes import ros_args  # noqa: E402
from support.recording import Recording  # noqa: E402

from slip_ros.analysis.events import read_events  # noqa: E402
from slip_ros.analysis.strides import reconstruct  # noqa: E402
from slip_ros.bag import BagReader  # noqa: E402
from slip_ros.model.robot import Robot  # noqa: E402

pytestmark = pytest.mark.ros

SIGMA_V, SIGMA_Z = 0.05, 0.01  # m/s, m


def test_strides_rebuilt_from_the_true_apex(tmp_path):
    with Recording(tmp_path, quiet_domain_id(101, 119), bag_name="noisy") as recording:
        sim = recording.start(
            "sim",
            *ros_args(
                real_time_factor=0.0,
                command_timeout=0.02,
                state_rate=20.0,
                marker_rate=0.0,
                max_strides=25,
                wait_for_subscribers=1,
                apex_noise_speed=SIGMA_V,
                apex_noise_height=SIGMA_Z,
                noise_seed=3,
            ),
        )
        assert sim.popen.wait(120) == 0, sim.output()[-2000:]
        time.sleep(1.0)  # the recorder takes what is in flight
    bag = recording.bag
    ev = read_events(BagReader(bag))
    assert any("/slip/apex_true" in w for w in ev.warnings), ev.warnings
    table = reconstruct(ev, Robot())
    ok = table.ok
    assert ok.sum() >= 20
    res = table.max_residual()
    assert res["residual_speed_mps"] < 1e-6 and res["residual_height_m"] < 1e-6, res
    # the measured apex (what the planner was given) differs from the true one by the noise
    measured = ev.counts.get("/slip/apex", 0)
    assert measured == ev.counts.get("/slip/apex_true", 0) and measured >= 25
    from mcap_ros2.reader import read_ros2_messages

    files = sorted(bag.glob("*.mcap"))
    speeds = {}
    for m in read_ros2_messages(str(files[0]), topics=["/slip/apex", "/slip/apex_true"]):
        stamp = (m.ros_msg.header.stamp.sec, m.ros_msg.header.stamp.nanosec)
        speeds.setdefault(stamp, {})[m.channel.topic] = (
            m.ros_msg.twist.twist.linear.x,
            m.ros_msg.pose.pose.position.z,
        )
    pairs = [v for v in speeds.values() if len(v) == 2]
    dv = np.array([p["/slip/apex"][0] - p["/slip/apex_true"][0] for p in pairs])
    dz = np.array([p["/slip/apex"][1] - p["/slip/apex_true"][1] for p in pairs])
    assert len(pairs) >= 25 and np.all(dv != 0)
    assert 0.4 * SIGMA_V < dv.std() < 2.0 * SIGMA_V and 0.4 * SIGMA_Z < dz.std() < 2.0 * SIGMA_Z
