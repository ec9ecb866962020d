"""PNG figures of an analysed bag (matplotlib's Agg canvas; no display, no pyplot state).

- :func:`plot_path`: the body path z over x from /slip/state, coloured by behaviour,
  with touchdown, liftoff and apex events and the behaviour switches; below it x over
  sim time (the path folds back on itself when the hopper reverses);
- :func:`plot_apexes`: start apex speed and height per stride and the residuals;
- :func:`plot_energy`: apex energy per stride (J), the thrust of each stride and the
  energy change it gave (recorded, and the stride map's closed form), with the
  behaviours as coloured bands;
- :func:`plot_map`: the strides on the Fig. 7 behaviour map computed for the robot at
  the bag's first apex height: each stride a point (start speed, touchdown angle),
  mirrored (|v0|, sign(v0) gamma) when it starts backwards; a stride with thrust is a
  cross (the map is the conservative stride map's: it does not predict that stride).

SI units on the axes (m, m/s, s), angles in degrees from the vertical.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .events import BagEvents
from .map_plot import plot_map
from .plot_style import DPI, behavior_colours, figure
from .stride_table import StrideTable
from .targets import segments

__all__ = [
    "plot_path",
    "plot_apexes",
    "plot_energy",
    "plot_map",
    "behavior_colours",
    "passes",
    "DPI",
]


def _stride_of(t: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, max(len(starts) - 1, 0))


def _switch_marks(ax, table: StrideTable, colours, where: str, y: float | None = None):
    for s in table.switches:
        if where == "t":
            pos = s["t_s"]
        elif where == "stride":
            pos = s["stride"] - 0.5
        else:
            pos = float(table.column("x_m")[s["stride"]])
        ax.axvline(pos, color=colours[s["to"]], lw=1.0, ls="--", alpha=0.8, zorder=1)


def passes(table: StrideTable, max_rows: int = 6) -> list[tuple[int, int, int]]:
    """Group the strides into passes over the ground: (first, last, direction +1/-1/0).

    A stretch of one behaviour moves forward or backward when its net apex-to-apex
    displacement exceeds 1 mm and half its travelled distance, else in place (shuttle).
    Consecutive stretches of one direction form a pass, a single-stride stretch joins
    the pass before it, and a failed or interrupted stride (the sim restarts elsewhere)
    ends its pass.  More than ``max_rows`` passes: one pass of everything (direction 0).
    """
    n = len(table)
    if n == 0:
        return []
    x = table.column("x_m").astype(float)
    labels = table.data["behavior"]
    broken = _broken(table)
    groups, k = [], 0
    while k < n:
        j = k
        while j + 1 < n and labels[j + 1] == labels[k] and not broken[j]:
            j += 1
        xs = x[k : j + 2]
        dx = np.diff(xs) if xs.size > 1 else np.zeros(1)
        net, total = float(np.sum(dx)), float(np.sum(np.abs(dx)))
        direction = int(np.sign(net)) if abs(net) > 1e-3 and abs(net) >= 0.5 * total else 0
        joins = groups and not broken[k - 1]
        if joins and (groups[-1][2] == direction or j == k):
            groups[-1] = (groups[-1][0], j, groups[-1][2])
        else:
            groups.append((k, j, direction))
        k = j + 1
    return groups if len(groups) <= max_rows else [(0, n - 1, 0)]


def _broken(table: StrideTable) -> np.ndarray:
    """Strides whose end is not the next stride's start (fault, reset)."""
    return np.array([o not in ("ok", "incomplete", "unknown") for o in table.data["outcome"]])


def _pieces(k: np.ndarray, labels, broken: np.ndarray) -> list[tuple[int, int]]:
    """[i0, i1) ranges of samples (stride k per sample) drawn as one line each: the
    strides of one behaviour in a row, cut after a broken stride (one line per stride
    would be thousands of lines in a long bag)."""
    if k.size == 0:
        return []
    new = np.flatnonzero(np.diff(k) != 0) + 1  # first sample of each stride
    lab = np.asarray(labels, dtype=object)
    cut = new[(lab[k[new]] != lab[k[new - 1]]) | broken[k[new - 1]]]
    starts = np.concatenate(([0], cut)).tolist()
    return list(zip(starts, np.concatenate((cut, [k.size])).tolist(), strict=True))


