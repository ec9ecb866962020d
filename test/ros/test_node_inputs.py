"""Bad input to the nodes at start and at run time: the terrain's bounds (in leg lengths
of the robot), the start apex inside the ground, wrong parameter types in every node
(one stderr line naming the parameter, the value and the type it takes, exit 2), and the
texts a user reads after a fault and at the start gate.  The processes are started as a
user starts them (``python -m slip_ros.nodes.X --ros-args ...``, real signals)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time

import pytest
from support.domains import quiet_domain_id
from support.processes import node_command, ros_args

from slip_ros.model.terrain import (
    MAX_EXTENT,
    MAX_FILE_BYTES,
    MAX_GROUND,
    MAX_STEPS,
    MIN_PIECE,
    Terrain,
)
from slip_ros.nodes.sim.params import world_error
from slip_ros.nodes.sim.world import check_start_apex, parse_terrain

pytestmark = pytest.mark.ros

L0 = 0.275  # the paper's leg length, m (the sim's default)
LONG_NUMBER = re.compile(r"\d{20,}")


def one_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in text and not LONG_NUMBER.search(text), text
    return lines[0]


# --- the bounds, without ROS -----------------------------------------------------------------
@pytest.mark.parametrize(
    "spec, words",
    [
        (
            "random:1e308,0.2,1",
            ["amplitude 1e+308 m", f"+-{MAX_GROUND:g} l0 = +-{MAX_GROUND * L0:g} m"],
        ),
        ("random:1e200,0.2,1", ["amplitude 1e+200 m", "ground height bound"]),
        (
            "random:0.03,1e-320,1",
            ["block_length", f"at least {MIN_PIECE:g} l0 = {MIN_PIECE * L0:g} m"],
        ),
        ("random:0.03,0.2,1,1e308", ["start + length 1e+308 m", f"+-{MAX_EXTENT:g} l0"]),
        ("random:0.03,0.2,1,10,-1e308", ["start -1e+308 m", "extent bound"]),
        ("random:0.03,0.2,1,inf", ["length must be finite"]),
        ("random:nan,0.2,1", ["amplitude must be finite"]),
        (
            "random:0.03,0.2,4294967296",
            ["SEED must be an integer in [0, 4294967295]", "4294967296"],
        ),
        ("random:0.03,0.2,-1", ["SEED must be an integer in [0, 4294967295]"]),
        ("random:0.03,0.003,1,100", ["makes 33334 blocks", f"at most {MAX_STEPS - 1}"]),
    ],
)
def test_random_terrain_numbers_beyond_the_bounds_are_refused(spec, words):
    with pytest.raises(ValueError) as info:
        parse_terrain(spec, L0)
    text = one_line(str(info.value))
    assert text.startswith(f"terrain {spec!r}: ") and all(w in text for w in words), text


def test_random_terrain_at_its_bounds_is_taken():
    amplitude, block = MAX_GROUND * L0, MIN_PIECE * L0
    t = parse_terrain(f"random:{amplitude!r},{block!r},{2**32 - 1},{block * (MAX_STEPS - 1)!r}", L0)
    assert t.edges.size == MAX_STEPS and max(abs(t.heights)) <= amplitude
    assert t.edges[1] - t.edges[0] == pytest.approx(block, rel=1e-12)
    far = parse_terrain(f"random:0.01,1.0,3,10,{MAX_EXTENT * L0 - 10!r}", L0)
    assert far.edges[-1] == pytest.approx(MAX_EXTENT * L0)
    # the same numbers for a robot with a shorter leg are beyond its bounds
    with pytest.raises(ValueError, match="ground height bound"):
        parse_terrain(f"random:{amplitude!r},0.2,1", L0 / 2)


def test_steps_files_beyond_the_bounds_are_refused(tmp_path):
    def refused(steps, *words):
        path = tmp_path / "t.yaml"
        path.write_text(f"steps: {steps}\n")
        with pytest.raises(ValueError) as info:
            parse_terrain(str(path), L0)
        text = one_line(str(info.value))
        assert text.startswith(f"terrain file {path}: ") and all(w in text for w in words), text

    refused("[[0.8, 1e300]]", "step 1 (x = 0.8 m): height 1e+300 m", "+-1.375 m")
    refused("[[0.8, 0.02], [1.0, -1.5]]", "step 2 (x = 1 m): height -1.5 m", "ground height bound")
    refused(f"[[{MAX_EXTENT * L0 * 1.001!r}, 0.1]]", "extent bound +-10000 l0 = +-2750 m")
    refused(
        "[[0.8, 0.02], [0.801, 0.0]]", "0.001 m apart", f"at least {MIN_PIECE:g} l0 = 0.00275 m"
    )
    # at the bounds: taken
    path = tmp_path / "ok.yaml"
    path.write_text(
        f"steps: [[0.8, {MAX_GROUND * L0!r}], [{0.8 + MIN_PIECE * L0!r}, "
        f"{-MAX_GROUND * L0!r}], [{MAX_EXTENT * L0!r}, 0.0]]\n"
    )
    assert parse_terrain(str(path), L0).edges.size == 3
    # a file too long to be a terrain is not read
    big = tmp_path / "big.yaml"
    big.write_text("steps: []\n" + "#" * MAX_FILE_BYTES)
    with pytest.raises(ValueError, match=f"at most {MAX_FILE_BYTES}"):
        parse_terrain(str(big), L0)


def test_model_bounds_in_leg_lengths():
    """Terrain.check_bounds in l0 (leg_length 1): the same bounds as above, in the
    terrain's own units."""
    Terrain.steps([[0.5, MAX_GROUND], [0.5 + MIN_PIECE, -MAX_GROUND]]).check_bounds()
    with pytest.raises(ValueError, match="ground height bound"):
        Terrain.steps([[0.5, MAX_GROUND * 1.0001]]).check_bounds()
    with pytest.raises(ValueError, match=f"{MAX_STEPS + 1} steps, at most {MAX_STEPS}"):
        Terrain.steps([[x, 0.0] for x in range(MAX_STEPS + 1)]).check_bounds()
    with pytest.raises(ValueError, match="seed"):
        Terrain.random_blocks(0.1, 0.5, 10.0, seed=2**32)


