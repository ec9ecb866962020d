"""Reproductions of the paper's Figs. 2-10 (PNG) and Table II (CSV, Markdown), and the
energy figure (energy.png, energy.csv): Fig. 7's question with the thrust as a third input.

Every figure is computed here from the model (numerical stride map; Table II also from
the analytic stance approximation) for a given robot; the paper's own values only
appear where the paper printed them (Table II's "paper" column).  The energy figure is
what planning.energy.plan_transition (the planner node's energy planner) answers from
the start apex (1.0 m/s, height) to each target apex.  Plotting uses matplotlib's Agg
canvas directly (no pyplot state, no display needed).

Conventions: SI on the axes (m, m/s, deg), angles from the vertical, positive = foot
ahead in +x; second touchdown by the mirror rule gamma_td,2 = -gamma_lo,1.
"""
from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .model.analytic import TABLE_II_ROWS, table_ii
from .model.batch import stride_batch
from .model.dynamics import thrust_energy_change
from .model.outcome import Outcome
from .model.robot import Robot
from .model.simulate import simulate
from .model.stride import Stride
from .planning.behavior_map import BehaviorMap, behavior_map
from .planning.energy import PlanError, plan_transition
from .planning.fixed_points import fixed_points
from .planning.table import LookupTable, build_table, default_grid
from .resources import DEFAULT_TABLE, config_file

__all__ = ["FIGURES", "FigureSettings", "make_figures", "stride_path", "response_path",
           "trace_lines", "draw_behavior_map", "first_stride_succeeds", "principal_fixed_points", "fig2_data", "fig3_data", "fig7_map",
           "RESPONSES", "write_table_ii", "parse_only", "EnergyMap", "EnergyTarget", "energy_map",
           "energy_table", "check_energy", "energy_examples", "plan_targets", "plot_energy", "write_energy_csv",
           "ENERGY_SPEEDS", "ENERGY_HEIGHTS", "ENERGY_MAX_STRIDES", "ENERGY_CSV_COLUMNS"]

#: start points of the paper's two-stride response figures: (speed m/s, angle deg)
FIXED_POINT_START = (1.0, 6.13)
AREA_POINTS = {"fig8": (1.5, 6.13, 3), "fig9": (1.0, 12.0, 2), "fig10": (1.0, 32.0, 1)}

LINE_STYLE = {   # Fig. 7 colours as the paper describes them
    "first_order": ("tab:blue", "1st-order fixed points ($\\dot x_1 = \\dot x_0$)"),
    "point_reach": ("#7fd16b", "point reach, vertical jump ($\\dot x_1 = 0$)"),
    "zero_mean": ("darkorange", "zero mean speed, shuttle ($\\dot x_1 = -\\dot x_0$)"),
    "obstacle": ("darkgreen", "obstacle clearance, h = {h:.2f} m"),
    "stumble": ("black", "stumble (no room for the next touchdown)"),
    "friction": ("red", "friction cone limit, CoF = {cof:g}"),
}
AREA_COLOURS = ("#e4e4e4", "#e9dcf5", "#fff3c4", "#d8ecfb")   # area 0 (fails), 1, 2, 3
AREA_LABELS = ("first stride fails", "Area 1: backwards, faster than $\\dot x_0$",
               "Area 2: higher and slower", "Area 3: lower and faster")


@dataclass(frozen=True)
class FigureSettings:
    """What the figures are computed for.

    height: start apex height (m); obstacle_height: Fig. 7's dark green line (m);
    grid: Fig. 7 points per axis; fig2_grid: (n_R, n_speed) of Fig. 2; fig3_points:
    speeds of Fig. 3; energy_grid: target points per axis of the energy figure;
    table: lookup table file of the energy figure (None: the shipped one); jobs: worker
    processes of the energy figure's plans.
    """

    robot: Robot
    height: float = 0.35
    obstacle_height: float = 0.1
    grid: int = 300
    fig2_grid: tuple = (26, 50)
    fig3_points: int = 100
    dpi: int = 120
    energy_grid: int = 25
    table: str | None = None
    jobs: int = 1

    def __post_init__(self):
        if not (math.isfinite(self.height) and self.height > self.robot.leg_length):
            raise ValueError(f"apex height must exceed the leg length {self.robot.leg_length} m, "
                             f"got {self.height!r} m")
        if not (math.isfinite(self.obstacle_height) and self.obstacle_height > 0):
            raise ValueError(f"obstacle height must be positive, got {self.obstacle_height!r} m")
        if not (isinstance(self.grid, int) and self.grid >= 10):
            raise ValueError(f"grid must be an integer of at least 10, got {self.grid!r}")
        if not (isinstance(self.energy_grid, int) and self.energy_grid >= 3):
            raise ValueError(f"energy grid must be an integer of at least 3, got {self.energy_grid!r}")
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ValueError(f"jobs must be a positive integer, got {self.jobs!r}")

    @property
    def y0(self) -> float:
        """Start apex height, non-dimensional."""
        return self.height / self.robot.leg_length


# --- data ---------------------------------------------------------------------------

def principal_fixed_points(speed, height, R, angles) -> tuple[np.ndarray, np.ndarray]:
    """Per element of broadcast(speed, height, R): the fixed-point angle nearest the
    vertical (rad, NaN if none) and its friction ratio."""
    fp = fixed_points(speed, height, R, angles)
    shape = np.broadcast_shapes(np.shape(speed), np.shape(height), np.shape(R))
    angle = np.full(shape, np.nan)
    fric = np.full(shape, np.nan)
    best = np.full(shape, np.inf)
    for idx, a, f in zip(map(tuple, fp.index), fp.angle, fp.friction_ratio):
        if abs(a) < best[idx]:
            best[idx], angle[idx], fric[idx] = abs(a), a, f
    return angle, fric


def fig2_data(y0: float, n_R: int = 41, n_speed: int = 60):
    """Fig. 2 surface: R (40..140), non-dim speeds (0.05..5), angle (rad), friction ratio."""
    Rs = np.linspace(40.0, 140.0, n_R)
    speeds = np.linspace(0.05, 5.0, n_speed)
    angles = np.radians(np.arange(-1.5, 60.0 + 1e-9, 1.5))     # the principal root stays below 50 deg here
    angle, fric = principal_fixed_points(speeds[None, :], y0, Rs[:, None], angles)
    return Rs, speeds, angle, fric


def fig3_data(R: float, y0: float, n: int = 100):
    """Fig. 3: every fixed point for non-dim speeds 0.1..10 at one R: (speed, angle rad, friction)."""
    speeds = np.linspace(0.1, 10.0, n)
    fp = fixed_points(speeds, y0, R)
    order = np.lexsort((fp.angle, fp.index[:, 0]))
    return speeds[fp.index[order, 0]], fp.angle[order], fp.friction_ratio[order]


