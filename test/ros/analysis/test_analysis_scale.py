"""The analysis' fast reading: the fields it takes straight from the CDR bytes (numpy) and
through rclpy equal what mcap_ros2 and rosbags decode, message by message, on a bag
recorded by a real scripted demo; the batches hold exactly the bag's messages; chunks
without a wanted topic are not decompressed; messages the numpy reader cannot take
(big-endian CDR, cut short) are decoded otherwise or reported; and it is faster."""

import os
import sys
import time

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from support.domains import any_domain
from support.markers import needs_rclpy
from support.recording import demo_bag

from slip_ros.analysis import cdr
from slip_ros.analysis.decode import COLUMNS, decode_topics
from slip_ros.analysis.events import _READ, read_events
from slip_ros.bag import BagMessage, BagReader, BagWriter, mcap_file
from slip_ros.bag.writer import TopicInfo
from slip_ros.topics import TOPICS

pytestmark = [pytest.mark.ros, pytest.mark.slow, needs_rclpy("the demo bag")]
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("scale") / "demo"
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(any_domain(1, 100)),
        AMENT_PREFIX_PATH=os.environ.get("AMENT_PREFIX_PATH", sys.prefix),
    )
    return demo_bag(out, "run:3,jump:3,reverse:3,shuttle:3", env)


def _used(reader):
    return {t: reader.topics[t].type for t in _READ if reader.message_counts.get(t, 0)}


#: read by the analysis, published only by some runs: not in the demo's bag (no thrust, no
#: apex noise, flat ground, no blind deadbeat schedule)
OPTIONAL = ("/slip/leg_command", "/slip/apex_true", "/slip/terrain", "/slip/leg_trajectory")


