"""Figs. 4-6 and 8-10: the hopper's response over a few strides from a start apex (body
path, feet, apexes), beside the 1st-order fixed point where the paper shows it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from ...model.robot import Robot
from ...model.simulate import simulate
from ...model.stride import Stride
from ...planning.policies import Reference, scalar_policy
from .canvas import new_figure, robot_text, save_figure
from .settings import FIXED_POINT_START, FigureSettings, fixed_point_angle

__all__ = ["stride_path", "response_path", "Response", "RESPONSES", "plot_response"]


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
        y.append(yl + vy * tr - 0.5 * tr**2)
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
    return {
        "t": np.concatenate(T),
        "x": np.concatenate(X),
        "y": np.concatenate(Y),
        "segments": [np.column_stack((x, y)) for x, y in zip(X, Y, strict=True)],
        "apex": np.array(apexes),
        "apex_speed": np.array(speeds),
        "apex_height": np.array(heights),
        "touchdown": np.array(td).reshape(-1, 2),
        "liftoff": np.array(lo).reshape(-1, 2),
        "feet": np.array(feet),
        "strides": strides,
    }


def _run(
    robot: Robot,
    speed: float,
    height: float,
    angle_deg: float,
    strides: int = 2,
    policy: str = "mirror",
) -> list[Stride]:
    angle = math.radians(angle_deg)
    return simulate(
        speed / robot.velocity_scale,
        height / robot.leg_length,
        angle,
        robot.R,
        scalar_policy(policy, Reference(angle=angle)),
        strides,
        robot.cof,
    )


@dataclass(frozen=True)
class Response:
    """A response figure: runs (label, speed m/s, angle deg or None = fixed point, style)."""

    title: str
    runs: tuple
    strides: int = 2
    policy: str = "mirror"


RESPONSES = {
    "fig4": Response(
        "Fig. 4: SLIP response at 1.5 m/s, 6.13° beside the fixed point 1.0 m/s",
        (
            ("$\\dot x_0$ = 1.5 m/s, $\\gamma_{td,0}$ = 6.13°", 1.5, 6.13, "thick"),
            ("fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = {fp}°", 1.0, None, "thin"),
        ),
    ),
    "fig5": Response(
        "Fig. 5: SLIP response at 1.0 m/s, 12° beside the fixed point 1.0 m/s",
        (
            ("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 12°", 1.0, 12.0, "thick"),
            ("fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = {fp}°", 1.0, None, "thin"),
        ),
    ),
    "fig6": Response(
        "Fig. 6: the 1st-order fixed point 1.0 m/s: every stride the same",
        (
            (
                "fixed point $\\dot x_0$ = 1.0 m/s, $\\gamma_{td}$ = {fp}° every stride",
                1.0,
                None,
                "thin",
            ),
        ),
        strides=5,
        policy="fixed",
    ),
    "fig8": Response(
        "Fig. 8: Area 3 2nd-order fixed point at 1.5 m/s, 6.13°",
        (("$\\dot x_0$ = 1.5 m/s, $\\gamma_{td,0}$ = 6.13°", 1.5, 6.13, "thick"),),
    ),
    "fig9": Response(
        "Fig. 9: Area 2 2nd-order fixed point at 1.0 m/s, 12°",
        (("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 12°", 1.0, 12.0, "thick"),),
    ),
    "fig10": Response(
        "Fig. 10: Area 1 2nd-order fixed point at 1.0 m/s, 32°",
        (("$\\dot x_0$ = 1.0 m/s, $\\gamma_{td,0}$ = 32°", 1.0, 32.0, "thick"),),
    ),
}

_STYLE = {"thick": dict(color="red", lw=2.6), "thin": dict(color="tab:blue", lw=1.2)}


def plot_response(settings: FigureSettings, spec: Response, path: Path) -> Path:
    r = settings.robot
    fp = fixed_point_angle(settings, FIXED_POINT_START[0])
    fig = new_figure((12, 8))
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
        ax.plot(
            p["touchdown"][:, 0],
            p["touchdown"][:, 1],
            "v",
            color=st["color"],
            ms=7,
            mec="black",
            mew=0.6,
        )
        ax.plot(
            p["liftoff"][:, 0],
            p["liftoff"][:, 1],
            "^",
            color=st["color"],
            ms=7,
            mec="black",
            mew=0.6,
        )
        for (xt, yt), foot in zip(p["touchdown"], p["feet"], strict=True):
            ax.plot([foot, xt], [0.0, yt], color=st["color"], lw=0.8, alpha=0.5)
        # a run that fails in its last stance has a foot more than liftoffs: that one has none
        for (xl, yl), foot in zip(p["liftoff"], p["feet"], strict=False):
            ax.plot([foot, xl], [0.0, yl], color=st["color"], lw=0.8, alpha=0.5, ls="--")
        ax.plot(
            p["feet"], np.zeros(len(p["feet"])), "s", color=st["color"], ms=6, mec="black", mew=0.6
        )
        ax.plot(
            p["apex"][:, 0], p["apex"][:, 1], "o", color=st["color"], ms=6, mec="black", mew=0.6
        )
        for k, (xa, ya) in enumerate(p["apex"]):
            ax.annotate(
                str(k),
                (xa, ya),
                xytext=(0, 5),
                textcoords="offset points",
                ha="center",
                fontsize=8,
                color=st["color"],
            )
        for seg in p["segments"]:  # direction of travel, mid-fall of each stride
            k = len(seg) // 12
            ax.annotate(
                "",
                seg[k + 2],
                seg[k],
                arrowprops=dict(
                    arrowstyle="-|>", color=st["color"], lw=st["lw"] * 0.6, mutation_scale=14
                ),
            )
        n = np.arange(len(p["apex_speed"]))
        a_v.plot(n, p["apex_speed"], "o-", label=label, color=st["color"], lw=st["lw"] * 0.7, ms=8)
        a_y.plot(n, p["apex_height"], "o-", label=label, color=st["color"], lw=st["lw"] * 0.7, ms=8)
        gam = ", ".join(f"{math.degrees(s.touchdown_angle):+.2f}°" for s in strides)
        ok = all(s.ok for s in strides)
        ret = (
            f"after {len(strides)} strides: {p['apex_speed'][-1]:.4f} m/s, "
            f"{p['apex_height'][-1]:.4f} m"
            if ok
            else f"stride {len(strides)} fails: {strides[-1].outcome.label}"
        )
        notes.append(
            f"{label}: touchdowns {gam}; {ret}; max CoF needed "
            f"{max(s.friction_ratio for s in strides):.3f}"
        )
    ax.axhline(0.0, color="0.3", lw=1)
    ax.set_ylim(-0.01, ax.get_ylim()[1] + 0.02)
    ax.set_xlabel("horizontal position x (m)")
    ax.set_ylabel("body height y (m)")
    ax.grid(alpha=0.3)
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0,
        fontsize=9,
        handles=ax.get_legend_handles_labels()[0]
        + [
            Line2D([], [], marker="v", color="0.4", ls="none", label="touchdown"),
            Line2D([], [], marker="^", color="0.4", ls="none", label="liftoff"),
            Line2D(
                [],
                [],
                marker="s",
                color="0.4",
                ls="none",
                label="foot (leg: solid at TD, dashed at LO)",
            ),
            Line2D([], [], marker="o", color="0.4", ls="none", label="apex n (0 = start)"),
        ],
    )
    ax.set_title(
        f"{spec.title}\n{robot_text(r)}; $y_0$ = {settings.height:g} m; "
        + (
            "mirror rule $\\gamma_{td,n+1} = -\\gamma_{lo,n}$"
            if spec.policy == "mirror"
            else "same touchdown angle every stride"
        ),
        fontsize=10,
    )
    for a, key, unit, pad in (
        (a_v, "apex speed $\\dot x$", "m/s", 0.05),
        (a_y, "apex height y", "m", 0.005),
    ):
        lo_, hi_ = a.get_ylim()
        if hi_ - lo_ < 2 * pad:  # a constant series: show it flat, not its rounding noise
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
    return save_figure(fig, path, settings.dpi)
