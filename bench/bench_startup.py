"""Start-up part of the benchmark (imported by benchmark.py; needs rclpy, colcon and the
ros2 command line for the launch part): how long a user waits, measured on real
processes started as a user starts them.

1. ``slip-ros demo`` (the default script, stride lines printed) on a warm install: wall
   time of the whole command, and from its own log the recorder ready -> the first
   /planner/run answered.  Target: <= 6 s wall.
2. ``ros2 launch slip_ros slip.launch.py`` (sim, planner, recorder; real time, the
   defaults) in a colcon workspace built for the run: from the launch command to the
   first planned stride (the first /slip/touchdown_angle, its publication time in the
   bag), on the first run after ``colcon build`` (which compiles
   the stance kernel into the install tree), on warm runs, and on first runs with the
   install tree's kernel cache cleared (as after a ``pip install``, which cannot compile
   it).  Targets: <= 3 s warm, <= 5 s on a first run.  The planner's own lines say what
   the kernel took; on a first run it plans on the kernel's interpreted code while the
   kernel compiles, and a run stopped before the compilation ended leaves no cache.
3. The stance kernel alone in a fresh interpreter (an empty NUMBA_CACHE_DIR): compile,
   then load from the cache, CPU seconds.
0. What the executables' and analyze's modules cost to import (``python -X importtime``
   totals, median of 3 fresh interpreters) and whether they load scipy, numba or
   matplotlib (limit: none; the functions needing them import them).

The machine's load average is printed beside each part: on 2 shared cores the figures
move with it.
"""

from __future__ import annotations

import ast
import os
import random
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO_TARGET, WARM_TARGET, FIRST_TARGET = 6.0, 3.0, 5.0  # s
#: a ROS log line's wall stamp, node and text
LOG = re.compile(r"\[(\d{9,}\.\d+)\] \[(\w+)\]: (.*)$", re.M)


def _load() -> str:
    return "load average " + " ".join(f"{x:.1f}" for x in os.getloadavg())


def _log_lines(text: str) -> list[tuple[float, str, str]]:
    return [(float(t), node, line) for t, node, line in LOG.findall(text)]


#: the modules whose import the benchmark times: the executables' and analyze's
IMPORTED = (
    "slip_ros.nodes.sim.process",
    "slip_ros.nodes.planner.process",
    "slip_ros.nodes.planner.node",
    "slip_ros.nodes.recorder.process",
    "slip_ros.cli.analyze",
)
HEAVY = ("scipy", "numba", "matplotlib")
_IMPORT_ROW = re.compile(r"^import time:\s+\d+ \|\s+(\d+) \| (\S.*)$", re.M)


