"""The recorder's parts one by one, without DDS: the topics it selects, the recording
clock and the subscription that feeds it, the parameter checks, the QoS it asks for, and
the report of losses and clock restarts."""

from __future__ import annotations

import json

import pytest

from slip_ros.nodes.recorder.clock import ClockSource
from slip_ros.nodes.recorder.topics import RecordedTopic, TopicSelection, has_stamp, message_class
from slip_ros.topics import DEFAULT_RECORD_TOPICS, TOPICS


# -- the topics to record ----------------------------------------------------------------
def test_named_topics_of_known_types_are_subscribed_at_once():
    names = ["/slip/apex", "/robot1/slip/state", "/some/other"]
    selection = TopicSelection(names)
    assert selection.known() == [
        ("/slip/apex", TOPICS["/slip/apex"]),
        ("/robot1/slip/state", TOPICS["/slip/state"]),
    ]
    assert selection.pending == set(names) and selection.looking


def test_a_named_topic_is_chosen_when_it_appears_with_one_type():
    selection = TopicSelection(["/some/other", "/twice"])
    graph = [
        ("/slip/apex", ["x/msg/A"]),
        ("/some/other", ["std_msgs/msg/Float64"]),
        ("/twice", ["a/msg/A", "b/msg/B"]),
    ]
    chosen = selection.choose(graph, subscribed={})
    assert chosen[0] == ("/some/other", "std_msgs/msg/Float64", None)
    name, type_name, why = chosen[1]
    assert (name, type_name) == ("/twice", None) and "several types" in why
    assert selection.pending == {"/some/other"}  # the double-typed one is given up
    selection.settled("/some/other")
    assert not selection.looking
    assert selection.choose(graph, subscribed={}) == []


def test_all_topics_leave_out_hidden_and_subscribed_ones():
    selection = TopicSelection(None)
    assert selection.all and selection.looking and selection.known() == []
    graph = [
        ("/a", ["t/msg/A"]),
        ("/_hidden/b", ["t/msg/B"]),
        ("/c/_d", ["t/msg/D"]),
        ("/e", ["t/msg/E"]),
    ]
    assert selection.choose(graph, subscribed={"/e"}) == [("/a", "t/msg/A", None)]
    assert selection.looking  # "all" keeps looking


def test_default_topics_cover_the_table():
    selection = TopicSelection(DEFAULT_RECORD_TOPICS)
    assert {name for name, _ in selection.known()} == set(DEFAULT_RECORD_TOPICS)


def test_message_types_and_stamps():
    assert has_stamp("nav_msgs/msg/Odometry") and has_stamp("rosgraph_msgs/msg/Clock")
    assert not has_stamp("std_msgs/msg/Float64")
    with pytest.raises(ValueError, match="is not 'pkg/msg/Type'"):
        message_class("std_msgs/Float64")


def test_a_push_stamped_zero_is_logged_when_it_arrives():
    assert RecordedTopic("/robot1/sim/push", "geometry_msgs/msg/WrenchStamped", True).zero_is_unset
    assert not RecordedTopic("/slip/state", "nav_msgs/msg/Odometry", True).zero_is_unset
    topic = RecordedTopic("/x", "t/msg/X", False)
    topic.seq_gaps, topic.lost_events = 2, 3
    assert topic.lost == 5


# -- the recording clock -----------------------------------------------------------------
def test_sim_clock_not_recorded_is_tracked_until_it_is():
    source = ClockSource("/clock", sim=True)
    assert source.wants_tracker({"/slip/state"})
    assert not source.wants_tracker({"/clock"})
    tracker = RecordedTopic("/clock", TOPICS["/clock"], True, record=False)
    source.track(tracker)
    assert source.feeds(tracker) and source.topic is tracker
    recorded = RecordedTopic("/clock", TOPICS["/clock"], True)
    assert source.follow(recorded) is tracker  # to unsubscribe
    assert source.feeds(recorded) and not source.feeds(tracker)
    assert source.tracker is None and source.follow(recorded) is None


