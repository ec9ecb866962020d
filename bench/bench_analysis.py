"""Offline analysis at scale: `slip-ros analyze` on a long bringup bag, beside the decoding
the analysis did before (mcap_ros2's dynamic decoder on every message of the topics it
uses, in log-time order through mcap's reader), measured in the same run.

    python bench/bench_analysis.py [--strides 3000] [--bag PATH]

Without --bag, a bag of that many strides is recorded first with `slip-ros bringup`
(about a minute for 3000 strides) in a temporary directory, removed afterwards.  Wall
and CPU seconds are both printed: the machine may be shared, CPU time is the steadier.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from slip_ros.analysis.events import _READ, read_events
from slip_ros.bag import BagReader
from slip_ros.cli import analyze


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


def _decode_every_message(bag: Path) -> int:
    """The analysis' decoding before: every message of its topics, mcap_ros2 objects."""
    reader = BagReader(bag)
    n = 0
    for m in reader.messages([t for t in _READ if t in reader.topics]):
        reader.decode(m)
        n += 1
    return n


def _analyze(bag: Path, out_dir: Path, plots: bool) -> int:
    args = [str(bag), "--out", str(out_dir)] + ([] if plots else ["--no-plots"])
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        rc = analyze.main(args, prog="analyze")
    if rc != 0:
        raise RuntimeError(f"analyze {bag} exited {rc}")
    return rc


def bench_analysis(strides: int = 3000, out=print, bag: str | os.PathLike | None = None) -> dict:
    """Time today's decoding against the new analysis on one bag; print and return the
    figures (seconds wall and CPU, messages, ratios old / new)."""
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
        res["old_wall_s"], res["old_cpu_s"], n = _timed(lambda: _decode_every_message(bag))
        assert n == res["messages_used"]
        res["read_wall_s"], res["read_cpu_s"], ev = _timed(lambda: read_events(BagReader(bag)))
        res["analyze_wall_s"], res["analyze_cpu_s"], _ = _timed(
            lambda: _analyze(bag, tmp / "out", plots=False)
        )
        res["analyze_plots_wall_s"], res["analyze_plots_cpu_s"], _ = _timed(
            lambda: _analyze(bag, tmp / "out_plots", plots=True)
        )
        for key in ("read", "analyze", "analyze_plots"):
            res[f"ratio_{key}_wall"] = res["old_wall_s"] / res[f"{key}_wall_s"]
            res[f"ratio_{key}_cpu"] = res["old_cpu_s"] / res[f"{key}_cpu_s"]
        out(
            f"   before: mcap_ros2 decoding every message of the {len(used)} topics used "
            f"({n}): {res['old_wall_s']:.2f} s wall, {res['old_cpu_s']:.2f} s CPU"
        )
        for key, what in (
            ("read", "read_events (the used topics' fields, numpy)"),
            ("analyze", "analyze --no-plots (read + strides + CSV/JSON)"),
            ("analyze_plots", "analyze with its 4 plots (path, apexes, energy, Fig. 7 map)"),
        ):
            out(
                f"   {what}: {res[f'{key}_wall_s']:.2f} s wall ({res[f'ratio_{key}_wall']:.1f}x), "
                f"{res[f'{key}_cpu_s']:.2f} s CPU ({res[f'ratio_{key}_cpu']:.1f}x)"
            )
        res["strides"] = len(ev.apex)
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--strides", type=int, default=3000, help="strides of the recorded bag")
    p.add_argument("--bag", default=None, help="analyse this bag instead of recording one")
    args = p.parse_args()
    bench_analysis(args.strides, bag=args.bag)


if __name__ == "__main__":
    main()
