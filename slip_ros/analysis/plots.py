"""PNG figures of an analysed bag (matplotlib's Agg canvas; no display, no pyplot state).
Each ``plot_*`` writes the figure its ``*_figure`` builds.

- :func:`plot_path` (:mod:`.path_plot`): the body path z over x from /slip/state,
  coloured by behaviour, with touchdown, liftoff and apex events and the behaviour
  switches; below it x over sim time (the path folds back on itself when the hopper
  reverses);
- :func:`plot_apexes`: start apex speed and height per stride and the residuals;
- :func:`plot_energy`: apex energy per stride (J), the thrust of each stride and the
  energy change it gave (recorded, and the stride map's closed form), with the
  behaviours as coloured bands;
- :func:`plot_map` (:mod:`.map_plot`): the strides on the Fig. 7 behaviour map computed
  for the robot at the bag's first apex height: each stride a point (start speed,
  touchdown angle), mirrored (|v0|, sign(v0) gamma) when it starts backwards; a stride
  with thrust is a cross (the map is the conservative stride map's: it does not predict
  that stride).

SI units on the axes (m, m/s, s), angles in degrees from the vertical.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from .map_plot import map_figure, plot_map
from .path_plot import passes, path_figure, plot_path
from .plot_style import DPI, behavior_colours, figure, place_column, save
from .stride_table import StrideTable
from .targets import segments

__all__ = [
    "plot_path",
    "plot_apexes",
    "plot_energy",
    "plot_map",
    "path_figure",
    "apexes_figure",
    "energy_figure",
    "map_figure",
    "behavior_colours",
    "passes",
    "DPI",
]


def _bands(ax, table: StrideTable, colours):
    labels = table.data["behavior"]
    k = 0
    while k < len(labels):
        j = k
        while j + 1 < len(labels) and labels[j + 1] == labels[k]:
            j += 1
        ax.axvspan(k - 0.5, j + 0.5, color=colours[labels[k]], alpha=0.13, lw=0)
        k = j + 1


def apexes_figure(table: StrideTable) -> Figure:
    """Start apex speed and height of each stride (and the last end apex), and the
    |residuals| against the stride map and the planner's prediction."""
    labels = table.data["behavior"]
    colours = behavior_colours(labels)
    n = len(table)
    k = np.arange(n)
    v, y = table.column("speed_mps").astype(float), table.column("height_m").astype(float)
    fig = figure((13, 9))
    ax_v, ax_y, ax_r = fig.subplots(3, 1, sharex=True, height_ratios=(1, 1, 0.9))
    for ax in (ax_v, ax_y, ax_r):
        _bands(ax, table, colours)
        ax.grid(alpha=0.3)
    for ax, data, name, span in (
        (ax_v, v, "apex speed (m/s)", 0.05),
        (ax_y, y, "apex height (m)", 0.01),
    ):
        ax.plot(k, data, color="0.4", lw=0.8, zorder=2)
        for b, c in colours.items():
            sel = np.array([lab == b for lab in labels])
            ax.plot(k[sel], data[sel], "o", color=c, ms=5, mec="black", mew=0.4, zorder=3)
        ax.set_ylabel(name)
        ax.ticklabel_format(axis="y", useOffset=False)
        finite = data[np.isfinite(data)]
        if finite.size:  # flat data: do not zoom into rounding noise
            mid, half = 0.5 * (finite.max() + finite.min()), 0.5 * (finite.max() - finite.min())
            half = max(half * 1.12, span)
            ax.set_ylim(mid - half, mid + half)
    ax_v.axhline(0.0, color="0.5", lw=0.6)
    bad = ~table.ok & np.array([o != "incomplete" for o in table.data["outcome"]])
    if bad.any():
        ax_v.plot(k[bad], v[bad], "x", color="red", ms=10, mew=2, zorder=4)
    floor = 1e-16
    plotted = []
    for key, marker, colour, label in (
        ("residual_speed_mps", "o", "tab:blue", "|speed - stride map| (m/s)"),
        ("residual_height_m", "s", "tab:green", "|height - stride map| (m)"),
        ("planner_residual_speed_mps", "^", "tab:red", "|speed - planner prediction| (m/s)"),
        ("planner_residual_height_m", "v", "tab:orange", "|height - planner prediction| (m)"),
    ):
        r = np.abs(table.column(key).astype(float))
        sel = np.isfinite(r)
        if sel.any():
            ax_r.semilogy(
                k[sel] + 0.5,
                np.maximum(r[sel], floor),
                marker,
                color=colour,
                ms=4,
                ls="none",
                label=label,
            )
            plotted.append(label)
    ax_r.set_ylabel("|residual| of the\nnext apex")
    right = []
    if plotted:
        right.append(
            (ax_r.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0)), 1.005)
        )
    ax_r.set_xlabel("stride (start apex; residuals at the stride's end apex)")
    ax_r.set_xlim(-0.7, n - 0.3)
    handles = [Patch(color=c, alpha=0.35, label=b) for b, c in colours.items()]
    legend = ax_v.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.005, 1.0),
        fontsize=9,
        title="behaviour",
    )
    ax_v.set_title(f"Apex states per stride ({n} strides)", fontsize=11)
    place_column(fig, (ax_v, ax_y, ax_r), right=[(legend, 1.005), *right])
    return fig