def test_wall_clock_needs_no_tracker():
    source = ClockSource("/clock", sim=False, start_wall_ns=5)
    assert not source.sim and not source.wants_tracker(set())
    assert source.log_clock.known
    assert source.log_clock.receive_time(123) == 123
    assert source.log_clock.publication_time(3, 10) == 5  # not before the start


def test_sim_clock_times_and_restarts():
    clock = ClockSource("/robot1/clock", sim=True).log_clock
    assert not clock.known and clock.receive_time(10) is None and clock.now() == 0
    assert clock.on_clock(1_000, received=100, source=90) is None
    assert clock.on_clock(2_000, received=200, source=190, previous=1_000) is None
    assert clock.receive_time(150) == 1_000 and clock.receive_time(250) == 2_000
    assert clock.receive_time(50) == 1_000  # before the first: the first
    assert clock.publication_time(195, 300) == 2_000
    assert clock.on_clock(500, received=300, source=290, previous=2_000) == (2_000, 500)
    assert clock.restarts == [(2_000, 500)] and clock.now() == 500


# -- parameters ----------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("topics", [], "topics: empty list"),
        ("topics", ["all", "/a"], '"all" must be the only entry'),
        ("topics", ["/a", "a"], "topics: duplicates"),
        ("topics", ["bad name"], "'bad name' is not a topic name (no spaces)"),
        ("compression", "gzip", "compression 'gzip' is not one of ('zstd', 'none')"),
        ("timestamp", "now", "timestamp 'now' is not one of"),
        ("clock", "gps", "clock 'gps' is not one of ('sim', 'wall')"),
        ("discovery_period", 0.001, "discovery_period 0.001 s outside [0.01, 60]"),
    ],
)
def test_parameter_problems(name, value, reason):
    from slip_ros.nodes.recorder.params import problem

    def resolve(topic):
        if " " in topic:
            raise ValueError("failed to resolve name: no spaces, at somewhere.c:12")
        return topic if topic.startswith("/") else "/" + topic

    assert reason in problem(name, value, resolve)


@pytest.mark.ros
def test_parameter_values_accepted(tmp_path):
    from slip_ros.nodes.recorder.params import problem

    def same(topic):
        return topic

    for name, value in (
        ("topics", ["all"]),
        ("topics", ["/a", "/b"]),
        ("compression", "none"),
        ("timestamp", "receive"),
        ("clock", "wall"),
        ("discovery_period", 1),
        ("output", ""),
        ("output", str(tmp_path / "new")),
    ):
        assert problem(name, value, same) is None, (name, value)
    assert "already exists; refusing to overwrite" in problem("output", str(tmp_path), same)


@pytest.mark.ros
def test_command_line_gives_overrides():
    from slip_ros.nodes.recorder.params import parse_args

    overrides = parse_args(["-o", "bag", "--topics", "/a", "/b", "--chunk-size", "4096"], "rec")
    assert {p.name: p.value for p in overrides} == {
        "output": "bag",
        "topics": ["/a", "/b"],
        "chunk_size": 4096,
    }
    with pytest.raises(SystemExit) as exc:
        parse_args(["--clock", "gps"], "rec")
    assert exc.value.code == 2


@pytest.mark.ros
def test_requested_qos_follows_the_publishers():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from slip_ros.nodes.recorder.subscriptions import request_qos

    qos, forced = request_qos("/slip/state", [])
    assert qos.reliability == ReliabilityPolicy.RELIABLE and not forced
    assert qos.durability == DurabilityPolicy.VOLATILE
    qos, _ = request_qos("/robot1/slip/behavior", [])  # latched by the table
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    offers = [
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
    ]
    qos, forced = request_qos("/slip/behavior", offers)
    assert forced and qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.durability == DurabilityPolicy.VOLATILE  # not every one latches


# -- the report of losses and clock restarts ----------------------------------------------
class Log:
    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda text: self.lines.append((level, text))


