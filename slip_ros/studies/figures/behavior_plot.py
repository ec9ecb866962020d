"""A Fig. 7 behaviour map drawn on matplotlib axes: the areas, the infeasible hatch and the
lines, in the paper's colours; used by Fig. 7 and by a bag analysis's map of its strides."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ...planning.behavior_map import BehaviorMap, first_stride_succeeds

__all__ = [
    "draw_behavior_map",
    "first_stride_succeeds",
    "trace_lines",
    "LINE_STYLE",
    "AREA_COLOURS",
    "AREA_LABELS",
]

LINE_STYLE = {  # Fig. 7 colours as the paper describes them
    "first_order": ("tab:blue", "1st-order fixed points ($\\dot x_1 = \\dot x_0$)"),
    "point_reach": ("#7fd16b", "point reach, vertical jump ($\\dot x_1 = 0$)"),
    "zero_mean": ("darkorange", "zero mean speed, shuttle ($\\dot x_1 = -\\dot x_0$)"),
    "obstacle": ("darkgreen", "obstacle clearance, h = {h:.2f} m"),
    "stumble": ("black", "stumble (no room for the next touchdown)"),
    "friction": ("red", "friction cone limit, CoF = {cof:g}"),
}
_NONE = np.empty((0, 3))
AREA_COLOURS = ("#e4e4e4", "#e9dcf5", "#fff3c4", "#d8ecfb")  # area 0 (fails), 1, 2, 3
AREA_LABELS = (
    "first stride fails",
    "Area 1: backwards, faster than $\\dot x_0$",
    "Area 2: higher and slower",
    "Area 3: lower and faster",
)


def draw_behavior_map(
    ax,
    m: BehaviorMap,
    velocity_scale: float,
    obstacle_height: float,
    cof: float,
    widths: dict | None = None,
    width: float = 2.0,
    lines: dict | None = None,
) -> list:
    """Draw a Fig. 7 map on ``ax`` in m/s and deg: the areas, the infeasible hatch and the
    lines (where the first stride succeeds), at zorder 2.  velocity_scale: m/s per unit of
    non-dimensional speed; obstacle_height (m), cof: for the legend; widths: line width
    per line name (default ``width``); lines: ``m``'s lines where the first stride
    succeeds (:func:`~slip_ros.planning.behavior_map.succeeding_lines`) when computed
    already, else computed here (strides: the stance kernel).  Returns the legend
    handles."""
    sp, an = m.speeds * velocity_scale, np.degrees(m.angles)
    ax.pcolormesh(
        sp,
        an,
        m.area.T,
        cmap=ListedColormap(AREA_COLOURS),
        vmin=-0.5,
        vmax=3.5,
        shading="nearest",
        rasterized=True,
    )
    hatch = ax.contourf(
        sp, an, (~m.feasible).astype(float).T, levels=[0.5, 1.5], colors="none", hatches=["////"]
    )
    hatch.set_edgecolor("0.6")
    hatch.set_linewidth(0)
    handles = [
        Patch(facecolor=c, edgecolor="0.6", label=lab)
        for c, lab in zip(AREA_COLOURS[1:], AREA_LABELS[1:], strict=True)
    ]
    handles += [
        Patch(facecolor=AREA_COLOURS[0], edgecolor="0.6", label=AREA_LABELS[0]),
        Patch(
            facecolor="white",
            edgecolor="0.6",
            hatch="////",
            label="not feasible (slips or stumbles)",
        ),
    ]
    step = abs(an[1] - an[0])
    for name, (colour, label) in LINE_STYLE.items():
        pts = first_stride_succeeds(m, name) if lines is None else lines.get(name, _NONE)
        if pts.size == 0:
            continue
        lw = (widths or {}).get(name, width)
        for tr in trace_lines(
            np.column_stack((pts[:, 0] * velocity_scale, np.degrees(pts[:, 1]))), 6 * step
        ):
            ax.plot(tr[:, 0], tr[:, 1], color=colour, lw=lw, solid_capstyle="round", zorder=2)
        handles.append(
            Line2D([], [], color=colour, lw=lw, label=label.format(h=obstacle_height, cof=cof))
        )
    return handles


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
        pairs = sorted(
            (abs(g - last), t, j)
            for t, last in open_tracks.items()
            for j, g in enumerate(row)
            if abs(g - last) < max_jump
        )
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
