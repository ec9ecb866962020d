"""The energy figure's data: what planning.energy.plan_transition (the planner node's
energy planner) answers from the start apex (1.0 m/s, height) to each target apex of a
grid, of the start's energy curve and of three worked examples; and its CSV."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...model.batch import stride_batch
from ...model.dynamics import thrust_energy_change
from ...model.outcome import Outcome
from ...model.robot import Robot
from ...planning.energy import PlanError, plan_transition
from ...planning.table import LookupTable, build_table, default_grid
from ...resources import DEFAULT_TABLE, config_file
from .settings import FIXED_POINT_START, FigureSettings

__all__ = [
    "EnergyMap",
    "EnergyTarget",
    "energy_map",
    "energy_table",
    "check_energy",
    "energy_examples",
    "plan_targets",
    "one_stride_energy",
    "write_energy_csv",
    "ENERGY_SPEEDS",
    "ENERGY_HEIGHTS",
    "ENERGY_MAX_STRIDES",
    "ENERGY_CSV_COLUMNS",
]

#: the energy figure's target axes (SI); the shipped table spans 0.2805..0.5555 m, +-4.93 m/s
ENERGY_SPEEDS = (-2.5, 4.0)
ENERGY_HEIGHTS = (0.30, 0.55)
#: strides one transition may take: the planner node's max_transition_strides (config/slip.yaml)
ENERGY_MAX_STRIDES = 30
#: below this many targets the plans run in this process
ENERGY_POOL_MIN = 120


def energy_examples(height: float) -> tuple:
    """The worked transitions from the start apex (1.0 m/s, height m):
    (label, target speed m/s, target height m)."""
    return (
        (f"speed up: 1.0 → 2.0 m/s at {height:g} m", 2.0, height),
        ("vertical jump: to 0.50 m at 0 m/s", 0.0, 0.50),
        (f"reverse: 1.0 → −1.5 m/s at {height:g} m", -1.5, height),
    )


@dataclass(frozen=True)
class EnergyTarget:
    """A target apex (SI) and what plan_transition answers for it from the start apex."""

    kind: str  # "grid", "curve" (on the start's energy curve) or "example"
    speed: float  # m/s
    height: float  # m
    plans: tuple = ()  # EnergyPlan per stride; () when refused
    reason: str = ""  # PlanError.reason when refused
    message: str = ""  # PlanError message when refused

    @property
    def strides(self) -> int:
        """Strides of the plan; 0 when refused."""
        return len(self.plans)


@dataclass(frozen=True)
class EnergyMap:
    """plan_transition from one start apex to every target of a (speed, height) grid, to
    targets on the start's conservative energy curve and to the worked examples."""

    robot: Robot
    start: tuple  # (speed m/s, height m)
    u_max: float  # |thrust| limit, fraction of l0
    max_strides: int
    speeds: np.ndarray  # target speed axis, m/s
    heights: np.ndarray  # target height axis, m
    grid: tuple  # EnergyTarget per cell, speed index outer
    curve: tuple
    examples: tuple
    labels: tuple  # of the examples
    one_stride: tuple = (
        math.nan,
        math.nan,
    )  # least and most energy one stride from the start can add, J

    def cell(self, i: int, j: int) -> EnergyTarget:
        return self.grid[i * self.heights.size + j]

    @property
    def strides(self) -> np.ndarray:
        """(n_speed, n_height) strides per cell, 0 where refused."""
        return np.array([t.strides for t in self.grid]).reshape(self.speeds.size, self.heights.size)

    @property
    def energy_height(self) -> float:
        """The start apex's energy as a height, y0 + v0^2/(2 g) (m)."""
        v0, y0 = self.start
        return y0 + v0 * v0 / (2.0 * self.robot.gravity)

    def energy_change(self, speed, height):
        """Apex energy of (speed m/s, height m) minus the start's, J."""
        r = self.robot
        return (
            r.mass * r.gravity * (np.asarray(height) - self.energy_height)
            + 0.5 * r.mass * np.asarray(speed) ** 2
        )


def _same_physics(a: Robot, b: Robot) -> bool:
    """Robots equal but for max_thrust (which a table does not depend on)."""
    return replace(a, max_thrust=b.max_thrust).same_as(b)


def _table_path(settings: FigureSettings) -> Path:
    return Path(settings.table) if settings.table else config_file(DEFAULT_TABLE)


