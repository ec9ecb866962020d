"""The stride windows of a bag: stride k owns the times in [t_k, t_(k+1)) between its
start apex and the next; which window a time falls in, and a window's first event."""

from __future__ import annotations

import numpy as np

__all__ = ["first_in", "window_of"]


def first_in(
    times: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    closed_lo: bool = False,
    closed_hi: bool = False,
) -> np.ndarray:
    """Index of the first entry of sorted ``times`` after ``lo`` (at or after if
    closed_lo) and before ``hi`` (at or before if closed_hi), per window; -1 if none."""
    i = np.searchsorted(times, lo, side="left" if closed_lo else "right")
    if times.size == 0:
        return np.full(np.shape(lo), -1)
    ti = times[np.minimum(i, times.size - 1)]
    inside = (i < times.size) & ((ti <= hi) if closed_hi else (ti < hi))
    return np.where(inside, i, -1)


def window_of(t: np.ndarray | list, starts: np.ndarray) -> np.ndarray:
    """Stride index whose window [t_k, t_(k+1)) holds each time (-1 before the first)."""
    return np.searchsorted(starts, np.asarray(t, dtype=float), side="right") - 1
