"""slip_ros.bag without ROS nodes: definitions, writer round trip, metadata, recovery.

Bags written by BagWriter are read back with libraries independent of this package:
the ``mcap`` reader + ``mcap_ros2`` decoder, and ``rosbags`` (AnyReader, Jazzy
typestore).  Messages are serialized with rclpy's own serializer.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

# the ROS imports below (E402) find their message types through the ament index
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

from ament_index_python.packages import get_package_share_directory  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2._dynamic import generate_dynamic  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from slip_ros.bag import BagError, BagReader, BagWriter, QosProfile  # noqa: E402
from slip_ros.bag.definitions import full_definition, type_hash  # noqa: E402
from slip_ros.topics import TOPICS  # noqa: E402

pytestmark = pytest.mark.ros

TYPES = sorted(
    set(TOPICS.values())
    | {"sensor_msgs/msg/PointCloud2", "std_msgs/msg/Header", "geometry_msgs/msg/PoseArray"}
)


# -- an independent rendition of rosbag2's LocalMessageDefinitionSource (regex based) ----
_RB2_FIELD = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_RB2_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def rosbag2_full_text(root: str) -> str:
    def load(name):
        parts = name.split("/")
        pkg, typ = parts[0], parts[-1]
        path = Path(get_package_share_directory(pkg)) / "msg" / f"{typ}.msg"
        return path.read_bytes().decode(), pkg

    seen = set()

    def rec(name):
        text, pkg = load(name)
        deps = set()
        for m in _RB2_FIELD.finditer(text):
            t = m.group(1)
            if t in _RB2_PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{pkg}/{t}")
        out = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + "=" * 80 + "\nMSG: " + dep + "\n" + rec(dep)
        return out

    return rec(root)


@pytest.mark.parametrize("type_name", TYPES)
def test_definition_is_rosbag2_text_and_parses(type_name):
    text = full_definition(type_name)
    assert text == rosbag2_full_text(type_name)
    # mcap_ros2 builds decoders for the root and every nested type
    dyn = generate_dynamic(type_name, text)
    assert type_name in dyn
    # rosbags parses it; the RIHS01 hash rosbags computes from *our text* equals the hash
    # rosidl installed, so the text carries every nested type completely
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, type_name))
    assert store.hash_rihs01(type_name) == type_hash(type_name)
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name) == type_hash(type_name)


def test_definition_errors():
    from slip_ros.bag.definitions import DefinitionError, parse_msg

    with pytest.raises(DefinitionError, match="not of the form"):
        full_definition("Odometry")
    with pytest.raises(DefinitionError, match="no_such_pkg"):
        full_definition("no_such_pkg/msg/Foo")
    with pytest.raises(DefinitionError, match="no file"):
        full_definition("std_msgs/msg/NoSuchType")
    fields = parse_msg(
        "uint8 A=1 # c\nstring<=5[<=3] names\nfloat64[36] cov\n"
        'int32 x 7\nstring s "a#b"  # comment\nPoint p\n'
    )
    assert [(f.type, f.string_bound, f.array, f.name, f.constant, f.value) for f in fields] == [
        ("uint8", "", "", "A", True, "1"),
        ("string", "<=5", "[<=3]", "names", False, None),
        ("float64", "", "[36]", "cov", False, None),
        ("int32", "", "", "x", False, "7"),
        ("string", "", "", "s", False, '"a#b"'),
        ("Point", "", "", "p", False, None),
    ]
    with pytest.raises(DefinitionError, match="line 1|:1:"):
        parse_msg("float64\n")


# -- writer round trip -------------------------------------------------------------------
def _messages(n: int, rng):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    out = []
    for i in range(n):
        t = 1_000_000_000 + i * 1_000_000  # 1 kHz from t = 1 s
        sec, nsec = divmod(t, 1_000_000_000)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        out.append(("/clock", clock, t))
        odom = Odometry()
        odom.header.stamp = clock.clock
        odom.header.frame_id = "world"
        odom.child_frame_id = "body"
        odom.pose.pose.position.x, odom.pose.pose.position.z = rng.normal(size=2)
        odom.twist.twist.linear.x = float(i)
        odom.pose.covariance = rng.normal(size=36)
        out.append(("/slip/state", odom, t))
        if i % 10 == 0:
            js = JointState()
            js.header.stamp = clock.clock
            js.name = ["leg_angle", "leg_length"]
            js.position = [float(v) for v in rng.normal(size=2)]
            out.append(("/slip/leg", js, t))
            w = WrenchStamped()
            w.header.stamp = clock.clock
            w.wrench.force.z = float(rng.normal())
            out.append(("/slip/ground_force", w, t))
            out.append(("/slip/touchdown_angle", Float64(data=float(rng.normal())), t))
    out.append(("/slip/behavior", String(data="run"), 1_000_000_000))
    out.sort(key=lambda x: x[2])  # stable: ties keep insertion order
    # serialize once: the CDR alignment padding is not zeroed, so two serializations of one
    # message can differ in padding bytes
    return [(topic, msg, t, serialize_message(msg)) for topic, msg, t in out]


LATCHED = QosProfile(
    history="unknown", depth=0, reliability="reliable", durability="transient_local"
)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    rng = np.random.default_rng(7)
    msgs = _messages(3000, rng)
    path = tmp_path_factory.mktemp("bags") / "roundtrip"
    topics = {t: TOPICS[t] for t, *_ in msgs if t != "/slip/behavior"}
    with BagWriter(path, topics, chunk_size=64 * 1024) as w:
        w.add_topic("/slip/behavior", TOPICS["/slip/behavior"], [LATCHED])
        for topic, _, t, data in msgs:
            w.write(topic, data, t, publish_time_ns=t + 5)
    return path, msgs


def test_layout_and_metadata(written):
    path, msgs = written
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "roundtrip_0.mcap"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["roundtrip_0.mcap"]
    counts = {}
    for topic, *_ in msgs:
        counts[topic] = counts.get(topic, 0) + 1
    assert info["message_count"] == len(msgs) == sum(counts.values())
    t0, t1 = min(m[2] for m in msgs), max(m[2] for m in msgs)
    assert info["starting_time"]["nanoseconds_since_epoch"] == t0
    assert info["duration"]["nanoseconds"] == t1 - t0
    assert info["files"] == [
        {
            "path": "roundtrip_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": t0},
            "duration": {"nanoseconds": t1 - t0},
            "message_count": len(msgs),
        }
    ]
    topics = {x["topic_metadata"]["name"]: x for x in info["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in topics.items()} == counts
    for name, entry in topics.items():
        md = entry["topic_metadata"]
        assert md["type"] == TOPICS[name] and md["serialization_format"] == "cdr"
        assert md["type_description_hash"] == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(
            TOPICS[name]
        )
    assert topics["/slip/behavior"]["topic_metadata"]["offered_qos_profiles"] == [LATCHED.to_dict()]
    assert topics["/slip/state"]["topic_metadata"]["offered_qos_profiles"] == []

    # the MCAP summary agrees with metadata.yaml
    with open(path / "roundtrip_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        meta_records = list(reader.iter_metadata())
    assert header.profile == "ros2"
    stats = summary.statistics
    assert stats.message_count == len(msgs)
    assert (stats.message_start_time, stats.message_end_time) == (t0, t1)
    assert {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()} == counts
    assert stats.chunk_count == len(summary.chunk_indexes) > 5
    assert all(
        ci.compression == "zstd"
        and ci.message_index_offsets
        and ci.compressed_size < ci.uncompressed_size
        for ci in summary.chunk_indexes
    )
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr"
        assert schema.name == TOPICS[ch.topic] and schema.encoding == "ros2msg"
        assert schema.data.decode() == rosbag2_full_text(schema.name)
        assert ch.metadata["topic_type_hash"] == type_hash(schema.name)
        offered = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert offered == ([LATCHED.to_dict()] if ch.topic == "/slip/behavior" else [])
    # rosbag2's MCAP plugin embeds the bag metadata as a "rosbag2" metadata record
    assert [m.name for m in meta_records] == ["rosbag2"]
    assert yaml.safe_load(meta_records[0].metadata["serialized_metadata"]) == info


def test_qos_yaml_is_rosbag2_layout():
    from slip_ros.bag.qos import qos_from_yaml, qos_to_yaml

    expected = textwrap.dedent("""\
        - history: unknown
          depth: 0
          reliability: reliable
          durability: transient_local
          deadline:
            sec: 9223372036
            nsec: 854775807
          lifespan:
            sec: 9223372036
            nsec: 854775807
          liveliness: automatic
          liveliness_lease_duration:
            sec: 9223372036
            nsec: 854775807
          avoid_ros_namespace_conventions: false""")
    assert qos_to_yaml([LATCHED]) == expected
    assert qos_to_yaml([]) == "[]"
    assert qos_from_yaml(expected) == [LATCHED]
    # metadata version <= 8 stored rmw enum integers
    old = yaml.safe_load(expected)
    old[0].update(history=3, reliability=1, durability=1, liveliness=1)
    assert qos_from_yaml(old) == [LATCHED]
    with pytest.raises(ValueError, match="reliability"):
        QosProfile(reliability="sometimes")


def test_mcap_ros2_reads_every_message(written):
    path, msgs = written
    with open(path / "roundtrip_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = [
            (ch.topic, m.log_time, m.publish_time, m.data, dec)
            for _, ch, m, dec in reader.iter_decoded_messages(log_time_order=True)
        ]
    assert len(got) == len(msgs)
    for (topic, msg, t, data), (g_topic, g_log, g_pub, g_data, dec) in zip(msgs, got, strict=True):
        assert (g_topic, g_log, g_pub) == (topic, t, t + 5)
        assert g_data == data
        if topic == "/slip/state":
            assert dec.header.frame_id == "world" and dec.child_frame_id == "body"
            assert dec.pose.pose.position.x == msg.pose.pose.position.x
            assert list(dec.pose.covariance) == list(msg.pose.covariance)
            assert dec.header.stamp.sec * 10**9 + dec.header.stamp.nanosec == t
        elif topic == "/slip/leg":
            assert list(dec.name) == ["leg_angle", "leg_length"]
            assert list(dec.position) == list(msg.position)
        elif topic == "/slip/behavior":
            assert dec.data == "run"


def test_rosbags_reads_directory_and_file(written):
    path, msgs = written
    store = get_typestore(Stores.ROS2_JAZZY)
    for target in (path, path / "roundtrip_0.mcap"):
        with AnyReader([target], default_typestore=store) as reader:
            assert reader.message_count == len(msgs)
            conns = {c.topic: c for c in reader.connections}
            assert {t: c.msgtype for t, c in conns.items()} == {m[0]: TOPICS[m[0]] for m in msgs}
            assert [
                q.durability.name for q in conns["/slip/behavior"].ext.offered_qos_profiles
            ] == ["TRANSIENT_LOCAL"]
            got = list(reader.messages())
            odom = [
                reader.deserialize(raw, c.msgtype) for c, _, raw in got if c.topic == "/slip/state"
            ]
        assert [(c.topic, t, raw) for c, t, raw in got] == [(m[0], m[2], m[3]) for m in msgs]
        ref = [m[1] for m in msgs if m[0] == "/slip/state"]
        assert [o.twist.twist.linear.x for o in odom] == [m.twist.twist.linear.x for m in ref]
        assert np.array_equal(odom[-1].pose.covariance, ref[-1].pose.covariance)


def test_bag_reader(written):
    path, msgs = written
    reader = BagReader(path)
    assert not reader.truncated and reader.reason is None
    assert reader.message_count == len(msgs)
    got = list(reader.messages())
    assert [(m.topic, m.log_time_ns, m.data) for m in got] == [(m[0], m[2], m[3]) for m in msgs]
    assert got[0].type == TOPICS[got[0].topic]
    state = [
        m for m in reader.messages(["/slip/state"], start_ns=2_000_000_000, end_ns=2_010_000_000)
    ]
    assert [m.log_time_ns for m in state] == list(range(2_000_000_000, 2_010_000_000, 1_000_000))
    assert reader.decode(state[0]).header.frame_id == "world"
    assert reader.offered_qos("/slip/behavior") == (LATCHED,)
    with pytest.raises(BagError, match="no topic"):
        list(reader.messages(["/nope"]))


def test_writer_refuses_overwrite_and_closes_once(tmp_path):
    from std_msgs.msg import String

    path = tmp_path / "once"
    w = BagWriter(path, {"/a": "std_msgs/msg/String"}, compression="none")
    w.write("/a", serialize_message(String(data="x")), 10)
    s1 = w.close()
    s2 = w.close()
    assert s1 is s2 and s1.message_count == 1 and s1.message_counts == {"/a": 1}
    with pytest.raises(RuntimeError, match="closed"):
        w.write("/a", b"\x00\x01\x00\x00", 11)
    before = (path / "once_0.mcap").read_bytes()
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        BagWriter(path, {"/a": "std_msgs/msg/String"})
    assert (path / "once_0.mcap").read_bytes() == before
    with pytest.raises(ValueError, match="compression"):
        BagWriter(tmp_path / "c", compression="gzip")
    w = BagWriter(tmp_path / "bad", {"/a": "std_msgs/msg/String"})
    with pytest.raises(KeyError, match="/b"):
        w.write("/b", b"", 0)
    with pytest.raises(ValueError, match="log_time_ns"):
        w.write("/a", b"", -1)
    with pytest.raises(ValueError, match="already in the bag"):
        w.add_topic("/a", "std_msgs/msg/Float64")
    w.add_topic("/a", "std_msgs/msg/String")  # same again: nothing to do
    with pytest.raises(ValueError, match="other offered QoS"):
        w.add_topic("/a", "std_msgs/msg/String", [LATCHED])
    w.close()
    assert BagReader(tmp_path / "bad").message_count == 0


def _chunk_prefix_counts(mcap_path: Path) -> list[tuple[int, int]]:
    """(end offset of chunk + its message indexes, messages in chunks up to it), from the
    complete file's summary: the expected outcome of recovering a truncated copy."""
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        times = sorted(m.log_time for _, _, m in reader.iter_messages())
    out, total = [], 0
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        # log times are unique and increasing in this bag: count by time range
        total += sum(1 for t in times if ci.message_start_time <= t <= ci.message_end_time)
        out.append((ci.chunk_start_offset + ci.chunk_length, total))
    return out