def fig7_map(settings: FigureSettings, grid: int | None = None) -> BehaviorMap:
    """The Fig. 7 behaviour map: start speed 0.02..3 m/s x start touchdown angle -20..60 deg."""
    r, n = settings.robot, grid or settings.grid
    speeds = np.linspace(0.02, 3.0, n) / r.velocity_scale
    angles = np.radians(np.linspace(-20.0, 60.0, n))
    return behavior_map(r.R, settings.y0, speeds, angles, r.cof,
                        settings.obstacle_height / r.leg_length)


def trace_lines(points: np.ndarray, max_jump: float) -> list[np.ndarray]:
    """Join a line's located points (rows (v0, gamma0, branch), grouped by speed) into
    polylines: points of consecutive speed rows are linked one-to-one, nearest angle
    first, when their angles differ by less than max_jump."""
    if points.size == 0:
        return []
    speeds = np.unique(points[:, 0])
    tracks: list[list] = []
    open_tracks: dict[int, float] = {}
    for v in speeds:
        row = np.sort(points[points[:, 0] == v, 1])
        pairs = sorted((abs(g - last), t, j) for t, last in open_tracks.items()
                       for j, g in enumerate(row) if abs(g - last) < max_jump)
        used_t, used_j, nxt = set(), set(), {}
        for _, t, j in pairs:
            if t in used_t or j in used_j:
                continue
            used_t.add(t)
            used_j.add(j)
            tracks[t].append((v, row[j]))
            nxt[t] = row[j]
        for j, g in enumerate(row):
            if j not in used_j:
                tracks.append([(v, g)])
                nxt[len(tracks) - 1] = g
        open_tracks = nxt
    return [np.array(t) for t in tracks]


