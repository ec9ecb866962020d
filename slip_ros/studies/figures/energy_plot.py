"""The energy figure (energy.png): the strides to each target apex over the iso-energy
lines, and three transitions apex by apex with each stride's thrust and angle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .canvas import new_figure, robot_text, save_figure
from .energy import EnergyMap
from .settings import FigureSettings

__all__ = ["plot_energy"]

#: hatch of a refused target per PlanError reason
REASON_HATCH = {
    "actuator_limit": "////",
    "friction_cone": "\\\\\\\\",
    "ground_clearance": "xxx",
    "outside_table": "...",
    "no_angle": "+++",
    "invalid_request": "---",
}
_EXAMPLE_COLOURS = ("crimson", "darkviolet", "darkorange")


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
    ax.pcolormesh(
        sp,
        hg,
        np.ma.masked_equal(n, 0).T,
        cmap=cmap,
        norm=norm,
        shading="nearest",
        alpha=alpha,
        rasterized=True,
    )
    dv, dh = sp[1] - sp[0], hg[1] - hg[0]
    reasons = {}
    for i in range(sp.size):
        for j in range(hg.size):
            t = m.cell(i, j)
            if not t.strides:
                ax.add_patch(
                    Rectangle(
                        (sp[i] - dv / 2, hg[j] - dh / 2),
                        dv,
                        dh,
                        facecolor="0.88",
                        edgecolor="0.45",
                        lw=0,
                        hatch=REASON_HATCH.get(t.reason, "ooo"),
                        alpha=alpha,
                        zorder=1,
                    )
                )
                reasons[t.reason] = reasons.get(t.reason, 0) + 1
            elif numbers:
                dark = t.strides > 0.55 * norm.N
                ax.text(
                    sp[i],
                    hg[j],
                    str(t.strides),
                    ha="center",
                    va="center",
                    fontsize=6.5,
                    color="white" if dark else "0.15",
                    zorder=2,
                )
    V, Y = np.meshgrid(
        np.linspace(sp[0] - dv / 2, sp[-1] + dv / 2, 300),
        np.linspace(hg[0] - dh / 2, hg[-1] + dh / 2, 200),
    )
    dE = m.energy_change(V, Y)
    step = _nice_step(float(np.ptp(dE)) / 12)
    levels = [
        lv
        for lv in np.arange(math.floor(dE.min() / step) * step, dE.max() + step, step)
        if abs(lv) > 1e-9
    ]
    cs = ax.contour(
        V,
        Y,
        dE,
        levels=levels,
        colors="0.2",
        linewidths=0.8,
        linestyles="--",
        alpha=max(alpha, 0.6),
        zorder=3,
    )
    ax.clabel(cs, fmt=lambda x: f"{x:+g} J", fontsize=7.5, inline_spacing=3)
    ax.contour(V, Y, dE, levels=[0.0], colors="black", linewidths=2.2, zorder=3)
    reach = sorted(
        {e for e in m.one_stride if math.isfinite(e) and abs(e) > 1e-9 and dE.min() < e < dE.max()}
    )
    if reach:  # (u_max = 0: both are the conservative curve)
        ax.contour(
            V, Y, dE, levels=reach, colors="darkred", linewidths=1.8, linestyles=":", zorder=3
        )
    v0, y0 = m.start
    ax.plot([v0], [y0], marker="*", ms=17, color="gold", mec="black", mew=1.0, ls="none", zorder=6)
    handles = [
        Line2D(
            [],
            [],
            marker="*",
            ms=13,
            color="gold",
            mec="black",
            ls="none",
            label=f"start apex ({v0:g} m/s, {y0:g} m)",
        ),
        Line2D(
            [],
            [],
            color="black",
            lw=2.2,
            label=f"its energy curve $y + \\dot x^2/2g$ = {m.energy_height:.3f} m:\n"
            "no energy to add (thrust 0)",
        ),
        Line2D(
            [],
            [],
            color="0.2",
            lw=0.8,
            ls="--",
            label="iso-energy lines: the energy the thrust must add\nto reach a target, J",
        ),
    ]
    if reach:
        lo, hi = m.one_stride
        handles.append(
            Line2D(
                [],
                [],
                color="darkred",
                lw=1.8,
                ls=":",
                label=f"the most one stride from the start can change it: {lo:+.2f} .. {hi:+.2f} "
                f"J\n(|u| = {m.u_max:g}, any touchdown angle in the friction cone)",
            )
        )
    for reason, count in sorted(reasons.items()):
        handles.append(
            Patch(
                facecolor="0.88",
                edgecolor="0.45",
                hatch=REASON_HATCH.get(reason, "ooo"),
                label=f"refused: {reason} ({count} cells)",
            )
        )
    return handles


def _nice_step(x: float) -> float:
    e = 10.0 ** math.floor(math.log10(x))
    return next(k * e for k in (1, 2, 2.5, 5, 10) if k * e >= x)


def plot_energy(settings: FigureSettings, path: Path, m: EnergyMap) -> Path:
    r = settings.robot
    n_max = max([1] + [t.strides for t in (*m.grid, *m.curve, *m.examples)])
    cmap, norm = _stride_colours(n_max)
    fig = new_figure((17, 8.6))
    gs = fig.add_gridspec(2, 2, width_ratios=(1.2, 1.0), height_ratios=(1.0, 0.13))
    ax = fig.add_subplot(gs[0, 0])
    leg1, leg2 = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    leg1.axis("off")
    leg2.axis("off")
    handles = _energy_background(ax, m, cmap, norm, numbers=m.speeds.size <= 40)
    cv = [t for t in m.curve if t.strides]
    if cv:
        ax.scatter(
            [t.speed for t in cv],
            [t.height for t in cv],
            c=[t.strides for t in cv],
            cmap=cmap,
            norm=norm,
            s=34,
            edgecolors="black",
            linewidths=1.0,
            zorder=5,
        )
        u = max(abs(p.thrust) for t in cv for p in t.plans)
        handles.insert(
            2,
            Line2D(
                [],
                [],
                marker="o",
                ms=6,
                mfc="white",
                mec="black",
                ls="none",
                label="targets on that curve (colour = strides): "
                + (f"|thrust| ≤ {u:.1e}" if u > 0 else "thrust 0 on every stride"),
            ),
        )
    bad = [t for t in m.curve if not t.strides]
    if bad:
        ax.scatter(
            [t.speed for t in bad], [t.height for t in bad], marker="x", color="red", s=30, zorder=5
        )
        handles.insert(
            3,
            Line2D(
                [], [], marker="x", color="red", ls="none", label="target on that curve refused"
            ),
        )
    if all(t.strides for t in m.grid):
        handles.append(
            Patch(
                facecolor="none",
                edgecolor="none",
                label=f"every grid target reachable (none refused in {len(m.grid)})",
            )
        )
    ax.set_xlim(
        m.speeds[0] - (m.speeds[1] - m.speeds[0]) / 2,
        m.speeds[-1] + (m.speeds[1] - m.speeds[0]) / 2,
    )
    ax.set_ylim(
        m.heights[0] - (m.heights[1] - m.heights[0]) / 2,
        m.heights[-1] + (m.heights[1] - m.heights[0]) / 2,
    )
    ax.set_xlabel("target apex speed $\\dot x^*$ (m/s, + = forward)")
    ax.set_ylabel("target apex height $y^*$ (m)")
    leg1.legend(
        handles=handles, loc="upper center", ncol=2, fontsize=8.5, frameon=False, borderaxespad=0
    )
    ax.set_title(
        f"strides plan_transition needs from ({m.start[0]:g} m/s, {m.start[1]:g} m) to each target "
        f"apex\n|thrust| ≤ {m.u_max:g} $l_0$ per stride, at most {m.max_strides} strides "
        f"(the planner's limit); cell = target, number = strides",
        fontsize=10,
    )
    fig.colorbar(
        ax.collections[0],
        ax=ax,
        ticks=range(1, n_max + 1),
        pad=0.01,
        fraction=0.04,
        aspect=35,
        label="strides to reach the target apex",
    )

    a2 = fig.add_subplot(gs[0, 1])
    _energy_background(a2, m, cmap, norm, numbers=False, alpha=0.35)
    lines = []
    pts = [m.start]
    for t, label, colour in zip(m.examples, m.labels, _EXAMPLE_COLOURS, strict=True):
        if not t.strides:
            a2.plot(
                [t.speed],
                [t.height],
                marker="X",
                ms=11,
                color=colour,
                mec="white",
                ls="none",
                zorder=7,
            )
            lines.append(
                Line2D(
                    [],
                    [],
                    marker="X",
                    color=colour,
                    ls="none",
                    label=f"{label}: refused ({t.reason})",
                )
            )
            pts.append((t.speed, t.height))
            continue
        path_v = [m.start[0]] + [p.next_speed for p in t.plans]
        path_y = [m.start[1]] + [p.next_height for p in t.plans]
        pts += list(zip(path_v, path_y, strict=True))
        for k in range(t.strides):
            a2.annotate(
                "",
                (path_v[k + 1], path_y[k + 1]),
                (path_v[k], path_y[k]),
                arrowprops=dict(
                    arrowstyle="-|>", color=colour, lw=2.0, mutation_scale=16, shrinkA=4, shrinkB=5
                ),
                zorder=6,
            )
        a2.plot(path_v[1:-1], path_y[1:-1], "o", color=colour, ms=7, mec="white", mew=1.0, zorder=7)
        a2.plot(path_v[-1:], path_y[-1:], "s", color=colour, ms=9, mec="white", mew=1.2, zorder=7)
        for k, p in enumerate(t.plans):  # a long plan: its first and last strides in full
            full = t.strides <= 4 or k in (0, t.strides - 1)
            a2.annotate(
                f"{k + 1}: u = {p.thrust:+.3f}\n    γ = {math.degrees(p.angle):+.1f}°"
                if full
                else str(k + 1),
                (p.next_speed, p.next_height),
                xytext=(7, -22 if k < t.strides - 1 else 6),
                textcoords="offset points",
                fontsize=7.5 if full else 6.5,
                color=colour,
                zorder=8,
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75),
            )
        dE = sum(p.energy_change for p in t.plans)
        lines.append(
            Line2D(
                [],
                [],
                color=colour,
                marker="s",
                lw=2.0,
                label=f"{label}: {t.strides} stride{'s' if t.strides > 1 else ''}, {dE:+.2f} J",
            )
        )
    pv, py = np.array(pts).T
    a2.set_xlim(pv.min() - 0.45, pv.max() + 0.75)
    a2.set_ylim(py.min() - 0.03, py.max() + 0.04)
    a2.plot(
        [m.start[0]],
        [m.start[1]],
        marker="*",
        ms=17,
        color="gold",
        mec="black",
        ls="none",
        zorder=9,
    )
    lines += [
        Line2D(
            [],
            [],
            marker="o",
            color="0.3",
            mec="white",
            ls="none",
            label="apex after stride k (label: k, the thrust u of stride k\nin $l_0$, its "
            "touchdown angle γ)",
        ),
        Line2D(
            [],
            [],
            marker="s",
            color="0.3",
            mec="white",
            ls="none",
            label="target apex (last stride)",
        ),
    ]
    leg2.legend(
        handles=lines, loc="upper center", ncol=2, fontsize=8.5, frameon=False, borderaxespad=0
    )
    a2.set_xlabel("apex speed $\\dot x$ (m/s)")
    a2.set_ylabel("apex height y (m)")
    a2.set_title(
        "three transitions, apex by apex (background: the map at left, faded)\n"
        "a stride at u = 0 stays on the iso-energy line it starts on; thrust u > 0 lifts it "
        "across them",
        fontsize=10,
    )
    fig.suptitle(
        f"Energy planning: the thrust u as a third input beside the touchdown angle — "
        f"{robot_text(r)}, max thrust {r.max_thrust:g} $l_0$",
        fontsize=12,
    )
    return save_figure(fig, path, settings.dpi)
