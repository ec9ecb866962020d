"""Figs. 2 and 3: the 1st-order fixed points over the relative stiffness R and the apex
speed (surface and contour), and every fixed point at the robot's R with its friction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from ...planning.fixed_points import fixed_points
from .canvas import new_figure, robot_text, save_figure
from .settings import FIXED_POINT_START, FigureSettings, fixed_point_angle, principal_fixed_points

__all__ = ["fig2_data", "fig3_data", "plot_fig2", "plot_fig3"]


def fig2_data(y0: float, n_R: int = 41, n_speed: int = 60):
    """Fig. 2 surface: R (40..140), non-dim speeds (0.05..5), angle (rad), friction ratio."""
    Rs = np.linspace(40.0, 140.0, n_R)
    speeds = np.linspace(0.05, 5.0, n_speed)
    angles = np.radians(
        np.arange(-1.5, 60.0 + 1e-9, 1.5)
    )  # the principal root stays below 50 deg here
    angle, fric = principal_fixed_points(speeds[None, :], y0, Rs[:, None], angles)
    return Rs, speeds, angle, fric


def fig3_data(R: float, y0: float, n: int = 100):
    """Fig. 3: every fixed point for non-dim speeds 0.1..10 at one R: (speed, angle rad,
    friction)."""
    speeds = np.linspace(0.1, 10.0, n)
    fp = fixed_points(speeds, y0, R)
    order = np.lexsort((fp.angle, fp.index[:, 0]))
    return speeds[fp.index[order, 0]], fp.angle[order], fp.friction_ratio[order]


def plot_fig2(settings: FigureSettings, path: Path) -> Path:
    r = settings.robot
    Rs, speeds, angle, fric = fig2_data(settings.y0, *settings.fig2_grid)
    deg = np.degrees(angle)
    fig = new_figure((13, 5.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    V, RR = np.meshgrid(speeds, Rs)
    surf = ax3.plot_surface(
        V,
        RR,
        np.ma.masked_invalid(deg),
        cmap="viridis",
        linewidth=0,
        antialiased=True,
        rstride=1,
        cstride=1,
    )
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
    top = ax.secondary_xaxis(
        "top", functions=(lambda v: v * r.velocity_scale, lambda u: u / r.velocity_scale)
    )
    top.set_xlabel(f"apex speed (m/s) for $l_0$ = {r.leg_length:g} m")
    fig.colorbar(cf, ax=ax, label="1st-order fixed-point touchdown angle $\\gamma_{td,0}$ (deg)")
    handles = [
        Line2D(
            [], [], color="red", lw=2, ls="--", label=f"needed CoF = {r.cof:g} (below right: slips)"
        ),
        Line2D([], [], color="black", lw=1, ls=":", label=f"R = {r.R:.1f} (Fig. 3)"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=9, framealpha=0.9)
    ax.set_title("filled contour")
    fig.colorbar(surf, ax=ax3, shrink=0.6, pad=0.1, label="$\\gamma_{td,0}$ (deg)")
    fig.suptitle(
        f"Fig. 2: 1st-order fixed points for R = 40…140 at $y_0^*$ = {settings.y0:.3f} "
        "(touchdown angle nearest the vertical)"
    )
    return save_figure(fig, path, settings.dpi)


def plot_fig3(settings: FigureSettings, path: Path) -> Path:
    r = settings.robot
    v, a, f = fig3_data(r.R, settings.y0, settings.fig3_points)
    ok = f <= r.cof
    vs = r.velocity_scale
    fig = new_figure((10, 6))
    ax = fig.add_subplot()
    ax.plot(v * vs, np.degrees(a), color="0.75", lw=1, zorder=1)
    ax.scatter(
        v[ok] * vs,
        np.degrees(a[ok]),
        s=60,
        facecolors="none",
        edgecolors="tab:blue",
        lw=1.5,
        label=f"feasible: needed CoF ≤ {r.cof:g}",
        zorder=3,
    )
    ax.scatter(
        v[~ok] * vs,
        np.degrees(a[~ok]),
        s=12,
        color="red",
        label=f"slips: needed CoF > {r.cof:g}",
        zorder=3,
    )
    fp = fixed_point_angle(settings, FIXED_POINT_START[0])
    ax.plot(
        [FIXED_POINT_START[0]],
        [fp],
        marker="*",
        ms=14,
        color="gold",
        mec="black",
        ls="none",
        label=f"{FIXED_POINT_START[0]:g} m/s: {fp:.2f}° (paper: {FIXED_POINT_START[1]}°)",
        zorder=4,
    )
    ax.set_xlabel("apex speed $\\dot x_0$ (m/s)")
    ax.set_ylabel("1st-order fixed-point touchdown angle $\\gamma_{td,0}$ (deg)")
    top = ax.secondary_xaxis("top", functions=(lambda u: u / vs, lambda w: w * vs))
    top.set_xlabel("apex speed $\\dot x_0^*$ (non-dim.)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title(
        f"Fig. 3: 1st-order fixed points, $y_0$ = {settings.height:g} m "
        f"($y_0^*$ = {settings.y0:.3f}), friction checked at CoF = {r.cof:g}\n{robot_text(r)}",
        fontsize=10,
    )
    return save_figure(fig, path, settings.dpi)
