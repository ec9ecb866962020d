"""The package driven only through the real `ros2` command line, as a ROS user does.

One `colcon build` of the repository (the colcon_workspace fixture), then every command runs
in `bash -c 'source install/setup.bash && ...'`: sim, planner and recorder as three
`ros2 run` processes, each in its own process group, stopped with Ctrl-C (SIGINT to the
group); behaviours by `ros2 service call`, parameters by `ros2 param set/get`, the
streams by `ros2 topic echo/hz`.  Needs the ros2 CLI (../shared/ros2cli, see
support.colcon.ros2cli_missing): skipped without it, failed without it under CI=true.
"""

import re
import time

import pytest
from support.bags import LOSS, check_bag
from support.ros2cli import call, echo_once, param_dump, param_get, param_set

pytestmark = pytest.mark.ros

BEHAVIOURS = [
    "run",
    "jump",
    "clear_obstacle",
    "reverse",
    "shuttle",
    "passive",
    "target",
    "speed",
    "height",
    "hold_energy",
]
NODE_EXECUTABLES = ["sim", "planner", "recorder"]


class Nodes:
    def __init__(self, cli, sim, planner, recorder, bag, early_answer):
        self.cli, self.sim, self.planner, self.recorder = cli, sim, planner, recorder
        self.bag, self.early_answer = bag, early_answer

    def assert_alive(self, after: str) -> None:
        for proc in (self.sim, self.planner, self.recorder):
            assert proc.alive(), (
                f"{proc.command} exited ({proc.popen.returncode}) after {after}:\n"
                f"{proc.output()[-3000:]}"
            )


@pytest.fixture(scope="module")
def nodes(ros_cli, tmp_path_factory):
    """`ros2 run slip_ros planner`, then (after one request it must refuse: no apex yet)
    `ros2 run slip_ros sim` and `ros2 run slip_ros recorder`, all with their defaults."""
    cli = ros_cli
    bag = tmp_path_factory.mktemp("cli_bag") / "bag"
    recorder = cli.start(f"ros2 run slip_ros recorder --ros-args -p output:={bag}", "recorder")
    planner = cli.start("ros2 run slip_ros planner", "planner")
    early = call(cli, "jump")  # waits for the service, then asks before any apex
    sim = cli.start("ros2 run slip_ros sim", "sim")
    echo_once(cli, "/slip/apex", timeout=30)
    yield Nodes(cli, sim, planner, recorder, bag, early)
    for proc in (sim, planner, recorder):
        if not proc._out.closed:
            proc.stop()


# --- no nodes needed -------------------------------------------------------------------------
def test_pkg_executables(ros_cli):
    done = ros_cli.run("ros2 pkg executables slip_ros", timeout=30)
    assert done.returncode == 0, done.stdout
    listed = sorted(line.split() for line in done.stdout.splitlines() if line.strip())
    assert listed == sorted(
        ["slip_ros", exe] for exe in ["sim", "planner", "recorder", "replay", "analyze", "bringup"]
    ), done.stdout


@pytest.mark.parametrize("executable", NODE_EXECUTABLES)
def test_unknown_ros_argument_is_one_line(ros_cli, executable):
    done = ros_cli.run(f"ros2 run slip_ros {executable} --ros-args --bogus", timeout=30)
    # ros2 run adds its own "[ros2run]: Process exited with failure N"
    lines = [
        line
        for line in done.stdout.splitlines()
        if line.strip() and not line.startswith("[ros2run]")
    ]
    assert done.returncode not in (0, None), done.stdout
    assert "Traceback" not in done.stdout and len(lines) == 1, done.stdout
    assert "--bogus" in lines[0], lines


@pytest.mark.parametrize(
    "executable, args, words",
    [
        ("sim", "-p speed:=abc", "parameter speed:=abc is a string; speed takes a number"),
        ("sim", "-p noise_seed:=1.5", "noise_seed:=1.5 is a number; noise_seed takes an integer"),
        ("sim", "-p terrain:=random:1e308,0.2,1", "amplitude 1e+308 m is beyond the ground height"),
        (
            "planner",
            "-p use_terrain:=3",
            "use_terrain:=3 is an integer; use_terrain takes a boolean",
        ),
        (
            "recorder",
            "-p chunk_size:=abc",
            "chunk_size:=abc is a string; chunk_size takes an integer",
        ),
        ("replay", "-p rate:=abc", "parameter rate:=abc is a string; rate takes a number"),
        (
            "bringup",
            "-p max_strides:=1.5",
            "max_strides:=1.5 is a number; max_strides takes an integer",
        ),
    ],
)
def test_bad_parameter_at_start_is_one_line_exit_2(ros_cli, tmp_path, executable, args, words):
    """`ros2 run` with a wrong-typed (or refused) parameter: one line naming it, exit 2."""
    bag = f" {tmp_path / 'no_bag'}" if executable == "replay" else ""
    done = ros_cli.run(f"ros2 run slip_ros {executable}{bag} --ros-args {args}", timeout=60)
    lines = [
        line
        for line in done.stdout.splitlines()
        if line.strip() and not line.startswith("[ros2run]")
    ]
    assert done.returncode == 2, done.stdout
    assert "Traceback" not in done.stdout and len(lines) == 1, done.stdout
    assert lines[0].startswith(f"{executable}: error: ") and words in lines[0], lines


