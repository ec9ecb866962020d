"""Periodicity of stretches of strides and the Fig. 7 area of each stride.

Periodicity compares apex states (speed m/s, height m) to a tolerance ``tol`` (both
components, in m/s and m): a stretch of consecutive successful strides of one behaviour
with apexes a_0 .. a_n (n strides) is

    1st-order  every stride returns to its start apex: |a_(j+1) - a_j| <= tol for all j
    2nd-order  not 1st-order, n >= 2, and |a_(j+2) - a_j| <= tol for all j: every apex
               comes back after two strides (the paper's 2nd-order fixed points:
               shuttle, and jump or clear_obstacle followed by their mirror stride)
    none       otherwise (or a single stride that does not return)

Fig. 7 areas, of a stride from start speed v0 to next apex speed v1, for v0 > 0:
3 if v1 > v0 (lower and faster), 2 if -v0 <= v1 <= v0 (higher and slower), 1 if
v1 < -v0 (backwards, faster than v0 was forwards).  For v0 < 0 the motion is mirrored
(v0, v1 -> -v0, -v1); for v0 = 0 the direction is taken from v1 (area 3 if v1 != 0).
A stride within ``tol`` (m/s) of a line of Fig. 7 lies on it: first_order (v1 = v0, the
border of areas 3 and 2, written "2/3"), zero_mean (v1 = -v0, border of 2 and 1, "1/2")
or point_reach (v1 = 0, inside area 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Stretch",
    "fig7_area",
    "fig7_line",
    "area_label",
    "stride_periods",
    "periodicity",
    "stretches",
    "PERIODS",
]

PERIODS = ("1st-order", "2nd-order", "none")


def fig7_area(v0, v1) -> np.ndarray:
    """Fig. 7 area (1, 2, 3) of strides from speeds v0 to v1 (any speed unit); NaN where
    either is NaN."""
    v0, v1 = np.broadcast_arrays(np.asarray(v0, dtype=float), np.asarray(v1, dtype=float))
    direction = np.where(v0 != 0, np.sign(v0), np.sign(v1))
    direction = np.where(direction == 0, 1.0, direction)
    a, b = v0 * direction, v1 * direction
    area = np.full(v0.shape, np.nan)
    with np.errstate(invalid="ignore"):
        area[b > a] = 3
        area[(b <= a) & (b >= -a)] = 2
        area[b < -a] = 1
    return area


def fig7_line(v0, v1, tol: float) -> list[str]:
    """The Fig. 7 line each stride lies on within tol ('' if none): first_order,
    zero_mean or point_reach (checked in this order)."""
    v0, v1 = np.broadcast_arrays(np.asarray(v0, dtype=float), np.asarray(v1, dtype=float))
    out = []
    for a, b in zip(v0.ravel(), v1.ravel(), strict=True):
        if abs(b - a) <= tol:
            out.append("first_order")
        elif abs(b + a) <= tol:
            out.append("zero_mean")
        elif abs(b) <= tol:
            out.append("point_reach")
        else:
            out.append("")
    return out


def area_label(area: float, line: str) -> str:
    """Text of a stride's area: '1', '2', '3', '0' (failed), the border '2/3' or '1/2'
    when it lies on the first_order or zero_mean line, '' when undefined."""
    if line == "first_order":
        return "2/3"
    if line == "zero_mean":
        return "1/2"
    return "" if not np.isfinite(area) else str(int(area))


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    return np.all(np.abs(a - b) <= tol, axis=-1)


def periodicity(apexes: np.ndarray, tol: float) -> str:
    """Periodicity of a stretch from its apex sequence ((n+1, 2) array: speed, height)."""
    a = np.asarray(apexes, dtype=float).reshape(-1, 2)
    n = a.shape[0] - 1
    if n < 1 or not np.all(np.isfinite(a)):
        return "none"
    if np.all(_close(a[1:], a[:-1], tol)):
        return "1st-order"
    if n >= 2 and np.all(_close(a[2:], a[:-2], tol)):
        return "2nd-order"
    return "none"


def stride_periods(start: np.ndarray, end: np.ndarray, ok: np.ndarray, tol: float) -> np.ndarray:
    """Per stride k: 1 if apex k+1 == apex k, 2 if apex k+2 == apex k (strides k and
    k+1 successful) but apex k+1 differs, else 0.  start/end: (n, 2) apex arrays."""
    n = len(ok)
    out = np.zeros(n, dtype=int)
    first = ok & _close(end, start, tol)
    out[first] = 1
    if n >= 2:
        second = ok[:-1] & ok[1:] & ~first[:-1] & _close(end[1:], start[:-1], tol)
        out[:-1][second] = 2
    return out


@dataclass(frozen=True)
class Stretch:
    """Consecutive successful strides first..last (inclusive) of one behaviour."""

    behavior: str
    first: int
    last: int
    t_start: float  # s, start apex of the first stride
    t_end: float  # s, end apex of the last stride
    periodicity: str
    apexes: tuple  # the distinct apexes of one period: ((speed, height), ...)

    @property
    def strides(self) -> int:
        return self.last - self.first + 1

    def to_dict(self) -> dict:
        return {
            "behavior": self.behavior,
            "first_stride": self.first,
            "last_stride": self.last,
            "strides": self.strides,
            "t_start_s": self.t_start,
            "t_end_s": self.t_end,
            "periodicity": self.periodicity,
            "period_apexes": [{"speed_mps": v, "height_m": h} for v, h in self.apexes],
        }


def stretches(behavior, ok, start, end, t_start, t_end, tol: float) -> list[Stretch]:
    """Split the strides at behaviour changes and unsuccessful strides; classify each.

    behavior: labels per stride; ok: bool per stride; start/end: (n, 2) start and end
    apexes (speed, height); t_start/t_end: their times (s).
    """
    out: list[Stretch] = []
    n = len(ok)
    k = 0
    while k < n:
        if not ok[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and ok[j + 1] and behavior[j + 1] == behavior[k]:
            j += 1
        seq = np.vstack((start[k : j + 1], end[j : j + 1]))
        kind = periodicity(seq, tol)
        period = {"1st-order": 1, "2nd-order": 2}.get(kind, 0)
        apexes = tuple((float(v), float(h)) for v, h in seq[:period])
        out.append(
            Stretch(str(behavior[k]), k, j, float(t_start[k]), float(t_end[j]), kind, apexes)
        )
        k = j + 1
    return out
