"""Real-time command margin (imported by benchmark.py; needs rclpy and the ros2 command line).

The sim (real time, the default) and the planner each in its own process, as ``ros2 run``
starts them (bench/margin_nodes.py runs their entry points with timing hooks), talking
over DDS.  Per stride, in wall time: the sim publishes the apex -> the planner's apex
callback starts -> the planner publishes the command (its DDS source time stamp) -> the
command reaches the sim's process (DDS reception time stamp) -> the sim's command callback
runs; the deadline is the touchdown the command would give (the window is the descent,
~0.125 s at the default gait).  The margin is the sim's own ``margin_s`` (touchdown minus
arrival) of each applied command.  Printed: median, p99 and max of each component, the
margin's median, 1st percentile and minimum, the fallbacks and late commands, the CPU
the two nodes used, once quiet and once beside ``loops`` loops of ``ros2`` command-line
calls (node list, topic list, a planner service call, a sim parameter get), as a user
would run them beside it; and, as the baseline in the same session, the loaded run with
Fast DDS shared memory on (the sim's profile before it took shared memory out).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: what the load loops run, in turn (each a short-lived DDS participant or daemon client)
CLI_CALLS = (
    "ros2 node list",
    "ros2 topic list",
    "ros2 service call /planner/run std_srvs/srv/Trigger",
    "ros2 param get /sim state_rate",
)
#: the sim's profile before shared memory was taken out: the writers' heartbeat alone
SHM_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
<data_writer profile_name="heartbeat_only" is_default_profile="true"><times><heartbeatPeriod>
<sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod></times></data_writer>
</profiles></dds>
"""


def _load(env: dict, stop: threading.Event, calls: list) -> None:
    """Run CLI_CALLS in turn until ``stop``; each call's (start, end, command) in calls."""
    i = random.randrange(len(CLI_CALLS))
    while not stop.is_set():
        command = CLI_CALLS[i % len(CLI_CALLS)]
        t0 = time.time()
        try:
            subprocess.run(command, shell=True, env=env, capture_output=True, timeout=60)
        except subprocess.TimeoutExpired:
            pass
        calls.append((t0, time.time(), command))
        i += 1