def test_truncated_file_is_recovered(tmp_path):
    from std_msgs.msg import Float64

    path = tmp_path / "trunc"
    n = 5000
    with BagWriter(path, {"/x": "std_msgs/msg/Float64"}, chunk_size=16 * 1024) as w:
        for i in range(n):
            w.write("/x", serialize_message(Float64(data=i * 0.5)), 1000 + i)
    full = path / "trunc_0.mcap"
    data = full.read_bytes()
    chunks = _chunk_prefix_counts(full)
    assert len(chunks) > 10
    cuts = [chunks[3][0] + 20, chunks[7][0] - 1, chunks[7][0], chunks[-1][0] + 3, len(data) - 5]
    for cut in cuts:
        copy = tmp_path / f"cut_{cut}.mcap"
        copy.write_bytes(data[:cut])
        expected = max([c for end, c in chunks if end <= cut], default=0)
        reader = BagReader(copy)
        assert reader.truncated and "no summary/footer" in reader.reason
        assert reader.message_count == expected
        values = [reader.decode(m).data for m in reader.messages()]
        assert values == [i * 0.5 for i in range(expected)]
        assert [m.log_time_ns for m in reader.messages()] == list(range(1000, 1000 + expected))
        with pytest.raises(BagError, match="truncated"):
            BagReader(copy, recover=False)
    # the whole directory without metadata.yaml (what a killed recorder leaves)
    (path / "metadata.yaml").unlink()
    (path / "trunc_0.mcap").write_bytes(data[: chunks[5][0] + 7])
    reader = BagReader(path)
    assert reader.truncated and "no metadata.yaml" in reader.reason
    assert reader.message_count == chunks[5][1]