# the fields, taken from a decoded message object by hand (rosbags' and mcap_ros2's alike)
def _stamp(m):
    return {"sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec}


def _joint(m):
    names, position, effort = list(m.name), list(m.position), list(m.effort)
    i = names.index("leg_length") if "leg_length" in names else -1
    a = names.index("leg_angle") if "leg_angle" in names else -1
    has_length, has_angle = 0 <= i < len(position), 0 <= a < len(position)
    has = has_length and i < len(effort)
    return {
        "position": float(position[i]) if has_length else 0.0,
        "effort": float(effort[i]) if has else 0.0,
        "has": has,
        "angle": float(position[a]) if has_angle else 0.0,
        "has_angle": has_angle,
        "has_length": has_length,
        "names": len(names),
        "positions": len(position),
    }


EXPECT = {
    "nav_msgs/msg/Odometry": lambda m: dict(
        _stamp(m),
        x=m.pose.pose.position.x,
        z=m.pose.pose.position.z,
        qy=m.pose.pose.orientation.y,
        qw=m.pose.pose.orientation.w,
        vx=m.twist.twist.linear.x,
        vz=m.twist.twist.linear.z,
    ),
    "geometry_msgs/msg/WrenchStamped": lambda m: dict(
        _stamp(m), fx=m.wrench.force.x, fz=m.wrench.force.z
    ),
    "sensor_msgs/msg/JointState": lambda m: dict(_stamp(m), **_joint(m)),
    "std_msgs/msg/Float64": lambda m: {"data": m.data},
    "std_msgs/msg/String": lambda m: {"data": m.data},
    "trajectory_msgs/msg/JointTrajectory": lambda m: dict(
        _stamp(m),
        joints=tuple(m.joint_names),
        trajectory=tuple(
            (p.time_from_start.sec + p.time_from_start.nanosec * 1e-9, tuple(p.positions))
            for p in m.points
        ),
    ),
    "diagnostic_msgs/msg/DiagnosticArray": lambda m: dict(
        _stamp(m),
        status=tuple(
            (int(s.level), s.name, s.message, tuple((kv.key, kv.value) for kv in s.values))
            for s in m.status
        ),
    ),
}


def _columns_by_path(reader, path):
    """topic -> (columns in write order, CDR bytes in write order) for one decoding path."""
    topics = _used(reader)
    data = {t: [] for t in topics}
    numpy_cols = {t: [] for t in topics}
    for batch in reader.batches(list(topics)):
        data[batch.topic] += [batch.data(i) for i in range(len(batch))]
        if path == "numpy":
            cols, ok = cdr.READERS[topics[batch.topic]](batch)
            assert ok.all(), batch.topic
            numpy_cols[batch.topic].append(cols)
    if path == "numpy":
        cols = {
            t: {k: np.concatenate([c[k] for c in numpy_cols[t]]) for k in COLUMNS[ty]}
            for t, ty in topics.items()
        }
    else:
        decoded = decode_topics(reader, topics, path)
        for t, tc in decoded.items():
            assert tc.failed == 0 and tc.decoded_by == {path: len(tc)}, (t, tc.decoded_by)
        cols = {t: tc.columns for t, tc in decoded.items()}
    return cols, data


@pytest.mark.parametrize("path", ["numpy", "rclpy"])
def test_every_message_equals_mcap_ros2_and_rosbags(bag, path):
    reader = BagReader(bag)
    topics = _used(reader)
    assert set(_READ) - set(OPTIONAL) <= set(topics) <= set(_READ)
    cols, data = _columns_by_path(reader, path)
    checked = 0
    for topic, type_name in topics.items():
        assert len(data[topic]) == reader.message_counts[topic] > 0, topic
        for i, raw in enumerate(data[topic]):
            ours = {k: cols[topic][k][i] for k in COLUMNS[type_name]}
            ours = {k: (v.item() if hasattr(v, "item") else v) for k, v in ours.items()}
            by_mcap = EXPECT[type_name](reader.decode(BagMessage(topic, type_name, raw, 0, 0, 0)))
            by_rosbags = EXPECT[type_name](STORE.deserialize_cdr(raw, type_name))
            assert ours == by_mcap == by_rosbags, (topic, i)
            checked += 1
    assert checked == sum(reader.message_counts[t] for t in topics)


def test_read_events_same_for_every_decoder(bag):
    events = {d: read_events(BagReader(bag), d) for d in ("numpy", "rclpy", "mcap_ros2")}
    ref = events["mcap_ros2"]
    for name, ev in events.items():
        for track in ("apex", "touchdown", "liftoff", "state", "prediction"):
            for f in ("t", "x", "z", "vx", "vz", "angle"):
                assert np.array_equal(
                    getattr(getattr(ev, track), f), getattr(getattr(ref, track), f), equal_nan=True
                ), (name, track, f)
        for f in (
            "force_t",
            "force_x",
            "force_z",
            "leg_t",
            "leg_length",
            "spring_force",
            "command_t",
            "command",
            "command_key",
            "leg_command_t",
            "leg_command_angle",
            "leg_command_length",
            "leg_command_shape_ok",
            "leg_command_key",
        ):
            assert np.array_equal(getattr(ev, f), getattr(ref, f)), (name, f)
        assert ev.behaviors == ref.behaviors and ev.statuses == ref.statuses
        assert ev.robots == ref.robots and len(ev.robots) >= 1
        assert ev.warnings == ref.warnings == [] and ev.restarts == []
    assert len(ref.apex) == BagReader(bag).message_counts["/slip/apex"]


def _multiset(pairs):
    return sorted(pairs)


def test_batches_hold_the_bags_messages(bag, tmp_path):
    src = next(bag.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    raw = src.read_bytes()
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    for path in (bag, cut):
        reader = BagReader(path)
        topics = list(_used(reader))
        for topic in topics:
            want = _multiset((m.log_time_ns, m.data) for m in reader.messages([topic]))
            got = _multiset(
                (int(b.log_time_ns[i]), b.data(i))
                for b in reader.batches([topic])
                for i in range(len(b))
            )
            assert got == want and len(want) > 0, (path.name, topic)
    assert BagReader(cut).truncated


def test_chunks_without_a_wanted_topic_stay_compressed(tmp_path, monkeypatch):
    out = tmp_path / "two"
    info = [TopicInfo("/a", "std_msgs/msg/Float64"), TopicInfo("/b", "std_msgs/msg/Float64")]

    def payload(v):
        return b"\x00\x01\x00\x00" + np.float64(v).tobytes()

    with BagWriter(out, info, chunk_size=1024) as w:
        for k in range(300):
            w.write("/a", payload(k), k)
        for k in range(300):
            w.write("/b", payload(-k), 1000 + k)
    calls = []
    real = mcap_file.McapFile._chunk_records

    def counted(f, offset):
        calls.append(offset)
        return real(f, offset)

    monkeypatch.setattr(mcap_file.McapFile, "_chunk_records", staticmethod(counted))
    reader = BagReader(out)
    values = np.concatenate([cdr.float64(b)[0]["data"] for b in reader.batches(["/a"])])
    assert values.tolist() == [float(k) for k in range(300)]
    only_a = len(calls)
    calls.clear()
    list(reader.batches(["/a", "/b"]))
    assert 0 < only_a < len(calls)  # /b's chunks were not even decompressed for /a


def test_big_endian_and_cut_messages(bag, tmp_path):
    reader = BagReader(bag)
    good = [m for m in reader.messages(["/slip/state"])][:3]
    msg = STORE.deserialize_cdr(good[1].data, "nav_msgs/msg/Odometry")
    big_endian = bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Odometry", little_endian=False))
    assert big_endian[:2] == b"\x00\x00"
    out = tmp_path / "odd"
    with BagWriter(out, [reader.topics["/slip/state"]]) as w:
        w.write("/slip/state", good[0].data, good[0].log_time_ns)
        w.write("/slip/state", big_endian, good[1].log_time_ns)
        w.write("/slip/state", good[2].data[:300], good[2].log_time_ns)  # cut short
    decoded = decode_topics(BagReader(out), {"/slip/state": TOPICS["/slip/state"]})
    tc = decoded["/slip/state"]
    assert len(tc) == 2 and tc.failed == 1 and tc.decoded_by == {"numpy": 1, "mcap_ros2": 1}
    assert tc.columns["x"][1] == msg.pose.pose.position.x
    assert tc.columns["vx"][1] == msg.twist.twist.linear.x
    ev = read_events(BagReader(out))
    assert len(ev.state) == 2
    assert any(
        w.startswith("1 message(s) on /slip/state could not be decoded") for w in ev.warnings
    )


def _decode_every_message(reader):
    """What the analysis did before: mcap_ros2 objects for every message of its topics."""
    for m in reader.messages(list(_used(reader))):
        reader.decode(m)


def test_faster_than_decoding_every_message(bag, tmp_path):
    # the demo bag's messages 20 times over (about 60k messages)
    src = BagReader(bag)
    big = tmp_path / "big"
    span = src.end_ns - src.start_ns + 1
    with BagWriter(big, list(src.topics.values())) as w:
        for k in range(20):
            for m in src.messages():
                w.write(m.topic, m.data, m.log_time_ns + k * span)
    reader = BagReader(big)
    c = time.process_time()
    _decode_every_message(reader)
    old = time.process_time() - c
    new = min(_timed(lambda: decode_topics(BagReader(big), _used(reader))) for _ in range(3))
    # 10x and more on a 3000-stride bag (bench/bench_analysis.py); the bound leaves room
    # for a loaded machine
    assert old / new >= 5.0, (old, new)


def _timed(fn):
    c = time.process_time()
    fn()
    return time.process_time() - c


@pytest.mark.parametrize("decoder", ["numpy", "rclpy", "mcap_ros2"])
def test_leg_trajectories_equal_mcap_ros2_and_rosbags(tmp_path, decoder):
    """/slip/leg_trajectory (JointTrajectory, blind deadbeat's schedules; not in the demo's
    bag), written by rosbags' serializer: every decoder's fields equal mcap_ros2's and
    rosbags' message by message, schedules of 0, 1 and many points, velocities in some
    and odd joint names among them."""
    topic, type_name = "/slip/leg_trajectory", TOPICS["/slip/leg_trajectory"]
    T = STORE.types
    rng = np.random.default_rng(3)
    raws = []
    for k in range(40):
        points = []
        for j in range(k % 13):
            t = 0.01 * j + 1e-9 * k
            points.append(
                T["trajectory_msgs/msg/JointTrajectoryPoint"](
                    positions=rng.normal(size=2),
                    velocities=rng.normal(size=2 if k % 3 == 0 else 0),
                    accelerations=np.empty(0),
                    effort=np.empty(0),
                    time_from_start=T["builtin_interfaces/msg/Duration"](
                        sec=int(t), nanosec=int(round(t % 1 * 1e9))
                    ),
                )
            )
        msg = T[type_name](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=k, nanosec=1000 * k), frame_id=""
            ),
            joint_names=["leg_angle", "leg_length"] if k % 7 else ["leg_length", "knee"],
            points=points,
        )
        raws.append(bytes(STORE.serialize_cdr(msg, type_name)))
    out = tmp_path / "trajectories"
    with BagWriter(out, [TopicInfo(topic, type_name)]) as w:
        for k, raw in enumerate(raws):
            w.write(topic, raw, 10**9 * k)
    reader = BagReader(out)
    tc = decode_topics(reader, {topic: type_name}, decoder)[topic]
    assert len(tc) == len(raws) and tc.failed == 0
    for i, raw in enumerate(raws):
        ours = {k: tc.columns[k][i] for k in COLUMNS[type_name]}
        ours = {k: (v.item() if hasattr(v, "item") else v) for k, v in ours.items()}
        by_mcap = EXPECT[type_name](reader.decode(BagMessage(topic, type_name, raw, 0, 0, 0)))
        by_rosbags = EXPECT[type_name](STORE.deserialize_cdr(raw, type_name))
        assert ours == by_mcap == by_rosbags, i
    assert sum(len(t) for t in tc.columns["trajectory"]) == sum(k % 13 for k in range(40))
