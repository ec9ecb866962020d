"""The analysis figures' canvas and colours: an Agg figure, a colour per behaviour."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["DPI", "behavior_colours", "figure"]

DPI = 110
_PALETTE = {
    "run": "tab:blue",
    "jump": "tab:green",
    "clear_obstacle": "tab:olive",
    "reverse": "tab:orange",
    "shuttle": "tab:purple",
    "passive": "tab:gray",
    "target": "tab:brown",
    "speed": "tab:cyan",
    "height": "tab:pink",
    "hold_energy": "tab:red",
}
_EXTRA = ("black", "darkgoldenrod", "teal", "navy")


def behavior_colours(labels) -> dict:
    """A colour per behaviour label (fixed for the planner's behaviours)."""
    out, extra = {}, iter(_EXTRA * 4)
    for name in labels:
        if name not in out:
            out[name] = _PALETTE.get(name) or next(extra)
    return out


def figure(size) -> Figure:
    """A matplotlib figure of ``size`` (inches) on an Agg canvas, laid out constrained."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig
