"""slip_ros benchmark: prints each figure beside a baseline measured in the same run.

    python bench/benchmark.py [--quick]
        [--only physics,thrust,energy,map,table,ros,recorder,topology,margin,analysis,startup]

physics   batch stride map vs scipy solve_ivp (DOP853, rtol 1e-12, events) on the same
          strides: strides/s, ratio, largest apex difference (non-dimensional)
thrust    the batch map with thrust (rest length switched at maximum compression) vs
          solve_ivp with the same events on the same strides
energy    the (gamma, u) planning queries: one-stride p50/p99 beside one stride_batch call
          of one stride measured in the same run, multi-stride transitions, table size
map       the Fig. 7 map on a 300 x 300 grid, and the full lookup table for the paper's
          robot, each beside the time solve_ivp per stride would take (measured on a sample)
ros       rclpy's own publish ceiling, then the bringup in lockstep with the planner and
          the recorder: strides/s, real-time factor, msgs/s vs the ceiling, planner latency
recorder  the recorder's sustained rate (msgs/s, MB/s), bag size per simulated minute
topology  `ros2 launch` (three processes, after a colcon build): lock-step strides/s
          recorded vs not, the bag against what was published, real-time /slip/state
          jitter (needs the ros2 command line: ../shared/ros2cli)
margin    real time, sim and planner in their own processes: where a command's time goes
          (apex -> planner -> command -> the sim), its margin before touchdown and the
          fallbacks, quiet and beside loops of `ros2` CLI calls, beside the same load with
          Fast DDS shared memory on (needs the ros2 command line)
analysis  `slip-ros analyze` on a 1,000-stride bringup bag vs decoding it with mcap_ros2
startup   `slip-ros demo` wall time warm; `ros2 launch` to the first planned stride, warm,
          after `colcon build` and with the kernel cache cleared (needs the ros2 command line)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slip_ros.model.batch import stride_batch
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride


def _random_strides(n, rng):
    """Strides around the paper's operating range: 0.3-3 m/s, 0.30-0.40 m, 0-30 deg."""
    vs, l0 = PAPER_ROBOT.velocity_scale, PAPER_ROBOT.leg_length
    return (
        rng.uniform(0.3, 3.0, n) / vs,
        rng.uniform(0.30, 0.40, n) / l0,
        np.radians(rng.uniform(0.0, 30.0, n)),
    )


def _solve_ivp_rate(v, y, g, R, sample):
    t0 = time.perf_counter()
    results = [stride(float(v[i]), float(y[i]), float(g[i]), R) for i in range(sample)]
    return sample / (time.perf_counter() - t0), results


def bench_physics(quick: bool) -> None:
    rng = np.random.default_rng(7)
    n = 20000 if quick else 100000
    sample = 100 if quick else 300
    v, y, g = _random_strides(n, rng)
    R = PAPER_ROBOT.R
    stride_batch(v[:100], y[:100], g[:100], R)  # warm-up
    t0 = time.perf_counter()
    b = stride_batch(v, y, g, R)
    batch_rate = n / (time.perf_counter() - t0)
    ivp_rate, ref = _solve_ivp_rate(v, y, g, R, sample)
    diff = 0.0
    for i, s in enumerate(ref):
        if s.ok:
            diff = max(
                diff, abs(s.apex_speed - b.apex_speed[i]), abs(s.apex_height - b.apex_height[i])
            )
    print("== physics: batch stride map vs solve_ivp with event detection (same strides) ==")
    print(f"  batch map       {batch_rate:12.0f} strides/s   ({n} strides)")
    print(f"  solve_ivp       {ivp_rate:12.1f} strides/s   (DOP853 rtol 1e-12, {sample} strides)")
    print(f"  ratio           {batch_rate / ivp_rate:12.0f} x        (target >= 300 x)")
    print(f"  max |apex diff| {diff:12.2e}            (non-dim; target <= 1e-8)")


