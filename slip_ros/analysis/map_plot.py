"""The strides of an analysed bag on the Fig. 7 behaviour map (a PNG).

Each stride is a point (start speed, touchdown angle) on the map computed for the robot
at the bag's first apex height, mirrored (|v0|, sign(v0) gamma) when it starts
backwards; a stride with thrust is a cross (the map is the conservative stride map's: it
does not predict that stride).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..studies.figures.behavior_plot import draw_behavior_map
from .map_data import MapData, map_data, stride_points
from .plot_style import behavior_colours, figure, place_column, save
from .stride_table import StrideTable

__all__ = ["map_figure", "plot_map"]


def map_figure(
    table: StrideTable,
    grid: int = 120,
    obstacle_height: float = 0.1,
    height_tol: float = 1e-3,
    data: MapData | None = None,
) -> Figure:
    """The strides on the Fig. 7 map at the first stride's start apex height.

    obstacle_height (m): the dark green line; height_tol (m): strides whose start height
    differs more than this from the map's are drawn hollow (they belong to another map);
    data: ``map_data(table, grid, obstacle_height)`` (:mod:`.map_data`) when computed
    already, else computed here.
    """
    if data is None:
        data = map_data(table, grid, obstacle_height)
    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    y0 = table.column("height_m").astype(float)
    px, py, have, sign = stride_points(table)
    height = float(y0[0])
    vmax, angles, obstacle_height = data.vmax, data.angles, data.obstacle_height

    fig = figure((13, 7.5))
    ax = fig.add_subplot()
    handles = draw_behavior_map(ax, data.m, vs, obstacle_height, r.cof, width=1.8, lines=data.lines)

    labels = table.data["behavior"]
    colours = behavior_colours(labels)
    same = np.abs(y0 - height) <= height_tol
    thrust = table.column("thrust").astype(float) != 0
    groups: dict[tuple, list[int]] = {}
    for k in np.flatnonzero(have):
        key = (
            labels[k],
            round(float(px[k]), 2),
            round(float(py[k]), 1),
            bool(same[k]),
            sign[k] < 0,
            bool(thrust[k]),
        )
        groups.setdefault(key, []).append(int(k))
    for (b, _, _, at_height, mirrored, pushed), ks in groups.items():
        c = colours[b]
        x, yv = float(np.mean(px[ks])), float(np.mean(py[ks]))
        marker = "X" if pushed else "<" if mirrored else "o"
        ax.plot(
            [x],
            [yv],
            marker,
            ms=11 if pushed else 10,
            color=c if at_height else "white",
            mec=c if not at_height else "black",
            mew=1.8 if not at_height else 0.8,
            zorder=5,
            clip_on=False,
        )
    # one label per place: the behaviours and stride numbers there
    places: dict[tuple, list[str]] = {}
    for (b, xr, ar, _at_height, _mirrored, pushed), ks in groups.items():
        text = f"{b}{' (thrust)' if pushed else ''} {_ranges(ks)}"
        places.setdefault((xr, ar), []).append(text)
    for i, ((xr, ar), texts) in enumerate(sorted(places.items())):
        ax.annotate(
            "\n".join(texts),
            (xr, ar),
            xytext=(12, 10 if i % 2 else -16),
            textcoords="offset points",
            fontsize=8,
            zorder=6,
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", alpha=0.85),
        )
    handles += [
        Line2D([], [], marker="o", ms=8, color=c, mec="black", ls="none", label=f"stride: {b}")
        for b, c in colours.items()
    ]
    handles += [
        Line2D(
            [],
            [],
            marker="<",
            ms=8,
            color="0.5",
            mec="black",
            ls="none",
            label="backward stride, mirrored (|v0|, -gamma)",
        ),
        Line2D(
            [],
            [],
            marker="o",
            ms=8,
            color="white",
            mec="0.3",
            mew=1.8,
            ls="none",
            label=f"start height not {height:.3f} m (other map)",
        ),
    ]
    if thrust[have].any():
        handles.append(
            Line2D(
                [],
                [],
                marker="X",
                ms=9,
                color="0.5",
                mec="black",
                ls="none",
                label="stride with thrust: not on this (conservative) map",
            )
        )
    ax.set_xlim(0.0, vmax)
    ax.set_ylim(angles[0], angles[-1])
    ax.set_xlabel("start apex speed |$\\dot x_0$| (m/s)")
    ax.set_ylabel("touchdown angle $\\gamma_{td}$ (deg from vertical, + = foot ahead)")
    legend = ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8.5, borderaxespad=0
    )
    ax.set_title(
        f"Strides on the Fig. 7 map at $y_0$ = {height:.4f} m "
        f"(mirror rule at the 2nd touchdown)\nm = {r.mass:g} kg, k = {r.stiffness:g} N/m, "
        f"$l_0$ = {l0:g} m, R = {r.R:.1f}, CoF = {r.cof:g}",
        fontsize=11,
    )
    place_column(fig, [ax], right=[(legend, 1.01)])
    return fig


def plot_map(
    table: StrideTable,
    path: Path,
    grid: int = 120,
    obstacle_height: float = 0.1,
    height_tol: float = 1e-3,
    data: MapData | None = None,
) -> Path:
    """:func:`map_figure` written to ``path`` (PNG)."""
    return save(map_figure(table, grid, obstacle_height, height_tol, data), path)


def _ranges(ks: list[int]) -> str:
    """[1, 2, 3, 7] -> '#1-3, 7'."""
    ks = sorted(ks)
    parts, a = [], ks[0]
    for p, q in zip(ks, ks[1:] + [None], strict=True):
        if q != p + 1:
            parts.append(f"{a}" if a == p else f"{a}-{p}")
            a = q
    text = ", ".join(parts)
    if len(text) > 28:
        text = text[:25] + "..."
    return f"#{text}"
