"""`ros2 launch slip_ros slip.launch.py` for real, as a ROS user runs it: arguments,
service calls while it runs, Ctrl-C (SIGINT to the launch's process group), the bag.

Uses the session's colcon workspace and the ros2 CLI (skipped without it, failed without
it under CI=true), one quiet ROS domain for the module.
"""

import re
import time

import pytest
import yaml
from support.bags import LOSS, check_bag
from support.ros2cli import call, echo_once, param_dump, param_get
from support.stopping import EXIT_GUARD, mcap_summary, stop_timed, wait_for_output

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LAUNCH = "ros2 launch slip_ros slip.launch.py"


def report_duration(bag) -> float:
    """The bag's duration (s of sim time) from its metadata.yaml."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info["duration"]["nanoseconds"] * 1e-9


def missed(report) -> dict:
    """The topics with messages the recorder reports missed at the start: none, the sim's
    and the planner's alike (the sim waits for the planner and the recorder to subscribe
    to /slip/apex, the planner for the sim and the recorder to subscribe to its topics)."""
    return {t: n for t, n in report["missed_at_start"].items() if n}


def stop_launch(launch, timeout=30.0) -> str:
    """Ctrl-C the launch's process group; it and its nodes end cleanly, without traceback."""
    code = launch.stop(timeout=timeout)
    out = launch.output()
    assert code == 0 and not launch.killed, (
        f"{launch.command}: exit {code}, killed {launch.killed}\n{out[-4000:]}"
    )
    assert "Traceback" not in out, out[-4000:]
    for node in ("sim", "planner"):
        assert f"[{node}-" in out and "process has died" not in out, out[-4000:]
    return out


#: what the sim logs once the planner and the recorder subscribed and it starts stepping
SIM_STARTS = "subscribers of /slip/apex matched"
LAUNCHED = ("sim", "planner", "recorder")
#: a line a launched node printed (launch's own lines start "[INFO] [launch]" and so on)
NODE_LINE = r"\[(sim|planner|recorder)-\d+\] "


def test_ctrl_c_ten_times_every_process_finishes_cleanly(ros_cli, tmp_path):
    """Ten launches with the recorder, each stopped by Ctrl-C to the launch's process group
    a moment after the sim started (0.1 to 1.9 s, real time and lock-step in turn): every
    process "finished cleanly", the group gone within EXIT_GUARD s of the signal, the bag
    closed with its MCAP summary, no ERROR and no warning line."""
    took = []
    for i in range(10):
        bag = tmp_path / f"bag{i}"
        rate = ("1.0", "0.0")[i % 2]
        launch = ros_cli.start(
            f"{LAUNCH} output:={bag} real_time_factor:={rate}", f"launch_ctrl_c_{i}"
        )
        wait_for_output(launch, SIM_STARTS)
        time.sleep(0.1 + 0.2 * i)  # the run: stopped at another moment each time
        took.append(stop_timed(launch))
        out = launch.output()
        where = f"launch {i} (real_time_factor {rate}): stopped in {took[-1]:.2f} s\n{out[-4000:]}"
        assert launch.popen.returncode == 0 and not launch.killed, where
        assert took[-1] < EXIT_GUARD, where
        for name in LAUNCHED:
            assert re.search(rf"\[INFO\] \[{name}-\d+\]: process has finished cleanly", out), where
        assert not [line for line in out.splitlines() if "ERROR" in line], where
        node_warnings = [
            line for line in out.splitlines() if re.match(NODE_LINE, line) and "[WARN]" in line
        ]
        assert not node_warnings, where
        assert "Traceback" not in out and "closed bag" in out, where
        summary = mcap_summary(bag)
        assert summary is not None and summary.statistics.message_count > 0, where
    print("launch + Ctrl-C, exit after the signal: " + ", ".join(f"{t:.2f}" for t in took) + " s")