def run(strides: int, loops: int, tmp: Path, name: str, profile: Path | None = None) -> dict:
    """One run of ``strides`` real-time strides beside ``loops`` CLI loops; raw results."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(120, 200)))
    for key in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(key, None)
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    out = {who: tmp / f"{name}_{who}.json" for who in ("sim", "planner")}
    node = [sys.executable, str(HERE / "margin_nodes.py")]
    logs = {who: open(tmp / f"{name}_{who}.log", "w") for who in out}
    planner = subprocess.Popen(
        node + ["planner", str(out["planner"]), "--ros-args", "--log-level", "warn"],
        env=env,
        stdout=logs["planner"],
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    sim = subprocess.Popen(
        node
        + [
            "sim",
            str(out["sim"]),
            "--ros-args",
            "-p",
            f"max_strides:={strides}",
            "-p",
            "wait_for_subscribers:=1",
            "--log-level",
            "warn",
        ],
        env=env,
        stdout=logs["sim"],
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    stop, calls, threads = threading.Event(), [], []
    load_before = os.getloadavg()[0]
    for _ in range(loops):
        threads.append(threading.Thread(target=_load, args=(env, stop, calls), daemon=True))
        threads[-1].start()
    try:
        sim.wait(timeout=60 + strides * 2.0)
    finally:
        stop.set()
        load_after = os.getloadavg()[0]
        for proc in (sim, planner):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in (sim, planner):
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for t in threads:
            t.join(70)
        subprocess.run("ros2 daemon stop", shell=True, env=env, capture_output=True, timeout=60)
        for f in logs.values():
            f.close()
    result = {who: json.loads(path.read_text()) for who, path in out.items() if path.is_file()}
    if len(result) < 2:
        raise RuntimeError(f"{name}: a node wrote no timings; see {tmp}/{name}_*.log")
    result.update(calls=calls, load=(load_before, load_after), loops=loops, name=name)
    return result


def components(r: dict) -> dict:
    """Per-stride chain (s): the components, the margins, fallbacks and late commands."""
    sim, planner = r["sim"], r["planner"]
    apex = {k: t for k, t in sim["apex"]}
    callbacks = np.asarray(planner["apex"])
    commands = np.asarray(sim["commands"]).reshape(-1, 3)  # source, received, callback
    chain = []
    for stride, td, _level, _margin in sim["strides"]:
        a, nxt = apex.get(stride), apex.get(stride + 1, np.inf)
        if a is None or td is None:
            continue
        mine = commands[(commands[:, 0] > a) & (commands[:, 0] < nxt)]
        seen = callbacks[(callbacks >= a) & (callbacks < nxt)]
        if not len(mine) or not len(seen):
            continue
        src, rcv, cb = mine[0]
        chain.append((seen[0] - a, src - seen[0], rcv - src, cb - rcv, td - a))
    chain = np.asarray(chain).reshape(-1, 5)
    levels = [s[2] for s in sim["strides"]]
    return dict(
        apex_to_planner=chain[:, 0],
        planner=chain[:, 1],
        dds=chain[:, 2],
        executor=chain[:, 3],
        window=chain[:, 4],
        margin=np.asarray([s[3] for s in sim["strides"] if s[3] is not None]),
        strides=len(levels),
        fallbacks=sum(level != 0 for level in levels),
        cpu={who: r[who]["cpu_s"] / r[who]["wall_s"] for who in ("sim", "planner")},
    )


def report(r: dict, c: dict, title: str, out=print) -> None:
    calls = len(r["calls"])
    out(
        f"  {title}: {c['strides']} strides, {c['fallbacks']} fallbacks; load average "
        f"{r['load'][0]:.1f} before, {r['load'][1]:.1f} after"
        + (f"; {calls} CLI calls from {r['loops']} loops" if r["loops"] else "")
        + f"; CPU sim {c['cpu']['sim']:.0%}, planner {c['cpu']['planner']:.0%} of a core"
    )
    out(f"    {'':42s}{'median':>8s}{'p99':>8s}{'max':>8s}  ms")
    for key, label in (
        ("apex_to_planner", "apex published -> planner callback"),
        ("planner", "planner callback -> command published"),
        ("dds", "command published -> reaches the sim"),
        ("executor", "reaches the sim -> sim's callback"),
        ("window", "window: apex published -> touchdown"),
    ):
        v = c[key] * 1e3
        out(f"    {label:42s}{np.median(v):8.2f}{np.percentile(v, 99):8.2f}{v.max():8.2f}")
    m = c["margin"] * 1e3
    if m.size:
        out(
            f"    {'margin: touchdown - arrival (med, p1, min)':42s}{np.median(m):8.2f}"
            f"{np.percentile(m, 1):8.2f}{m.min():8.2f}"
        )


def bench_margin(quick: bool = False, loops: int = 2, out=print) -> dict:
    """Quiet, loaded, and loaded with shared memory on; prints and returns the figures."""
    strides = 150 if quick else 500
    results = {}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        shm = tmp / "shm_profile.xml"
        shm.write_text(SHM_PROFILE)
        out(
            f"== real-time command margin: sim and planner in their own processes, "
            f"{strides} strides each =="
        )
        for name, n_loops, profile, title in (
            ("quiet", 0, None, "quiet"),
            ("loaded", loops, None, f"beside {loops} loops of ros2 CLI calls"),
            ("shm", loops, shm, f"baseline, shared memory on, beside {loops} loops"),
        ):
            r = run(strides, n_loops, tmp, name, profile)
            c = components(r)
            report(r, c, title, out)
            results[name] = c
    return results


if __name__ == "__main__":
    bench_margin("--quick" in sys.argv)