def stride_path(s: Stride, samples: int = 80) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body path of one stride (non-dim, x from its start apex): (t, x, y).

    Ballistic fall in closed form, stance from the dense solution, ballistic rise to the
    next apex; a failed stride ends where it failed.
    """
    v, y0 = s.start_speed, s.start_height
    if not math.isfinite(s.t_touchdown):
        return np.zeros(1), np.zeros(1), np.full(1, y0)
    t = [np.linspace(0.0, s.t_touchdown, samples)]
    x = [v * t[0]]
    y = [y0 - 0.5 * t[0] ** 2]
    if s.stance_solution is not None:
        t_end = s.stance_time if math.isfinite(s.stance_time) else s.fail_time - s.t_touchdown
        ts = np.linspace(0.0, t_end, 2 * samples)
        st = s.stance_state(ts)
        t.append(s.t_touchdown + ts)
        x.append(st[0])
        y.append(st[1])
    if s.ok:
        tr = np.linspace(0.0, s.t_rise, samples)
        xl, yl, vx, vy = s.liftoff
        t.append(s.t_touchdown + s.stance_time + tr)
        x.append(xl + vx * tr)
        y.append(yl + vy * tr - 0.5 * tr ** 2)
    return np.concatenate(t), np.concatenate(x), np.concatenate(y)


def response_path(strides: list[Stride], robot: Robot) -> dict:
    """A run of strides in SI: dense path (t s, x m, y m), apex speeds (m/s), heights (m),
    touchdown/liftoff points (m) and feet (m), positions continuing stride to stride."""
    l0, ts, vs = robot.leg_length, robot.time_scale, robot.velocity_scale
    T, X, Y, td, lo, feet = [], [], [], [], [], []
    x0 = t0 = 0.0
    speeds, heights = [strides[0].start_speed * vs], [strides[0].start_height * l0]
    apexes = [(0.0, heights[0])]
    for s in strides:
        t, x, y = stride_path(s)
        T.append((t + t0) * ts)
        X.append((x + x0) * l0)
        Y.append(y * l0)
        if math.isfinite(s.t_touchdown):
            td.append(((s.touchdown[0] + x0) * l0, s.touchdown[1] * l0))
            feet.append((s.foot_x + x0) * l0)
        if math.isfinite(s.stance_time):
            lo.append(((s.liftoff[0] + x0) * l0, s.liftoff[1] * l0))
        if not s.ok:
            break
        speeds.append(s.apex_speed * vs)
        heights.append(s.apex_height * l0)
        x0 += s.apex_x
        apexes.append((x0 * l0, s.apex_height * l0))
        t0 += s.duration
    return {"t": np.concatenate(T), "x": np.concatenate(X), "y": np.concatenate(Y),
            "segments": [np.column_stack((x, y)) for x, y in zip(X, Y)],
            "apex": np.array(apexes), "apex_speed": np.array(speeds), "apex_height": np.array(heights),
            "touchdown": np.array(td).reshape(-1, 2), "liftoff": np.array(lo).reshape(-1, 2),
            "feet": np.array(feet), "strides": strides}


def _run(robot: Robot, speed: float, height: float, angle_deg: float, strides: int = 2,
         policy: str = "mirror") -> list[Stride]:
    return simulate(speed / robot.velocity_scale, height / robot.leg_length, math.radians(angle_deg),
                    robot.R, policy, strides, robot.cof)


def _fixed_point_angle(settings: FigureSettings, speed: float) -> float:
    """The 1st-order fixed-point angle nearest the vertical at (speed m/s, settings.height), deg."""
    r = settings.robot
    a, _ = principal_fixed_points(np.array([speed / r.velocity_scale]), settings.y0, r.R,
                                  np.radians(np.arange(-80.0, 80.0 + 1e-9, 0.5)))
    if not np.isfinite(a[0]):
        raise ValueError(f"no 1st-order fixed point at {speed} m/s, {settings.height} m for this robot")
    return math.degrees(a[0])


# --- plotting -------------------------------------------------------------------------

def _figure(size) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
    return path


def _robot_text(r: Robot) -> str:
    return (f"m = {r.mass:g} kg, k = {r.stiffness:g} N/m, $l_0$ = {r.leg_length:g} m, "
            f"R = {r.R:.1f}, CoF = {r.cof:g}")


def plot_fig2(settings: FigureSettings, path: Path) -> Path:
    r = settings.robot
    Rs, speeds, angle, fric = fig2_data(settings.y0, *settings.fig2_grid)
    deg = np.degrees(angle)
    fig = _figure((13, 5.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    V, RR = np.meshgrid(speeds, Rs)
    surf = ax3.plot_surface(V, RR, np.ma.masked_invalid(deg), cmap="viridis", linewidth=0,
                            antialiased=True, rstride=1, cstride=1)
    ax3.set_xlabel("apex speed $\\dot x_0^*$ (non-dim.)")
    ax3.set_ylabel("relative stiffness R")
    ax3.set_zlabel("touchdown angle $\\gamma_{td,0}$ (deg)")
    ax3.view_init(elev=25, azim=-125)
    ax3.set_title("surface")
    ax = fig.add_subplot(1, 2, 2)
    cf = ax.contourf(speeds, Rs, deg, levels=20, cmap="viridis")
    cs = ax.contour(speeds, Rs, deg, levels=np.arange(5, 80, 5), colors="white", linewidths=0.6)
    ax.clabel(cs, fmt="%d°", fontsize=8)
    ax.contour(speeds, Rs, fric, levels=[r.cof], colors="red", linewidths=2, linestyles="--")
    ax.axhline(r.R, color="black", lw=1, ls=":")
    ax.set_xlabel("apex speed $\\dot x_0^*$ (non-dim., units of $\\sqrt{g l_0}$)")
    ax.set_ylabel("relative leg stiffness R = $k l_0/(m g)$")
    top = ax.secondary_xaxis("top", functions=(lambda v: v * r.velocity_scale,
                                               lambda u: u / r.velocity_scale))
    top.set_xlabel(f"apex speed (m/s) for $l_0$ = {r.leg_length:g} m")
    fig.colorbar(cf, ax=ax, label="1st-order fixed-point touchdown angle $\\gamma_{td,0}$ (deg)")
    handles = [Line2D([], [], color="red", lw=2, ls="--", label=f"needed CoF = {r.cof:g} (below right: slips)"),
               Line2D([], [], color="black", lw=1, ls=":", label=f"R = {r.R:.1f} (Fig. 3)")]
    ax.legend(handles=handles, loc="upper left", fontsize=9, framealpha=0.9)
    ax.set_title("filled contour")
    fig.colorbar(surf, ax=ax3, shrink=0.6, pad=0.1, label="$\\gamma_{td,0}$ (deg)")
    fig.suptitle(f"Fig. 2: 1st-order fixed points for R = 40…140 at $y_0^*$ = {settings.y0:.3f} "
                 "(touchdown angle nearest the vertical)")
    return _save(fig, path, settings.dpi)


def plot_fig3(settings: FigureSettings, path: Path) -> Path:
    r = settings.robot
    v, a, f = fig3_data(r.R, settings.y0, settings.fig3_points)
    ok = f <= r.cof
    vs = r.velocity_scale
    fig = _figure((10, 6))
    ax = fig.add_subplot()
    ax.plot(v * vs, np.degrees(a), color="0.75", lw=1, zorder=1)
    ax.scatter(v[ok] * vs, np.degrees(a[ok]), s=60, facecolors="none", edgecolors="tab:blue", lw=1.5,
               label=f"feasible: needed CoF ≤ {r.cof:g}", zorder=3)
    ax.scatter(v[~ok] * vs, np.degrees(a[~ok]), s=12, color="red",
               label=f"slips: needed CoF > {r.cof:g}", zorder=3)
    fp = _fixed_point_angle(settings, FIXED_POINT_START[0])
    ax.plot([FIXED_POINT_START[0]], [fp], marker="*", ms=14, color="gold", mec="black", ls="none",
            label=f"{FIXED_POINT_START[0]:g} m/s: {fp:.2f}° (paper: {FIXED_POINT_START[1]}°)", zorder=4)
    ax.set_xlabel("apex speed $\\dot x_0$ (m/s)")
    ax.set_ylabel("1st-order fixed-point touchdown angle $\\gamma_{td,0}$ (deg)")
    top = ax.secondary_xaxis("top", functions=(lambda u: u / vs, lambda w: w * vs))
    top.set_xlabel("apex speed $\\dot x_0^*$ (non-dim.)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title(f"Fig. 3: 1st-order fixed points, $y_0$ = {settings.height:g} m "
                 f"($y_0^*$ = {settings.y0:.3f}), friction checked at CoF = {r.cof:g}\n{_robot_text(r)}",
                 fontsize=10)
    return _save(fig, path, settings.dpi)


def plot_fig7(settings: FigureSettings, path: Path, bmap: BehaviorMap | None = None) -> Path:
    r = settings.robot
    m = bmap if bmap is not None else fig7_map(settings)
    vs = r.velocity_scale
    sp, an = m.speeds * vs, np.degrees(m.angles)
    fig = _figure((12.5, 7.5))
    ax = fig.add_subplot()
    handles = draw_behavior_map(ax, m, vs, settings.obstacle_height, r.cof,
                                widths={"first_order": 2.4, "stumble": 2.4, "friction": 2.4})
    fp = _fixed_point_angle(settings, FIXED_POINT_START[0])
    ax.plot([FIXED_POINT_START[0]], [fp], marker="*", ms=16, color="gold", mec="black", ls="none", zorder=5)
    handles.append(Line2D([], [], marker="*", ms=12, color="gold", mec="black", ls="none",
                          label=f"fixed point {FIXED_POINT_START[0]:g} m/s, {fp:.2f}° (Figs. 4-6)"))
    for name, (speed, angle, area) in AREA_POINTS.items():
        ax.plot([speed], [angle], marker="o", ms=9, color="white", mec="black", mew=1.6, zorder=5)
        ax.annotate(f"Fig. {name[3:]}\n{speed:g} m/s, {angle:g}°", (speed, angle),
                    xytext=(10, -4 if area != 3 else -22), textcoords="offset points", fontsize=9,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.5", alpha=0.85), zorder=6)
    handles.append(Line2D([], [], marker="o", ms=8, color="white", mec="black", ls="none",
                          label="start points of Figs. 8, 9, 10"))
    for k, txt in ((1, "1"), (2, "2"), (3, "3")):
        sel = (m.area == k) & m.feasible
        if sel.any():
            i, j = _label_cell(sel)
            ax.text(sp[i], an[j], f"Area {txt}", fontsize=14, weight="bold", color="0.35",
                    ha="center", va="center", zorder=4)
    ax.set_xlim(sp[0], sp[-1])
    ax.set_ylim(an[0], an[-1])
    ax.set_xlabel("start apex speed $\\dot x_0$ (m/s)")
    ax.set_ylabel("start touchdown angle $\\gamma_{td,0}$ (deg from vertical, + = foot ahead)")
    top = ax.secondary_xaxis("top", functions=(lambda u: u / vs, lambda w: w * vs))
    top.set_xlabel("$\\dot x_0^*$ (non-dim.)")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9,
              borderaxespad=0)
    ax.set_title(f"Fig. 7: SLIP 2nd-order fixed points: areas and lines "
                 f"($y_0$ = {settings.height:g} m, mirror rule at the 2nd touchdown)\n{_robot_text(r)}",
                 fontsize=11)
    return _save(fig, path, settings.dpi)


def draw_behavior_map(ax, m: BehaviorMap, velocity_scale: float, obstacle_height: float,
                      cof: float, widths: dict | None = None, width: float = 2.0) -> list:
    """Draw a Fig. 7 map on ``ax`` in m/s and deg: the areas, the infeasible hatch and the
    lines (where the first stride succeeds), at zorder 2.  velocity_scale: m/s per unit of
    non-dimensional speed; obstacle_height (m), cof: for the legend; widths: line width
    per line name (default ``width``).  Returns the legend handles."""
    sp, an = m.speeds * velocity_scale, np.degrees(m.angles)
    ax.pcolormesh(sp, an, m.area.T, cmap=ListedColormap(AREA_COLOURS), vmin=-0.5, vmax=3.5,
                  shading="nearest", rasterized=True)
    hatch = ax.contourf(sp, an, (~m.feasible).astype(float).T, levels=[0.5, 1.5],
                        colors="none", hatches=["////"])
    hatch.set_edgecolor("0.6")
    hatch.set_linewidth(0)
    handles = [Patch(facecolor=c, edgecolor="0.6", label=lab)
               for c, lab in zip(AREA_COLOURS[1:], AREA_LABELS[1:])]
    handles += [Patch(facecolor=AREA_COLOURS[0], edgecolor="0.6", label=AREA_LABELS[0]),
                Patch(facecolor="white", edgecolor="0.6", hatch="////",
                      label="not feasible (slips or stumbles)")]
    step = abs(an[1] - an[0])
    for name, (colour, label) in LINE_STYLE.items():
        pts = first_stride_succeeds(m, name)
        if pts.size == 0:
            continue
        lw = (widths or {}).get(name, width)
        for tr in trace_lines(np.column_stack((pts[:, 0] * velocity_scale, np.degrees(pts[:, 1]))),
                              6 * step):
            ax.plot(tr[:, 0], tr[:, 1], color=colour, lw=lw, solid_capstyle="round", zorder=2)
        handles.append(Line2D([], [], color=colour, lw=lw,
                              label=label.format(h=obstacle_height, cof=cof)))
    return handles


def first_stride_succeeds(m: BehaviorMap, name: str) -> np.ndarray:
    """A line's points (speed, angle, ...) where the first stride reaches its next apex
    (all of the stumble line, which is that boundary): a crossing inside the failed
    region bounds nothing."""
    pts = m.lines.get(name, np.empty((0, 3)))
    if name == "stumble" or pts.size == 0:
        return pts
    b = stride_batch(pts[:, 0], m.height, pts[:, 1], m.R)
    return pts[b.outcome == Outcome.OK]


def _label_cell(sel: np.ndarray) -> tuple[int, int]:
    """A grid cell well inside a region (the point farthest from its boundary, coarse)."""
    from scipy.ndimage import distance_transform_edt
    d = distance_transform_edt(np.pad(sel, 1))[1:-1, 1:-1]
    i, j = np.unravel_index(np.argmax(d), d.shape)
    return int(i), int(j)


@dataclass(frozen=True)
class Response:
    """A response figure: runs (label, speed m/s, angle deg or None = fixed point, style)."""

    title: str
    runs: tuple
    strides: int = 2
    policy: str = "mirror"


RESPONSES = {
    "fig4": Response("Fig. 4: SLIP response at 1.5 m/s, 6.13° beside the fixed point 1.0 m/s",
                     (("$\\dot x_0$ = 1.5 m/s, $\\gamma_{td,0}$ = 6.13°", 1.5, 6.13, "thick"),
                      ("fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = {fp}°", 1.0, None, "thin"))),
    "fig5": Response("Fig. 5: SLIP response at 1.0 m/s, 12° beside the fixed point 1.0 m/s",
                     (("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 12°", 1.0, 12.0, "thick"),
                      ("fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = {fp}°", 1.0, None, "thin"))),
    "fig6": Response("Fig. 6: the 1st-order fixed point 1.0 m/s: every stride the same",
                     (("fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td}$ = {fp}° every stride",
                       1.0, None, "thin"),), strides=5, policy="fixed"),
    "fig8": Response("Fig. 8: Area 3 2nd-order fixed point at 1.5 m/s, 6.13°",
                     (("$\\dot x_0$ = 1.5 m/s, $\\gamma_{td,0}$ = 6.13°", 1.5, 6.13, "thick"),)),
    "fig9": Response("Fig. 9: Area 2 2nd-order fixed point at 1.0 m/s, 12°",
                     (("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 12°", 1.0, 12.0, "thick"),)),
    "fig10": Response("Fig. 10: Area 1 2nd-order fixed point at 1.0 m/s, 32°",
                      (("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 32°", 1.0, 32.0, "thick"),)),
}

_STYLE = {"thick": dict(color="red", lw=2.6), "thin": dict(color="tab:blue", lw=1.2)}


def plot_response(settings: FigureSettings, spec: Response, path: Path) -> Path:
    r = settings.robot
    fp = _fixed_point_angle(settings, FIXED_POINT_START[0])
    fig = _figure((12, 8))
    gs = fig.add_gridspec(2, 2, height_ratios=(1.35, 1.0))
    ax = fig.add_subplot(gs[0, :])
    a_v, a_y = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    notes = []
    for label, speed, angle, style in spec.runs:
        angle = fp if angle is None else angle
        label = label.replace("{fp}", f"{fp:.2f}")
        strides = _run(r, speed, settings.height, angle, spec.strides, spec.policy)
        p = response_path(strides, r)
        st = _STYLE[style]
        ax.plot(p["x"], p["y"], label=label, **st)
        ax.plot(p["touchdown"][:, 0], p["touchdown"][:, 1], "v", color=st["color"], ms=7, mec="black", mew=0.6)
        ax.plot(p["liftoff"][:, 0], p["liftoff"][:, 1], "^", color=st["color"], ms=7, mec="black", mew=0.6)
        for (xt, yt), foot in zip(p["touchdown"], p["feet"]):
            ax.plot([foot, xt], [0.0, yt], color=st["color"], lw=0.8, alpha=0.5)
        for (xl, yl), foot in zip(p["liftoff"], p["feet"]):
            ax.plot([foot, xl], [0.0, yl], color=st["color"], lw=0.8, alpha=0.5, ls="--")
        ax.plot(p["feet"], np.zeros(len(p["feet"])), "s", color=st["color"], ms=6, mec="black", mew=0.6)
        ax.plot(p["apex"][:, 0], p["apex"][:, 1], "o", color=st["color"], ms=6, mec="black", mew=0.6)
        for k, (xa, ya) in enumerate(p["apex"]):
            ax.annotate(str(k), (xa, ya), xytext=(0, 5), textcoords="offset points", ha="center",
                        fontsize=8, color=st["color"])
        for seg in p["segments"]:          # direction of travel, mid-fall of each stride
            k = len(seg) // 12
            ax.annotate("", seg[k + 2], seg[k], arrowprops=dict(arrowstyle="-|>", color=st["color"],
                                                                lw=st["lw"] * 0.6, mutation_scale=14))
        n = np.arange(len(p["apex_speed"]))
        a_v.plot(n, p["apex_speed"], "o-", label=label, color=st["color"], lw=st["lw"] * 0.7, ms=8)
        a_y.plot(n, p["apex_height"], "o-", label=label, color=st["color"], lw=st["lw"] * 0.7, ms=8)
        gam = ", ".join(f"{math.degrees(s.touchdown_angle):+.2f}°" for s in strides)
        ok = all(s.ok for s in strides)
        ret = (f"after {len(strides)} strides: {p['apex_speed'][-1]:.4f} m/s, {p['apex_height'][-1]:.4f} m"
               if ok else f"stride {len(strides)} fails: {strides[-1].outcome.label}")
        notes.append(f"{label}: touchdowns {gam}; {ret}; max CoF needed "
                     f"{max(s.friction_ratio for s in strides):.3f}")
    ax.axhline(0.0, color="0.3", lw=1)
    ax.set_ylim(-0.01, ax.get_ylim()[1] + 0.02)
    ax.set_xlabel("horizontal position x (m)")
    ax.set_ylabel("body height y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, fontsize=9,
              handles=ax.get_legend_handles_labels()[0] + [
                  Line2D([], [], marker="v", color="0.4", ls="none", label="touchdown"),
                  Line2D([], [], marker="^", color="0.4", ls="none", label="liftoff"),
                  Line2D([], [], marker="s", color="0.4", ls="none", label="foot (leg: solid at TD, dashed at LO)"),
                  Line2D([], [], marker="o", color="0.4", ls="none", label="apex n (0 = start)")])
    ax.set_title(f"{spec.title}\n{_robot_text(r)}; $y_0$ = {settings.height:g} m; "
                 + ("mirror rule $\\gamma_{td,n+1} = -\\gamma_{lo,n}$" if spec.policy == "mirror"
                    else "same touchdown angle every stride"), fontsize=10)
    for a, key, unit, pad in ((a_v, "apex speed $\\dot x$", "m/s", 0.05), (a_y, "apex height y", "m", 0.005)):
        lo_, hi_ = a.get_ylim()
        if hi_ - lo_ < 2 * pad:          # a constant series: show it flat, not its rounding noise
            mid = 0.5 * (lo_ + hi_)
            a.set_ylim(mid - pad, mid + pad)
        a.ticklabel_format(axis="y", useOffset=False)
        a.set_xlabel("apex number (0 = start, n = after stride n)")
        a.set_ylabel(f"{key} ({unit})")
        a.set_xticks(range(spec.strides + 1))
        a.grid(alpha=0.3)
        a.set_title(f"per-stride {key.split(' $')[0]}", fontsize=10)
    if a_v.get_ylim()[0] < 0:
        a_v.axhline(0.0, color="0.6", lw=0.8)
    fig.text(0.01, 0.0, "\n".join(notes), fontsize=8, va="bottom", ha="left", family="monospace")
    fig.get_layout_engine().set(rect=(0, 0.04 * len(notes), 1, 1 - 0.04 * len(notes)))
    return _save(fig, path, settings.dpi)


def write_table_ii(robot: Robot, csv_path: Path, md_path: Path) -> list[Path]:
    """Table II (two strides, mirror rule) as CSV (long form) and Markdown (one table per column)."""
    table = table_ii(robot)
    sources = ("paper", "analytic", "analytic_energy", "numeric")
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "apex", "variable", "unit", *sources])
        for name, col in table.items():
            for i, (apex, var, unit) in enumerate(TABLE_II_ROWS):
                w.writerow([name, apex, var, unit, *(_csv_value(col[k], i) for k in sources)])
    lines = ["# Table II: two-cycle SLIP calculations", "",
             f"Robot: {robot.describe()}. Mirror rule at the next touchdown "
             "($\\gamma_{td,n+1} = -\\gamma_{lo,n}$).", "",
             "- **paper**: the values printed in the paper (its analytic calculation);",
             "- **analytic**: the analytic stance approximation (Geyer et al. 2005), liftoff velocity "
             "from the differentiated formulas;",
             "- **analytic (E)**: the same, horizontal liftoff speed from energy conservation;",
             "- **numeric**: the numerical stride map (tight DOP853 integration).", ""]
    for name, col in table.items():
        speed, height, angle = col["start"]
        lines += [f"## {name}: start {speed:g} m/s, {height:g} m, {angle:g} deg", "",
                  "| apex | variable | paper | analytic | analytic (E) | numeric |",
                  "|---|---|---:|---:|---:|---:|"]
        for i, (apex, var, unit) in enumerate(TABLE_II_ROWS):
            digits = 2 if unit == "deg" else 3
            cells = [_md_value(col[k], i, digits + (k != "paper")) for k in sources]
            lines.append(f"| {apex} | {var} ({unit}) | " + " | ".join(cells) + " |")
        lines.append("")
    md_path.write_text("\n".join(lines))
    return [csv_path, md_path]


def _csv_value(values, i):
    if values is None or not math.isfinite(values[i]):
        return ""
    return repr(float(values[i]))


def _md_value(values, i, digits):
    if values is None or not math.isfinite(values[i]):
        return "–"
    return f"{values[i]:.{digits}f}"


# --- energy planning: the thrust as a third input --------------------------------------

#: the energy figure's target axes (SI); the shipped table spans 0.2805..0.5555 m, +-4.93 m/s
ENERGY_SPEEDS = (-2.5, 4.0)
ENERGY_HEIGHTS = (0.30, 0.55)
#: strides one transition may take: the planner node's max_transition_strides (config/slip.yaml)
ENERGY_MAX_STRIDES = 30
#: below this many targets the plans run in this process
ENERGY_POOL_MIN = 120
#: hatch of a refused target per PlanError reason
REASON_HATCH = {"actuator_limit": "////", "friction_cone": "\\\\\\\\", "ground_clearance": "xxx",
                "outside_table": "...", "no_angle": "+++", "invalid_request": "---"}
_EXAMPLE_COLOURS = ("crimson", "darkviolet", "darkorange")


def energy_examples(height: float) -> tuple:
    """The worked transitions from the start apex (1.0 m/s, height m):
    (label, target speed m/s, target height m)."""
    return ((f"speed up: 1.0 → 2.0 m/s at {height:g} m", 2.0, height),
            ("vertical jump: to 0.50 m at 0 m/s", 0.0, 0.50),
            (f"reverse: 1.0 → −1.5 m/s at {height:g} m", -1.5, height))


@dataclass(frozen=True)
class EnergyTarget:
    """A target apex (SI) and what plan_transition answers for it from the start apex."""

    kind: str                 # "grid", "curve" (on the start's energy curve) or "example"
    speed: float              # m/s
    height: float             # m
    plans: tuple = ()         # EnergyPlan per stride; () when refused
    reason: str = ""          # PlanError.reason when refused
    message: str = ""         # PlanError message when refused

    @property
    def strides(self) -> int:
        """Strides of the plan; 0 when refused."""
        return len(self.plans)


@dataclass(frozen=True)
class EnergyMap:
    """plan_transition from one start apex to every target of a (speed, height) grid, to
    targets on the start's conservative energy curve and to the worked examples."""

    robot: Robot
    start: tuple              # (speed m/s, height m)
    u_max: float              # |thrust| limit, fraction of l0
    max_strides: int
    speeds: np.ndarray        # target speed axis, m/s
    heights: np.ndarray       # target height axis, m
    grid: tuple               # EnergyTarget per cell, speed index outer
    curve: tuple
    examples: tuple
    labels: tuple             # of the examples
    one_stride: tuple = (math.nan, math.nan)   # least and most energy one stride from the start can add, J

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
        return r.mass * r.gravity * (np.asarray(height) - self.energy_height) + 0.5 * r.mass * np.asarray(speed) ** 2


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
        raise ValueError(f"lookup table {path} is for {table.robot.describe()}, not for "
                         f"{r.describe()}; build one with `slip-ros table build`")
    else:                                   # energy_table builds one on the default grid
        grid = default_grid(r)
        speeds, heights = grid["speeds"], grid["heights"]
    v, y = FIXED_POINT_START[0] / r.velocity_scale, settings.height / r.leg_length
    if not (speeds[0] <= v <= speeds[-1] and heights[0] <= y <= heights[-1]):
        raise ValueError(f"the energy figure's start apex ({FIXED_POINT_START[0]:g} m/s, {settings.height:g} m) "
                         f"is outside the lookup table (height {heights[0] * r.leg_length:.4g}.."
                         f"{heights[-1] * r.leg_length:.4g} m)")