def plot_path(ev: BagEvents, table: StrideTable | None, path: Path, run: int | None = None) -> Path:
    """Body path z over x, one row per pass over the ground, with the events and the
    behaviour switches; below, x over sim time.  ``run``: the run of a bag whose sim
    restarted that ``ev`` and ``table`` hold (named in the title; strides are labelled
    with the table's stride numbers)."""
    S = ev.state
    labels = list(table.data["behavior"]) if table is not None and len(table) else []
    colours = behavior_colours(labels or ["(no behaviour)"])
    rows = passes(table) if labels else []
    t_apex = table.column("t_s").astype(float) if labels else np.empty(0)
    number = [int(k) for k in table.column("stride")] if labels else []
    spans = [
        (t_apex[a], t_apex[b + 1] if b + 1 < len(t_apex) else np.inf, a, b, d) for a, b, d in rows
    ] or [(-np.inf, np.inf, 0, 0, 0)]
    fig = figure((14, 2.0 * len(spans) + 4.2))
    axes = fig.subplots(len(spans) + 1, 1, height_ratios=[1.0] * len(spans) + [1.7])
    path_axes, bottom = list(axes[:-1]), axes[-1]
    for ax in path_axes[1:]:
        ax.sharex(path_axes[0])
    handles = []
    k_of = _stride_of(S.t, t_apex) if labels and len(S) else None
    broken = _broken(table) if labels else np.zeros(0, dtype=bool)
    for ax, (t0, t1, a, b, d) in zip(path_axes, spans, strict=True):
        sel = (S.t >= t0) & (S.t <= t1)
        idx = np.flatnonzero(sel)
        if idx.size:
            if k_of is not None:
                k = k_of[idx]
                for i0, i1 in _pieces(k, labels, broken):
                    j = idx[
                        i0 : min(i1 + (0 if broken[k[i1 - 1]] else 1), idx.size)
                    ]  # join strides
                    ax.plot(S.x[j], S.z[j], color=colours[labels[k[i0]]], lw=1.4)
            else:
                ax.plot(S.x[idx], S.z[idx], color="tab:blue", lw=1.4)
        for track, marker, colour in (
            (ev.touchdown, "v", "tab:red"),
            (ev.liftoff, "^", "tab:green"),
            (ev.apex, "o", "black"),
        ):
            if len(track):
                m = (track.t >= t0) & (track.t <= t1)
                ax.plot(
                    track.x[m],
                    track.z[m],
                    marker,
                    color=colour,
                    ms=4.5,
                    ls="none",
                    mec="black",
                    mew=0.4,
                    zorder=4,
                )
        if labels:
            way = {1: "forward", -1: "backward", 0: "in place"}[d] if len(spans) > 1 else "all"
            ax.text(
                0.005,
                0.04,
                f"strides {number[a]}-{number[b]} ({way})",
                transform=ax.transAxes,
                fontsize=8.5,
                va="bottom",
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.7", alpha=0.9),
            )
            for i, s in enumerate(sw for sw in table.switches if a <= sw["stride"] <= b):
                k = s["stride"]
                x, z = float(table.column("x_m")[k]), float(table.column("height_m")[k])
                ax.annotate(
                    f"{number[k]}: {s['to']}",
                    (x, z),
                    xytext=(0, 8 + 10 * (i % 2)),
                    textcoords="offset points",
                    fontsize=8,
                    ha="center",
                    color=colours[s["to"]],
                    weight="bold",
                    arrowprops=dict(arrowstyle="-", color="0.5", lw=0.6),
                )
        ax.set_ylabel("z (m)")
        ax.grid(alpha=0.3)
        ax.margins(y=0.25)
    if len(S):
        zlo, zhi = float(S.z.min()), float(S.z.max())
        for ax in path_axes:
            ax.set_ylim(zlo - 0.03, zhi + 0.05)
    path_axes[-1].set_xlabel("x (m)")
    for track, marker, colour, name in (
        (ev.touchdown, "v", "tab:red", "touchdown"),
        (ev.liftoff, "^", "tab:green", "liftoff"),
        (ev.apex, "o", "black", "apex"),
    ):
        if len(track):
            bottom.plot(
                track.t,
                track.x,
                marker,
                color=colour,
                ms=3.5,
                ls="none",
                mec="black",
                mew=0.3,
                zorder=4,
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    marker=marker,
                    color=colour,
                    mec="black",
                    ls="none",
                    label=f"{name} ({len(track)})",
                )
            )
    if len(S):
        if k_of is not None:
            for i0, i1 in _pieces(k_of, labels, broken):
                i2 = i1 + (0 if broken[k_of[i1 - 1]] else 1)
                bottom.plot(S.t[i0:i2], S.x[i0:i2], color=colours[labels[k_of[i0]]], lw=1.4)
        else:
            bottom.plot(S.t, S.x, color="tab:blue", lw=1.4)
    if labels:
        _switch_marks(bottom, table, colours, "t")
        for s in table.switches:
            bottom.text(
                s["t_s"],
                0.98,
                f" {number[s['stride']]}: {s['to']}",
                transform=bottom.get_xaxis_transform(),
                fontsize=8,
                color=colours[s["to"]],
                va="top",
                rotation=90,
            )
        failed = broken
        if failed.any():
            bottom.plot(
                t_apex[failed], table.column("x_m")[failed], "x", color="red", ms=9, mew=2, zorder=5
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    marker="x",
                    color="red",
                    mew=2,
                    ls="none",
                    label="stride failed/interrupted (table)",
                )
            )
    handles = [Line2D([], [], color=c, lw=2, label=b) for b, c in colours.items()] + handles
    handles.append(Line2D([], [], color="0.3", lw=1, ls="--", label="behaviour switch"))
    bottom.set_xlabel("sim time t (s)")
    bottom.set_ylabel("x (m)")
    bottom.grid(alpha=0.3)
    path_axes[0].legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8.5
    )
    title = (
        f"Body path z(x) from /slip/state ({len(S)} samples), one row per pass - "
        f"{Path(ev.path).name}"
    )
    if run is not None:
        title += f", run {run} of the sim"
    if ev.truncated:
        title += " (recovered from a truncated bag)"
    path_axes[0].set_title(title, fontsize=11)
    fig.savefig(path, dpi=DPI)
    return path