def test_start_apex_inside_the_ground(tmp_path):
    path = tmp_path / "raised.yaml"
    path.write_text("steps: [[-1.0, 0.5]]\n")
    terrain = parse_terrain(str(path), L0)  # within the bounds: the ground is 0.5 m
    reason = check_start_apex(terrain, 0.35)
    assert reason and "0.35 m is inside the ground" in reason and "0.5 m under it" in reason
    assert check_start_apex(terrain, 0.9) is None
    assert check_start_apex(None, 0.35) is None
    text = world_error(str(path), L0, 0.35)
    assert text.startswith(f"terrain {str(path)!r}: the start apex height 0.35 m"), text
    assert world_error(str(path), L0, 0.9) is None
    # a leg too short for the ground's height: the bound moves with leg_length
    assert "ground height bound" in world_error(str(path), 0.05, 0.9)


# --- the nodes at start: one stderr line, exit 2 ---------------------------------------------
@pytest.fixture(scope="module")
def domain():
    """A quiet ROS domain for the processes of this module."""
    return str(quiet_domain_id(161, 200))


def run_node(domain, module, *args, timeout=90):
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    return subprocess.run(
        node_command(module, *args),
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        start_new_session=True,
    )


@pytest.mark.parametrize(
    "module, pre, name, value, given, takes",
    [
        ("sim", [], "speed", "abc", "a string", "a number"),
        ("sim", [], "noise_seed", "1.5", "a number", "an integer"),
        ("sim", [], "terrain", "5", "an integer", "a string"),
        ("sim", [], "on_fault", "1.0", "a number", "a string"),
        ("sim", [], "fallback", "3", "an integer", "a string"),
        ("planner", [], "target_speed", "abc", "a string", "a number"),
        ("planner", [], "use_terrain", "3", "an integer", "a boolean"),
        ("recorder", [], "chunk_size", "abc", "a string", "an integer"),
        ("replay", ["/no/such/bag"], "rate", "abc", "a string", "a number"),
        ("bringup", [], "speed", "abc", "a string", "a number"),
        ("bringup", [], "max_strides", "1.5", "a number", "an integer"),
        ("bringup", [], "use_terrain", "abc", "a string", "a boolean"),
        ("bringup", [], "output", "5", "an integer", "a string"),
    ],
)
def test_wrong_parameter_type_at_start_is_one_line(domain, module, pre, name, value, given, takes):
    done = run_node(domain, module, *pre, "--ros-args", "-p", f"{name}:={value}")
    line = one_line(done.stderr)
    assert done.returncode == 2, (done.returncode, done.stderr)
    said = f"{module}: error: parameter {name}:={value} is {given}; {name} takes {takes}"
    assert line.startswith(said), line
    assert not done.stdout.strip(), done.stdout