def import_cost(module: str, runs: int = 3) -> tuple[float, list[str]]:
    """(median s of the ``-X importtime`` top-level totals of importing ``module`` in a
    fresh interpreter, the HEAVY packages it loaded)."""
    code = f"import sys, {module}; print(sorted({{m.split('.')[0] for m in sys.modules}}))"
    totals, heavy = [], []
    for _ in range(runs):
        done = subprocess.run(
            [sys.executable, "-X", "importtime", "-c", code],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if done.returncode != 0:
            raise RuntimeError(f"importing {module} failed: {done.stderr[-500:]}")
        rows = _IMPORT_ROW.findall(done.stderr)
        totals.append(sum(int(us) for us, name in rows if not name.startswith(" ")) * 1e-6)
        heavy = sorted(set(ast.literal_eval(done.stdout.splitlines()[-1])) & set(HEAVY))
    return statistics.median(totals), heavy


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def demo_run(tmp: Path, env: dict | None = None) -> dict:
    """One ``slip-ros demo`` (default script) to its end: wall s, and from its log the
    recorder ready -> first /planner/run answer (s)."""
    exe = shutil.which("slip-ros", path=os.path.dirname(sys.executable))
    cmd = [exe] if exe else [sys.executable, "-m", "slip_ros.cli"]
    bag = tmp / f"demo_{time.monotonic_ns()}"
    t0 = time.perf_counter()
    done = subprocess.run(
        [*cmd, "demo", "--output", str(bag)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp,
    )
    wall = time.perf_counter() - t0
    out = done.stdout + done.stderr
    lines = _log_lines(out)
    ready = [t for t, node, text in lines if node == "recorder" and text.startswith("recording ")]
    answer = [t for t, node, text in lines if node == "planner" and text.startswith("run: ")]
    strides = re.search(r"^(\d+) strides in ([\d.]+) s wall", done.stdout, re.M)
    shutil.rmtree(bag, ignore_errors=True)
    return dict(
        code=done.returncode,
        wall=wall,
        first_answer=answer[0] - ready[0] if ready and answer else float("nan"),
        strides=int(strides.group(1)) if strides else 0,
        run_wall=float(strides.group(2)) if strides else float("nan"),
        tail=out[-1500:],
    )


def _first_publication(bag: Path, topic: str) -> float | None:
    """Wall time (s) the first message of ``topic`` in the bag was published: its DDS
    source time stamp, which the recorder keeps as the MCAP publish time."""
    from mcap.reader import make_reader

    mcaps = sorted(bag.glob("*.mcap"))
    if not mcaps:
        return None
    with open(mcaps[0], "rb") as f:
        times = [m.publish_time for _, _, m in make_reader(f).iter_messages(topics=[topic])]
    return min(times) * 1e-9 if times else None


def launch_run(ws: Path, tmp: Path, name: str, timeout: float = 120.0) -> dict:
    """``ros2 launch slip_ros slip.launch.py`` (defaults, recorded) in a shell with the
    workspace sourced; Ctrl-C to its process group a second after the sim started.
    Returns s from the launch command to the first /slip/touchdown_angle published (the
    bag's first: the planner's start gate waits for the recorder, so it has the first
    command), and the planner's lines on its start."""
    bag = tmp / f"bag_{name}"
    log_path = tmp / f"{name}.log"
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(150, 200)))
    env.pop("COLCON", None)
    cmd = (
        "source install/setup.bash && echo LAUNCH $(date +%s.%N) && exec ros2 launch "
        f"slip_ros slip.launch.py output:={bag}"
    )
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            ["bash", "-c", cmd],
            cwd=ws,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            deadline = time.monotonic() + timeout
            started = None
            while time.monotonic() < deadline and proc.poll() is None:
                if started is None and "[sim]: start:" in log_path.read_text(errors="replace"):
                    started = time.monotonic()
                if started is not None and time.monotonic() - started > 1.0:
                    break
                time.sleep(0.05)
        finally:
            try:
                os.killpg(proc.pid, signal.SIGINT)
                proc.wait(30)
            except ProcessLookupError:
                pass
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)
    text = log_path.read_text(errors="replace")
    launched = re.search(r"^LAUNCH (\d+\.\d+)$", text, re.M)
    t0 = float(launched.group(1)) if launched else float("nan")
    first = _first_publication(bag, "/slip/touchdown_angle")
    lines = [
        f"{node}: {line[:90]} (+{t - t0:.1f} s)"
        for t, node, line in _log_lines(text)
        if (node == "planner" and ("stance kernel" in line or line.startswith("table ")))
        or (node in ("planner", "sim") and line.startswith("start:"))
        or (node == "sim" and line.startswith("sim ready"))
    ]
    shutil.rmtree(bag, ignore_errors=True)
    return dict(
        first=first - t0 if first is not None else float("nan"), kernel=lines, code=proc.returncode
    )


def clear_kernel_cache(ws: Path) -> int:
    """Remove the install tree's compiled kernel (numba's index and data files)."""
    removed = 0
    for f in (ws / "install").rglob("__pycache__/stance_jit.*.nb[ic]"):
        f.unlink()
        removed += 1
    return removed