def _bands(ax, table: StrideTable, colours):
    labels = table.data["behavior"]
    k = 0
    while k < len(labels):
        j = k
        while j + 1 < len(labels) and labels[j + 1] == labels[k]:
            j += 1
        ax.axvspan(k - 0.5, j + 0.5, color=colours[labels[k]], alpha=0.13, lw=0)
        k = j + 1


def plot_apexes(table: StrideTable, path: Path) -> Path:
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
    if plotted:
        ax_r.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0))
    ax_r.set_xlabel("stride (start apex; residuals at the stride's end apex)")
    ax_r.set_xlim(-0.7, n - 0.3)
    handles = [Patch(color=c, alpha=0.35, label=b) for b, c in colours.items()]
    ax_v.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.005, 1.0),
        fontsize=9,
        title="behaviour",
    )
    ax_v.set_title(f"Apex states per stride ({n} strides)", fontsize=11)
    fig.savefig(path, dpi=DPI)
    return path


#: strides up to which the energy plot draws bars (beyond: one line per stride, much faster)
_MAX_BARS = 300


def _bars(ax, x, height, colours, label=None):
    if x.size <= _MAX_BARS:
        top = float(np.max(np.abs(height))) if x.size else 0.0
        edge = ["black" if abs(h) > 2e-3 * top else "none" for h in height]  # no ticks at 0
        ax.bar(x, height, width=0.7, color=colours, edgecolor=edge, lw=0.5, zorder=3, label=label)
    else:
        ax.vlines(x, 0.0, height, colors=colours, lw=1.0, zorder=3, label=label)


def plot_energy(table: StrideTable, path: Path) -> Path:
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
    ax_d.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.06, 1.0))
    ax_d.set_xlabel(
        "stride (energy at its start apex, hollow: the last end apex; thrust and "
        "energy change of the stride)"
    )
    ax_d.set_xlim(-0.7, n + 0.3)
    handles = [Patch(color=c, alpha=0.35, label=b) for b, c in colours.items()]
    ax_e.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.06, 1.0), fontsize=9, title="behaviour"
    )
    strides = int(np.sum(pushed != 0))
    total = float(np.nansum(de)) if have.any() else 0.0
    ax_e.set_title(
        f"Energy per stride ({n} strides, {strides} with thrust; energy change "
        f"{total:+.4g} J) - m = {table.robot.mass:g} kg, $l_0$ = {l0:g} m",
        fontsize=11,
    )
    fig.savefig(path, dpi=DPI)
    return path