@pytest.mark.ros
def test_findings_wait_for_a_sim_time_then_go_out_stamped():
    from slip_ros.nodes.recorder.report import Findings

    source = ClockSource("/clock", sim=True)
    log, sent = Log(), []
    findings = Findings(log, sent.append, source.log_clock)
    topic = RecordedTopic("/slip/state", "nav_msgs/msg/Odometry", True)
    topic.seq_gaps = 3
    findings.on_loss(topic, "gap", 3, 10)
    assert ("warning", "/slip/state: 3 message(s) missing before publication #10") in log.lines
    assert sent == [] and findings.held == 1  # no sim time yet
    source.log_clock.on_clock(2_500_000_000, 1, 1)
    findings.publish_held()
    (array,) = sent
    assert (array.header.stamp.sec, array.header.stamp.nanosec) == (2, 500_000_000)
    (status,) = array.status
    assert status.name == "recorder: loss" and status.hardware_id == "recorder"
    values = {kv.key: kv.value for kv in status.values}
    assert values["kind"] == "lost in transport" and values["lost"] == "3"
    findings.on_loss(topic, "start", 4, 5)
    assert len(sent) == 2 and "matched the publisher" in sent[1].status[0].message


@pytest.mark.ros
def test_clock_restarts_logged_then_counted_and_reported():
    from slip_ros.nodes.recorder.report import CLOCK_WARNINGS, Findings

    source = ClockSource("/clock", sim=False)
    log, sent = Log(), []
    findings = Findings(log, sent.append, source.log_clock)
    clock = RecordedTopic("/clock", "rosgraph_msgs/msg/Clock", True)
    for _ in range(CLOCK_WARNINGS + 2):
        source.log_clock.on_clock(10, 0, 0, previous=20)
        findings.on_clock_back(clock, 20, 10)
    warnings = [text for level, text in log.lines if level == "warning"]
    assert len(warnings) == len(sent) == CLOCK_WARNINGS
    assert warnings[-1].endswith("further restarts only counted")
    report = findings.recording([clock], held_at_close=7)
    assert json.loads(json.dumps(report)) == {
        "lost_in_transport": {"/clock": 0},
        "missed_at_start": {"/clock": 0},
        "clock_restarts": [[20, 10]] * (CLOCK_WARNINGS + 2),
        "logged_at_zero_without_clock": 7,
    }


def quiet(name, publishers=0, received=0):
    """A recorded topic that had ``publishers`` publishers of other nodes matched."""
    topic = RecordedTopic(name, TOPICS.get(name, "std_msgs/msg/String"), True)
    topic.publishers_seen, topic.received = publishers, received
    return topic


@pytest.mark.ros
def test_closing_lines_warn_only_where_something_was_due():
    from slip_ros.bag import BagSummary
    from slip_ros.nodes.recorder.report import Findings

    log = Log()
    findings = Findings(log, lambda array: None, ClockSource("/clock", sim=True).log_clock)
    got = quiet("/slip/state", publishers=1, received=5)
    summary = BagSummary(
        path="bag",
        mcap_path="bag/bag_0.mcap",
        message_count=7,
        message_counts={"/slip/state": 4, "/slip/apex": 3},
        start_ns=0,
        end_ns=2_000_000_000,
    )
    findings.closing(
        summary,
        [
            got,
            quiet("/slip/apex", publishers=1, received=3),  # two whole strides
            quiet("/slip/liftoff", publishers=1),  # matched, strides recorded: due
            quiet("/slip/terrain", publishers=1),  # flat ground: the sim sends none
            quiet("/slip/prediction"),  # no planner
        ],
        pending={"/sim/push"},
        held_at_close=2,
    )
    texts = dict((text, level) for level, text in log.lines)
    assert texts["closed bag bag: 7 messages on 2 topic(s), 2.000 s of log time"] == "info"
    assert texts["/slip/state: received 5, written 4, lost in transport 0"] == "warning"
    assert texts["no /clock received: 2 message(s) without a stamp logged at time 0"] == "warning"
    off = "nothing recorded on /sim/push, /slip/terrain (off by configuration or not requested)"
    assert texts[off] == "info"
    unpublished = "nothing recorded on /slip/prediction (no publisher during the recording)"
    assert texts[unpublished] == "info"
    due = (
        "no messages received on /slip/liftoff, though a publisher was matched and a "
        "whole stride was recorded"
    )
    assert [(level, text) for level, text in log.lines if "/slip/liftoff" in text] == [
        ("warning", due)
    ]