def plot_apexes(table: StrideTable, path: Path) -> Path:
    """:func:`apexes_figure` written to ``path`` (PNG)."""
    return save(apexes_figure(table), path)


#: strides up to which the energy plot draws bars (beyond: a vertical line per stride)
_MAX_BARS = 300


def _bars(ax, x, height, colours, label=None):
    """Bars of ``height`` at ``x`` in ``colours`` (one per bar); beyond _MAX_BARS a vertical
    line from 0 per bar, the lines of a colour drawn as one (NaN-separated) line."""
    if x.size <= _MAX_BARS:
        top = float(np.max(np.abs(height))) if x.size else 0.0
        edge = ["black" if abs(h) > 2e-3 * top else "none" for h in height]  # no ticks at 0
        ax.bar(x, height, width=0.7, color=colours, edgecolor=edge, lw=0.5, zorder=3, label=label)
    else:  # one line per colour, its strides' bars NaN-separated
        colours = np.asarray(colours, dtype=object)
        for i, c in enumerate(dict.fromkeys(colours)):
            sel = colours == c
            xs = np.repeat(np.asarray(x, dtype=float)[sel], 3)
            ys = np.zeros(xs.size)
            ys[1::3] = np.asarray(height, dtype=float)[sel]
            xs[2::3] = ys[2::3] = np.nan
            ax.plot(
                xs,
                ys,
                color=c,
                lw=1.0,
                solid_capstyle="butt",
                zorder=3,
                label=label if i == 0 else None,
            )