def check_energy(settings: FigureSettings) -> None:
    """Before any work: the energy figure's table loads, is for settings.robot (when given
    as settings.table) and holds the start apex (1.0 m/s, settings.height); ValueError or
    OSError with a one-line message otherwise."""
    path = _table_path(settings)
    table = LookupTable.load(path)
    r = settings.robot
    if _same_physics(table.robot, r):
        speeds, heights = table.speeds, table.heights
    elif settings.table:
        raise ValueError(
            f"lookup table {path} is for {table.robot.describe()}, not for "
            f"{r.describe()}; build one with `slip-ros table build`"
        )
    else:  # energy_table builds one on the default grid
        grid = default_grid(r)
        speeds, heights = grid["speeds"], grid["heights"]
    v, y = FIXED_POINT_START[0] / r.velocity_scale, settings.height / r.leg_length
    if not (speeds[0] <= v <= speeds[-1] and heights[0] <= y <= heights[-1]):
        raise ValueError(
            f"the energy figure's start apex ({FIXED_POINT_START[0]:g} m/s, {settings.height:g} m) "
            f"is outside the lookup table (height {heights[0] * r.leg_length:.4g}.."
            f"{heights[-1] * r.leg_length:.4g} m)"
        )


def energy_table(settings: FigureSettings, progress=None) -> LookupTable:
    """The lookup table of the energy figure: settings.table (refused when it is for another
    robot), else the shipped one, else (another robot) one built for settings.robot (some
    15 s).  progress: optional callable(stage, done, total), stage "table" while building."""
    path = _table_path(settings)
    table = LookupTable.load(path)
    if _same_physics(table.robot, settings.robot):
        return table
    if settings.table:
        raise ValueError(
            f"lookup table {path} is for {table.robot.describe()}, not for "
            f"{settings.robot.describe()}; build one with `slip-ros table build`"
        )
    return build_table(
        settings.robot, progress=(lambda d, n: progress("table", d, n)) if progress else None
    )


def _plan_one(table, start_speed, start_height, speed, height, u_max, max_strides):
    try:
        return (
            tuple(
                plan_transition(table, start_speed, start_height, speed, height, u_max, max_strides)
            ),
            "",
            "",
        )
    except PlanError as exc:
        return (), exc.reason, str(exc)


_WORKER_TABLE: LookupTable | None = None  # the table of a worker process (inherited at fork)


def _plan_chunk(requests):
    return [_plan_one(_WORKER_TABLE, *r) for r in requests]


def plan_targets(
    table: LookupTable,
    start: tuple,
    targets,
    u_max: float,
    max_strides: int = ENERGY_MAX_STRIDES,
    jobs: int = 1,
    progress=None,
    pool_min: int = ENERGY_POOL_MIN,
) -> list[tuple]:
    """plan_transition(table, *start, speed, height, u_max, max_strides) for each target
    (speed m/s, height m): per target (plans, reason, message), plans () when refused.

    jobs > 1 spreads the targets over that many forked worker processes (interleaved
    chunks, so the costly far targets are shared); each answer is the same call's, only
    computed elsewhere (fewer than pool_min targets run here).  progress: optional
    callable("energy", done, total)."""
    global _WORKER_TABLE
    requests = [
        (float(start[0]), float(start[1]), float(v), float(y), float(u_max), int(max_strides))
        for v, y in targets
    ]
    n = len(requests)
    import multiprocessing

    if jobs <= 1 or n < pool_min or "fork" not in multiprocessing.get_all_start_methods():
        out = []
        for k, r in enumerate(requests):
            out.append(_plan_one(table, *r))
            if progress:
                progress("energy", k + 1, n)
        return out
    from concurrent.futures import ProcessPoolExecutor, as_completed

    chunks = min(n, 16 * jobs)
    index = [list(range(c, n, chunks)) for c in range(chunks)]
    out: list = [None] * n
    _WORKER_TABLE = table  # fork: the workers inherit it, nothing to pickle or re-import
    try:
        with ProcessPoolExecutor(
            max_workers=jobs, mp_context=multiprocessing.get_context("fork")
        ) as pool:
            futures = {pool.submit(_plan_chunk, [requests[k] for k in idx]): idx for idx in index}
            done = 0
            for f in as_completed(futures):
                for k, answer in zip(futures[f], f.result(), strict=True):
                    out[k] = answer
                done += len(futures[f])
                if progress:
                    progress("energy", done, n)
    finally:
        _WORKER_TABLE = None
    return out


