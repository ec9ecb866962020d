"""A recorded bag checked with the independent mcap and mcap-ros2-support readers, and
payloads compared as DDS delivers them."""

import json
import re
from itertools import pairwise
from pathlib import Path

import yaml

#: the recorder's log lines for messages lost in transport (sequence gaps, middleware events)
LOSS = re.compile(r"lost in transport [1-9]|missing before publication|middleware lost", re.I)


EVENTS = ("/slip/apex", "/slip/touchdown", "/slip/liftoff")


def same_payloads(got: list[bytes], sent: list[bytes]) -> bool:
    """The CDR payloads GOT (received or recorded) == SENT, message for message, up to the
    zero padding DDS adds to a multiple of 4 bytes (a bag recorded in-process holds
    unpadded payloads)."""
    return len(got) == len(sent) and all(
        g[: len(s)] == s and not any(g[len(s) :]) and len(g) == (len(s) + 3) // 4 * 4
        for g, s in zip(got, sent, strict=True)
    )


def check_bag(
    bag: Path, state_rate: float | None = None, namespace: str = ""
) -> tuple[dict[str, int], dict]:
    """metadata.yaml against the MCAP summary (per-topic counts, total), no message lost
    in transport in the recorder's report (metadata custom_data), every event message
    decoded, the events in stride order (apex -> touchdown -> liftoff -> apex ..., none
    missing or repeated) and, with STATE_RATE, /slip/state without a gap in sim time.
    NAMESPACE ("/robot1"): the robot's topics are NAMESPACE/slip/...
    Returns the per-topic counts and the recorder's report (its JSON in custom_data)."""
    events_of = tuple(namespace + e for e in EVENTS)
    state = namespace + "/slip/state"
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap", meta
    files = [bag / f for f in meta["relative_file_paths"]]
    assert len(files) == 1 and files[0].suffix == ".mcap" and files[0].is_file(), meta
    per_topic = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    report = json.loads((meta.get("custom_data") or {}).get("slip_ros.recording", "null"))
    assert report is not None, (
        f"no recording report in {bag}/metadata.yaml: {meta.get('custom_data')}"
    )
    lost = {topic: n for topic, n in report["lost_in_transport"].items() if n}
    assert not lost, f"messages lost in transport: {lost}"
    with open(files[0], "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {cid: ch.topic for cid, ch in summary.channels.items()}
        in_mcap = {}
        for cid, n in summary.statistics.channel_message_counts.items():
            in_mcap[channels[cid]] = in_mcap.get(channels[cid], 0) + n
        assert {k: v for k, v in per_topic.items() if v} == {
            k: v for k, v in in_mcap.items() if v
        }, (per_topic, in_mcap)
        assert meta["message_count"] == summary.statistics.message_count == sum(in_mcap.values())
        events, states = [], []
        topics = list(events_of) + ([state] if state_rate else [])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            (states if channel.topic == state else events).append((stamp, channel.topic))
    assert len(events) == sum(per_topic.get(t, 0) for t in events_of), (
        "event messages that do not decode"
    )
    kinds = [topic for _, topic in sorted(events, key=lambda e: (e[0], events_of.index(e[1])))]
    assert kinds, f"no stride events in {bag}"
    first = events_of.index(kinds[0])
    for i, topic in enumerate(kinds):
        expected = events_of[(first + i) % 3]
        assert topic == expected, (
            f"event #{i} is {topic}, expected {expected}: a message is missing or repeated"
        )
    if state_rate:
        stamps = sorted(s for s, _ in states)
        assert len(stamps) == per_topic[state]
        gaps = [b - a for a, b in pairwise(stamps)]
        assert gaps and max(gaps) <= 1.5 / state_rate, (
            f"/slip/state gap of {max(gaps):.4f} s sim time"
        )
    return per_topic, report