def energy_table(settings: FigureSettings, progress=None) -> LookupTable:
    """The lookup table of the energy figure: settings.table (refused when it is for another
    robot), else the shipped one, else (another robot) one built for settings.robot (some
    15 s).  progress: optional callable(stage, done, total), stage "table" while building."""
    path = _table_path(settings)
    table = LookupTable.load(path)
    if _same_physics(table.robot, settings.robot):
        return table
    if settings.table:
        raise ValueError(f"lookup table {path} is for {table.robot.describe()}, not for "
                         f"{settings.robot.describe()}; build one with `slip-ros table build`")
    return build_table(settings.robot, progress=(lambda d, n: progress("table", d, n)) if progress else None)


def _plan_one(table, start_speed, start_height, speed, height, u_max, max_strides):
    try:
        return tuple(plan_transition(table, start_speed, start_height, speed, height, u_max, max_strides)), "", ""
    except PlanError as exc:
        return (), exc.reason, str(exc)


_WORKER_TABLE: LookupTable | None = None      # the table of a worker process (inherited at fork)


def _plan_chunk(requests):
    return [_plan_one(_WORKER_TABLE, *r) for r in requests]


def plan_targets(table: LookupTable, start: tuple, targets, u_max: float, max_strides: int = ENERGY_MAX_STRIDES,
                 jobs: int = 1, progress=None, pool_min: int = ENERGY_POOL_MIN) -> list[tuple]:
    """plan_transition(table, *start, speed, height, u_max, max_strides) for each target
    (speed m/s, height m): per target (plans, reason, message), plans () when refused.

    jobs > 1 spreads the targets over that many forked worker processes (interleaved
    chunks, so the costly far targets are shared); each answer is the same call's, only
    computed elsewhere (fewer than pool_min targets run here).  progress: optional
    callable("energy", done, total)."""
    global _WORKER_TABLE
    requests = [(float(start[0]), float(start[1]), float(v), float(y), float(u_max), int(max_strides))
                for v, y in targets]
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
    _WORKER_TABLE = table           # fork: the workers inherit it, nothing to pickle or re-import
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            futures = {pool.submit(_plan_chunk, [requests[k] for k in idx]): idx for idx in index}
            done = 0
            for f in as_completed(futures):
                for k, answer in zip(futures[f], f.result()):
                    out[k] = answer
                done += len(futures[f])
                if progress:
                    progress("energy", done, n)
    finally:
        _WORKER_TABLE = None
    return out


