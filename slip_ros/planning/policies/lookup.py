"""The table policies: the lookup table's grid turned into vectorised angle maps
(:class:`TablePolicies`), and ``table`` and ``table_thrust`` as policies, blind or over a
known terrain (:class:`Table`, :func:`table_foothold`).

Units: non-dimensional (lengths l0, speeds sqrt(g l0), energy m g l0, angles rad from the
vertical); TablePolicies' apex heights are above the ground of the stride.

* ``table`` (angle only): the touchdown angle whose next apex speed is v_ref, computed on
  the lookup table's grid points from its stored next-speed map (the root nearest the
  vertical, linear along the angle axis) and interpolated bilinearly over the apex (speed,
  height): a deadbeat speed controller.  It cannot change the energy;
* ``table_thrust`` (angle + thrust): the target apex (v_ref, y_target); the angle from the
  table's grid (the next-speed map with the thrust, a quadratic in the thrust through the
  table's thrust axis, with the thrust of the closed form below), interpolated over (speed,
  height, target height), and the thrust that restores the target energy,
  u = l_min - 1 + sqrt((1 - l_min)^2 + 2 dE / R), l_min the table's leg length at maximum
  compression interpolated at the chosen angle (planning/energy.py), saturated at the limit;
  where no angle reaches the target, the speed angle and the thrust whose predicted height
  is nearest the target.

Terrain knowledge (:class:`Table`).  Blind: the apex height above the ground of the last
stance; table_thrust aims at the reference height over that ground (it holds the reference
energy).  Known ``ground``: the foot placed by planning.foothold among the pieces near
the landing (:func:`table_foothold`), table_thrust aiming above the highest ground within
LOOKAHEAD ahead.  Known ``level`` (a level per stride): planned on it, table_thrust aiming
above ``level_ahead``.  Where a plan faults the angle is the reference angle.

Faults of :meth:`TablePolicies.plan`: FAULT_OUTSIDE_TABLE (the apex off the grid),
FAULT_NO_ANGLE (no root), -1 none.
"""

from __future__ import annotations

import numpy as np

from ...model.dynamics import thrust_for_energy
from ..foothold import Foothold, aim_height, choose_foothold
from ..table import LookupTable
from .protocol import FAULT_NO_ANGLE, FAULT_OUTSIDE_TABLE, Apexes, Choice, Reference

__all__ = [
    "TablePolicies",
    "TABLE_POLICIES",
    "FAULT_OUTSIDE_TABLE",
    "FAULT_NO_ANGLE",
    "Table",
    "table_foothold",
]

#: the table policies' names
TABLE_POLICIES = ("table", "table_thrust")


def _roots_nearest_vertical(f, angles):
    """Per leading index the root of f along the last (angle) axis nearest 0 rad,
    linear between the grid angles; NaN where f changes sign nowhere."""
    a, b = f[..., :-1], f[..., 1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        hit = np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b))
        t = np.where(hit, a / (a - b), np.nan)
    root = angles[:-1] + t * np.diff(angles)
    score = np.where(hit, np.abs(root), np.inf)
    j = np.argmin(score, axis=-1)
    best = np.take_along_axis(root, j[..., None], -1)[..., 0]
    return np.where(np.isfinite(np.take_along_axis(score, j[..., None], -1)[..., 0]), best, np.nan)


def _corners(grid, x):
    """Cell index and fraction of x on a regular or irregular increasing grid."""
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2)
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


def _interp(values, grids, points):
    """Multilinear interpolation of ``values`` (shape of the grids) at points (tuple of
    arrays), NaN corners left out and the weights of the others renormalised; NaN where
    every corner is NaN.  Points must lie inside the grids."""
    cells = [_corners(g, p) for g, p in zip(grids, points, strict=True)]
    total = 0.0
    weight = 0.0
    for corner in np.ndindex(*(2,) * len(grids)):
        idx = tuple(i + c for (i, _), c in zip(cells, corner, strict=True))
        w = np.prod([a if c else 1.0 - a for (_, a), c in zip(cells, corner, strict=True)], axis=0)
        val = values[idx]
        ok = np.isfinite(val)
        total = total + np.where(ok, w * np.where(ok, val, 0.0), 0.0)
        weight = weight + np.where(ok, w, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight > 1e-12, total / weight, np.nan)