def bench_map(quick: bool) -> None:
    from slip_ros.planning.behavior_map import behavior_map
    from slip_ros.planning.table import build_table

    r = PAPER_ROBOT
    vs, l0 = r.velocity_scale, r.leg_length
    speeds = np.linspace(0.1, 5.0, 300) / vs
    angles = np.radians(np.linspace(-30.0, 70.0, 300))
    behavior_map(r.R, 0.35 / l0, speeds[:10], angles[:10], r.cof)  # warm-up
    t0 = time.perf_counter()
    m = behavior_map(r.R, 0.35 / l0, speeds, angles, r.cof, 0.12 / l0)
    t_map = time.perf_counter() - t0
    rng = np.random.default_rng(3)
    idx = rng.integers(0, speeds.size, 60), rng.integers(0, angles.size, 60)
    t0 = time.perf_counter()
    for i, j in zip(*idx, strict=True):
        stride(float(speeds[i]), 0.35 / l0, float(angles[j]), r.R)
    per_stride = (time.perf_counter() - t0) / 60
    print("== Fig. 7 map, 300 x 300 grid ==")
    print(f"  batch map + line refinement {t_map:8.2f} s      (target <= 2 s)")
    print(
        f"  solve_ivp per stride        {per_stride * speeds.size * angles.size:8.1f} s      "
        f"(estimated from {60} strides: {per_stride * 1e3:.2f} ms/stride)  "
        f"ratio {per_stride * speeds.size * angles.size / t_map:.0f} x"
    )
    print("  lines located: " + ", ".join(f"{k} {len(v)}" for k, v in m.lines.items()))
    if quick:
        return
    t0 = time.perf_counter()
    table = build_table(r)
    t_table = time.perf_counter() - t0
    n = table.maps["next_speed"].size
    print("== lookup table for the paper's robot ==")
    print(
        f"  build_table                 {t_table:8.2f} s      ({n} strides + per-point refinement)"
    )
    print(
        f"  solve_ivp per stride        {per_stride * n:8.1f} s      (estimated, map strides only) "
        f"ratio {per_stride * n / t_table:.0f} x"
    )


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--quick", action="store_true", help="smaller samples")
    p.add_argument(
        "--only", default="physics,thrust,energy,map,ros,recorder,topology,margin,analysis,startup"
    )
    args = p.parse_args()
    parts = args.only.split(",")
    if "physics" in parts:
        bench_physics(args.quick)
    if "thrust" in parts:
        from bench_thrust import bench_thrust

        bench_thrust(args.quick)
    if "energy" in parts:
        from bench_energy import bench_energy

        bench_energy(queries=50 if args.quick else 200, build=False)
    if "map" in parts or "table" in parts:
        bench_map(args.quick)
    if "ros" in parts or "recorder" in parts:
        try:
            from bench_ros import bench_ros  # noqa: PLC0415 - needs rclpy
        except ImportError as exc:
            print(f"== ros: skipped ({exc}) ==")
        else:
            bench_ros(args.quick, "recorder" in parts)
    if "topology" in parts:
        import shutil

        if shutil.which("ros2") is None:
            print(
                "== topology: skipped (no `ros2` command: bash ../shared/ros2cli/install.sh "
                "--colcon .venv && source .venv/bin/ros2-env.sh) =="
            )
        else:
            from bench_topology import bench_topology  # noqa: PLC0415 - needs rclpy and ros2

            bench_topology(args.quick)
    if "margin" in parts:
        import shutil

        if shutil.which("ros2") is None:
            print("== margin: skipped (no `ros2` command: source .venv/bin/ros2-env.sh) ==")
        else:
            from bench_margin import bench_margin  # noqa: PLC0415 - needs rclpy and ros2

            bench_margin(args.quick)
    if "analysis" in parts:
        from bench_analysis import bench_analysis

        bench_analysis(strides=500 if args.quick else 1000)
    if "startup" in parts:
        from bench_startup import bench_startup  # noqa: PLC0415 - needs rclpy

        bench_startup(args.quick)


if __name__ == "__main__":
    main()
