"""Offline analysis at scale: `slip-ros analyze` on a long bringup bag, beside decoding the
same bag with mcap_ros2, measured in the same run.

    python bench/bench_analysis.py [--strides 1000] [--bag PATH] [--repeat 3]

Without --bag, a bag of that many strides is recorded first with `slip-ros bringup`
(about 20 s for 1000 strides) in a temporary directory, removed afterwards.

- reading: `read_events` (the used topics' fields, numpy) against mcap_ros2's dynamic
  decoder on every message of the topics it uses, in log-time order (the decoding the
  analysis did before);
- the whole command: `slip-ros analyze BAG --out DIR` (its four plots included) and
  `--no-plots`, each in a fresh interpreter as a user runs it, against decoding every
  message of the bag with `mcap_ros2.reader.read_ros2_messages` (target: >= 5x, plots
  included; `--no-plots` the faster).

Wall and CPU seconds are both printed (CPU: the command's process and its children): the
machine may be shared, CPU time is the steadier.  The commands run --repeat times; the
median is printed with the range.  The wall-time ratio needs two free cores: `analyze`
reads, rebuilds and draws in two processes at once, the decode runs on one.
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from slip_ros.analysis.events import _READ, read_events
from slip_ros.bag import BagReader

#: the whole command, plots included, at least this many times faster than the full decode
TARGET = 5.0


def record_bag(strides: int, directory: Path) -> Path:
    """A bringup bag of ``strides`` strides (sim, planner, recorder in one process)."""
    bag = directory / f"bringup_{strides}"
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(101, 200)))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "slip_ros.cli",
            "bringup",
            "--ros-args",
            "-p",
            f"max_strides:={strides}",
            "-p",
            f"output:={bag}",
            "--log-level",
            "warn",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=max(600, strides),
    )
    if proc.returncode != 0:
        raise RuntimeError(f"bringup failed ({proc.returncode}): {proc.stderr[-500:]}")
    return bag


def _timed(fn) -> tuple[float, float, object]:
    w, c = time.perf_counter(), time.process_time()
    value = fn()
    return time.perf_counter() - w, time.process_time() - c, value


def _decode_used_topics(bag: Path) -> int:
    """The analysis' decoding before: every message of its topics, mcap_ros2 objects."""
    reader = BagReader(bag)
    n = 0
    for m in reader.messages([t for t in _READ if t in reader.topics]):
        reader.decode(m)
        n += 1
    return n


