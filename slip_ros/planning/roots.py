"""Vectorised root bracketing and refinement along the last axis of a gridded function.

Used to locate, to far below the grid spacing, the touchdown angles where a stride-map
quantity crosses a target: every bracket along the axis is found first (so every root in
the searched range is reported, not only the first), then all brackets are refined
together by the Illinois method, one vectorised function evaluation per iteration.
"""

from __future__ import annotations

import numpy as np

from ..model.fixed_step import illinois_update

__all__ = ["find_brackets", "refine_brackets"]


def find_brackets(values: np.ndarray) -> np.ndarray:
    """Index tuples (..., i) where values changes sign between i and i+1 on the last axis.

    NaN entries (failed strides) never take part in a bracket.  Returns an int array of
    shape (k, ndim) holding the lower-index corners.
    """
    v = np.asarray(values, dtype=float)
    a, b = v[..., :-1], v[..., 1:]
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(a) & np.isfinite(b) & (((a <= 0) & (b > 0)) | ((a > 0) & (b <= 0)))
        hit &= ~((a == 0) & (b == 0))
    return np.argwhere(hit)


def refine_brackets(
    fun,
    lo: np.ndarray,
    hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    xtol: float = 1e-12,
    ftol: float = 1e-13,
    max_iter: int = 60,
):
    """Refine many brackets [lo, hi] at once.

    fun(x, idx) evaluates the function of brackets ``idx`` (integer array) at points x.

    Returns (x, f(x), converged).  A bracket whose function turns NaN inside (a failure
    boundary rather than a crossing) is returned with converged False.
    """
    a, b = np.array(lo, dtype=float), np.array(hi, dtype=float)
    fa, fb = np.array(f_lo, dtype=float), np.array(f_hi, dtype=float)
    x = np.where(np.abs(fa) < np.abs(fb), a, b)
    fx = np.where(np.abs(fa) < np.abs(fb), fa, fb)
    side = np.zeros(a.shape, dtype=np.int8)
    active = np.abs(fx) > ftol
    ok = np.ones(a.shape, dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        ai, bi, fai, fbi = a[idx], b[idx], fa[idx], fb[idx]
        t = (ai * fbi - bi * fai) / (fbi - fai)
        bad_t = ~np.isfinite(t) | (t <= np.minimum(ai, bi)) | (t >= np.maximum(ai, bi))
        t = np.where(bad_t, 0.5 * (ai + bi), t)
        ft = np.asarray(fun(t, idx), dtype=float)
        nan = ~np.isfinite(ft)
        ok[idx[nan]] = False
        illinois_update(a, b, fa, fb, side, idx, t, ft)
        x[idx], fx[idx] = t, ft
        done = nan | (np.abs(ft) <= ftol) | (np.abs(b[idx] - a[idx]) <= xtol)
        active[idx[done]] = False
    converged = ok & (np.abs(fx) <= max(ftol * 1e3, 1e-10))
    return x, fx, converged