# --- sim, planner, recorder as three `ros2 run` processes ------------------------------------
def test_request_before_first_apex_refused(nodes):
    ok, message = nodes.early_answer
    assert not ok and "apex" in message, message
    nodes.assert_alive("a request before the first apex")


def test_behaviours_with_refusals_interleaved(nodes):
    """Every behaviour by service call; refusals after successes and successes after
    refusals; the planner answers each and stays up."""
    cli = nodes.cli
    asked = set()

    def expect(behaviour, success, contains=None):
        """Ask; a request refused while a sequence is under way ("busy"), or before the
        sim's first apex has reached the planner (a loaded machine), is asked again, as
        the refusal says."""
        asked.add(behaviour)
        deadline = time.monotonic() + 20
        while True:
            ok, message = call(cli, behaviour)
            nodes.assert_alive(f"/planner/{behaviour} -> {ok}: {message}")
            transient = "(busy)" in message or "no apex received from the sim yet" in message
            if ok or not transient or time.monotonic() > deadline:
                break
            time.sleep(0.3)
        assert ok is success, (
            f"/planner/{behaviour}: expected success={success}, got {ok}: {message}"
        )
        assert message.strip() and "\n" not in message.strip(), message
        if contains:
            assert contains in message, message
        return message

    expect("run", True)
    expect("jump", True)
    assert param_set(cli, "/planner", "obstacle_height", "5.0")[0]
    expect("clear_obstacle", False, contains="clear_obstacle")  # success -> refusal
    assert param_set(cli, "/planner", "obstacle_height", "0.1")[0]
    expect("clear_obstacle", True)  # refusal -> success
    expect("reverse", True)  # now running backwards
    assert param_set(cli, "/planner", "target_speed", "60.0")[0]
    expect("target", False)  # no angle reaches 60 m/s at this energy
    assert param_set(cli, "/planner", "target_speed", "1.0")[0]
    expect("target", True)  # backwards to +1.0 m/s, then run
    # the energy behaviours: the thrust on /slip/leg_command
    assert param_set(cli, "/planner", "target_speed", "1.5")[0]
    expect("speed", True, contains="energy stride")  # 1.0 -> 1.5 m/s, pumping
    assert param_set(cli, "/planner", "target_height", "0.45")[0]
    assert param_set(cli, "/planner", "max_thrust", "0")[0]  # an integer literal
    expect("height", False, contains="actuator_limit")  # success -> refusal
    assert param_set(cli, "/planner", "max_thrust", "0.05")[0]
    expect("height", True)  # refusal -> success
    expect("hold_energy", True, contains="hold_energy every stride")
    expect("shuttle", True)
    expect("passive", True)
    expect("run", True)
    assert asked == set(BEHAVIOURS)


def test_behavior_parameter_names_the_behaviour_in_force(nodes):
    cli = nodes.cli
    ok, message = call(cli, "jump")
    assert ok, message
    assert param_get(cli, "/planner", "behavior") in (
        "jump",
        "run",
    )  # run once the sequence is over
    deadline = time.monotonic() + 8
    while (
        current := param_get(cli, "/planner", "behavior")
    ) != "run" and time.monotonic() < deadline:
        time.sleep(0.3)
    assert current == "run", f"the jump sequence is over, but behavior still reads {current!r}"
    nodes.assert_alive("jump and parameter reads")


def test_param_set_good_bad_and_integer_literal(nodes):
    cli = nodes.cli
    ok, lines = param_set(cli, "/planner", "obstacle_height", "0.12")
    assert ok, lines
    # bad: refused in one line, nothing changes, the node stays up
    for node, name, value in (
        ("/planner", "obstacle_height", "-1.0"),
        ("/planner", "behavior", "fly"),
        ("/sim", "state_rate", "-5.0"),
    ):
        ok, lines = param_set(cli, node, name, value)
        assert not ok and len(lines) == 1 and lines[0].startswith("Setting parameter failed"), lines
        nodes.assert_alive(f"ros2 param set {node} {name} {value}")
    assert param_get(cli, "/planner", "obstacle_height") == pytest.approx(0.12)
    assert param_get(cli, "/planner", "behavior") == "run"
    # an integer literal for a double parameter is taken as that double
    ok, lines = param_set(cli, "/planner", "target_speed", "2")
    assert ok, lines
    value = param_get(cli, "/planner", "target_speed")
    assert isinstance(value, float) and value == 2.0, value


