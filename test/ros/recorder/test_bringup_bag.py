"""Round trip of a real run: the one-process bringup records ~100 strides; the bag holds
every message that was published (counted where the nodes publish: rclpy's
Publisher.publish, for every slip_ros topic; a subscriber of its own would, under load,
fall behind the writers' history and miss what the recorder got), and readers
independent of this package decode all of it."""

import os
import threading
from collections import Counter
from pathlib import Path

import pytest
import yaml
from support.domains import any_domain

rclpy = pytest.importorskip("rclpy")
from support.processes import ros_args  # noqa: E402

from slip_ros.topics import TOPICS  # noqa: E402

pytestmark = pytest.mark.ros

STRIDES = 100


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from rclpy.publisher import Publisher

    from slip_ros.nodes.bringup import Bringup, ros_argv

    os.environ["ROS_DOMAIN_ID"] = str(any_domain(161, 200))
    out = tmp_path_factory.mktemp("bringup") / "run"
    argv = [*ros_args(max_strides=STRIDES, state_rate=100.0, output=out), "--log-level", "warn"]
    context = rclpy.Context()
    rclpy.init(args=ros_argv("test", argv), context=context)
    counts = Counter()  # every publish() of a slip_ros topic, by any node of the bringup
    lock = threading.Lock()
    publish = Publisher.publish

    def counted(self, msg):
        publish(self, msg)
        if self.topic_name in TOPICS:
            with lock:
                counts[self.topic_name] += 1

    Publisher.publish = counted  # before the nodes exist: their parts keep bound methods
    try:
        b = Bringup(context=context)
        b.start()
        assert b.wait(timeout=240), "the bringup did not reach max_strides"
        summary = b.close()
        lost = dict(b.recorder.lost_counts)
    finally:
        Publisher.publish = publish
        rclpy.try_shutdown(context=context)
    return Path(summary.path), dict(counts), summary, lost


def test_bag_holds_every_published_message(run):
    path, counts, summary, lost = run
    assert all(v == 0 for v in lost.values()), lost
    from slip_ros.bag import BagReader

    reader = BagReader(path)
    assert not reader.truncated
    assert counts["/slip/apex"] == STRIDES + 1 and counts["/slip/touchdown"] == STRIDES
    for topic in (
        "/clock",
        "/slip/state",
        "/slip/leg",
        "/slip/ground_force",
        "/slip/markers",
        "/slip/touchdown_angle",
        "/slip/prediction",
        "/diagnostics",
        "/slip/behavior",
    ):
        assert counts[topic] > 0, topic
    assert {t: n for t, n in reader.message_counts.items() if n} == {
        t: n for t, n in counts.items() if n
    }
    assert summary.message_count == sum(counts.values())


def test_independent_readers_decode_everything(run):
    path, counts, _, _ = run
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcap_file = path / f"{path.name}_0.mcap"
    decoded = Counter()
    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes  # indexed
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr" and "offered_qos_profiles" in channel.metadata
        for _, channel, _, _ in reader.iter_decoded_messages():
            decoded[channel.topic] += 1
    assert dict(decoded) == {t: n for t, n in counts.items() if n}

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    seen = Counter()
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            seen[conn.topic] += 1
    assert dict(seen) == dict(decoded)


def test_metadata_matches_the_mcap(run):
    path, counts, summary, _ = run
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == [f"{path.name}_0.mcap"]
    assert meta["message_count"] == summary.message_count
    per_topic = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert {t: n for t, n in per_topic.items() if n} == {t: n for t, n in counts.items() if n}
    types = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
        for t in meta["topics_with_message_count"]
    }
    assert all(types[t] == TOPICS[t] for t in types if t in TOPICS)
    assert meta["duration"]["nanoseconds"] == summary.duration_ns


def test_every_stride_has_its_behaviour(run):
    """The planner's latched /slip/behavior, published before the sim starts, reaches the
    recorder only once its reader matched, strides later: it is logged at its
    publication (the first /clock), so the first strides are not "unknown"."""
    path, _, _, _ = run
    from slip_ros.analysis.events import read_events
    from slip_ros.analysis.strides import reconstruct
    from slip_ros.bag import BagReader
    from slip_ros.model.robot import Robot

    reader = BagReader(path)
    behaviours = [
        (m.log_time_ns, reader.decode(m).data) for m in reader.messages(["/slip/behavior"])
    ]
    first_apex = min(m.log_time_ns for m in reader.messages(["/slip/apex"]))
    first_clock = min(m.log_time_ns for m in reader.messages(["/clock"]))
    assert behaviours and behaviours[0] == (first_clock, "run") and first_clock <= first_apex
    table = reconstruct(read_events(reader), Robot())
    labels = list(table.data["behavior"])
    assert len(labels) == STRIDES + 1 and set(labels) == {"run"}, Counter(labels)
