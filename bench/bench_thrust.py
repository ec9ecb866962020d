"""Benchmark: the batch stride map with leg thrust beside solve_ivp with the same events.

    python bench/bench_thrust.py [--quick]

The same strides (the paper's robot, 0.3-3 m/s, 0.30-0.40 m, 0-30 deg, thrust uniform in
+-max_thrust) go through ``stride_batch`` (fixed-step DOP853, events by Illinois
iteration) and through the scalar ``stride`` (scipy solve_ivp DOP853 at rtol 1e-12 with
the maximum compression, liftoff, ground, leg-angle and friction-cone events), in the
same run: strides/s of both, their ratio (target >= 300x) and the largest difference of
the next apex (non-dimensional, target <= 1e-8).  Both maps at zero thrust on the same
apexes are timed beside them, to show what the thrust costs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slip_ros.model.batch import stride_batch
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride

__all__ = ["bench_thrust"]


def _strides(n: int, rng):
    r = PAPER_ROBOT
    vs, l0 = r.velocity_scale, r.leg_length
    return (
        rng.uniform(0.3, 3.0, n) / vs,
        rng.uniform(0.30, 0.40, n) / l0,
        np.radians(rng.uniform(0.0, 30.0, n)),
        rng.uniform(-r.max_thrust, r.max_thrust, n),
    )


def _best_rate(fn, n: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def bench_thrust(quick: bool = False, out=print) -> dict:
    """Run the benchmark; print with ``out`` and return the figures as a dict."""
    rng = np.random.default_rng(17)
    n = 20000 if quick else 100000
    sample = 100 if quick else 300
    repeats = 2 if quick else 3
    v, y, g, u = _strides(n, rng)
    R = PAPER_ROBOT.R
    t0 = time.perf_counter()
    stride_batch(
        v[:100], y[:100], g[:100], R, thrust=u[:100]
    )  # warm-up: the one-time JIT compile / cache load
    first_call = time.perf_counter() - t0
    holder = {}

    def run_batch():
        holder["b"] = stride_batch(v, y, g, R, thrust=u)

    batch_rate = _best_rate(run_batch, n, repeats)
    zero_rate = _best_rate(lambda: stride_batch(v, y, g, R), n, repeats)
    b = holder["b"]
    t0 = time.perf_counter()
    ref = [
        stride(float(v[i]), float(y[i]), float(g[i]), R, thrust=float(u[i])) for i in range(sample)
    ]
    ivp_rate = sample / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for i in range(sample):
        stride(float(v[i]), float(y[i]), float(g[i]), R)
    ivp_zero_rate = sample / (time.perf_counter() - t0)
    diff = de_diff = 0.0
    ok = agree = 0
    for i, s in enumerate(ref):
        agree += int(s.outcome) == int(b.outcome[i])
        if s.ok and b.ok[i]:
            ok += 1
            diff = max(
                diff, abs(s.apex_speed - b.apex_speed[i]), abs(s.apex_height - b.apex_height[i])
            )
            de_diff = max(de_diff, abs(s.energy_change - b.energy_change[i]))
    result = {
        "strides": n,
        "sample": sample,
        "batch_rate": batch_rate,
        "batch_zero_thrust_rate": zero_rate,
        "solve_ivp_rate": ivp_rate,
        "solve_ivp_zero_thrust_rate": ivp_zero_rate,
        "ratio": batch_rate / ivp_rate,
        "ratio_zero_thrust": zero_rate / ivp_zero_rate,
        "max_apex_diff": diff,
        "max_energy_change_diff": de_diff,
        "outcomes_agree": agree,
        "ok_compared": ok,
        "first_call_s": first_call,
    }
    out(
        "== thrust: batch stride map vs solve_ivp with the same events (same strides, |u| <= "
        f"{PAPER_ROBOT.max_thrust:g}) =="
    )
    out(f"  batch map, thrust   {batch_rate:12.0f} strides/s   ({n} strides, best of {repeats})")
    out(f"  batch map, u = 0    {zero_rate:12.0f} strides/s   (same apexes)")
    out(f"  solve_ivp, thrust   {ivp_rate:12.1f} strides/s   (DOP853 rtol 1e-12, {sample} strides)")
    out(f"  solve_ivp, u = 0    {ivp_zero_rate:12.1f} strides/s   (same apexes)")
    out(
        f"  ratio               {result['ratio']:12.0f} x        (target >= 300 x; at u = 0: "
        f"{result['ratio_zero_thrust']:.0f} x)"
    )
    out(f"  max |apex diff|     {diff:12.2e}            (non-dim, {ok} ok strides; target <= 1e-8)")
    out(
        f"  max |dE diff|       {de_diff:12.2e}            (non-dim; outcomes agree "
        f"{agree}/{sample})"
    )
    out(
        f"  first call          {first_call:12.2f} s        (100 strides: the stance kernel's "
        "one-time compile or load from numba's cache; not in the rates)"
    )
    return result


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20k strides instead of 100k")
    bench_thrust(ap.parse_args().quick)
