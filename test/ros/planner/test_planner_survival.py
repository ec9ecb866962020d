"""The planner survives where the robustness study says its policy survives, over DDS:
sim and planner in separate processes (``python -m slip_ros.nodes.sim`` / ``planner``),
lock-step, 1000 strides, and no fault, no fallback, no refused stride.

* terrain known (use_terrain, the default): run (the study's ``table``) and hold_energy
  (``table_thrust``) on ``random:0.0275,0.1375,3`` (blocks 0.5 l0, +-10 % l0: the study's
  setting, 100 % of its runs survive) and ``random:0.03,0.2,7`` (0.727 l0, +-10.9 % l0,
  where the study's runs survive too); LENGTH 400 m so all 1000 strides are over blocks.
  test_planner_foothold.py checks that the study's own code survives these same blocks.
* blind raibert (use_terrain false, the study's gain) over ground made the way the study's
  ``--terrain levels`` draws it (a new flat level per stride, A U[run, stride]): a steps
  file with each step between one stance foot and the next descending foot, placed from
  the study's own run over those levels (which survives 1000 strides at +-20 % l0; raibert
  survives up to 25 % there).

SLOW: each test runs 1000 lock-stepped strides (measured on this 2-core machine: 22-28 s
each, 36-43 s while other test runs loaded it); they are what the planner node promises, so
they stay in the suite.
"""

import math
import threading
import time
from itertools import pairwise

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402

from slip_ros.model.robot import PAPER_ROBOT  # noqa: E402
from slip_ros.studies import robustness as rb  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STRIDES = 1000
L0 = PAPER_ROBOT.leg_length


class Reports:
    """The sim's per-stride reports and every WARN/ERROR status on /diagnostics."""

    def __init__(self, node):
        self.lock = threading.Lock()
        self.strides, self.problems = [], []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 5000)

    def _on(self, msg):
        with self.lock:
            for s in msg.status:
                if s.name == "sim: stride":
                    self.strides.append({kv.key: kv.value for kv in s.values})
                if ord(s.level) > 0 and s.name != "sim: pacing":  # this probe's, not the run's
                    self.problems.append((s.name, s.message))


@pytest.fixture
def lockstep(tmp_path):
    probe = Probe()
    reports = Reports(probe.node)
    started = []

    def run(terrain, *planner_args):
        """Sim (lock-step, this terrain, STRIDES strides) and planner; the sim's reports."""
        planner = Process(tmp_path, "planner", *ros_args(max_thrust=0.05), *planner_args)
        sim = Process(
            tmp_path,
            "sim",
            *ros_args(
                real_time_factor=0.0,
                state_rate=10.0,
                marker_rate=0.0,
                command_timeout=10.0,
                terrain=terrain,
                max_strides=STRIDES,
                wait_for_subscribers=2,  # the planner and the probe
            ),
        )
        started.extend((planner, sim))
        deadline = time.monotonic() + 900
        while sim.popen.poll() is None:  # on a fault the sim halts: fail at once
            with reports.lock:
                faults = [p for p in reports.problems if p[0] == "sim: stride"]
            assert not faults, (len(reports.strides), faults[:1], planner.output()[-2000:])
            assert time.monotonic() < deadline, f"{STRIDES} strides not done in 900 s"
            time.sleep(0.2)
        assert sim.popen.returncode == 0, sim.output()[-3000:]
        out = sim.output()
        assert f"max_strides={STRIDES} reached" in out, out[-3000:]
        with reports.lock:
            return list(reports.strides), list(reports.problems), planner

    try:
        yield run
    finally:
        stopped = stop_all(started)
        probe.close()
        check_exits(stopped, killed_ok=True)


def _survived(strides, problems, planner):
    assert len(strides) == STRIDES, (len(strides), strides[-3:])
    bad = [s for s in strides if s["outcome"] != "ok" or s["angle_source"] != "command"]
    assert not bad, (bad[:3], problems[:3], planner.output()[-3000:])
    assert not problems, problems[:5]
    assert "no command" not in planner.output(), planner.output()[-3000:]


@pytest.mark.parametrize("terrain", ["random:0.0275,0.1375,3,400", "random:0.03,0.2,7,400"])
@pytest.mark.parametrize("behavior", ["run", "hold_energy"])
def test_known_terrain_1000_strides(lockstep, terrain, behavior):
    strides, problems, planner = lockstep(terrain, "-p", f"behavior:={behavior}")
    _survived(strides, problems, planner)
    grounds = {float(s["ground_height"]) for s in strides}
    assert len(grounds) > 500  # every stride on its own block
    speeds = np.array([float(s["apex_speed"]) for s in strides])
    assert np.all(np.abs(speeds - 1.0) < 0.5)  # back to the reference speed
    assert abs(speeds[-100:].mean() - 1.0) < 0.05
    energy = [float(s["energy_J"]) for s in strides]
    if behavior == "run":  # angle only: conservative
        assert max(energy) - min(energy) < 1e-6 * energy[0], (min(energy), max(energy))
    else:  # above the highest ground 3 l0 ahead
        assert max(energy) - min(energy) > 0.5


def _levels_steps(amplitude, run=0, seed=0, strides=STRIDES):
    """The study's levels terrain (amplitude l0) of one run as steps (m): level k under
    stride k's foot, each step midway between stride k's stance foot and the descending
    foot of stride k + 1 at its apex, both from the study's own raibert run (which must
    survive).  Returns (steps, that run's Row)."""
    settings = rb.StudySettings(
        runs=run + 1,
        strides=strides,
        amplitudes=(amplitude,),
        pushes=(),
        noise=(),
        terrain="levels",
        variants=(("raibert", False),),
        seed=seed,
    )
    from slip_ros.planning.table import LookupTable
    from slip_ros.resources import DEFAULT_TABLE, config_file

    trace = []
    study = rb.Study(settings, LookupTable.load(str(config_file(DEFAULT_TABLE))))
    rows = study.run(trace=lambda d: trace.append({k: np.array(v) for k, v in d.items()}))
    assert rows[0].survival == 1.0, rows[0]
    at = [
        {k: float(v[list(d["run"]).index(run)]) for k, v in d.items() if np.ndim(v)} for d in trace
    ]
    steps = [[0.0, at[0]["ground"] * L0]]
    for a, b in pairwise(at):
        drop = math.sqrt(2 * (a["Y"] - math.cos(a["gamma"]) - a["ground"]))
        foot = a["x"] + math.sin(a["gamma"]) + a["v"] * drop
        swing = b["x"] + math.sin(b["gamma"])
        assert swing - foot > 0.2, (a, b)  # room for the step between them
        steps.append([0.5 * (foot + swing) * L0, b["ground"] * L0])
    return steps, rows[0]


def test_blind_raibert_over_study_levels_1000_strides(lockstep, tmp_path):
    steps, row = _levels_steps(0.2)
    path = tmp_path / "levels.yaml"
    path.write_text("steps:\n" + "".join(f"  - [{x!r}, {h!r}]\n" for x, h in steps))
    gain = math.degrees(rb.RAIBERT_GAIN / PAPER_ROBOT.velocity_scale)  # the study's, deg/(m/s)
    strides, problems, planner = lockstep(
        str(path),
        "-p",
        "use_terrain:=false",
        "-p",
        "blind_policy:=raibert",
        "-p",
        f"raibert_gain:={gain!r}",
    )
    _survived(strides, problems, planner)
    levels = [float(s["ground_height"]) for s in strides]
    assert levels == pytest.approx([h for _, h in steps], abs=1e-12)  # a level a stride, as drawn
    assert max(levels) - min(levels) > 1.6 * 0.2 * L0