@pytest.mark.parametrize(
    "value, words",
    [
        (
            "random:1e308,0.2,1",
            "amplitude 1e+308 m is beyond the ground height bound +-5 l0 = +-1.375 m",
        ),
        ("random:0.03,0.2,1,1e308", "start + length 1e+308 m is beyond the extent bound"),
        ("random:0.03,1e-320,1", "block_length must be at least 0.01 l0 = 0.00275 m"),
        ("STEPS_1E300", "height 1e+300 m (3.63636e+300 l0) is beyond the ground height bound"),
        ("STEPS_INSIDE", "the start apex height 0.35 m is inside the ground"),
    ],
)
def test_terrain_refused_at_start_is_one_line(domain, tmp_path, value, words):
    if value.startswith("STEPS"):
        path = tmp_path / "steps.yaml"
        huge = value == "STEPS_1E300"
        path.write_text("steps: [[0.8, 1e300]]\n" if huge else "steps: [[-1.0, 0.5]]\n")
        value = str(path)
    done = run_node(domain, "sim", *ros_args(terrain=value))
    line = one_line(done.stderr)
    assert done.returncode == 2, done.stderr
    assert line.startswith(f"sim: error: parameter terrain:={value} refused: "), line
    assert words in line, line


def test_params_file_that_is_not_there_is_one_line(domain):
    for module in ("sim", "bringup"):
        done = run_node(domain, module, "--ros-args", "--params-file", "/no/such.yaml")
        line = one_line(done.stderr)
        assert done.returncode == 2 and "/no/such.yaml" in line, line
        assert line.startswith(f"{module}: error:"), line


# --- the texts after a fault and at the start gate --------------------------------------------
class Output:
    """The merged output of a process, read line by line in a thread."""

    def __init__(self, proc):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc):
        for line in proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pattern, timeout=60.0) -> str:
        """The first line matching ``pattern`` (AssertionError after ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if re.search(pattern, line):
                    return line
            if not self._thread.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f"no line matching {pattern!r}:\n" + "\n".join(self.lines)[-3000:])


def start_node(domain, module, *args):
    env = dict(os.environ, ROS_DOMAIN_ID=domain, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        node_command(module, *args),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def stop(proc) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait(timeout=10)


@pytest.mark.parametrize(
    "on_fault, namespace, says",
    [
        (
            "stop",
            None,
            "the sim is halted (on_fault=stop); /sim/reset restarts it from the start apex",
        ),
        ("stop", "/robot1", "the sim is halted (on_fault=stop); /robot1/sim/reset restarts it"),
        ("reset", None, "on_fault=reset, restarting from the start apex"),
    ],
)
def test_the_fault_message_says_what_the_sim_does_next(domain, on_fault, namespace, says):
    """A start apex too low for the leg (the foot below the ground at the apex): the first
    stride fails; the ERROR says whether the sim halts (and which service restarts it) or
    restarts."""
    args = [
        *ros_args(
            height=0.2,
            touchdown_angle=0.1,
            real_time_factor=0.0,
            command_timeout=0.01,
            on_fault=on_fault,
        ),
    ]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    proc = start_node(domain, "sim", *args)
    out = Output(proc)
    try:
        line = out.wait_for(r"stride 0 failed")
        assert "ERROR" in line, line
        assert line.endswith(says) if namespace is None else says in line, line
        if on_fault == "reset":
            out.wait_for(r"reset to the start apex", timeout=10.0)
    finally:
        assert stop(proc) == 0, out.lines


def test_start_gate_names_the_remapped_apex_topic(domain):
    """With /slip/apex remapped, the start gate's log names the topic it waited on."""
    import rclpy
    from nav_msgs.msg import Odometry

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(domain))
    node = rclpy.create_node("gate_listener", context=context)
    node.create_subscription(Odometry, "/robot_a/apex", lambda msg: None, 10)
    proc = start_node(
        domain,
        "sim",
        "--ros-args",
        "-r",
        "/slip/apex:=/robot_a/apex",
        "-p",
        "wait_for_subscribers:=1",
        "-p",
        "real_time_factor:=0.0",
        "-p",
        "command_timeout:=0.01",
        "-p",
        "max_strides:=1",
    )
    out = Output(proc)
    try:
        line = out.wait_for(r"start: ")
        assert "start: 1 subscribers of /robot_a/apex matched" in line, line
        assert "/slip/apex" not in line, line
    finally:
        stop(proc)
        node.destroy_node()
        rclpy.shutdown(context=context)