def test_launch_real_time_with_arguments(ros_cli, tmp_path):
    """Real time by default; launch arguments reach the nodes; behaviours by service call
    while it runs; Ctrl-C closes a complete bag."""
    bag = tmp_path / "bag"
    launch = ros_cli.start(
        f"{LAUNCH} output:={bag} record:=true speed:=1.2 height:=0.36 "
        "target_speed:=0.8 state_rate:=100.0",
        "launch_rt",
    )
    echo_once(ros_cli, "/slip/apex", timeout=40)
    sim = param_dump(ros_cli, "/sim")
    assert (sim["real_time_factor"], sim["speed"], sim["height"], sim["state_rate"]) == (
        1.0,
        1.2,
        0.36,
        100.0,
    ), sim
    assert sim["mass"] == 4.0, sim  # from the parameter file
    assert param_get(ros_cli, "/planner", "target_speed") == 0.8
    assert launch.alive(), launch.output()[-3000:]
    ok, message = call(ros_cli, "jump")
    assert ok, message
    time.sleep(2.0)
    ok, message = call(ros_cli, "target")
    assert ok and "+0.8000 m/s" in message, message
    time.sleep(1.5)
    assert launch.alive(), launch.output()[-3000:]
    out = stop_launch(launch)
    assert "closed bag" in out and not LOSS.search(out), out[-4000:]
    counts, report = check_bag(bag, state_rate=100.0)
    assert counts["/slip/apex"] >= 8, counts  # real time: about 2.8 strides a second
    assert not missed(report), report  # the start waits for the recorder


def test_launch_lock_step_runs_fast(ros_cli, tmp_path):
    """real_time_factor:=0 with the recorder in its own process: lock-stepped, lossless
    and fast -- not one stride per Fast DDS heartbeat (about 3 s)."""
    bag = tmp_path / "bag"
    launch = ros_cli.start(f"{LAUNCH} output:={bag} real_time_factor:=0.0", "launch_lockstep")
    echo_once(ros_cli, "/slip/apex", timeout=40)
    started = time.monotonic()
    time.sleep(6.0)
    assert launch.alive(), launch.output()[-3000:]
    ok, message = call(ros_cli, "reverse")
    assert ok, message
    wall = time.monotonic() - started
    out = stop_launch(launch)
    assert "closed bag" in out and not LOSS.search(out), out[-4000:]
    counts, report = check_bag(bag, state_rate=200.0)
    # a stride is 0.36 s of sim time: real time would give about 3 strides a second, one
    # per heartbeat 0.3; lock-step gives about 27 here, quiet, and well over 5 under load
    assert counts["/slip/apex"] >= 5 * wall, f"{counts['/slip/apex']} strides in {wall:.1f} s wall"
    # the start waits for the recorder: the bag has every topic from the first stride,
    # a command every stride
    assert not missed(report), report
    assert counts["/slip/touchdown_angle"] >= counts["/slip/apex"] - 1, (counts, report)


def test_launch_without_recorder(ros_cli, tmp_path):
    bag = tmp_path / "bag"
    launch = ros_cli.start(
        f"{LAUNCH} record:=false output:={bag} behavior:=passive", "launch_norec"
    )
    echo_once(ros_cli, "/slip/apex", timeout=40)
    nodes = set()
    deadline = time.monotonic() + 20
    while not {"/sim", "/planner"} <= nodes and time.monotonic() < deadline:
        done = ros_cli.run("ros2 node list --no-daemon --spin-time 2", timeout=20)
        nodes = {line.strip() for line in done.stdout.splitlines() if line.strip()}
    assert nodes == {"/sim", "/planner"}, nodes
    assert param_get(ros_cli, "/planner", "behavior") == "passive"
    out = stop_launch(launch)
    assert "[recorder" not in out and not bag.exists(), out[-3000:]


@pytest.mark.parametrize(
    "argument",
    [
        "speed:=fast",
        "real_time_factor:=x",
        "params_file:=/no/such.yaml",
        "use_terrain:=maybe",
        "noise_seed:=1.5",
    ],
)
def test_launch_bad_argument_one_line(ros_cli, argument):
    """A bad argument, a params_file that is not there: one line, no node started."""
    done = ros_cli.run(f"{LAUNCH} {argument}", timeout=40)
    assert done.returncode not in (0, None), done.stdout
    assert "Traceback" not in done.stdout, done.stdout
    errors = [line for line in done.stdout.splitlines() if "ERROR" in line]
    assert len(errors) == 1 and argument.split(":=")[1] in errors[0], done.stdout
    assert "process started" not in done.stdout, done.stdout


#: the launch file's world arguments: the sim's, then the planner's
SIM_WORLD_ARGUMENTS = (
    "terrain",
    "apex_noise_speed",
    "apex_noise_height",
    "angle_noise",
    "noise_seed",
    "on_fault",
)
WORLD_ARGUMENTS = (*SIM_WORLD_ARGUMENTS, "use_terrain", "blind_policy")


