"""Read what the analysis needs from a bag into time-ordered arrays, run by run.

Times are sim time in s: the header stamp of stamped messages (Odometry, WrenchStamped,
JointState, DiagnosticArray), the MCAP log time of the others (Float64 commands, String
behaviours and robots), which the slip_ros recorder takes from /clock at receipt.  A
/slip/leg_command (JointState) is therefore placed by its header stamp: its sender
should stamp it with the apex it answers, as the planner stamps /slip/prediction
(unstamped, it falls in the first stride's window, and the sim's reports decide); so is a
/slip/leg_trajectory (JointTrajectory).  Leg angles are
rad from the vertical (+ = foot ahead in +x), recovered from the event orientation
q = (0, -sin(g/2), 0, cos(g/2)) as g = -2 atan2(q.y, q.w) (see slip_ros.nodes.sim).

Only the topics below are read (:func:`slip_ros.analysis.decode.decode_topics`: the
chunks holding them decompressed, the fields used read from the CDR bytes with numpy by
default).  Messages that fail to decode, and topics recorded with an unexpected type,
are skipped and reported in :attr:`BagEvents.warnings`; nothing is guessed.

Runs.  A sim restart (its time going back) or reset starts a new run (:mod:`.runs`):
:attr:`BagEvents.runs` holds one BagEvents per run (``run`` = 0, 1, ...),
:attr:`BagEvents.restarts` where the time went back, :attr:`BagEvents.resets` where a
reset started a run.  The behaviour in force carries over into the next run (the planner
is not restarted with the sim) until the run's own /slip/behavior says otherwise.

Apexes.  With apex noise the sim publishes the measured (noisy) apex on /slip/apex and
the true one on /slip/apex_true, with the same stamp, just before it.  Each apex is taken
from /slip/apex_true where there is one at its stamp, else from /slip/apex (exact when no
apex noise is set): :attr:`BagEvents.apex_true` says which, apex by apex, so a run where
the noise was switched on mid-run keeps every stride.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..bag import BagReader
from ..topics import TOPICS
from .decode import DECODERS, decode_topics
from .runs import message_times, split_runs

__all__ = ["Track", "Status", "BagEvents", "read_events", "EVENT_TOPICS", "leg_angle", "DECODERS"]

#: the topics a stride table cannot be made without
EVENT_TOPICS = ("/slip/apex", "/slip/touchdown", "/slip/liftoff")
_ODOMETRY = (
    "/slip/apex",
    "/slip/touchdown",
    "/slip/liftoff",
    "/slip/state",
    "/slip/prediction",
    "/slip/apex_true",
)
_READ = _ODOMETRY + (
    "/slip/ground_force",
    "/slip/leg",
    "/slip/touchdown_angle",
    "/slip/leg_command",
    "/slip/leg_trajectory",
    "/slip/behavior",
    "/slip/robot",
    "/diagnostics",
    "/slip/terrain",
)


def leg_angle(q) -> float:
    """Leg angle (rad) of a leg-frame quaternion as the sim publishes it (rotation about -y)."""
    return -2.0 * math.atan2(q.y, q.w)


def _stamp(header) -> float:
    return (header.stamp.sec * 1_000_000_000 + header.stamp.nanosec) / 1e9


@dataclass
class Track:
    """Body states at times t (s): x, z (m), vx, vz (m/s) and leg angle (rad; NaN where
    the message carries none).  Columns are numpy arrays of equal length."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    angle: np.ndarray

    def __len__(self) -> int:
        return int(self.t.size)

    @classmethod
    def of(cls, rows: list[tuple]) -> "Track":
        a = np.array(rows, dtype=float).reshape(-1, 6)
        order = np.argsort(a[:, 0], kind="stable")
        return cls(*(a[order, i] for i in range(6)))

    @classmethod
    def sorted(cls, t, x, z, vx, vz, angle) -> "Track":
        """A track of the columns, in time order (stable: equal times keep their order)."""
        order = np.argsort(t, kind="stable")
        return cls(*(np.asarray(c, dtype=float)[order] for c in (t, x, z, vx, vz, angle)))


