"""The robustness study's figure: survival and median strides to the first fault against
each disturbance's size, one curve per policy and terrain knowledge."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .settings import NOISE_UNIT, Row, StudySettings, disturbance

__all__ = ["plot_survival"]

_SWEEP_TITLE = {"terrain": "terrain amplitude", "push": "push", "noise": "noise level"}
_COLOURS = {
    "fixed": "tab:gray",
    "mirror": "tab:purple",
    "raibert": "tab:orange",
    "table": "tab:blue",
    "table_thrust": "tab:red",
    "retraction": "tab:green",
    "deadbeat": "tab:brown",
}


def plot_survival(settings: StudySettings, rows: list[Row], path: Path, dpi: int = 110) -> Path:
    """Survival (top) and median strides to the first fault (bottom) against each
    disturbance's size, one curve per policy and terrain knowledge."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sweeps = [sw for sw in ("terrain", "push", "noise") if any(r.sweep == sw for r in rows)]
    fig = Figure(figsize=(max(4.6 * len(sweeps) + 1.2, 8.0), 8.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(sweeps), squeeze=False, sharex="col")
    r0 = settings.robot
    unit = NOISE_UNIT
    kind = "block" if settings.terrain == "blocks" else "level"
    xlabels = {
        "terrain": f"random-{kind} amplitude (% of leg length $l_0$)",
        "push": "push size (m/s, 1 in 10 strides, random direction)",
        "noise": f"noise level (x {unit[0]:g} m/s, {1000 * unit[1]:g} mm, "
        f"{math.degrees(unit[2]):g} deg s.d.)",
    }
    legend = None
    for c, sw in enumerate(sweeps):
        top, bottom = axes[0, c], axes[1, c]
        sel = [r for r in rows if r.sweep == sw]
        zero = (
            [r for r in rows if r.sweep == "terrain" and r.amplitude == 0.0]
            if sw != "terrain"
            else []
        )
        for p, kn in settings.variants:
            if sw != "terrain" and p in ("table", "table_thrust") and not kn:
                continue  # flat ground: known and blind are the same runs
            pts = [r for r in sel if r.policy == p and r.terrain_known == kn]
            pts += [r for r in zero if r.policy == p and r.terrain_known == kn]
            if not pts:
                continue
            pts.sort(key=disturbance)
            xs = np.array([disturbance(r) for r in pts]) * (100.0 if sw == "terrain" else 1.0)
            label = (
                p
                if p not in ("table", "table_thrust")
                else (f"{p}, terrain {'known' if kn else 'blind'}" if sw == "terrain" else p)
            )
            solid = kn or p not in ("table", "table_thrust")
            style = dict(
                color=_COLOURS[p],
                ls="-" if solid else "--",
                marker="o" if kn else "s",
                ms=4,
                lw=2.2 if (p == "table_thrust" and kn) or p == "deadbeat" else 1.4,
            )
            top.plot(xs, [100 * r.survival for r in pts], label=label, **style)
            bottom.plot(xs, [max(r.median_strides, 0.8) for r in pts], **style)
        top.set_ylim(-3, 103)
        top.set_ylabel(f"runs without a fault in {settings.strides} strides (%)")
        bottom.set_yscale("log")
        bottom.set_ylim(0.8, settings.strides * 1.6)
        bottom.set_ylabel("median strides to the first fault")
        bottom.set_xlabel(xlabels[sw])
        where = (
            f" (blocks {settings.block_length:g} $l_0$ long)"
            if settings.terrain == "blocks"
            else " (a new level every stride, no step faces)"
        )
        top.set_title(_SWEEP_TITLE[sw] + (where if sw == "terrain" else " (flat ground)"))
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
        if sw == "terrain":
            l0 = r0.leg_length
            for ax in (top, bottom):
                ax.axvline(10, color="tab:red", lw=0.8, ls=":")
                ax.axvline(30, color="k", lw=1.2, ls="--")
            from matplotlib.lines import Line2D

            handles, labels = top.get_legend_handles_labels()
            handles += [
                Line2D([], [], color="tab:red", lw=0.8, ls=":"),
                Line2D([], [], color="k", lw=1.2, ls="--"),
            ]
            labels += [
                "goal: table_thrust (known) >= 99 % at +-10 % $l_0$",
                "anchor: Wu & Geyer 2013 (blind, time-based deadbeat):\nground changes up to "
                f"30 % $l_0$ ({0.3 * l0 * 100:.2g} cm here)",
            ]
            if settings.terrain == "levels" and any(p == "deadbeat" for p, _ in settings.variants):
                for yv, xv in ((99, 30), (90, 40)):
                    top.plot([xv], [yv], marker="v", color="tab:brown", ms=7, ls="none")
                handles.append(Line2D([], [], marker="v", color="tab:brown", ms=7, ls="none"))
                labels.append("goals: deadbeat >= 99 % at +-30 % $l_0$, >= 90 % at +-40 %")
            legend = (handles, labels)
    if legend is None:
        legend = axes[0, 0].get_legend_handles_labels()
    # one legend for all panels (the same policies and colours), below them
    fig.legend(*legend, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    sep = "; " if len(sweeps) > 1 else "\n"
    start = f"from ({settings.speed:g} m/s, {settings.height:g} m)"
    if any(p == "deadbeat" for p, _ in settings.variants):
        start += (
            f", deadbeat from its nominal ({settings.deadbeat_speed * r0.velocity_scale:.3g} m/s, "
            f"{settings.deadbeat_height * r0.leg_length:.3g} m)"
        )
    fig.suptitle(
        f"Robustness on the batch stride map: {settings.runs} runs x {settings.strides} "
        f"strides per point {start}{sep}"
        f"R = {r0.R:.1f}, CoF {r0.cof:g}, |thrust| <= {r0.max_thrust:g} $l_0$, "
        f"seed {settings.seed}",
        fontsize=10,
    )
    fig.savefig(path, dpi=dpi)
    return path
