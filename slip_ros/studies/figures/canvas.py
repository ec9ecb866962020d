"""The figures' canvas: a matplotlib Agg figure (no pyplot state, no display), saving it,
and the robot line of the figures' titles."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ...model.robot import Robot

__all__ = ["new_figure", "save_figure", "robot_text"]


def new_figure(size) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
    return path


def robot_text(r: Robot) -> str:
    return (
        f"m = {r.mass:g} kg, k = {r.stiffness:g} N/m, $l_0$ = {r.leg_length:g} m, "
        f"R = {r.R:.1f}, CoF = {r.cof:g}"
    )