@dataclass(frozen=True)
class Status:
    """One diagnostic_msgs/DiagnosticStatus: time (s), level (0 OK, 1 WARN, 2 ERROR,
    3 STALE), name, message and its key/value pairs."""

    t: float
    level: int
    name: str
    message: str
    values: dict

    def number(self, key: str) -> float:
        """A value as float (NaN if absent or not a number)."""
        try:
            return float(self.values[key])
        except (KeyError, ValueError):
            return math.nan


@dataclass
class BagEvents:
    """Everything read from one bag.  ``counts`` are the bag's per-topic message counts
    (all topics), ``types`` the recorded type of each topic."""

    path: str
    counts: dict
    types: dict
    truncated: bool
    reason: str | None
    start: float  # s, first / last log time of the bag
    end: float
    apex: Track
    touchdown: Track
    liftoff: Track
    state: Track
    prediction: Track  # apex it was made at (t), predicted next apex (x, z, vx)
    force_t: np.ndarray  # /slip/ground_force: s, N (horizontal, normal)
    force_x: np.ndarray
    force_z: np.ndarray
    leg_t: np.ndarray  # /slip/leg: s, leg length m, spring force N
    leg_length: np.ndarray
    spring_force: np.ndarray
    command_t: np.ndarray  # /slip/touchdown_angle: s, rad
    command: np.ndarray
    command_key: np.ndarray = field(default_factory=lambda: np.empty((0, 3), np.int64))
    # /slip/leg_command: s (header stamp), leg_angle rad, leg_length m (the rest length
    # after the thrust), shape_ok (exactly the joints leg_angle and leg_length, a position
    # each, as the sim requires) and the write keys (file, chunk, record)
    leg_command_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    leg_command_angle: np.ndarray = field(default_factory=lambda: np.empty(0))
    leg_command_length: np.ndarray = field(default_factory=lambda: np.empty(0))
    leg_command_shape_ok: np.ndarray = field(default_factory=lambda: np.empty(0, bool))
    leg_command_key: np.ndarray = field(default_factory=lambda: np.empty((0, 3), np.int64))
    # /slip/leg_trajectory: s (header stamp), (joint names, ((time s, positions), ...))
    # each, and the write keys
    leg_trajectory_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    leg_trajectory: list = field(default_factory=list)
    leg_trajectory_key: np.ndarray = field(default_factory=lambda: np.empty((0, 3), np.int64))
    robots: list = field(default_factory=list)  # /slip/robot: (t s, JSON text)
    terrains: list = field(default_factory=list)  # /slip/terrain: (t s, ((x, z), ...) m)
    #: per apex of ``apex``: True where it is /slip/apex_true's, False where /slip/apex's
    apex_true: np.ndarray = field(default_factory=lambda: np.empty(0, bool))
    behaviors: list = field(default_factory=list)  # (t s, label)
    statuses: list = field(default_factory=list)  # Status, time order
    warnings: list = field(default_factory=list)
    run: int = 0  # this run's number (0 = the first)
    runs: list = field(default_factory=list)  # BagEvents per run (bag: >= 2 runs)
    restarts: list = field(default_factory=list)  # dicts run, from_s, to_s, topic
    resets: list = field(default_factory=list)  # dicts run, t_s (its first apex), robot_s
    #: the run ends in a reset (its /slip/robot time, s; None: it ends otherwise)
    reset_at: float | None = None

    def has(self, topic: str) -> bool:
        return self.counts.get(topic, 0) > 0

    def split(self) -> list:
        """The runs apart: [self] for a bag of one run."""
        return list(self.runs) or [self]


