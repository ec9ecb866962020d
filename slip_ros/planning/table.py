"""The planner's fixed-point lookup table: build, save, load (validated), query.

Design.  At an apex the hopper's state is (speed v, height y); energy E = y + v^2/2 is
conserved, so a touchdown angle only chooses where on that energy curve the next apex
falls, i.e. the next apex speed v1 (signed).  Every behaviour is a target for v1:

    run      v1 = v       (1st-order fixed point, forwards or backwards)
    jump     v1 = 0       (point reach: all energy in height)
    reverse  v1 = -v      (orange line; shuttle = this stride then the mirror rule)
    target   v1 = any reachable signed speed
    clear_obstacle        toe height at the next apex y1 - cos(gamma_lo) = h, at the
                          highest speed in the direction of travel

The table stores the forward stride map on a regular grid over apex speed x apex height
x touchdown angle (non-dimensional; the grid axes are the quantities the simulator
publishes at every apex): next apex speed, liftoff angle and friction ratio, NaN where
the stride fails, and the leg length at maximum compression (``min_length``, l_min of the
conservative stride: the compression comes before a thrust switches the rest length, so
l_min does not depend on the thrust and the energy a thrust u adds has the closed form
R/2 [max(0, 1 + u - l_min)^2 - (1 - l_min)^2]; see planning.energy).  A query
interpolates the map bilinearly in (v, y) -- only where all four corner strides
succeed -- brackets the target along the angle axis, then refines
the chosen angle on the exact (batch) stride map until the target is hit to far below
1e-3 m/s.  States outside the grid and targets no angle reaches are refused with the
reason, never extrapolated.  Per grid point the table also holds the entries of run,
jump and reverse (angle, whether the stride respects the friction cone at the robot's
CoF and leaves room for the next touchdown).

The file format: :mod:`.table_file`.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..model.batch import stride_batch
from ..model.outcome import Outcome
from ..model.robot import Robot
from .plan import Plan, PlanError
from .roots import refine_brackets
from .table_file import (
    FORMAT,
    GRID_ARRAYS,
    MAP_ARRAYS,
    TABLE_BEHAVIORS,
    VERSION,
    read_table_file,
    write_table_file,
)

__all__ = [
    "FORMAT",
    "VERSION",
    "TABLE_BEHAVIORS",
    "PlanError",
    "Plan",
    "LookupTable",
    "build_table",
    "default_grid",
]

_REFINE_POINTS = 17
#: thrust axis of the table (fraction of l0): the default actuator limit either way
TABLE_THRUSTS = (-0.05, 0.05)


def default_grid(robot: Robot) -> dict:
    """Grid of the shipped table: speed +-3 sqrt(g l0), height 1.02..2.02 l0, angle +-50 deg."""
    return {
        "speeds": np.round(np.arange(-3.0, 3.0 + 1e-9, 0.1), 10),
        "heights": np.round(np.arange(1.02, 2.02 + 1e-9, 0.025), 10),
        "angles": np.radians(np.arange(-50.0, 50.0 + 1e-9, 1.0)),
    }


def build_table(robot: Robot, grid: dict | None = None, progress=None) -> "LookupTable":
    """Compute the table for a robot.  progress: optional callable(done, total)."""
    grid = default_grid(robot) if grid is None else grid
    speeds, heights, angles = (np.asarray(grid[k], dtype=float) for k in GRID_ARRAYS)
    maps = {k: np.full((speeds.size, heights.size, angles.size), np.nan) for k in MAP_ARRAYS}
    thrusts = np.asarray(grid.get("thrusts", TABLE_THRUSTS), dtype=float)
    maps["thrust_next_speed"] = np.full(
        (speeds.size, heights.size, angles.size, thrusts.size), np.nan
    )
    for i, v in enumerate(speeds):
        b = stride_batch(v, heights[:, None], angles[None, :], robot.R)
        ok = b.outcome == Outcome.OK
        maps["next_speed"][i] = np.where(ok, b.apex_speed, np.nan)
        maps["liftoff_angle"][i] = np.where(ok, b.liftoff_angle, np.nan)
        maps["friction_ratio"][i] = np.where(ok, b.friction_ratio, np.nan)
        maps["min_length"][i] = np.where(ok, 1.0 - b.max_compression, np.nan)
        bt = stride_batch(
            v, heights[:, None, None], angles[None, :, None], robot.R, thrust=thrusts[None, None, :]
        )
        maps["thrust_next_speed"][i] = np.where(bt.outcome == Outcome.OK, bt.apex_speed, np.nan)
        if progress:
            progress(i + 1, speeds.size)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "robot": robot.to_dict(),
        "relative_stiffness": robot.R,
        "cof": robot.cof,
        "grid": {
            k: [float(grid[k][0]), float(grid[k][-1]), int(len(grid[k]))] for k in GRID_ARRAYS
        },
        "units": "speeds in sqrt(g*l0), heights in l0, angles in rad from the vertical",
        "generator": f"slip_ros {__version__}",
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    table = LookupTable(meta, speeds, heights, angles, maps, {}, thrusts)
    table.entries = table._grid_entries()
    return table


class LookupTable:
    """A loaded or freshly built table; query with :meth:`plan`."""

    def __init__(self, meta, speeds, heights, angles, maps, entries, thrusts):
        self.meta = meta
        self.thrusts = thrusts
        self.speeds, self.heights, self.angles = speeds, heights, angles
        self.maps = maps
        self.entries = entries
        r = meta["robot"]
        self.robot = Robot(
            mass=r["mass"],
            stiffness=r["stiffness"],
            leg_length=r["leg_length"],
            gravity=r["gravity"],
            cof=r["cof"],
        )

    # --- file format ----------------------------------------------------------------
    def save(self, path) -> Path:
        path = Path(path)
        arrays = {k: getattr(self, k) for k in GRID_ARRAYS}
        arrays["thrusts"] = self.thrusts
        arrays.update({k: v.astype(np.float32) for k, v in self.maps.items()})
        for name, entry in self.entries.items():
            for key, value in entry.items():
                arrays[f"{name}_{key}"] = value
        return write_table_file(path, self.meta, arrays)

    @classmethod
    def load(cls, path) -> "LookupTable":
        """Load and validate a table file; ValueError saying what is wrong."""
        path = Path(path)
        meta, grids, maps, entries, thrusts = read_table_file(path)
        try:
            table = cls(meta, *grids, maps, entries, thrusts)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"lookup table {path}: bad robot in metadata ({exc})") from None
        if not math.isclose(table.robot.R, float(meta["relative_stiffness"]), rel_tol=1e-9):
            raise ValueError(
                f"lookup table {path}: relative_stiffness {meta['relative_stiffness']} "
                f"does not match its robot (R = {table.robot.R})"
            )
        return table

    def check_robot(self, robot: Robot) -> None:
        """Refuse a robot other than the one the table was built for."""
        if not self.robot.same_as(robot):
            raise ValueError(
                f"lookup table is for {self.robot.describe()}, not for {robot.describe()}; "
                "build one with `slip-ros table build`"
            )

    def summary(self) -> dict:
        valid = np.isfinite(self.maps["next_speed"])
        s = {
            "format": self.meta["format"],
            "version": self.meta["version"],
            "generator": self.meta["generator"],
            "created": self.meta.get("created"),
            "robot": self.meta["robot"],
            "relative_stiffness": self.meta["relative_stiffness"],
            "cof": self.meta["cof"],
            "speed_range_mps": [
                float(self.speeds[0] * self.robot.velocity_scale),
                float(self.speeds[-1] * self.robot.velocity_scale),
                int(self.speeds.size),
            ],
            "height_range_m": [
                float(self.heights[0] * self.robot.leg_length),
                float(self.heights[-1] * self.robot.leg_length),
                int(self.heights.size),
            ],
            "angle_range_deg": [
                float(np.degrees(self.angles[0])),
                float(np.degrees(self.angles[-1])),
                int(self.angles.size),
            ],
            "successful_strides": f"{int(valid.sum())}/{valid.size}",
        }
        for b, e in self.entries.items():
            found = np.isfinite(e["angle"])
            s[f"{b}_entries"] = {
                "found": int(found.sum()),
                "grid_points": int(found.size),
                "feasible": int((found & e["friction_ok"] & e["ground_ok"]).sum()),
            }
        return s

    # --- queries ---------------------------------------------------------------------
    def target_speed(
        self,
        behavior: str,
        speed: float,
        obstacle_height: float | None = None,
        target_speed: float | None = None,
    ) -> float | None:
        """Non-dim next apex speed a behaviour aims at (None for clear_obstacle)."""
        if behavior == "run":
            return speed
        if behavior == "jump":
            return 0.0
        if behavior in ("reverse", "shuttle"):
            return -speed
        if behavior == "target":
            if target_speed is None or not math.isfinite(target_speed):
                raise PlanError(
                    "invalid_request", f"target needs a finite target speed, got {target_speed!r}"
                )
            return target_speed / self.robot.velocity_scale
        if behavior == "clear_obstacle":
            if obstacle_height is None or not (
                math.isfinite(obstacle_height) and obstacle_height > 0
            ):
                raise PlanError(
                    "invalid_request",
                    f"clear_obstacle needs a positive obstacle height, got {obstacle_height!r} m",
                )
            return None
        raise PlanError("invalid_request", f"unknown behaviour {behavior!r}")

    def plan(
        self,
        behavior: str,
        speed: float,
        height: float,
        *,
        obstacle_height: float | None = None,
        target_speed: float | None = None,
    ) -> Plan:
        """Touchdown angle for ``behavior`` from the apex (speed m/s, height m).

        obstacle_height (m) for clear_obstacle, target_speed (m/s, signed) for target.
        Raises PlanError with the reason when no admissible angle exists.
        """
        vs, l0 = self.robot.velocity_scale, self.robot.leg_length
        if not (math.isfinite(speed) and math.isfinite(height)):
            raise PlanError(
                "invalid_request", f"apex must be finite, got {speed!r} m/s, {height!r} m"
            )
        v, y = speed / vs, height / l0
        target = self.target_speed(behavior, v, obstacle_height, target_speed)
        curves = self.curves(v, y, speed, height)
        energy = y + 0.5 * v * v
        if target is not None:
            if 0.5 * target * target >= energy - 1.0:
                raise PlanError(
                    "beyond_energy",
                    f"{behavior}: next apex speed {target * vs:+.3f} m/s needs more energy than "
                    f"the apex ({speed:+.3f} m/s, {height:.3f} m) has: the next apex would be "
                    f"below the leg length {l0:.3f} m",
                )
            values = curves["next_speed"] - target

            def fun(b):
                return b.apex_speed - target
        else:
            h = obstacle_height / l0
            values = curves["next_height"] - np.cos(curves["liftoff_angle"]) - h
            direction = 1.0 if v >= 0 else -1.0
            values = np.where(direction * curves["next_speed"] > 0, values, np.nan)

            def fun(b):
                return np.where(
                    direction * b.apex_speed > 0,
                    b.apex_height - np.cos(b.liftoff_angle) - h,
                    np.nan,
                )

        brackets = _sign_changes(values)
        if not brackets:
            what = (
                f"next apex speed {target * vs:+.3f} m/s"
                if target is not None
                else f"toe clearance {obstacle_height:.3f} m moving "
                f"{'forwards' if v >= 0 else 'backwards'}"
            )
            raise PlanError(
                "no_angle",
                f"{behavior}: no touchdown angle in "
                f"[{math.degrees(self.angles[0]):.0f}, {math.degrees(self.angles[-1]):.0f}] deg "
                f"gives {what} from the apex ({speed:+.3f} m/s, {height:.3f} m)",
            )
        if target is not None:
            # the root nearest the vertical: the gentlest stride that does the job
            j = min(brackets, key=lambda j: abs(_interp_root(self.angles, values, j)))
        else:
            # the root with the highest speed in the direction of travel
            j = max(
                brackets,
                key=lambda j: direction * _interp(self.angles, curves["next_speed"], values, j),
            )
        angle, at, err = self._refine(v, y, fun, j)
        clearance = at["apex_height"] - math.cos(at["liftoff_angle"])
        err *= vs if target is not None else l0
        fr = at["friction_ratio"]
        return Plan(
            behavior=behavior,
            angle=angle,
            next_speed=at["apex_speed"] * vs,
            next_height=at["apex_height"] * l0,
            next_x=at["apex_x"] * l0,
            liftoff_angle=at["liftoff_angle"],
            friction_ratio=fr,
            friction_ok=fr <= self.robot.cof,
            ground_ok=clearance > 0,
            target_error=err,
        )

    def curves(self, v, y, speed, height):
        """Map quantities along the angle axis, bilinearly interpolated at (v, y)."""
        sp, hg = self.speeds, self.heights
        vs, l0 = self.robot.velocity_scale, self.robot.leg_length
        if not (sp[0] <= v <= sp[-1] and hg[0] <= y <= hg[-1]):
            raise PlanError(
                "outside_table",
                f"apex ({speed:+.3f} m/s, {height:.3f} m) is outside the table "
                f"(speed {sp[0] * vs:+.2f}..{sp[-1] * vs:+.2f} m/s, "
                f"height {hg[0] * l0:.3f}..{hg[-1] * l0:.3f} m)",
            )
        i = min(int(np.searchsorted(sp, v, side="right")) - 1, sp.size - 2)
        k = min(int(np.searchsorted(hg, y, side="right")) - 1, hg.size - 2)
        a = (v - sp[i]) / (sp[i + 1] - sp[i])
        c = (y - hg[k]) / (hg[k + 1] - hg[k])
        w = ((1 - a) * (1 - c), a * (1 - c), (1 - a) * c, a * c)
        corners = ((i, k), (i + 1, k), (i, k + 1), (i + 1, k + 1))
        out = {}
        for name in self.maps:
            m = self.maps[name]
            # NaN if any corner failed
            out[name] = sum(wi * m[ci, ki] for wi, (ci, ki) in zip(w, corners, strict=True))
        out["next_height"] = y + 0.5 * v * v - 0.5 * out["next_speed"] ** 2  # energy conservation
        return out

    def _refine(self, v, y, fun, j):
        """Refine the root near [angles[j], angles[j+1]] on the exact stride map.

        The bracket comes from the interpolated map, so the exact root may lie just
        outside it: the search spans the bracket and its two neighbours.  One vectorised
        evaluation of the batch map at _REFINE_POINTS angles per table cell; the sign
        change nearest the bracket's centre is taken and, inside it, the root and the
        stride quantities are interpolated by cubics through the four nearest points.
        Returns (angle, quantities at it, error estimate of the root function there:
        the difference between the cubic and the linear interpolant).
        """
        lo, hi = max(j - 1, 0), min(j + 2, self.angles.size - 1)
        n = (hi - lo) * (_REFINE_POINTS - 1) + 1
        grid = np.linspace(self.angles[lo], self.angles[hi], n)
        centre = 0.5 * (self.angles[j] + self.angles[j + 1])
        b = stride_batch(v, y, grid, self.robot.R)
        f = np.asarray(fun(b), dtype=float)
        idx = _sign_changes(f)
        if not idx:
            raise PlanError(
                "no_angle",
                f"the table's bracket [{math.degrees(self.angles[j]):.1f}, "
                f"{math.degrees(self.angles[j + 1]):.1f}] deg and its neighbours hold no root "
                "on the exact stride map (apex near a failure boundary)",
            )
        m = min(idx, key=lambda m: abs(grid[m] + grid[m + 1] - 2.0 * centre))
        sel = np.arange(max(0, min(m - 1, n - 4)), max(0, min(m - 1, n - 4)) + 4)
        x0 = grid[m]
        dx = grid[sel] - x0
        keys = ("apex_speed", "apex_height", "apex_x", "liftoff_angle", "friction_ratio")
        usable = np.isfinite(f[sel]) & np.all(
            [np.isfinite(getattr(b, k)[sel]) for k in keys], axis=0
        )
        t_lin = -f[m] / (f[m + 1] - f[m]) * (grid[m + 1] - x0)
        if usable.all():
            poly = np.polyfit(dx, f[sel], 3)
            roots = np.roots(poly)
            roots = roots[np.isreal(roots)].real
            inside = roots[(roots >= 0) & (roots <= grid[m + 1] - x0)]
            t = float(inside[np.argmin(np.abs(inside - t_lin))]) if inside.size else t_lin
            at = {k: float(np.polyval(np.polyfit(dx, getattr(b, k)[sel], 3), t)) for k in keys}
            err = abs(float(f[m] + (f[m + 1] - f[m]) * t / (grid[m + 1] - x0)))
        else:
            t = t_lin
            w = t / (grid[m + 1] - x0)
            at = {
                k: float(getattr(b, k)[m] + w * (getattr(b, k)[m + 1] - getattr(b, k)[m]))
                for k in keys
            }
            err = abs(float(f[m + 1] - f[m]))
        return float(x0 + t), at, err

    def _grid_entries(self) -> dict:
        """run/jump/reverse at every grid point, refined on the exact map (vectorised)."""
        V, Y = np.meshgrid(self.speeds, self.heights, indexing="ij")
        out = {}
        for name in TABLE_BEHAVIORS:
            target = {"run": V, "jump": np.zeros_like(V), "reverse": -V}[name]
            values = self.maps["next_speed"] - target[..., None]
            hit = _first_bracket_nearest_vertical(values, self.angles)
            angle = np.full(V.shape, np.nan)
            f_ok = np.zeros(V.shape, dtype=bool)
            g_ok = np.zeros(V.shape, dtype=bool)
            cells = np.flatnonzero(hit >= 0)
            if cells.size:
                jj = hit.ravel()[cells]
                vv, yy, tt = V.ravel()[cells], Y.ravel()[cells], target.ravel()[cells]
                vals = values.reshape(-1, self.angles.size)[cells]
                ar = np.arange(cells.size)

                def fun(x, i, vv=vv, yy=yy, tt=tt):  # this behaviour's cells
                    return stride_batch(vv[i], yy[i], x, self.robot.R).apex_speed - tt[i]

                x, _, conv = refine_brackets(
                    fun, self.angles[jj], self.angles[jj + 1], vals[ar, jj], vals[ar, jj + 1]
                )
                b = stride_batch(vv, yy, x, self.robot.R)
                good = conv & (b.outcome == Outcome.OK)
                flat = angle.reshape(-1)
                flat[cells[good]] = x[good]
                f_ok.reshape(-1)[cells[good]] = b.friction_ratio[good] <= self.robot.cof
                g_ok.reshape(-1)[cells[good]] = (b.apex_height - np.cos(b.liftoff_angle))[good] > 0
            out[name] = {"angle": angle, "friction_ok": f_ok, "ground_ok": g_ok}
        return out


def _first_bracket_nearest_vertical(values, angles) -> np.ndarray:
    """Per grid point the bracket index (into angles) of the sign change nearest 0 rad, or -1."""
    a, b = values[..., :-1], values[..., 1:]
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b))
    mid = np.abs(0.5 * (angles[:-1] + angles[1:]))
    score = np.where(hit, mid, np.inf)
    best = np.argmin(score, axis=-1)
    return np.where(np.isfinite(np.take_along_axis(score, best[..., None], -1)[..., 0]), best, -1)


def _sign_changes(f) -> list[int]:
    f = np.asarray(f, dtype=float)
    a, b = f[:-1], f[1:]
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b))
    return [int(j) for j in np.flatnonzero(hit)]


def _interp_root(x, f, j) -> float:
    return float(x[j] - f[j] * (x[j + 1] - x[j]) / (f[j + 1] - f[j]))


def _interp(x, g, f, j) -> float:
    """g at the linearly interpolated root of f in [x[j], x[j+1]]."""
    t = -f[j] / (f[j + 1] - f[j])
    return float(g[j] + t * (g[j + 1] - g[j]))
