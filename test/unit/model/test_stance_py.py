"""The stance kernel interpreted (model.stance_py) against the compiled one: the same
numbers bit for bit on strides of every outcome, with and without thrust and friction;
and batch.interpret_stances_until hands the stances to it only until its event is set."""

from __future__ import annotations

import math
import threading
from dataclasses import fields

import numpy as np
import pytest

from slip_ros.model import batch, stance_jit, stance_py


def _strides(seed: int, n: int):
    rng = np.random.default_rng(seed)
    return dict(
        speed=rng.uniform(0.2, 3.0, n),
        height=rng.uniform(0.9, 3.0, n),
        angle=rng.uniform(-0.2, 0.7, n),
        R=rng.choice([20.0, 84.1, 300.0], n),
        cof=np.where(rng.random(n) < 0.2, np.inf, 0.7),
        thrust=np.where(rng.random(n) < 0.5, 0.0, rng.uniform(-0.05, 0.05, n)),
    )


def _batch(monkeypatch, run, **kw):
    monkeypatch.setattr(stance_jit, "run_stances", run)
    try:
        return batch.stride_batch(**kw)
    finally:
        monkeypatch.undo()


def _differing(a, b) -> list[str]:
    return [
        f.name
        for f in fields(a)
        if not np.array_equal(getattr(a, f.name), getattr(b, f.name), equal_nan=True)
    ]


@pytest.mark.parametrize("seed", [0, 1])
def test_interpreted_stances_equal_the_compiled_bit_for_bit(monkeypatch, seed):
    kw = _strides(seed, 400)
    compiled = batch.stride_batch(**kw)
    counts = compiled.counts()
    assert counts["ok"] > 100 and counts["slip"] > 10 and counts["no_apex"] > 10, counts
    assert np.any(compiled.thrust != 0) and np.any(np.isfinite(compiled.switch_time))
    interpreted = _batch(monkeypatch, stance_py.run_stances, **kw)
    assert _differing(compiled, interpreted) == []


def test_pythons_hypot_would_differ_in_the_last_bit(monkeypatch):
    """Why stance_py calls the C library's hypot: with Python's own some strides differ."""
    monkeypatch.setattr(stance_py, "_c_hypot", math.hypot)
    run = stance_py._interpreted(stance_jit)
    monkeypatch.undo()

    def python_hypot(cols, s, R, mu, u, *rest):
        cl = [int(c) for c in cols]
        states = {(i, c): float(s[i, c]) for c in cl for i in range(4)}
        R, mu, u = ({c: float(a[c]) for c in cl} for a in (R, mu, u))
        run(np.asarray(cl), states, R, mu, u, *rest)

    kw = _strides(0, 400)
    assert _differing(batch.stride_batch(**kw), _batch(monkeypatch, python_hypot, **kw))


def test_interpret_until_the_event_then_compiled(monkeypatch):
    monkeypatch.setattr(batch, "_interim", None)
    ready = threading.Event()
    batch.interpret_stances_until(ready)
    assert batch._interim == (ready, stance_py.run_stances)
    calls = []

    def counted(*args):
        calls.append(len(args[0]))
        stance_py.run_stances(*args)

    monkeypatch.setattr(batch, "_interim", (ready, counted))
    kw = dict(speed=2.0, height=1.2, angle=[0.2, 0.3], R=84.1)
    first = batch.stride_batch(**kw)
    assert calls == [2] and first.ok.all()
    ready.set()  # the compiled kernel from now on
    again = batch.stride_batch(**kw)
    assert calls == [2] and _differing(first, again) == []
