"""The analysis figures' canvas, layout and colours: an Agg figure without a layout engine,
its column of axes placed once from the measured extents of its texts, a colour per
behaviour."""

from __future__ import annotations

import numpy as np
from matplotlib import rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["DPI", "behavior_colours", "figure", "place_column", "save"]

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
#: inches: the free border around the figure's contents and between its elements
_PAD = 0.06


def behavior_colours(labels) -> dict:
    """A colour per behaviour label (fixed for the planner's behaviours)."""
    out, extra = {}, iter(_EXTRA * 4)
    for name in labels:
        if name not in out:
            out[name] = _PALETTE.get(name) or next(extra)
    return out


def figure(size) -> Figure:
    """A matplotlib figure of ``size`` (inches) at DPI on an Agg canvas, without a layout
    engine (:func:`place_column` places its axes)."""
    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path):
    """Write ``fig`` as a PNG at DPI: one draw (no layout engine, no tight bounding box),
    the pixels compressed at zlib level 1 (files about a quarter larger than at the
    default level, written in two thirds of its time)."""
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": 1})
    return path


def _inches(renderer, artists, attr: str) -> float:
    """The largest width or height (``attr``) of the visible, non-empty ``artists``, in."""
    sizes = [
        getattr(a.get_window_extent(renderer), attr)
        for a in artists
        if a.get_visible() and (not hasattr(a, "get_text") or a.get_text())
    ]
    return max(sizes, default=0.0) / DPI


def _tick_space(axis, labels: list) -> float:
    """In taken by ``axis``'s major ticks outside the axes, and by its tick ``labels``'
    pad (when it has labels)."""
    tick = axis.get_major_ticks(1)[0]
    return (tick.get_tick_padding() + (tick.get_pad() if labels else 0.0)) / 72.0


def _axis_label(renderer, axis, attr: str) -> float:
    """The extent of ``axis``'s label and its pad, in (0 without a label)."""
    label = axis.label
    if not (label.get_visible() and label.get_text()):
        return 0.0
    return getattr(label.get_window_extent(renderer), attr) / DPI + axis.labelpad / 72.0


def _tick_labels(axis) -> list:
    """The tick labels ``axis`` draws (major and minor, inside its view), with their texts."""
    axis.get_majorticklabels()  # brings the major and minor ticks' positions and texts up to date
    lo, hi = sorted(axis.get_view_interval())
    span = (hi - lo) * 1e-9
    out = []
    for get_locs, get_ticks in (
        (axis.get_majorticklocs, axis.get_major_ticks),
        (axis.get_minorticklocs, axis.get_minor_ticks),
    ):
        locs = np.asarray(get_locs())
        for loc, tick in zip(locs, get_ticks(len(locs)), strict=True):
            if lo - span <= loc <= hi + span:
                out += [t for t in (tick.label1, tick.label2) if t.get_visible()]
    return out


def _x_below(renderer, ax) -> float:
    """In below ``ax``: its x tick labels, ticks and x label."""
    labels = _tick_labels(ax.xaxis)
    space = _tick_space(ax.xaxis, labels) + _inches(renderer, labels, "height")
    return space + _axis_label(renderer, ax.xaxis, "height")


def _title(renderer, ax) -> float:
    """In above ``ax``: its title and the title's pad."""
    if not ax.title.get_text():
        return 0.0
    return ax.title.get_window_extent(renderer).height / DPI + rcParams["axes.titlepad"] / 72.0


def _y_left(renderer, ax) -> float:
    """In left of ``ax``: its y tick labels, ticks and y label."""
    labels = _tick_labels(ax.yaxis)
    space = _tick_space(ax.yaxis, labels) + _inches(renderer, labels, "width")
    return space + _axis_label(renderer, ax.yaxis, "width")


def place_column(fig: Figure, axes, right=(), gap_extra: float = 0.0) -> None:
    """Place a column of ``axes`` (top to bottom, one gridspec) on ``fig``: the margins and
    the gap between rows fit the tick labels, axis labels and titles as measured on the
    figure's renderer (which keeps the measured texts for the draw).  ``right``: what
    stands right of the axes, (legend, anchor x in axes fractions) for a legend anchored
    outside, or a secondary axes; ``gap_extra`` (in): more room between rows (texts
    annotated above the data).  Vertical first: the y ticks depend on the axes' height."""
    renderer = fig.canvas.get_renderer()
    w, h = fig.get_size_inches()
    axes = list(axes)
    n = len(axes)
    top = _PAD + _title(renderer, axes[0])
    bottom = _PAD + _x_below(renderer, axes[-1])
    gap = max(
        [
            _x_below(renderer, axes[i]) + _title(renderer, axes[i + 1]) + _PAD + gap_extra
            for i in range(n - 1)
        ],
        default=0.0,
    )
    inner = h - top - bottom
    hspace = gap * n / (inner - gap * (n - 1)) if n > 1 else 0.0
    fig.subplots_adjust(top=1 - top / h, bottom=bottom / h, hspace=hspace)
    left = _PAD + max(_y_left(renderer, ax) for ax in axes)
    need, anchors = 0.0, []
    for item in right:
        if isinstance(item, tuple):  # a legend at x = anchor (axes fraction), its left edge
            legend, anchor = item
            width = legend.get_window_extent(renderer).width / DPI
            anchors.append((anchor, width))
        else:  # a secondary y axis on the right
            labels = _tick_labels(item.yaxis)
            need = max(
                need,
                _tick_space(item.yaxis, labels)
                + _inches(renderer, labels, "width")
                + _axis_label(renderer, item.yaxis, "width"),
            )
    # a legend at anchor a: a - 1 of the axes' width, then the legend, then the border
    right_in = max(
        [need + _PAD] + [((a - 1) * (w - left) + width + _PAD) / a for a, width in anchors]
    )
    fig.subplots_adjust(left=left / w, right=1 - right_in / w)