def test_sim_refuses_a_terrain_beyond_its_bounds_and_runs_on(nodes, tmp_path):
    """`ros2 param set /sim terrain ...` with numbers beyond the bounds (which killed the
    sim with an OverflowError) or a start apex inside the ground: refused in one line with
    the value and the bound, the sim runs on with its terrain unchanged."""
    cli = nodes.cli
    huge = tmp_path / "huge.yaml"
    huge.write_text("steps: [[0.8, 1e300]]\n")
    inside = tmp_path / "inside.yaml"
    inside.write_text("steps: [[-1.0, 0.5]]\n")
    cases = [
        (
            "random:1e308,0.2,1",
            "amplitude 1e+308 m is beyond the ground height bound +-5 l0 = +-1.375 m",
        ),
        (
            "random:0.03,0.2,1,1e308",
            "start + length 1e+308 m is beyond the extent bound +-10000 l0",
        ),
        ("random:0.03,1e-320,1", "block_length must be at least 0.01 l0 = 0.00275 m"),
        ("random:1e200,0.2,1", "amplitude 1e+200 m (3.63636e+200 l0) is beyond"),
        (str(huge), "step 1 (x = 0.8 m): height 1e+300 m (3.63636e+300 l0) is beyond"),
        (str(inside), "the start apex height 0.35 m is inside the ground: the terrain is at 0.5 m"),
    ]
    for value, words in cases:
        ok, lines = param_set(cli, "/sim", "terrain", value)
        assert not ok and len(lines) == 1 and lines[0].startswith("Setting parameter failed"), lines
        assert words in lines[0] and not re.search(r"\d{20}", lines[0]), lines
        nodes.assert_alive(f"ros2 param set /sim terrain {value}")
    assert param_dump(cli, "/sim")["terrain"] == ""
    first = echo_once(cli, "/slip/apex")["header"]["stamp"]
    later = echo_once(cli, "/slip/apex")["header"]["stamp"]
    assert (later["sec"], later["nanosec"]) > (first["sec"], first["nanosec"]), (first, later)
    nodes.assert_alive("the refused terrains")


def test_topic_echo_apex(nodes):
    apex = echo_once(nodes.cli, "/slip/apex")
    assert apex["header"]["frame_id"] == "world" and apex["child_frame_id"] == "body"
    p, v = apex["pose"]["pose"]["position"], apex["twist"]["twist"]["linear"]
    assert v["z"] == 0.0 and p["y"] == 0.0 and v["y"] == 0.0, apex
    assert 0.28 < p["z"] < 0.56 and abs(v["x"]) < 4.93, apex
    stamp = apex["header"]["stamp"]
    assert stamp["sec"] + stamp["nanosec"] * 1e-9 > 0


def test_topic_hz_state_is_real_time(nodes):
    """The sim's default is real time: /slip/state at state_rate = 200 Hz of wall time, as
    `ros2 topic hz` sees it.  Never above 210 Hz (lock-step would be thousands); below
    190 Hz only where the CLI's own Python subscriber falls behind on a loaded machine
    (162-179 Hz seen in full runs on a slow host), so 150 Hz is the floor."""
    done = nodes.cli.run("timeout -s INT 8 ros2 topic hz /slip/state --window 400", timeout=30)
    rates = [float(x) for x in re.findall(r"average rate: ([0-9.]+)", done.stdout)]
    assert len(rates) >= 3, done.stdout
    assert 150.0 < rates[-1] < 210.0, done.stdout[-1500:]
    nodes.assert_alive("ros2 topic hz")


def test_ctrl_c_stops_every_node_and_closes_the_bag(nodes):
    """Last in the module: Ctrl-C each process group; exit 0, no traceback, a full bag."""
    nodes.assert_alive("the module's tests")
    codes = {
        proc.command: proc.stop(timeout=20) for proc in (nodes.sim, nodes.planner, nodes.recorder)
    }
    for proc in (nodes.sim, nodes.planner, nodes.recorder):
        out = proc.output()
        assert codes[proc.command] == 0 and not proc.killed, (
            f"{proc.command}: {codes[proc.command]}\n{out[-3000:]}"
        )
        assert "Traceback" not in out, out[-3000:]
    recorder_log = nodes.recorder.output()
    assert "closed bag" in recorder_log and not LOSS.search(recorder_log), recorder_log[-3000:]
    counts, _ = check_bag(nodes.bag, state_rate=200.0)
    assert counts["/slip/apex"] >= 20, counts