def _thrust_for(l_min, dE, R, u_lo, u_hi):
    """The closed-form thrust restoring dE (model.dynamics.thrust_for_energy), saturated to
    [u_lo, u_hi]; where not even leaving at once dumps dE, u_lo."""
    u = thrust_for_energy(dE, l_min, R)
    u = np.where(np.isnan(u), u_lo, u)
    return np.clip(np.where(np.isfinite(u), u, 0.0), u_lo, u_hi)


class TablePolicies:
    """The table's grid turned into the two vectorised angle maps of the table policies.

    ``speed_angle[i, k]``: at grid apex (speeds[i], heights[k]) the angle whose next apex
    speed is v_ref (the conservative next-speed map).  ``thrust_angle[i, k, q]``: the angle
    whose next apex speed is v_ref with the thrust u(gamma) that brings the energy to
    heights[q] + v_ref^2/2 (next speed with thrust: the quadratic in u through the table's
    thrust axis, u saturated at the limit).  Both interpolated (multi)linearly at the apex.
    """

    def __init__(self, table: LookupTable, v_ref: float, u_max: float):
        self.table = table
        self.sp, self.hg, self.an = table.speeds, table.heights, table.angles
        self.R = table.robot.R
        thr = np.asarray(table.thrusts, dtype=float)
        if not (thr.size == 2 and thr[0] < 0 < thr[1]):
            raise ValueError(
                f"the table's thrust axis {thr.tolist()} is not one negative and one "
                "positive thrust"
            )
        self.u_lo, self.u_hi = max(float(thr[0]), -u_max), min(float(thr[1]), u_max)
        self.v_ref = float(v_ref)
        F = table.maps["next_speed"]
        self.l_min = table.maps["min_length"]
        self.speed_angle = _roots_nearest_vertical(F - v_ref, self.an)
        # thrust_angle, its grid cells computed when first needed (a column of them ~40 ms)
        self._thrust_angle = np.full((self.sp.size, self.hg.size, self.hg.size), np.nan)
        self._done = np.zeros(self._thrust_angle.shape, dtype=bool)

    @property
    def thrust_angle(self) -> np.ndarray:
        """thrust_angle[i, k, q] (class docstring), every cell."""
        grid = np.indices(self._thrust_angle.shape).reshape(3, -1)
        self._ensure(*grid)
        return self._thrust_angle

    def _ensure(self, i, k, q) -> None:
        """Compute the cells (i, k, q) (int arrays) of thrust_angle not yet computed: each
        cell's angle axis as the whole grid would give it."""
        todo = ~self._done[i, k, q]
        if not todo.any():
            return
        i, k, q = np.unique(np.stack((i[todo], k[todo], q[todo])), axis=1)
        maps = self.table.maps
        t0, t1 = (float(t) for t in self.table.thrusts)
        F, Fm, Fp = (
            maps["next_speed"][i, k],
            maps["thrust_next_speed"][i, k, :, 0],
            maps["thrust_next_speed"][i, k, :, 1],
        )
        E = self.hg[k, None] + 0.5 * self.sp[i, None] ** 2
        v_ref = self.v_ref
        dE = self.hg[q, None] + 0.5 * v_ref * v_ref - E
        u = _thrust_for(self.l_min[i, k], dE, self.R, self.u_lo, self.u_hi)
        v1 = (
            Fm * u * (u - t1) / (t0 * (t0 - t1))
            + F * (u - t0) * (u - t1) / (t0 * t1)
            + Fp * (u - t0) * u / ((t1 - t0) * t1)
        )
        self._thrust_angle[i, k, q] = _roots_nearest_vertical(v1 - v_ref, self.an)
        self._done[i, k, q] = True

    def inside(self, v, y):
        return (v >= self.sp[0]) & (v <= self.sp[-1]) & (y >= self.hg[0]) & (y <= self.hg[-1])

    def angle(self, v, y):
        """Angle-only deadbeat angle at apexes (v, y) inside the grid (NaN: none)."""
        return _interp(self.speed_angle, (self.sp, self.hg), (v, y))

    def angle_thrust(self, v, y, y_target, gamma=None):
        """(angle, thrust) for the target apex (v_ref, y_target), all relative to the ground
        of the stride; y_target limited to the grid's heights.  gamma: use this angle
        instead of the planned one (the thrust is then computed at it)."""
        yt = np.clip(y_target, self.hg[0], self.hg[-1])
        if gamma is None:
            points = np.broadcast_arrays(v, y, yt)
            grids = (self.sp, self.hg, self.hg)
            lo = [np.ravel(_corners(grid, p)[0]) for grid, p in zip(grids, points, strict=True)]
            corners = list(np.ndindex(2, 2, 2))  # the cells _interp reads
            self._ensure(
                *(np.concatenate([c + d[axis] for d in corners]) for axis, c in enumerate(lo))
            )
            g = _interp(self._thrust_angle, (self.sp, self.hg, self.hg), (v, y, yt))
        else:
            g = gamma
        return g, self.thrust(v, y, yt, g)

    def predict(self, v, y, gamma, u):
        """Next apex (speed, height) of the stride (v, y, gamma) with thrust u, from the
        table: the next speed quadratic in u through the thrust axis, the height from the
        closed-form energy change (all relative to the stride's ground)."""
        gq = np.clip(gamma, self.an[0], self.an[-1])
        grids, pts = (self.sp, self.hg, self.an), (v, y, gq)
        f0 = _interp(self.table.maps["next_speed"], grids, pts)
        fm = _interp(self.table.maps["thrust_next_speed"][..., 0], grids, pts)
        fp = _interp(self.table.maps["thrust_next_speed"][..., 1], grids, pts)
        lm = _interp(self.l_min, grids, pts)
        t0, t1 = (float(t) for t in self.table.thrusts)
        v1 = (
            fm * u * (u - t1) / (t0 * (t0 - t1))
            + f0 * (u - t0) * (u - t1) / (t0 * t1)
            + fp * (u - t0) * u / ((t1 - t0) * t1)
        )
        gain = 0.5 * self.R * (np.maximum(0.0, 1.0 + u - lm) ** 2 - (1.0 - lm) ** 2)
        return v1, y + 0.5 * v * v + gain - 0.5 * v1 * v1

    def height_thrust(self, v, y, y_target, gamma, samples: int = 21):
        """The thrust in [u_lo, u_hi] whose predicted next apex height is nearest y_target at
        a given angle (the speed then follows): the thrust of a foot placed off the plan."""
        us = np.linspace(self.u_lo, self.u_hi, samples)
        v1, h1 = self.predict(v[:, None], y[:, None], gamma[:, None], us[None, :])
        miss = (h1 - y_target[:, None]) ** 2 + 0.1 * (v1 - self.v_ref) ** 2
        cost = np.where(np.isfinite(h1), miss, np.inf)
        j = np.argmin(cost, axis=1)
        fallback = self.thrust(v, y, y_target, gamma)
        return np.where(np.isfinite(cost[np.arange(v.size), j]), us[j], fallback)

    def thrust(self, v, y, y_target, gamma):
        gq = np.clip(np.where(np.isfinite(gamma), gamma, 0.0), self.an[0], self.an[-1])
        lm = _interp(self.l_min, (self.sp, self.hg, self.an), (v, y, gq))
        dE = y_target + 0.5 * self.v_ref**2 - (y + 0.5 * v * v)
        return _thrust_for(np.where(np.isfinite(lm), lm, 1.0), dE, self.R, self.u_lo, self.u_hi)

    def plan(self, name: str, v, y, yt):
        """(angle, thrust, fault) of the table policy ``name`` from the apexes (v, y) above
        the stride's ground (as the policy believes it) and the target heights yt above it
        (table_thrust); angle NaN and thrust 0 where fault >= 0."""
        inside = self.inside(v, y)
        vq, yq = np.where(inside, v, self.sp[0]), np.where(inside, y, self.hg[0])  # any grid point
        if name == "table":
            g, u = self.angle(vq, yq), np.zeros(v.size)
        elif name == "table_thrust":
            g, u = self.angle_thrust(vq, yq, yt)
            none = ~np.isfinite(g)
            if none.any():  # no angle reaches the target: the speed angle, the height thrust
                j = np.flatnonzero(none)
                g[j] = self.angle(vq[j], yq[j])
                ok = np.isfinite(g[j])
                j = j[ok]
                if j.size:
                    yc = np.clip(yt[j], self.hg[0], self.hg[-1])
                    u[j] = self.height_thrust(vq[j], yq[j], yc, g[j])
        else:
            raise ValueError(f"table policy {name!r} is not one of {', '.join(TABLE_POLICIES)}")
        f = np.where(~inside, FAULT_OUTSIDE_TABLE, np.where(np.isfinite(g), -1, FAULT_NO_ANGLE))
        return np.where(f < 0, g, np.nan), np.where(f < 0, u, 0.0), f