@pytest.mark.ros
def test_a_default_run_has_no_false_alarm():
    """What every default run leaves empty -- the terrain and the true apex (off by
    configuration), pushes (none requested), the leg command (no thrust behaviour), the
    markers (marker_rate 0), in a namespace too -- is no warning, however many strides the
    sim ran with their publishers matched."""
    from slip_ros.nodes.recorder.report import quiet_topics

    for ns in ("", "/robot1"):
        topics = [
            quiet(f"{ns}/slip/apex", publishers=1, received=30),
            quiet(f"{ns}/slip/touchdown_angle", publishers=1, received=29),
            quiet(f"{ns}/slip/leg_command", publishers=1),
            quiet(f"{ns}/slip/terrain", publishers=1),
            quiet(f"{ns}/slip/apex_true", publishers=1),
            quiet(f"{ns}/slip/markers", publishers=1),
        ]
        missing, why = quiet_topics(topics, pending={f"{ns}/sim/push"})
        assert missing == [], missing
        off = ("/sim/push", "/slip/apex_true", "/slip/leg_command", "/slip/markers")
        assert why == {
            "off by configuration or not requested": sorted(
                f"{ns}{t}" for t in (*off, "/slip/terrain")
            )
        }


@pytest.mark.ros
def test_quiet_topics_tell_their_reasons():
    from slip_ros.nodes.recorder.report import quiet_topics

    apexes = quiet("/slip/apex", publishers=1, received=4)
    # no command on either command topic while the planner was matched: due
    missing, _ = quiet_topics(
        [
            apexes,
            quiet("/slip/touchdown_angle", publishers=1),
            quiet("/slip/leg_command", publishers=1),
        ],
        pending=(),
    )
    assert missing == ["/slip/leg_command", "/slip/touchdown_angle"]
    # commands of another robot do not count for this one
    missing, _ = quiet_topics(
        [
            apexes,
            quiet("/slip/touchdown_angle", publishers=1),
            quiet("/robot2/slip/touchdown_angle", publishers=1, received=9),
        ],
        pending=(),
    )
    assert missing == ["/slip/touchdown_angle"]
    # stopped before a whole stride (one apex: the sim's first): nothing was due yet
    missing, why = quiet_topics(
        [quiet("/slip/apex", publishers=1, received=1), quiet("/slip/liftoff", publishers=1)],
        pending=(),
    )
    assert missing == [] and why == {"no whole stride recorded": ["/slip/liftoff"]}
    # a robot whose /slip/apex is not recorded: nothing known to be due
    missing, why = quiet_topics([quiet("/robot3/slip/state", publishers=1)], pending=())
    assert missing == [] and why == {"no whole stride recorded": ["/robot3/slip/state"]}
    # a topic outside the package (topics:=[all]) with a publisher and nothing on it
    missing, why = quiet_topics([apexes, quiet("/parameter_events", publishers=2)], pending=())
    assert missing == [] and why == {
        "not a slip_ros topic: nothing expected": ["/parameter_events"]
    }
    # a latched topic of the sim (sent at its start), matched and empty: due
    missing, _ = quiet_topics(
        [
            quiet("/robot1/slip/apex", publishers=1, received=2),
            quiet("/robot1/slip/robot", publishers=1),
        ],
        pending=(),
    )
    assert missing == ["/robot1/slip/robot"]
