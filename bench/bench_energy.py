"""Energy planning benchmark: one-stride (gamma, u) query p99, multi-stride transition p99,
and the lookup table build time for the paper's robot.

    python bench/bench_energy.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slip_ros.model.batch import stride_batch
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.planning.energy import PlanError, plan_energy_stride, plan_transition
from slip_ros.planning.table import LookupTable, build_table
from slip_ros.resources import DEFAULT_TABLE, config_file

__all__ = ["bench_energy"]

TRANSITIONS = (
    ("1.0 -> 2.0 m/s at 0.35 m", 2.0, 0.35),
    ("climb to 0.50 m", 1.0, 0.50),
    ("1.0 -> -1.5 m/s", -1.5, 0.35),
)


def bench_energy(out=print, queries: int = 200, build: bool = True, u_max: float = 0.05) -> dict:
    """Measure and print; returns the numbers (ms, s, counts)."""
    table = LookupTable.load(config_file(DEFAULT_TABLE))
    t0 = time.perf_counter()
    stride_batch(
        0.6, 1.27, 0.1, PAPER_ROBOT.R, thrust=0.02
    )  # the one-time JIT compile / cache load
    first_call = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    times, planned, worst_v, worst_y = [], 0, 0.0, 0.0
    for _ in range(queries):
        v, y = rng.uniform(0.3, 1.8), rng.uniform(0.31, 0.42)
        tv, ty = v + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.03, 0.03)
        t0 = time.perf_counter()
        try:
            p = plan_energy_stride(table, v, y, tv, ty, u_max)
        except PlanError:
            p = None
        times.append(time.perf_counter() - t0)
        if p is not None:
            planned += 1
            worst_v, worst_y = max(worst_v, p.speed_error), max(worst_y, p.height_error)
    res = {
        "stride_queries": queries,
        "stride_planned": planned,
        "stride_p50_ms": float(np.percentile(times, 50) * 1e3),
        "stride_p99_ms": float(np.percentile(times, 99) * 1e3),
        "stride_worst_speed_error_mps": worst_v,
        "stride_worst_height_error_m": worst_y,
    }
    one = []
    for _ in range(50):  # the floor: one exact batch-map call of one stride with thrust
        t0 = time.perf_counter()
        stride_batch(0.6, 1.27, 0.1, PAPER_ROBOT.R, thrust=0.02)
        one.append(time.perf_counter() - t0)
    res["batch_call_p50_ms"] = float(np.percentile(one, 50) * 1e3)
    res["first_call_s"] = first_call
    out(
        f"first stride_batch call in this process {first_call:.2f} s (the stance kernel's compile "
        "or load from numba's cache; before the timings)"
    )
    out(
        f"baseline, same run: one stride_batch call (1 stride) p50 {res['batch_call_p50_ms']:.2f} "
        "ms; a query makes 2 (Newton on the exact map) in the median"
    )
    out(
        f"one-stride query: {planned}/{queries} planned, p50 {res['stride_p50_ms']:.2f} ms, "
        f"p99 {res['stride_p99_ms']:.2f} ms (target 5 ms); worst error {worst_v:.1e} m/s, "
        f"{worst_y:.1e} m"
    )
    ttimes = []
    for name, ts, th in TRANSITIONS:
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            plans = plan_transition(table, 1.0, 0.35, ts, th, u_max)
            runs.append(time.perf_counter() - t0)
        ttimes += runs
        res[f"strides {name}"] = len(plans)
        out(f"transition {name}: {len(plans)} strides, median {np.median(runs) * 1e3:.0f} ms")
    res["transition_p99_ms"] = float(np.percentile(ttimes, 99) * 1e3)
    out(f"transition query p99 {res['transition_p99_ms']:.0f} ms over {len(ttimes)}")
    if build:
        t0 = time.perf_counter()
        build_table(PAPER_ROBOT)
        res["table_build_s"] = time.perf_counter() - t0
        out(
            "table build (paper's robot, 61 x 41 x 101, thrust axis 2): "
            f"{res['table_build_s']:.1f} s"
        )
    res["table_file_mb"] = config_file(DEFAULT_TABLE).stat().st_size / 1e6
    out(f"shipped table {res['table_file_mb']:.2f} MB (limit 20 MB)")
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="50 queries, no table build")
    a = ap.parse_args()
    bench_energy(queries=50 if a.quick else 200, build=not a.quick)