def test_launch_show_args_lists_the_world_arguments(ros_cli):
    done = ros_cli.run(f"{LAUNCH} --show-args", timeout=40)
    assert done.returncode == 0, done.stdout
    listed = set(re.findall(r"^\s+'(\w+)':", done.stdout, re.M))
    assert set(WORLD_ARGUMENTS) <= listed, (sorted(listed), done.stdout)


def test_launch_world_arguments_reach_the_nodes(ros_cli, tmp_path):
    """terrain, the noise, on_fault (sim) and use_terrain, blind_policy (planner) given as
    launch arguments: the nodes have them, and the sim publishes that terrain."""
    from slip_ros.model.terrain import Terrain
    from slip_ros.nodes.terrain_msg import terrain_message

    terrain = "random:0.02,0.15,5,6"
    launch = ros_cli.start(
        f"{LAUNCH} record:=false real_time_factor:=0.0 terrain:={terrain} "
        "apex_noise_speed:=0.01 apex_noise_height:=0.002 angle_noise:=0.001 "
        "noise_seed:=7 on_fault:=reset use_terrain:=false "
        "blind_policy:=raibert",
        "launch_world",
    )
    try:
        echo_once(ros_cli, "/slip/apex", timeout=40)
        sim = param_dump(ros_cli, "/sim")
        given = [sim[k] for k in SIM_WORLD_ARGUMENTS]
        assert given == [terrain, 0.01, 0.002, 0.001, 7, "reset"], sim
        planner = param_dump(ros_cli, "/planner")
        assert (planner["use_terrain"], planner["blind_policy"]) == (False, "raibert"), planner
        # the terrain the sim reports is the one of the argument (Terrain.random_blocks, m)
        profile = echo_once(ros_cli, "/slip/terrain", kind="nav_msgs/msg/Path")
        got = [(p["pose"]["position"]["x"], p["pose"]["position"]["z"]) for p in profile["poses"]]
        expected = Terrain.random_blocks(0.02, 0.15, 6.0, 5)
        want = [
            (p.pose.position.x, p.pose.position.z)
            for p in terrain_message(expected, 0.275, 0.0).poses
        ]
        assert len(got) == len(want), (got[:4], want[:4])
        assert [v for point in got for v in point] == pytest.approx(
            [v for point in want for v in point], abs=1e-9
        ), (got[:4], want[:4])
    finally:
        stop_launch(launch)


def test_launch_params_file_lock_step_to_max_strides_ends_the_launch(ros_cli, tmp_path):
    """A parameter file's real_time_factor 0 holds without a launch argument; the bag has
    every stride from the first; the sim's exit at max_strides ends the launch and the
    recorder closes the bag."""
    strides = 150
    config = ros_cli.ws / "install" / "slip_ros" / "share" / "slip_ros" / "config" / "slip.yaml"
    doc = yaml.safe_load(config.read_text())
    doc["/**"]["ros__parameters"].update(real_time_factor=0.0, max_strides=strides)
    params = tmp_path / "lock_step.yaml"
    params.write_text(yaml.safe_dump(doc))
    bag = tmp_path / "bag"
    started = time.monotonic()
    launch = ros_cli.start(f"{LAUNCH} params_file:={params} output:={bag}", "launch_max_strides")
    try:
        code = launch.popen.wait(timeout=90)  # 150 strides are 54 s of sim time
    except Exception as exc:
        launch.stop()
        raise AssertionError(
            f"the launch did not end after max_strides:\n{launch.output()[-3000:]}"
        ) from exc
    wall = time.monotonic() - started
    out = launch.output()
    assert code == 0, out[-4000:]
    assert "Traceback" not in out and "process has died" not in out, out[-4000:]
    assert f"max_strides={strides} reached" in out and "closed bag" in out, out[-4000:]
    assert not LOSS.search(out), out[-4000:]
    counts, report = check_bag(bag, state_rate=200.0)
    assert not missed(report), report
    assert counts["/slip/apex"] == strides + 1, counts
    assert counts["/slip/touchdown_angle"] >= strides, (counts, report)
    # The file's real_time_factor 0 held: the run's sim time went by faster than the wall
    # time of the whole launch, start-up included (in real time it could not).
    sim_time = report_duration(bag)
    assert sim_time > 40.0 and wall < sim_time, (sim_time, wall)
    print(
        f"{strides} lock-step strides, {sim_time:.1f} s of sim time,"
        f" launch to end: {wall:.1f} s wall"
    )