def energy_map(settings: FigureSettings, table: LookupTable | None = None, grid: int | None = None,
               progress=None) -> EnergyMap:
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
    for y in 0.5 * (heights[1:] + heights[:-1]):       # between the rows: clear of the cell numbers
        if y < e_height:
            v = math.sqrt(2.0 * r.gravity * (e_height - y))
            curve += [("curve", s * v, float(y)) for s in (1.0, -1.0) if ENERGY_SPEEDS[0] <= s * v <= ENERGY_SPEEDS[1]]
    if ENERGY_HEIGHTS[0] <= e_height <= ENERGY_HEIGHTS[1]:
        curve.append(("curve", 0.0, e_height))
    examples = energy_examples(settings.height)
    ex = [("example", float(v), float(y)) for _, v, y in examples]
    wanted = cells + curve + ex
    answers = plan_targets(table, start, [(v, y) for _, v, y in wanted], r.max_thrust, ENERGY_MAX_STRIDES,
                           settings.jobs, progress)
    targets = [EnergyTarget(kind, v, y, *a) for (kind, v, y), a in zip(wanted, answers)]
    nc, nu = len(cells), len(curve)
    return EnergyMap(robot=r, start=start, u_max=r.max_thrust, max_strides=ENERGY_MAX_STRIDES,
                     speeds=speeds, heights=heights, grid=tuple(targets[:nc]),
                     curve=tuple(targets[nc:nc + nu]), examples=tuple(targets[nc + nu:]),
                     labels=tuple(label for label, _, _ in examples), one_stride=one_stride_energy(r, *start))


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
    return (float(np.min(thrust_energy_change(-robot.max_thrust, l_min, robot.R))) * mgl,
            float(np.max(thrust_energy_change(robot.max_thrust, l_min, robot.R))) * mgl)