def energy_figure(table: StrideTable) -> Figure:
    """Apex energy m g z + m vx^2/2 (J) at the start of each stride (and the last end
    apex), the thrust of each stride (fraction of l0; rest-length change in mm on the
    right) and its energy change (J): recorded (next apex - this apex) as bars, the
    stride map's closed form as markers."""
    labels = table.data["behavior"]
    colours = behavior_colours(labels)
    n = len(table)
    k = np.arange(n)
    e = table.column("energy_J").astype(float)
    de = table.column("energy_change_J").astype(float)
    model = table.column("energy_change_model_J").astype(float)
    if "pushes" in table.data:  # the rebuilt stride's change: thrust work + pushes
        model = model + np.where(
            table.column("pushes") > 0, table.column("push_energy_J").astype(float), 0.0
        )
    u = table.column("thrust").astype(float)
    l0 = table.robot.leg_length
    fig = figure((13, 8.5))
    ax_e, ax_u, ax_d = fig.subplots(3, 1, sharex=True, height_ratios=(1.2, 0.8, 0.9))
    for ax in (ax_e, ax_u, ax_d):
        _bands(ax, table, colours)
        ax.grid(alpha=0.3)
    xe, ye = k.astype(float), e
    if n and np.isfinite(de[-1]):  # the last stride's end apex
        xe, ye = np.append(xe, n), np.append(e, e[-1] + de[-1])
    ax_e.plot(xe, ye, color="0.4", lw=0.8, zorder=2)
    small = n > _MAX_BARS  # long bags: smaller marks
    for b, c in colours.items():
        sel = np.array([lab == b for lab in labels])
        ax_e.plot(
            k[sel],
            e[sel],
            "o",
            color=c,
            ms=2 if small else 5,
            mec="black",
            mew=0 if small else 0.4,
            zorder=3,
        )
    if xe.size > n:
        ax_e.plot(xe[-1:], ye[-1:], "o", color="white", ms=5, mec="black", mew=0.6, zorder=3)
    finite = ye[np.isfinite(ye)]
    if finite.size:  # flat data: do not zoom into rounding noise
        mid, half = 0.5 * (finite.max() + finite.min()), 0.5 * (finite.max() - finite.min())
        half = max(half * 1.12, 0.05)
        ax_e.set_ylim(mid - half, mid + 1.4 * half)  # headroom for the behaviours' labels
    ax_e.ticklabel_format(axis="y", useOffset=False)
    segs = segments(labels)
    if len(segs) <= 40:  # each behaviour's energy change, on its band
        for a, b in segs:
            d = de[a : b + 1]
            if np.isfinite(d).any() and abs(np.nansum(d)) >= 1e-3:
                ax_e.text(
                    0.5 * (a + b),
                    0.97,
                    f"{np.nansum(d):+.3g} J",
                    ha="center",
                    va="top",
                    fontsize=8.5,
                    color="0.15",
                    transform=ax_e.get_xaxis_transform(),
                    bbox=dict(
                        boxstyle="round,pad=0.15", fc="white", ec=colours[labels[a]], alpha=0.85
                    ),
                )
    ax_e.set_ylabel("apex energy (J)\n$m g z + m \\dot x^2/2$")
    bar_colour = [colours[b] for b in labels]
    pushed = np.where(np.isfinite(u), u, 0.0)
    _bars(ax_u, k, pushed, bar_colour)
    ax_u.axhline(0.0, color="0.3", lw=0.7)
    span = max(float(np.max(np.abs(pushed))) if n else 0.0, table.robot.max_thrust, 1e-3)
    ax_u.set_ylim(-1.15 * span, 1.15 * span)
    ax_u.set_ylabel("thrust u\n(fraction of $l_0$)")
    mm = ax_u.secondary_yaxis("right", functions=(lambda x: x * l0 * 1e3, lambda y: y / (l0 * 1e3)))
    mm.set_ylabel("rest-length change (mm)")
    have = np.isfinite(de)
    _bars(
        ax_d,
        k[have],
        de[have],
        [bar_colour[i] for i in np.flatnonzero(have)],
        label="recorded: next apex - this apex",
    )
    mk = np.isfinite(model)
    ax_d.plot(
        k[mk],
        model[mk],
        "." if small else "_",
        color="black",
        ms=2 if small else 11,
        mew=1.6,
        ls="none",
        zorder=4,
        label="stride map: $k/2\\,[(l_0(1+u)-l_{min})^2-(l_0-l_{min})^2]$"
        + (" + push energy" if table.pushes else ""),
    )
    ax_d.axhline(0.0, color="0.3", lw=0.7)
    ax_d.set_ylabel("energy change\nof the stride (J)")
    big = np.abs(np.concatenate((de[have], model[mk])))
    if big.size and big.max() < 1e-6:  # conservative run: show the scale of 0
        ax_d.set_ylim(-1e-3, 1e-3)
    legend_d = ax_d.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.06, 1.0))
    ax_d.set_xlabel(
        "stride (energy at its start apex, hollow: the last end apex; thrust and "
        "energy change of the stride)"
    )
    ax_d.set_xlim(-0.7, n + 0.3)
    handles = [Patch(color=c, alpha=0.35, label=b) for b, c in colours.items()]
    legend_e = ax_e.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.06, 1.0), fontsize=9, title="behaviour"
    )
    strides = int(np.sum(pushed != 0))
    total = float(np.nansum(de)) if have.any() else 0.0
    ax_e.set_title(
        f"Energy per stride ({n} strides, {strides} with thrust; energy change "
        f"{total:+.4g} J) - m = {table.robot.mass:g} kg, $l_0$ = {l0:g} m",
        fontsize=11,
    )
    place_column(fig, (ax_e, ax_u, ax_d), right=[(legend_e, 1.06), (legend_d, 1.06), mm])
    return fig


def plot_energy(table: StrideTable, path: Path) -> Path:
    """:func:`energy_figure` written to ``path`` (PNG)."""
    return save(energy_figure(table), path)