def read_events(reader: BagReader, decoder: str = "numpy") -> BagEvents:
    """Decode the event, state, force, leg, command, behaviour and diagnostics topics
    (``decoder``: one of DECODERS) and split them into the sim's runs."""
    warnings: list[str] = []
    types = {name: info.type for name, info in reader.topics.items()}
    wanted = {}
    for topic in _READ:
        if topic not in types:
            continue
        if types[topic] != TOPICS[topic]:
            warnings.append(
                f"topic {topic} has type {types[topic]}, expected {TOPICS[topic]}: ignored"
            )
            continue
        wanted[topic] = types[topic]
    cols = decode_topics(reader, wanted, decoder)
    for topic, tc in cols.items():
        if tc.failed:
            warnings.append(
                f"{tc.failed} message(s) on {topic} could not be decoded "
                f"(first: {tc.first_error}): skipped"
            )
    times = {topic: message_times(tc) for topic, tc in cols.items()}
    run_of, restarts, resets, n_runs = split_runs(cols, times)
    counts = dict(reader.message_counts)

    def events(select, run: int, carry: str | None) -> BagEvents:
        def pick(topic, name=None):
            if topic not in cols:
                return np.empty(0)
            values = times[topic] if name is None else cols[topic].columns[name]
            return values[select(topic)]

        def track(topic, with_angle):
            t = pick(topic)
            if topic not in cols:
                return Track.sorted(*(np.empty(0),) * 6)
            # math.atan2 per event (a few per stride), as leg_angle: numpy's may differ by an ulp
            angle = (
                np.array(
                    [
                        -2.0 * math.atan2(y, w)
                        for y, w in zip(
                            pick(topic, "qy").tolist(), pick(topic, "qw").tolist(), strict=True
                        )
                    ]
                )
                if with_angle
                else np.full(t.size, np.nan)
            )
            return Track.sorted(
                t, pick(topic, "x"), pick(topic, "z"), pick(topic, "vx"), pick(topic, "vz"), angle
            )

        def series(topic, *names):
            t = pick(topic)
            order = np.argsort(t, kind="stable")
            return (t[order],) + tuple(
                np.asarray(pick(topic, n), dtype=float)[order] for n in names
            )

        def keys(topic):
            """Write keys in the time order of series()."""
            if topic not in cols:
                return np.empty((0, 3), np.int64)
            return cols[topic].write_key[select(topic)][np.argsort(pick(topic), kind="stable")]

        def apex_track():
            """/slip/apex with each apex replaced by /slip/apex_true's at the same stamp."""
            measured, true = track("/slip/apex", False), track("/slip/apex_true", False)
            if not len(true):
                return measured, np.zeros(len(measured), bool)
            i = np.minimum(np.searchsorted(true.t, measured.t), len(true) - 1)
            alone = true.t[i] != measured.t
            cols_ = [
                np.concatenate((getattr(measured, f)[alone], getattr(true, f)))
                for f in ("t", "x", "z", "vx", "vz", "angle")
            ]
            is_true = np.concatenate((np.zeros(int(alone.sum()), bool), np.ones(len(true), bool)))
            order = np.argsort(cols_[0], kind="stable")
            return Track(*(c[order] for c in cols_)), is_true[order]

        apex, apex_true = apex_track()
        leg_t, leg_length, spring = series("/slip/leg", "position", "effort")
        if "/slip/leg" in cols:
            has = pick("/slip/leg", "has")[np.argsort(pick("/slip/leg"), kind="stable")]
            leg_t, leg_length, spring = leg_t[has], leg_length[has], spring[has]
        force_t, force_x, force_z = series("/slip/ground_force", "fx", "fz")
        command_t, command = series("/slip/touchdown_angle", "data")
        command_key = keys("/slip/touchdown_angle")
        leg_cmd = series(
            "/slip/leg_command",
            "angle",
            "position",
            "names",
            "positions",
            "has_angle",
            "has_length",
        )
        leg_command_t, leg_command_angle, leg_command_length = leg_cmd[:3]
        names, positions, has_angle, has_length = leg_cmd[3:]
        shape_ok = (names == 2) & (positions == 2) & (has_angle > 0) & (has_length > 0)

        traj_t = pick("/slip/leg_trajectory")
        traj_order = np.argsort(traj_t, kind="stable")
        trajectories = list(
            zip(
                pick("/slip/leg_trajectory", "joints")[traj_order].tolist(),
                pick("/slip/leg_trajectory", "trajectory")[traj_order].tolist(),
                strict=True,
            )
        )

        def in_time(topic, name):  # [(t, value of the field name), ...] in time order
            pairs = zip(pick(topic).tolist(), pick(topic, name).tolist(), strict=True)
            return sorted(pairs, key=lambda m: m[0])

        robots = in_time("/slip/robot", "data")
        terrains = in_time("/slip/terrain", "points")
        all_t = [pick(topic) for topic in cols]
        all_t = np.concatenate(all_t) if all_t else np.empty(0)
        behaviors = in_time("/slip/behavior", "data")
        if carry is not None and all_t.size:
            behaviors.insert(0, (float(all_t.min()), carry))
        statuses = [
            Status(float(t), level, name, message, dict(values))
            for t, arr in zip(
                pick("/diagnostics").tolist(), pick("/diagnostics", "status").tolist(), strict=True
            )
            for level, name, message, values in arr
        ]
        statuses.sort(key=lambda s: s.t)
        return BagEvents(
            path=str(reader.path),
            counts=counts,
            types=types,
            truncated=reader.truncated,
            reason=reader.reason,
            start=reader.start_ns / 1e9,
            end=reader.end_ns / 1e9,
            apex=apex,
            apex_true=apex_true,
            touchdown=track("/slip/touchdown", True),
            liftoff=track("/slip/liftoff", True),
            state=track("/slip/state", False),
            prediction=track("/slip/prediction", True),
            force_t=force_t,
            force_x=force_x,
            force_z=force_z,
            leg_t=leg_t,
            leg_length=leg_length,
            spring_force=spring,
            command_t=command_t,
            command=command,
            command_key=command_key,
            leg_command_t=leg_command_t,
            leg_command_angle=leg_command_angle,
            leg_command_length=leg_command_length,
            leg_command_shape_ok=shape_ok,
            leg_command_key=keys("/slip/leg_command"),
            leg_trajectory_t=traj_t[traj_order],
            leg_trajectory=trajectories,
            leg_trajectory_key=keys("/slip/leg_trajectory"),
            robots=robots,
            terrains=terrains,
            behaviors=behaviors,
            statuses=statuses,
            warnings=warnings,
            run=run,
        ), all_t

    whole, _ = events(lambda topic: slice(None), 0, None)
    n_true = int(whole.apex_true.sum())
    if n_true:
        warnings.append(
            f"apexes: {n_true} from /slip/apex_true (the sim's true apex, published "
            f"while apex noise is set), {len(whole.apex) - n_true} from /slip/apex "
            "(no true apex at their stamp: the apex as published, exact without apex "
            "noise); /slip/apex carries the measured apex the planner was given"
        )
    if n_runs == 1:
        return whole
    runs, carry = [], None
    for r in range(n_runs):
        ev, t = events(lambda topic, r=r: run_of[topic] == r, r, carry)
        ev.counts = {topic: int(np.sum(run_of[topic] == r)) for topic in cols}
        ev.warnings = []
        if t.size:
            ev.start, ev.end = float(t.min()), float(t.max())
        if ev.behaviors:
            carry = ev.behaviors[-1][1]
        ev.reset_at = next((x["robot_s"] for x in resets if x["run"] == r + 1), None)
        runs.append(ev)
    whole.runs, whole.restarts, whole.resets = runs, restarts, resets
    if restarts:
        jumps = ", ".join(f"{x['from_s']:.3f} s -> {x['to_s']:.3f} s" for x in restarts[:5])
        more = f" and {len(restarts) - 5} more" if len(restarts) > 5 else ""
        warnings.append(
            f"the sim restarted {len(restarts)} time(s) during the recording (sim "
            f"time on {restarts[0]['topic']} went back: {jumps}{more}): {len(runs)} "
            "runs analysed apart (column run; stride numbers count on over the bag)"
        )
    if resets:
        at = ", ".join(f"{x['t_s']:.3f} s" for x in resets[:5])
        more = f" and {len(resets) - 5} more" if len(resets) > 5 else ""
        warnings.append(
            f"the sim was reset {len(resets)} time(s) during the recording "
            f"(/slip/robot published again while sim time ran on; new runs from "
            f"{at}{more}): {len(runs)} runs analysed apart (column run; stride "
            "numbers count on over the bag)"
        )
    return whole