def kernel_alone(tmp: Path) -> dict:
    """Compile, then load, the stance kernel in fresh interpreters (an empty
    NUMBA_CACHE_DIR): CPU s of warm_up() each."""
    code = (
        "import time; from slip_ros.model import stance_jit as k; c = time.process_time(); "
        "k.warm_up(); print(time.process_time() - c)"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "numba_cache"))
    out = {}
    for what in ("compile", "load"):
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
        )
        out[what] = float(done.stdout.split()[-1]) if done.returncode == 0 else float("nan")
    return out


def _fmt_runs(values: list[float]) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def bench_startup(quick: bool = False, out=print) -> dict:
    """Run the three parts and print the figures; returns the raw results."""
    from bench_topology import colcon_install

    runs = 1 if quick else 3
    results: dict = {}
    out("== start-up: importing the executables' and analyze's modules (-X importtime) ==")
    for module in IMPORTED:
        total, heavy = import_cost(module, 1 if quick else 3)
        results.setdefault("imports", {})[module] = (total, heavy)
        out(
            f"  {module:34s} {total:5.2f} s; loads {', '.join(heavy) or 'none'} of "
            f"{'/'.join(HEAVY)} (limit: none) {_verdict(not heavy)}"
        )
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        out("== start-up: slip-ros demo (default script) on a warm install ==")
        demo_run(tmp)  # the kernel compiled or loaded once: a warm install
        demos = [demo_run(tmp) for _ in range(runs)]
        bad = [d for d in demos if d["code"] != 0]
        if bad:
            out(f"  demo failed ({bad[0]['code']}):\n{bad[0]['tail']}")
        walls = [d["wall"] for d in demos]
        out(
            f"  wall {statistics.median(walls):6.2f} s median of {runs} ({_fmt_runs(walls)}) "
            f"(target <= {DEMO_TARGET:g} s) "
            f"{_verdict(statistics.median(walls) <= DEMO_TARGET)}; "
            f"{demos[0]['strides']} strides, the run itself {demos[0]['run_wall']:.1f} s"
        )
        out(
            "  recorder ready -> first /planner/run answered: "
            f"{_fmt_runs([d['first_answer'] for d in demos])} s   ({_load()})"
        )
        results["demo"] = demos

        if shutil.which("ros2") is None:
            out("== start-up: ros2 launch skipped (no `ros2` command) ==")
            return results
        t0 = time.perf_counter()
        ws = colcon_install(tmp / "ws")
        out(
            "== start-up: ros2 launch slip_ros slip.launch.py -> first planned stride "
            "(/slip/touchdown_angle) =="
        )
        out(f"  colcon build {time.perf_counter() - t0:.1f} s (the stance kernel compiled in it)")
        cases = [("first run after colcon build", launch_run(ws, tmp, "after_build"))]
        warm_runs = 3 if quick else 6
        cases += [(f"warm run {i + 1}", launch_run(ws, tmp, f"warm{i}")) for i in range(warm_runs)]
        for i in range(max(1, runs - 1)):
            cleared = clear_kernel_cache(ws)
            cases.append(
                (
                    f"first run, kernel cache cleared ({cleared} files)"
                    if cleared
                    else "first run, no kernel cache (the last stopped compiling)",
                    launch_run(ws, tmp, f"cleared{i}"),
                )
            )
        for label, r in cases:
            target = WARM_TARGET if label.startswith("warm") else FIRST_TARGET
            out(
                f"  {label:44s} {r['first']:6.2f} s   (target <= {target:g} s) "
                f"{_verdict(r['first'] <= target)}"
            )
            for line in r["kernel"]:
                out(f"      {line}")
        warm = [r["first"] for label, r in cases if label.startswith("warm")]
        median = statistics.median(warm)
        out(
            f"  warm median {median:.2f} s of {len(warm)} (target <= {WARM_TARGET:g} s) "
            f"{_verdict(median <= WARM_TARGET)}   ({_load()})"
        )
        results["launch"] = cases

        k = kernel_alone(tmp)
        out(
            f"== start-up: the stance kernel alone: compile {k['compile']:.2f} s of CPU, "
            f"load from the cache {k['load']:.2f} s of CPU =="
        )
        results["kernel"] = k
    return results


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    bench_startup("--quick" in sys.argv)
