"""The stance kernel interpreted: ``stance_jit.run_stances`` and its helpers run by Python,
nothing compiled, with the compiled kernel's numbers bit for bit, at about 0.3 ms a
stride here (the compiled kernel: about 5 us).

What the planner plans its first strides with while the compiled kernel compiles
(``batch.interpret_stances_until``; the first start after an install compiles it for
about 2.5 s of CPU, longer beside the other nodes' start): a first apex's command takes
about 25 ms so.

The functions are stance_jit's own code objects (one source of the stance), given
globals of their own, but for the DOP853 step ``_rk``, which is written out with its
loops unrolled and the tableau's values as literals (``_rk_source``: the same operations
in the same order).  In those globals ``math.hypot`` is the C library's ``hypot``, the
one the compiled code calls (Python's ``math.hypot`` rounds differently in the last
bit), and the inputs and the scratch array are Python floats.  The rest is the same IEEE
arithmetic in both (numba compiles without fast-math or fused multiply-adds; a float
division by zero raises ZeroDivisionError in both); test/unit/model/test_stance_py.py
checks it bit for bit.  Importing this module imports numba (through stance_jit) but
compiles nothing.
"""

from __future__ import annotations

import math
import types

import numpy as np

from . import stance_jit

__all__ = ["run_stances"]


def _c_hypot(x, y) -> float:
    """sqrt(x^2 + y^2) by the C library's hypot (numpy's hypot is it), as numba's is."""
    return float(np.hypot(x, y))


def _table(a) -> dict:
    """A 2-D array as a dict of Python floats keyed (i, j): indexed as the array is, and
    about twice as fast as numpy scalars in the stance's arithmetic."""
    return {(i, j): float(a[i, j]) for i in range(a.shape[0]) for j in range(a.shape[1])}


def _rk_source(A, B) -> str:
    """``stance_jit._rk`` written out for DOP853's tableau A, B: the same operations in the
    same order (each stage's sums from 0.0, term by term), its loops unrolled and the
    tableau's values as literals (repr: exact), about four times faster interpreted."""
    lines = [
        "def _rk(x, y, vx, vy, h, R, Rl, K):",
        "    s = Rl / math.sqrt(x * x + y * y) - R",
        "    k0_0, k0_1, k0_2, k0_3 = vx, vy, s * x, s * y - 1.0",
    ]

    def sums(weights):
        return [
            f"    d{c} = 0.0"
            + "".join(f" + {float(w)!r} * k{j}_{c}" for j, w in enumerate(weights))
            for c in range(4)
        ]

    for i in range(1, len(B)):
        lines += sums(A[i, :i])
        lines += [
            "    px = x + h * d0",
            "    py = y + h * d1",
            "    s = Rl / math.sqrt(px * px + py * py) - R",
            f"    k{i}_0, k{i}_1 = vx + h * d2, vy + h * d3",
            f"    k{i}_2, k{i}_3 = s * px, s * py - 1.0",
        ]
    lines += sums(B)
    lines.append("    return x + h * d0, y + h * d1, vx + h * d2, vy + h * d3")
    return "\n".join(lines) + "\n"


def _interpreted(module):
    """``module.run_stances``'s Python function, with its helpers, sharing globals in which
    math.hypot is ``_c_hypot``, the tableau is Python floats and the scratch array a dict."""
    maths = types.SimpleNamespace(**{n: getattr(math, n) for n in dir(math) if n[0] != "_"})
    maths.hypot = _c_hypot
    nums = types.SimpleNamespace(empty=lambda shape: {}, int64=int)
    names = dict(
        vars(module),
        math=maths,
        np=nums,
        _A=_table(module._A),
        _B=[float(b) for b in module._B],
    )
    for name, obj in vars(module).items():
        fn = getattr(obj, "py_func", obj)  # run_stances: the dispatcher's Python function
        if isinstance(fn, types.FunctionType) and fn.__module__ == module.__name__:
            names[name] = types.FunctionType(
                fn.__code__, names, fn.__name__, fn.__defaults__, fn.__closure__
            )
    exec(_rk_source(module._A, module._B), names)  # noqa: S102 - stance_jit._rk unrolled
    return names["run_stances"]


_run = _interpreted(stance_jit)


def run_stances(cols, s, R, mu, u, hfrac, t_limit, max_steps, res, rows, outcome, err, errinfo):
    """``stance_jit.run_stances`` interpreted: the same arguments, the same results
    written; the strides' inputs read as Python floats first."""
    cl = [int(c) for c in cols]
    states = {(i, c): float(s[i, c]) for c in cl for i in range(4)}
    R, mu, u = ({c: float(a[c]) for c in cl} for a in (R, mu, u))
    _run(
        np.asarray(cl),
        states,
        R,
        mu,
        u,
        float(hfrac),
        float(t_limit),
        int(max_steps),
        res,
        rows,
        outcome,
        err,
        errinfo,
    )
