"""The `slip-ros` offline tools run as a user runs them (the installed console script in a
subprocess): bad numbers refused in one line with exit status 2, no hang, no unbounded
work, the output path checked before the work, one default per help line."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SLIP_ROS = shutil.which("slip-ros", path=os.path.dirname(sys.executable)) or shutil.which(
    "slip-ros"
)


def run(*args, timeout=60, cwd=None):
    """slip-ros ARGS; a run past ``timeout`` s fails the test (the hang guard)."""
    assert SLIP_ROS, "the slip-ros console script is not installed (pip install -e .)"
    try:
        return subprocess.run(
            [SLIP_ROS, *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=cwd,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"slip-ros {' '.join(args)} still running after {timeout} s")


def one_line_error(done, *words):
    assert done.returncode == 2, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert "error:" in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# --- the two reported hangs: a timed guard --------------------------------------------


@pytest.mark.parametrize(
    "args,words",
    [
        (["simulate", "--speed", "1e155", "--strides", "2"], ["1e+155", "164.2 m/s"]),
        (["simulate", "--speed", "1e155", "--strides", "2", "--angle", "10"], ["1e+155"]),
        (["fixed-point", "--speed", "1e300", "--height", "0.35"], ["1e+300", "5000 g*l0"]),
    ],
)
def test_reported_hangs_end_at_once_with_the_limit(args, words):
    one_line_error(run(*args, timeout=20), *words)


# --- every numeric option: NaN, inf, negative, huge -----------------------------------

BAD = [
    (["simulate", "--speed", "nan"], ["--speed nan", "finite"]),
    (["simulate", "--speed", "inf"], ["--speed inf", "finite"]),
    (["simulate", "--speed", "-1e200"], ["-1e+200", "beyond"]),
    (["simulate", "--speed", "-inf"], ["--speed -inf", "finite"]),
    (["fixed-point", "--speed", "-NaN"], ["--speed nan"]),
    (["simulate", "--height", "-1"], ["--height -1", "positive"]),
    (["simulate", "--height", "0"], ["positive"]),
    (["simulate", "--height", "1e9"], ["1e+09", "1375 m"]),
    (["simulate", "--height", "nan"], ["nan"]),
    (["simulate", "--angle", "90"], ["--angle 90", "(-90, 90)"]),
    (["simulate", "--angle", "nan"], ["--angle nan"]),
    (["simulate", "--angle", "-1e300"], ["(-90, 90)"]),
    (["simulate", "--strides", "1000000000"], ["--strides 1000000000", "10000"]),
    (["simulate", "--strides", "0"], ["--strides 0"]),
    (["simulate", "--strides", "-5"], ["--strides -5"]),
    (["simulate", "--mass", "-1"], ["mass", "-1"]),
    (["simulate", "--mass", "nan"], ["mass", "nan"]),
    (["simulate", "--stiffness", "inf"], ["stiffness", "inf"]),
    (["simulate", "--stiffness", "1e300"], ["relative stiffness", "1e+06"]),
    (["simulate", "--leg-length", "0"], ["leg_length"]),
    (["simulate", "--gravity", "-9.81"], ["gravity"]),
    (["simulate", "--cof", "nan"], ["cof", "nan"]),
    (["fixed-point", "--speed", "nan"], ["--speed nan"]),
    (["fixed-point", "--height", "inf"], ["--height inf"]),
    (["fixed-point", "--height", "-0.3"], ["positive"]),
    (["fixed-point", "--mass", "1e-300"], ["relative stiffness"]),
    (["table2", "--mass", "0"], ["mass"]),
    (["table2", "--gravity", "inf"], ["gravity"]),
    (["table2", "--leg-length", "1e-9"], ["Table II column", "beyond"]),
    (["table", "build", "--out", "OUT", "--mass", "nan"], ["mass", "nan"]),
    (["table", "build", "--out", "OUT", "--stiffness", "1e300"], ["relative stiffness"]),
    (["figures", "--out", "OUT", "--grid", "100000000"], ["--grid 100000000", "1000"]),
    (["figures", "--out", "OUT", "--grid", "-1"], ["--grid -1"]),
    (["figures", "--out", "OUT", "--height", "1e9"], ["--height 1e+09", "beyond"]),
    (["figures", "--out", "OUT", "--height", "nan"], ["--height nan"]),
    (["figures", "--out", "OUT", "--obstacle-height", "inf"], ["obstacle height", "inf"]),
    (["figures", "--out", "OUT", "--mass", "-4"], ["mass"]),
    (["demo", "--script", "run:1000000000"], ["run:1000000000", "10000"]),
    (["demo", "--script", "run:-3"], ["run:-3"]),
    (["demo", "--script", "speed=fast:3"], ["speed=fast:3", "'fast'", "not a number"]),
    (["demo", "--script", "speed=nan:3"], ["speed=nan:3", "not finite"]),
    (["demo", "--script", "passive=1:3"], ["passive=1:3", "takes no value"]),
    (["analyze", "OUT", "--map-grid", "100000000"], ["--map-grid 100000000", "1000"]),
    (["analyze", "OUT", "--map-grid", "3"], ["--map-grid 3", "10"]),
    (["analyze", "OUT", "--period-tol", "nan"], ["--period-tol", "nan"]),
    (["simulate", "--speed", "abc"], ["--speed", "'abc'", "--help"]),
    (["fixed-point", "--bogus"], ["--bogus"]),
]


@pytest.mark.parametrize("args,words", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_numbers_are_one_line_errors(tmp_path, args, words):
    args = [str(tmp_path / "out.npz") if a == "OUT" else a for a in args]
    one_line_error(run(*args, timeout=30, cwd=tmp_path), *words)
    assert not (tmp_path / "out.npz").exists()  # refused before any work


def test_simulate_keeps_working_at_the_limit_of_strides():
    done = run("simulate", "--strides", "10000", "--json", "--angle", "30", timeout=60)
    # a 30 deg touchdown from 1 m/s does not last long: the run ends at its first failure
    assert done.returncode == 1 and '"outcome"' in done.stdout, done.stderr


# --- output path checked first --------------------------------------------------------


@pytest.mark.parametrize(
    "out,words",
    [
        ("/proc/foo/t.npz", ["/proc/foo", "does not exist"]),
        ("/proc/t.npz", ["/proc", "cannot write"]),
        ("DIR", ["is a directory"]),
    ],
)
def test_table_build_checks_its_output_before_the_build(tmp_path, out, words):
    out = str(tmp_path) if out == "DIR" else out
    one_line_error(run("table", "build", "--out", out, "--no-progress", timeout=15), *words)


def test_table_build_refuses_to_overwrite(tmp_path):
    out = tmp_path / "t.npz"
    out.write_bytes(b"keep")
    one_line_error(run("table", "build", "--out", str(out), timeout=15), "exists", "--force")
    assert out.read_bytes() == b"keep"


# --- table show on what is not a table ------------------------------------------------


def test_table_show_on_random_bytes_and_on_a_directory(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(np.random.default_rng(0).bytes(4096))
    line = one_line_error(run("table", "show", str(junk)), "not a lookup table", ".npz")
    assert "pickle" not in line
    one_line_error(run("table", "show", str(tmp_path)), "is a directory")
    one_line_error(run("table", "show", str(tmp_path / "absent.npz")), "does not exist")


# --- help: one default per option -----------------------------------------------------


@pytest.mark.parametrize(
    "command",
    [
        ["simulate"],
        ["fixed-point"],
        ["table2"],
        ["figures"],
        ["table", "build"],
        ["table", "show"],
        ["demo"],
    ],
)
def test_help_states_each_default_once(command):
    done = run(*command, "--help")
    assert done.returncode == 0, done.stderr
    text = re.sub(r"\s+", " ", done.stdout)
    # every "default" in the help text belongs to a different option
    entries = re.split(r" (?=--?[a-z][a-z-]* )", text)
    for entry in entries:
        assert entry.lower().count("default") <= 1, entry
    assert "(default: None)" not in text and "(default: False)" not in text


def test_help_states_the_apex_limits():
    text = re.sub(r"\s+", " ", run("simulate", "--help").stdout)
    assert "5000 g*l0" in text and "164 m/s" in text and "1 to 10000" in text


# --- the demo numbers strides as `slip-ros analyze` does --------------------------------


@pytest.mark.ros
def test_demo_numbers_strides_from_0_like_analyze(capsys):
    """analysis.strides: stride k starts at the k-th recorded apex, 0 the first.  The demo's
    print-out of a touchdown names the stride of the apex before it."""
    import threading
    from collections import deque
    from types import SimpleNamespace as NS

    from slip_ros.analysis.stride_table import COLUMNS
    from slip_ros.cli.demo import _Client

    assert "0 = first recorded apex" in COLUMNS["stride"][1]

    def msg(t, v=1.0, z=0.35):
        stamp = NS(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
        return NS(
            header=NS(stamp=stamp),
            twist=NS(twist=NS(linear=NS(x=v))),
            pose=NS(pose=NS(position=NS(z=z), orientation=None)),
        )

    client = _Client.__new__(_Client)  # the callbacks alone, without a node
    client.quiet, client.cv, client.apexes, client.behavior = False, threading.Condition(), 0, "run"
    client.recent, client._angle = deque(maxlen=8), lambda q: 0.1
    client.thrusts, client.leg_length = {}, 0.275
    for k in range(3):
        client._on_apex(msg(0.3 * k))
        if k == 1:  # a /slip/leg_command for stride 1, stamped at its apex
            leg = msg(0.3 * k)
            leg.name, leg.position = ["leg_angle", "leg_length"], [0.1, 0.275 * 1.03]
            client._on_leg_command(leg)
        client._on_touchdown(msg(0.3 * k + 0.1))
    lines = capsys.readouterr().out.splitlines()
    assert [int(line.split()[1]) for line in lines] == [0, 1, 2]
    assert [line.split("thrust")[1].strip() for line in lines] == ["+0.0000", "+0.0300", "+0.0000"]


@pytest.mark.ros
def test_demo_script_values_set_the_behaviours_parameters():
    from slip_ros.cli.demo import DEFAULT_SCRIPT, parse_script

    assert parse_script("run:2,speed=2.0:6,height=0.45:5,jump=0.5,shuttle=1.5:8") == [
        ("run", 2, None),
        ("speed", 6, ("target_speed", 2.0)),
        ("height", 5, ("target_height", 0.45)),
        ("jump", 5, ("jump_height", 0.5)),
        ("shuttle", 8, ("shuttle_speed", 1.5)),
    ]
    steps = parse_script(DEFAULT_SCRIPT)  # the default speeds up, climbs, slows back down
    energy = [(name, setting[1]) for name, _, setting in steps if setting is not None]
    assert energy == [("speed", 2.0), ("height", 0.45), ("speed", 1.0), ("height", 0.35)]