def energy_map(
    settings: FigureSettings,
    table: LookupTable | None = None,
    grid: int | None = None,
    progress=None,
) -> EnergyMap:
    """The energy figure's plans from (1.0 m/s, settings.height) with |u| <= the robot's
    max_thrust: a grid x grid target grid over ENERGY_SPEEDS x ENERGY_HEIGHTS, targets on
    the start's energy curve (between the grid rows, both directions, and its top) and
    the worked examples.  progress: optional callable(stage, done, total)."""
    r = settings.robot
    if table is None:
        check_energy(settings)
        table = energy_table(settings, progress)
    n = grid or settings.energy_grid
    start = (FIXED_POINT_START[0], settings.height)
    speeds = np.linspace(*ENERGY_SPEEDS, n)
    heights = np.linspace(*ENERGY_HEIGHTS, n)
    e_height = start[1] + start[0] ** 2 / (2.0 * r.gravity)
    cells = [("grid", float(v), float(y)) for v in speeds for y in heights]
    curve = []
    for y in 0.5 * (heights[1:] + heights[:-1]):  # between the rows: clear of the cell numbers
        if y < e_height:
            v = math.sqrt(2.0 * r.gravity * (e_height - y))
            curve += [
                ("curve", s * v, float(y))
                for s in (1.0, -1.0)
                if ENERGY_SPEEDS[0] <= s * v <= ENERGY_SPEEDS[1]
            ]
    if ENERGY_HEIGHTS[0] <= e_height <= ENERGY_HEIGHTS[1]:
        curve.append(("curve", 0.0, e_height))
    examples = energy_examples(settings.height)
    ex = [("example", float(v), float(y)) for _, v, y in examples]
    wanted = cells + curve + ex
    answers = plan_targets(
        table,
        start,
        [(v, y) for _, v, y in wanted],
        r.max_thrust,
        ENERGY_MAX_STRIDES,
        settings.jobs,
        progress,
    )
    targets = [
        EnergyTarget(kind, v, y, *a) for (kind, v, y), a in zip(wanted, answers, strict=True)
    ]
    nc, nu = len(cells), len(curve)
    return EnergyMap(
        robot=r,
        start=start,
        u_max=r.max_thrust,
        max_strides=ENERGY_MAX_STRIDES,
        speeds=speeds,
        heights=heights,
        grid=tuple(targets[:nc]),
        curve=tuple(targets[nc : nc + nu]),
        examples=tuple(targets[nc + nu :]),
        labels=tuple(label for label, _, _ in examples),
        one_stride=one_stride_energy(r, *start),
    )


def one_stride_energy(robot: Robot, speed: float, height: float, step_deg: float = 0.25) -> tuple:
    """The least and the most energy (J) one stride from the apex (speed m/s, height m)
    can add with |u| <= robot.max_thrust: the closed form R/2 [(1 + u - l_min)^2 -
    (1 - l_min)^2] at u = -+max_thrust over the touchdown angles (step_deg apart) whose
    conservative stride succeeds within the friction cone (l_min from that stride)."""
    g = np.radians(np.arange(-89.0, 89.0, step_deg))
    b = stride_batch(speed / robot.velocity_scale, height / robot.leg_length, g, robot.R)
    with np.errstate(invalid="ignore"):
        ok = (b.outcome == Outcome.OK) & (b.friction_ratio <= robot.cof)
    if not ok.any():
        return (math.nan, math.nan)
    l_min = 1.0 - b.max_compression[ok]
    mgl = robot.mass * robot.gravity * robot.leg_length
    return (
        float(np.min(thrust_energy_change(-robot.max_thrust, l_min, robot.R))) * mgl,
        float(np.max(thrust_energy_change(robot.max_thrust, l_min, robot.R))) * mgl,
    )


ENERGY_CSV_COLUMNS = (
    "kind",
    "target_speed_mps",
    "target_height_m",
    "energy_change_J",
    "strides",
    "reason",
    "thrusts",
    "touchdown_angles_deg",
    "message",
)


def write_energy_csv(m: EnergyMap, path: Path) -> Path:
    """One row per target: kind (grid, curve, example), the target apex (m/s, m), its energy
    minus the start's (J), the strides (empty when refused) and the reason, the thrust
    (fraction of l0) and touchdown angle (deg) of each stride (';'-separated)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ENERGY_CSV_COLUMNS)
        for t in (*m.grid, *m.curve, *m.examples):
            w.writerow(
                [
                    t.kind,
                    repr(t.speed),
                    repr(t.height),
                    f"{float(m.energy_change(t.speed, t.height)):.6f}",
                    t.strides or "",
                    t.reason,
                    ";".join(repr(p.thrust) for p in t.plans),
                    ";".join(repr(math.degrees(p.angle)) for p in t.plans),
                    t.message,
                ]
            )
    return path