def table_foothold(
    tables: TablePolicies, name: str, ground, lanes, x, y, v, y_ref: float, angle: float
) -> Foothold:
    """The table policy ``name``'s touchdown over a known ground (planning.foothold) from
    the apexes (x, y world datum, v) of ``lanes``: table_thrust aims at y_ref above the
    highest ground within LOOKAHEAD ahead; ``angle`` the reference angle (the nominal
    landing's, and a faulted plan's)."""
    lanes = np.asarray(lanes)

    def plan(i, yb, ytb):
        g, u, f = tables.plan(name, np.broadcast_to(v, lanes.shape)[i], yb, ytb)
        return np.where(f < 0, g, angle), u, f

    if name == "table_thrust":
        target = aim_height(ground, lanes, x, y_ref)
        hg = tables.hg

        def replan(i, yb, ytb, gam):
            return tables.height_thrust(
                np.broadcast_to(v, lanes.shape)[i], yb, np.clip(ytb, hg[0], hg[-1]), gam
            )

    else:
        target, replan = np.full(lanes.shape, y_ref), None  # angle only: no target height
    return choose_foothold(ground, lanes, x, y, v, target, angle, plan, replan)


class Table:
    """The table policy ``name`` (table, table_thrust) of the reference apex, blind or over
    the terrain the apexes carry (module docstring)."""

    def __init__(self, reference: Reference, name: str):
        reference.need(name, "angle", "speed", "height")
        if not isinstance(reference.tables, TablePolicies):
            raise ValueError(f"policy {name} needs the lookup table's TablePolicies")
        if name not in TABLE_POLICIES:
            raise ValueError(f"table policy {name!r} is not one of {', '.join(TABLE_POLICIES)}")
        self.name, self.tables = name, reference.tables
        self.angle, self.y_ref = reference.angle, reference.height

    def plan(self, v, y, yt) -> Choice:
        """TablePolicies.plan with the reference angle where it faults."""
        g, u, f = self.tables.plan(self.name, v, y, yt)
        return Choice(np.where(f < 0, g, self.angle), u, f)

    def __call__(self, apexes: Apexes) -> Choice:
        v, Y = apexes.speed, apexes.height
        if apexes.level is not None:  # known: a level per stride
            G = apexes.level
            if self.name == "table_thrust":
                return self.plan(v, Y - G, self.y_ref + apexes.level_ahead - G)
            return self.plan(v, Y - G, np.full(v.shape, self.y_ref))
        if apexes.ground is not None:  # known: the foot placed on the ground
            hold = table_foothold(
                self.tables,
                self.name,
                apexes.ground,
                np.arange(apexes.size),
                apexes.x,
                Y,
                v,
                self.y_ref,
                self.angle,
            )
            ok = hold.fault < 0
            return Choice(
                np.where(ok, hold.angle, self.angle), np.where(ok, hold.thrust, 0.0), hold.fault
            )
        Gb = apexes.stance_ground  # blind: above the ground of the last stance
        return self.plan(v, Y - Gb, self.y_ref - Gb)