def test_writer_killed_leaves_recoverable_file(tmp_path):
    """A writer process killed with SIGKILL: every complete chunk is readable."""
    path = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import os, signal, sys
        from slip_ros.bag import BagWriter
        from std_msgs.msg import Float64
        from rclpy.serialization import serialize_message
        w = BagWriter({str(path)!r}, {{"/x": "std_msgs/msg/Float64"}}, chunk_size=4096)
        for i in range(3000):
            w.write("/x", serialize_message(Float64(data=float(i))), i + 1)
        sys.stdout.write("written\\n"); sys.stdout.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert proc.stdout == "written\n"
    assert not (path / "metadata.yaml").exists()
    reader = BagReader(path)
    assert reader.truncated
    n = reader.message_count
    # a Float64 message record is 43 bytes (12 bytes CDR + 31 of framing): only the chunk
    # being filled (< 4096 / 43 + 1 = 96 messages) can be lost with the process
    assert 3000 - 96 <= n <= 3000
    assert [reader.decode(m).data for m in reader.messages()] == [float(i) for i in range(n)]


def test_reader_errors(tmp_path):
    with pytest.raises(BagError, match="no such bag") as e:
        BagReader(tmp_path / "missing")
    assert "\n" not in str(e.value) and "missing" in str(e.value)
    (tmp_path / "text.mcap").write_text("definitely not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(tmp_path / "text.mcap")
    (tmp_path / "zero.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="empty file"):
        BagReader(tmp_path / "zero.mcap")
    (tmp_path / "emptydir").mkdir()
    with pytest.raises(BagError, match="empty bag directory"):
        BagReader(tmp_path / "emptydir")
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "metadata.yaml").write_text("just: text\n")
    with pytest.raises(BagError, match="rosbag2_bagfile_information"):
        BagReader(tmp_path / "meta")
    shutil.rmtree(tmp_path / "meta")
