"""The body path of an analysed bag as a PNG: z over x from /slip/state, one row per pass
over the ground, coloured by behaviour, with touchdown, liftoff and apex events and the
behaviour switches; below it x over sim time (the path folds back on itself when the
hopper reverses).  SI units on the axes (m, s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .events import BagEvents
from .plot_style import behavior_colours, figure, place_column, save
from .stride_table import StrideTable

__all__ = ["path_figure", "plot_path", "passes"]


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


def path_figure(ev: BagEvents, table: StrideTable | None, run: int | None = None) -> Figure:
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
    legend = path_axes[0].legend(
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
    # room above each row for the switches' labels, annotated above their apexes
    place_column(fig, axes, right=[(legend, 1.005)], gap_extra=0.12)
    return fig


def plot_path(ev: BagEvents, table: StrideTable | None, path: Path, run: int | None = None) -> Path:
    """:func:`path_figure` written to ``path`` (PNG)."""
    return save(path_figure(ev, table, run), path)
