"""Fig. 7: the 2nd-order behaviour map over the start speed and touchdown angle, with the
fixed point of Figs. 4-6 and the start points of Figs. 8-10."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from ...planning.behavior_map import BehaviorMap, behavior_map
from .behavior_plot import draw_behavior_map
from .canvas import new_figure, robot_text, save_figure
from .settings import FIXED_POINT_START, FigureSettings, fixed_point_angle

__all__ = ["fig7_map", "plot_fig7", "AREA_POINTS"]

#: start points of Figs. 8-10 on the map: (speed m/s, angle deg, area)
AREA_POINTS = {"fig8": (1.5, 6.13, 3), "fig9": (1.0, 12.0, 2), "fig10": (1.0, 32.0, 1)}


def fig7_map(settings: FigureSettings, grid: int | None = None) -> BehaviorMap:
    """The Fig. 7 behaviour map: start speed 0.02..3 m/s x start touchdown angle -20..60 deg."""
    r, n = settings.robot, grid or settings.grid
    speeds = np.linspace(0.02, 3.0, n) / r.velocity_scale
    angles = np.radians(np.linspace(-20.0, 60.0, n))
    return behavior_map(
        r.R, settings.y0, speeds, angles, r.cof, settings.obstacle_height / r.leg_length
    )


def plot_fig7(settings: FigureSettings, path: Path, bmap: BehaviorMap | None = None) -> Path:
    r = settings.robot
    m = bmap if bmap is not None else fig7_map(settings)
    vs = r.velocity_scale
    sp, an = m.speeds * vs, np.degrees(m.angles)
    fig = new_figure((12.5, 7.5))
    ax = fig.add_subplot()
    handles = draw_behavior_map(
        ax,
        m,
        vs,
        settings.obstacle_height,
        r.cof,
        widths={"first_order": 2.4, "stumble": 2.4, "friction": 2.4},
    )
    fp = fixed_point_angle(settings, FIXED_POINT_START[0])
    ax.plot(
        [FIXED_POINT_START[0]],
        [fp],
        marker="*",
        ms=16,
        color="gold",
        mec="black",
        ls="none",
        zorder=5,
    )
    handles.append(
        Line2D(
            [],
            [],
            marker="*",
            ms=12,
            color="gold",
            mec="black",
            ls="none",
            label=f"fixed point {FIXED_POINT_START[0]:g} m/s, {fp:.2f}° (Figs. 4-6)",
        )
    )
    for name, (speed, angle, area) in AREA_POINTS.items():
        ax.plot([speed], [angle], marker="o", ms=9, color="white", mec="black", mew=1.6, zorder=5)
        ax.annotate(
            f"Fig. {name[3:]}\n{speed:g} m/s, {angle:g}°",
            (speed, angle),
            xytext=(10, -4 if area != 3 else -22),
            textcoords="offset points",
            fontsize=9,
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.5", alpha=0.85),
            zorder=6,
        )
    handles.append(
        Line2D(
            [],
            [],
            marker="o",
            ms=8,
            color="white",
            mec="black",
            ls="none",
            label="start points of Figs. 8, 9, 10",
        )
    )
    for k, txt in ((1, "1"), (2, "2"), (3, "3")):
        sel = (m.area == k) & m.feasible
        if sel.any():
            i, j = _label_cell(sel)
            ax.text(
                sp[i],
                an[j],
                f"Area {txt}",
                fontsize=14,
                weight="bold",
                color="0.35",
                ha="center",
                va="center",
                zorder=4,
            )
    ax.set_xlim(sp[0], sp[-1])
    ax.set_ylim(an[0], an[-1])
    ax.set_xlabel("start apex speed $\\dot x_0$ (m/s)")
    ax.set_ylabel("start touchdown angle $\\gamma_{td,0}$ (deg from vertical, + = foot ahead)")
    top = ax.secondary_xaxis("top", functions=(lambda u: u / vs, lambda w: w * vs))
    top.set_xlabel("$\\dot x_0^*$ (non-dim.)")
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, borderaxespad=0
    )
    ax.set_title(
        f"Fig. 7: SLIP 2nd-order fixed points: areas and lines "
        f"($y_0$ = {settings.height:g} m, mirror rule at the 2nd touchdown)\n{robot_text(r)}",
        fontsize=11,
    )
    return save_figure(fig, path, settings.dpi)


def _label_cell(sel: np.ndarray) -> tuple[int, int]:
    """A grid cell well inside a region (the point farthest from its boundary, coarse)."""
    from scipy.ndimage import distance_transform_edt

    d = distance_transform_edt(np.pad(sel, 1))[1:-1, 1:-1]
    i, j = np.unravel_index(np.argmax(d), d.shape)
    return int(i), int(j)