ENERGY_CSV_COLUMNS = ("kind", "target_speed_mps", "target_height_m", "energy_change_J", "strides", "reason",
                      "thrusts", "touchdown_angles_deg", "message")


def write_energy_csv(m: EnergyMap, path: Path) -> Path:
    """One row per target: kind (grid, curve, example), the target apex (m/s, m), its energy
    minus the start's (J), the strides (empty when refused) and the reason, the thrust
    (fraction of l0) and touchdown angle (deg) of each stride (';'-separated)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ENERGY_CSV_COLUMNS)
        for t in (*m.grid, *m.curve, *m.examples):
            w.writerow([t.kind, repr(t.speed), repr(t.height), f"{float(m.energy_change(t.speed, t.height)):.6f}",
                        t.strides or "", t.reason,
                        ";".join(repr(p.thrust) for p in t.plans),
                        ";".join(repr(math.degrees(p.angle)) for p in t.plans), t.message])
    return path


def _stride_colours(n_max: int):
    from matplotlib import colormaps
    from matplotlib.colors import BoundaryNorm
    cmap = ListedColormap(colormaps["YlGnBu"](np.linspace(0.12, 0.95, n_max)))
    return cmap, BoundaryNorm(np.arange(0.5, n_max + 1.0), n_max)


def _energy_background(ax, m: EnergyMap, cmap, norm, numbers: bool, alpha: float = 1.0) -> list:
    """The stride map, refused cells hatched, iso-energy lines, the conservative curve and the
    start apex; returns the legend handles."""
    from matplotlib.patches import Rectangle
    sp, hg = m.speeds, m.heights
    n = m.strides
    ax.pcolormesh(sp, hg, np.ma.masked_equal(n, 0).T, cmap=cmap, norm=norm, shading="nearest",
                  alpha=alpha, rasterized=True)
    dv, dh = sp[1] - sp[0], hg[1] - hg[0]
    reasons = {}
    for i in range(sp.size):
        for j in range(hg.size):
            t = m.cell(i, j)
            if not t.strides:
                ax.add_patch(Rectangle((sp[i] - dv / 2, hg[j] - dh / 2), dv, dh, facecolor="0.88",
                                       edgecolor="0.45", lw=0, hatch=REASON_HATCH.get(t.reason, "ooo"),
                                       alpha=alpha, zorder=1))
                reasons[t.reason] = reasons.get(t.reason, 0) + 1
            elif numbers:
                dark = t.strides > 0.55 * norm.N
                ax.text(sp[i], hg[j], str(t.strides), ha="center", va="center", fontsize=6.5,
                        color="white" if dark else "0.15", zorder=2)
    V, Y = np.meshgrid(np.linspace(sp[0] - dv / 2, sp[-1] + dv / 2, 300),
                       np.linspace(hg[0] - dh / 2, hg[-1] + dh / 2, 200))
    dE = m.energy_change(V, Y)
    step = _nice_step(float(np.ptp(dE)) / 12)
    levels = [lv for lv in np.arange(math.floor(dE.min() / step) * step, dE.max() + step, step) if abs(lv) > 1e-9]
    cs = ax.contour(V, Y, dE, levels=levels, colors="0.2", linewidths=0.8, linestyles="--", alpha=max(alpha, 0.6),
                    zorder=3)
    ax.clabel(cs, fmt=lambda x: f"{x:+g} J", fontsize=7.5, inline_spacing=3)
    ax.contour(V, Y, dE, levels=[0.0], colors="black", linewidths=2.2, zorder=3)
    reach = sorted({e for e in m.one_stride if math.isfinite(e) and abs(e) > 1e-9 and dE.min() < e < dE.max()})
    if reach:                                # (u_max = 0: both are the conservative curve)
        ax.contour(V, Y, dE, levels=reach, colors="darkred", linewidths=1.8, linestyles=":", zorder=3)
    v0, y0 = m.start
    ax.plot([v0], [y0], marker="*", ms=17, color="gold", mec="black", mew=1.0, ls="none", zorder=6)
    handles = [Line2D([], [], marker="*", ms=13, color="gold", mec="black", ls="none",
                      label=f"start apex ({v0:g} m/s, {y0:g} m)"),
               Line2D([], [], color="black", lw=2.2,
                      label=f"its energy curve $y + \\dot x^2/2g$ = {m.energy_height:.3f} m:\n"
                            "no energy to add (thrust 0)"),
               Line2D([], [], color="0.2", lw=0.8, ls="--",
                      label="iso-energy lines: the energy the thrust must add\nto reach a target, J")]
    if reach:
        lo, hi = m.one_stride
        handles.append(Line2D([], [], color="darkred", lw=1.8, ls=":",
                              label=f"the most one stride from the start can change it: {lo:+.2f} .. {hi:+.2f} J\n"
                                    f"(|u| = {m.u_max:g}, any touchdown angle in the friction cone)"))
    for reason, count in sorted(reasons.items()):
        handles.append(Patch(facecolor="0.88", edgecolor="0.45", hatch=REASON_HATCH.get(reason, "ooo"),
                             label=f"refused: {reason} ({count} cells)"))
    return handles


def _nice_step(x: float) -> float:
    e = 10.0 ** math.floor(math.log10(x))
    return next(k * e for k in (1, 2, 2.5, 5, 10) if k * e >= x)


def plot_energy(settings: FigureSettings, path: Path, m: EnergyMap) -> Path:
    r = settings.robot
    n_max = max([1] + [t.strides for t in (*m.grid, *m.curve, *m.examples)])
    cmap, norm = _stride_colours(n_max)
    fig = _figure((17, 8.6))
    gs = fig.add_gridspec(2, 2, width_ratios=(1.2, 1.0), height_ratios=(1.0, 0.13))
    ax = fig.add_subplot(gs[0, 0])
    leg1, leg2 = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    leg1.axis("off")
    leg2.axis("off")
    handles = _energy_background(ax, m, cmap, norm, numbers=m.speeds.size <= 40)
    cv = [t for t in m.curve if t.strides]
    if cv:
        ax.scatter([t.speed for t in cv], [t.height for t in cv], c=[t.strides for t in cv], cmap=cmap, norm=norm,
                   s=34, edgecolors="black", linewidths=1.0, zorder=5)
        u = max(abs(p.thrust) for t in cv for p in t.plans)
        handles.insert(2, Line2D([], [], marker="o", ms=6, mfc="white", mec="black", ls="none",
                                 label="targets on that curve (colour = strides): "
                                       + (f"|thrust| ≤ {u:.1e}" if u > 0 else "thrust 0 on every stride")))
    bad = [t for t in m.curve if not t.strides]
    if bad:
        ax.scatter([t.speed for t in bad], [t.height for t in bad], marker="x", color="red", s=30, zorder=5)
        handles.insert(3, Line2D([], [], marker="x", color="red", ls="none", label="target on that curve refused"))
    if all(t.strides for t in m.grid):
        handles.append(Patch(facecolor="none", edgecolor="none",
                             label=f"every grid target reachable (none refused in {len(m.grid)})"))
    ax.set_xlim(m.speeds[0] - (m.speeds[1] - m.speeds[0]) / 2, m.speeds[-1] + (m.speeds[1] - m.speeds[0]) / 2)
    ax.set_ylim(m.heights[0] - (m.heights[1] - m.heights[0]) / 2, m.heights[-1] + (m.heights[1] - m.heights[0]) / 2)
    ax.set_xlabel("target apex speed $\\dot x^*$ (m/s, + = forward)")
    ax.set_ylabel("target apex height $y^*$ (m)")
    leg1.legend(handles=handles, loc="upper center", ncol=2, fontsize=8.5, frameon=False, borderaxespad=0)
    ax.set_title(f"strides plan_transition needs from ({m.start[0]:g} m/s, {m.start[1]:g} m) to each target "
                 f"apex\n|thrust| ≤ {m.u_max:g} $l_0$ per stride, at most {m.max_strides} strides "
                 f"(the planner's limit); cell = target, number = strides", fontsize=10)
    fig.colorbar(ax.collections[0], ax=ax, ticks=range(1, n_max + 1), pad=0.01, fraction=0.04, aspect=35,
                 label="strides to reach the target apex")

    a2 = fig.add_subplot(gs[0, 1])
    _energy_background(a2, m, cmap, norm, numbers=False, alpha=0.35)
    lines = []
    pts = [m.start]
    for t, label, colour in zip(m.examples, m.labels, _EXAMPLE_COLOURS):
        if not t.strides:
            a2.plot([t.speed], [t.height], marker="X", ms=11, color=colour, mec="white", ls="none", zorder=7)
            lines.append(Line2D([], [], marker="X", color=colour, ls="none", label=f"{label}: refused ({t.reason})"))
            pts.append((t.speed, t.height))
            continue
        path_v = [m.start[0]] + [p.next_speed for p in t.plans]
        path_y = [m.start[1]] + [p.next_height for p in t.plans]
        pts += list(zip(path_v, path_y))
        for k in range(t.strides):
            a2.annotate("", (path_v[k + 1], path_y[k + 1]), (path_v[k], path_y[k]),
                        arrowprops=dict(arrowstyle="-|>", color=colour, lw=2.0, mutation_scale=16,
                                        shrinkA=4, shrinkB=5), zorder=6)
        a2.plot(path_v[1:-1], path_y[1:-1], "o", color=colour, ms=7, mec="white", mew=1.0, zorder=7)
        a2.plot(path_v[-1:], path_y[-1:], "s", color=colour, ms=9, mec="white", mew=1.2, zorder=7)
        for k, p in enumerate(t.plans):      # a long plan: its first and last strides in full
            full = t.strides <= 4 or k in (0, t.strides - 1)
            a2.annotate(f"{k + 1}: u = {p.thrust:+.3f}\n    γ = {math.degrees(p.angle):+.1f}°" if full else str(k + 1),
                        (p.next_speed, p.next_height), xytext=(7, -22 if k < t.strides - 1 else 6),
                        textcoords="offset points", fontsize=7.5 if full else 6.5, color=colour, zorder=8,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))
        dE = sum(p.energy_change for p in t.plans)
        lines.append(Line2D([], [], color=colour, marker="s", lw=2.0,
                            label=f"{label}: {t.strides} stride{'s' if t.strides > 1 else ''}, {dE:+.2f} J"))
    pv, py = np.array(pts).T
    a2.set_xlim(pv.min() - 0.45, pv.max() + 0.75)
    a2.set_ylim(py.min() - 0.03, py.max() + 0.04)
    a2.plot([m.start[0]], [m.start[1]], marker="*", ms=17, color="gold", mec="black", ls="none", zorder=9)
    lines += [Line2D([], [], marker="o", color="0.3", mec="white", ls="none",
                     label="apex after stride k (label: k, the thrust u of stride k\nin $l_0$, its touchdown angle γ)"),
              Line2D([], [], marker="s", color="0.3", mec="white", ls="none", label="target apex (last stride)")]
    leg2.legend(handles=lines, loc="upper center", ncol=2, fontsize=8.5, frameon=False, borderaxespad=0)
    a2.set_xlabel("apex speed $\\dot x$ (m/s)")
    a2.set_ylabel("apex height y (m)")
    a2.set_title("three transitions, apex by apex (background: the map at left, faded)\n"
                 "a stride at u = 0 stays on the iso-energy line it starts on; thrust u > 0 lifts it across them",
                 fontsize=10)
    fig.suptitle(f"Energy planning: the thrust u as a third input beside the touchdown angle — "
                 f"{_robot_text(r)}, max thrust {r.max_thrust:g} $l_0$", fontsize=12)
    return _save(fig, path, settings.dpi)


# --- driver ---------------------------------------------------------------------------

FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "table2", "energy")


def parse_only(text: str | None) -> list[str]:
    """'2,7,table2' or 'fig2,fig7' -> canonical names in FIGURES order; ValueError on unknown."""
    if text is None:
        return list(FIGURES)
    wanted = set()
    for item in (t.strip().lower() for t in text.split(",")):
        if not item:
            continue
        name = {"table": "table2", "tableii": "table2"}.get(item, item)
        if name.isdigit():
            name = f"fig{name}"
        if name not in FIGURES:
            raise ValueError(f"unknown figure {item!r} in --only; choose from {', '.join(FIGURES)}")
        wanted.add(name)
    if not wanted:
        raise ValueError("--only names no figure")
    return [f for f in FIGURES if f in wanted]


def make_figures(settings: FigureSettings, out_dir, only=None, log=None, progress=None) -> list[Path]:
    """Write the selected figures into out_dir (created); returns the files written.

    log: optional callable(name, paths, seconds) called after each item; progress:
    optional callable(stage, done, total) while the energy figure plans ("energy") or
    builds a lookup table for a robot other than the shipped table's ("table").
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(FIGURES) if only is None else list(only)
    written: list[Path] = []
    for name in names:
        t0 = time.perf_counter()
        if name == "fig2":
            paths = [plot_fig2(settings, out / "fig2.png")]
        elif name == "fig3":
            paths = [plot_fig3(settings, out / "fig3.png")]
        elif name == "fig7":
            paths = [plot_fig7(settings, out / "fig7.png")]
        elif name in RESPONSES:
            paths = [plot_response(settings, RESPONSES[name], out / f"{name}.png")]
        elif name == "table2":
            paths = write_table_ii(settings.robot, out / "table2.csv", out / "table2.md")
        elif name == "energy":
            m = energy_map(settings, progress=progress)
            paths = [plot_energy(settings, out / "energy.png", m), write_energy_csv(m, out / "energy.csv")]
        else:
            raise ValueError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
        written += paths
        if log:
            log(name, paths, time.perf_counter() - t0)
    return written