def _decode_everything(files: list[Path]) -> int:
    """Every message of the bag decoded with mcap_ros2 (read_ros2_messages, log-time order)."""
    from mcap_ros2.reader import read_ros2_messages

    n = 0
    for f in files:
        for _ in read_ros2_messages(str(f)):
            n += 1
    return n


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_command(args: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of ``python -m slip_ros.cli ARGS`` in a fresh interpreter (its CPU
    time with its children's); it must exit 0."""
    env = dict(os.environ, MPLBACKEND="Agg")
    cpu = _children_cpu()
    w = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "slip_ros.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    wall = time.perf_counter() - w
    if proc.returncode != 0:
        raise RuntimeError(f"slip-ros {' '.join(args)} exited {proc.returncode}: {proc.stderr}")
    return wall, _children_cpu() - cpu


def _spread(samples: list[float]) -> str:
    return f"{statistics.median(samples):.2f} s ({min(samples):.2f}-{max(samples):.2f})"


def bench_analysis(
    strides: int = 1000, out=print, bag: str | os.PathLike | None = None, repeat: int = 3
) -> dict:
    """Time the analysis against mcap_ros2 decoding on one bag; print and return the
    figures (seconds wall and CPU, medians of ``repeat`` runs of each command, messages,
    ratios decode / analysis)."""
    tmp = Path(tempfile.mkdtemp(prefix="slip_bench_analysis_"))
    try:
        if bag is None:
            w, _, bag = _timed(lambda: record_bag(strides, tmp))
            out(f"   (recorded {bag.name} with slip-ros bringup in {w:.1f} s)")
        bag = Path(bag)
        reader = BagReader(bag)
        used = [t for t in _READ if t in reader.topics]
        size = sum(f.stat().st_size for f in reader.files) / 1e6
        res = {
            "bag": str(bag),
            "messages": reader.message_count,
            "apexes": reader.message_counts.get("/slip/apex", 0),
            "bag_mb": size,
            "messages_used": sum(reader.message_counts[t] for t in used),
        }
        out(
            f"== analysis: {bag.name}: {res['messages']} messages, {size:.1f} MB, "
            f"{res['apexes']} apexes =="
        )
        # reading: the used topics, mcap_ros2 against the analysis' reader
        res["old_wall_s"], res["old_cpu_s"], n = _timed(lambda: _decode_used_topics(bag))
        assert n == res["messages_used"], (n, res["messages_used"])
        res["read_wall_s"], res["read_cpu_s"], ev = _timed(lambda: read_events(BagReader(bag)))
        res["ratio_read_wall"] = res["old_wall_s"] / res["read_wall_s"]
        res["ratio_read_cpu"] = res["old_cpu_s"] / res["read_cpu_s"]
        out(
            f"   reading: read_events (the used topics' fields, numpy) {res['read_wall_s']:.2f} s "
            f"wall, {res['read_cpu_s']:.2f} s CPU; mcap_ros2 decoding the {len(used)} topics "
            f"used ({n} messages): {res['old_wall_s']:.2f} s wall, {res['old_cpu_s']:.2f} s CPU "
            f"-> {res['ratio_read_wall']:.1f}x wall, {res['ratio_read_cpu']:.1f}x CPU"
        )
        # the whole command against decoding every message, interleaved run by run
        files = list(reader.files)
        runs = {"decode": [], "plots": [], "no_plots": []}
        for i in range(repeat):
            w, c, n = _timed(lambda: _decode_everything(files))
            assert n == res["messages"], (n, res["messages"])
            runs["decode"].append((w, c))
            runs["plots"].append(run_command(["analyze", str(bag), "--out", str(tmp / f"p{i}")]))
            runs["no_plots"].append(
                run_command(["analyze", str(bag), "--out", str(tmp / f"n{i}"), "--no-plots"])
            )
        for key, samples in runs.items():
            walls, cpus = [s[0] for s in samples], [s[1] for s in samples]
            res[f"{key}_wall_s"], res[f"{key}_cpu_s"] = (
                statistics.median(walls),
                statistics.median(cpus),
            )
            res[f"{key}_wall_runs"], res[f"{key}_cpu_runs"] = walls, cpus
        for key in ("plots", "no_plots"):
            res[f"ratio_{key}_wall"] = res["decode_wall_s"] / res[f"{key}_wall_s"]
            res[f"ratio_{key}_cpu"] = res["decode_cpu_s"] / res[f"{key}_cpu_s"]
        out(
            f"   baseline: mcap_ros2 read_ros2_messages decoding all {res['messages']} "
            f"messages: {_spread(res['decode_wall_runs'])} wall, "
            f"{_spread(res['decode_cpu_runs'])} CPU"
        )
        for key, what in (
            ("plots", "slip-ros analyze BAG --out DIR (its 4 plots)"),
            ("no_plots", "slip-ros analyze BAG --out DIR --no-plots"),
        ):
            out(
                f"   {what}: {_spread(res[f'{key}_wall_runs'])} wall "
                f"({res[f'ratio_{key}_wall']:.1f}x), {_spread(res[f'{key}_cpu_runs'])} CPU "
                f"({res[f'ratio_{key}_cpu']:.1f}x)"
            )
        res["met"] = res["ratio_plots_wall"] >= TARGET
        res["no_plots_fastest"] = res["no_plots_wall_s"] < res["plots_wall_s"]
        out(
            f"   the whole command, plots included: {res['ratio_plots_wall']:.1f}x wall, "
            f"{res['ratio_plots_cpu']:.1f}x CPU faster than the full decode "
            f"(target >= {TARGET:g}x wall: {'met' if res['met'] else 'NOT met'}); "
            f"--no-plots the fastest: {'yes' if res['no_plots_fastest'] else 'NO'}"
        )
        res["strides"] = len(ev.apex)
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--strides", type=int, default=1000, help="strides of the recorded bag")
    p.add_argument("--bag", default=None, help="analyse this bag instead of recording one")
    p.add_argument("--repeat", type=int, default=3, help="runs of each command (median)")
    args = p.parse_args()
    bench_analysis(args.strides, bag=args.bag, repeat=args.repeat)


if __name__ == "__main__":
    main()
