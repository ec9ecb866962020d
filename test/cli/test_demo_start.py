"""`slip-ros demo` starts at once: it runs as a user runs it (the console script, a real
process on a quiet ROS domain) and its own log shows the first service call answered
right after the nodes are up, not after a wait for a message that cannot arrive."""

import os
import re
import shutil
import subprocess
import sys

import pytest
from support.domains import quiet_domain_id

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SLIP_ROS = shutil.which("slip-ros", path=os.path.dirname(sys.executable)) or shutil.which(
    "slip-ros"
)
#: a ROS log line: [LEVEL] [stamp s] [node]: text
LOG = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)$", re.M)
#: s between the recorder's "recording" and the planner's answer to the first call: about
#: 0.3 s here; the demo used to wait 10 s for the planner's latched /slip/behavior before
#: anything spun, so it always ran out.  A hang guard, not a timing target (that is
#: bench/bench_startup.py's).
FIRST_ANSWER_GUARD = 5.0


def test_demo_answers_its_first_call_right_after_the_start(tmp_path):
    assert SLIP_ROS, "the slip-ros console script is not installed (pip install -e .)"
    env = dict(os.environ, ROS_DOMAIN_ID=str(quiet_domain_id(120, 159)), MPLBACKEND="Agg")
    try:
        done = subprocess.run(
            [SLIP_ROS, "demo", "--script", "run:3,jump:2", "--output", str(tmp_path / "bag")],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
            start_new_session=True,
        )
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"slip-ros demo still running after {exc.timeout} s")
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-3000:]
    lines = [(float(stamp), node, text) for _, stamp, node, text in LOG.findall(out)]
    ready = [t for t, node, text in lines if node == "recorder" and text.startswith("recording ")]
    answered = [t for t, node, text in lines if node == "planner" and text.startswith("run: ")]
    assert ready and answered, out[-3000:]
    assert 0.0 <= answered[0] - ready[0] < FIRST_ANSWER_GUARD, out[-3000:]
    # every stride line names its behaviour: the planner's latched /slip/behavior came first
    strides = re.findall(r"^stride +(\d+) .*? (\S+) +apex ", done.stdout, re.M)
    assert strides and all(name != "?" for _, name in strides), done.stdout[-3000:]
    assert "-- /planner/run: ok" in done.stdout and "-- /planner/jump: ok" in done.stdout
