"""The analysis figures of a bag recorded by a real scripted demo: `slip-ros analyze`
writes the four PNGs at their sizes, pixel for pixel the figures drawn here in one
process (the command draws them in worker processes); each figure has its panels, axis
labels, titles and legend entries; its texts lie inside the figure, its rows and legends
do not overlap; a map the figure refuses is reported, not drawn."""

import dataclasses
import os
import sys

import numpy as np
import pytest
from matplotlib.image import imread
from support.domains import any_domain
from support.markers import needs_rclpy
from support.recording import analyze_json, demo_bag

from slip_ros.analysis.events import read_events
from slip_ros.analysis.plot_worker import PlotWorker
from slip_ros.analysis.plots import (
    DPI,
    apexes_figure,
    energy_figure,
    map_figure,
    passes,
    path_figure,
)
from slip_ros.analysis.strides import reconstruct
from slip_ros.bag import BagReader
from slip_ros.model.robot import Robot

pytestmark = [pytest.mark.ros, needs_rclpy("the demo bag")]

# forward, a jump, backward, in place, thrust: several rows of the path, bars, switches
SCRIPT = "run:3,jump:2,run:2,reverse:2,run:3,shuttle:3,run:2,speed=2.0:3,run:2"


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    env = dict(os.environ, ROS_DOMAIN_ID=str(any_domain(1, 100)), AMENT_PREFIX_PATH=sys.prefix)
    return demo_bag(tmp_path_factory.mktemp("plots") / "demo", SCRIPT, env)


@pytest.fixture(scope="module")
def analysed(bag):
    return analyze_json(bag, bag.parent / "analysis")


@pytest.fixture(scope="module")
def data(bag):
    ev = read_events(BagReader(bag))
    return ev, reconstruct(ev, Robot(), 1e-4)


@pytest.fixture(scope="module")
def figures(data):
    ev, table = data
    return {
        "path": path_figure(ev, table),
        "apexes": apexes_figure(table),
        "energy": energy_figure(table),
        "map": map_figure(table),
    }


FILES = {"path": "path_plot", "apexes": "apex_plot", "energy": "energy_plot", "map": "map_plot"}


def _pixels(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())


def test_the_pngs_are_the_figures(analysed, figures, data):
    outputs = analysed["summary"]["outputs"]
    assert analysed["summary"]["errors"] == []
    rows = len(passes(data[1]))
    assert rows >= 3  # forward, backward, in place, forward
    for name, fig in figures.items():
        png = imread(outputs[FILES[name]])
        w, h = fig.get_size_inches() * DPI
        assert png.shape == (round(h), round(w), 4), name
        drawn = _pixels(fig)
        assert drawn[..., :3].std() > 20, name  # not blank
        same = np.round(png * 255).astype(np.uint8) == drawn
        assert same.all(), f"{name}: {np.count_nonzero(~same.all(axis=2))} pixels differ"
    assert figures["path"].get_size_inches()[1] == pytest.approx(2.0 * rows + 4.2)


def _labels(ax) -> tuple[str, str]:
    return ax.get_xlabel(), ax.get_ylabel()


def _legend_texts(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_path_panels(figures, data):
    ev, table = data
    fig, rows = figures["path"], passes(table)
    axes = fig.axes
    assert len(axes) == len(rows) + 1
    assert all(ax.get_ylabel() == "z (m)" for ax in axes[:-1])
    assert axes[-2].get_xlabel() == "x (m)" and _labels(axes[-1]) == ("sim time t (s)", "x (m)")
    assert axes[0].get_title().startswith(f"Body path z(x) from /slip/state ({len(ev.state)} ")
    behaviours = list(dict.fromkeys(table.data["behavior"]))
    assert _legend_texts(axes[0]) == behaviours + [
        f"touchdown ({len(ev.touchdown)})",
        f"liftoff ({len(ev.liftoff)})",
        f"apex ({len(ev.apex)})",
        "behaviour switch",
    ]
    way = {1: "forward", -1: "backward", 0: "in place"}
    for ax, (a, b, d) in zip(axes, rows, strict=False):
        texts = [t.get_text() for t in ax.texts]
        assert f"strides {a}-{b} ({way[d]})" in texts
    switches = [f"{s['stride']}: {s['to']}" for s in table.switches]
    annotated = [t.get_text() for ax in axes[:-1] for t in ax.texts if ": " in t.get_text()]
    assert sorted(annotated) == sorted(switches)


def test_apex_panels(figures, data):
    table = data[1]
    ax_v, ax_y, ax_r = figures["apexes"].axes
    assert ax_v.get_ylabel() == "apex speed (m/s)" and ax_y.get_ylabel() == "apex height (m)"
    assert ax_r.get_ylabel() == "|residual| of the\nnext apex" and ax_r.get_yscale() == "log"
    assert ax_r.get_xlabel().startswith("stride (start apex")
    assert ax_v.get_title() == f"Apex states per stride ({len(table)} strides)"
    assert ax_v.get_legend().get_title().get_text() == "behaviour"
    assert _legend_texts(ax_v) == list(dict.fromkeys(table.data["behavior"]))
    assert len(_legend_texts(ax_r)) == 4


def test_energy_panels(figures, data):
    table = data[1]
    ax_e, ax_u, ax_d = figures["energy"].axes
    assert ax_e.get_ylabel().startswith("apex energy (J)")
    assert ax_u.get_ylabel().startswith("thrust u")
    assert ax_u.child_axes[0].get_ylabel() == "rest-length change (mm)"
    assert ax_d.get_ylabel() == "energy change\nof the stride (J)"
    thrust = np.count_nonzero(table.column("thrust").astype(float) != 0)
    assert thrust >= 1
    assert ax_e.get_title().startswith(f"Energy per stride ({len(table)} strides, {thrust} with")
    bars = ax_u.containers[0]
    assert len(bars) == len(table)
    assert sum(abs(bar.get_height()) > 0 for bar in bars) == thrust
    assert _legend_texts(ax_e) == list(dict.fromkeys(table.data["behavior"]))
    assert any(t.startswith("recorded: next apex") for t in _legend_texts(ax_d))


def test_map_panel(figures, data):
    table = data[1]
    (ax,) = figures["map"].axes
    assert ax.get_xlabel().startswith("start apex speed")
    assert ax.get_ylabel().startswith("touchdown angle")
    assert ax.get_title().startswith("Strides on the Fig. 7 map at $y_0$ = 0.3500 m")
    texts = _legend_texts(ax)
    for b in dict.fromkeys(table.data["behavior"]):
        assert f"stride: {b}" in texts
    assert "stride with thrust: not on this (conservative) map" in texts
    assert any(t.startswith("1st-order fixed points") for t in texts)


def _parts(ax, r) -> list:
    """The boxes of an axes, its axes' ticks and labels, its title, its secondary axes'."""
    out = [ax.get_window_extent(r), ax.title.get_window_extent(r)]
    for axes in [ax, *ax.child_axes]:
        out += [b for b in (axes.xaxis.get_tightbbox(r), axes.yaxis.get_tightbbox(r)) if b]
    return out


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 - 0.5 and b.x0 < a.x1 - 0.5 and a.y0 < b.y1 - 0.5 and b.y0 < a.y1 - 0.5


@pytest.mark.parametrize("name", list(FILES))
def test_layout_fits(figures, name):
    """Inside the figure: every axes with its ticks, labels, title and legend; the x axis
    of a row clear of the next row (its box, title and the texts annotated in it); each
    legend right of its axes and clear of every axes' box, ticks, labels and title."""
    fig = figures[name]
    r = fig.canvas.get_renderer()
    frame = fig.bbox
    legends = [(ax, ax.get_legend()) for ax in fig.axes if ax.get_legend() is not None]
    assert legends
    for ax in fig.axes:
        box = ax.get_tightbbox(r)
        assert box.x0 >= -0.5 and box.y0 >= -0.5, (name, ax.get_ylabel(), box)
        assert box.x1 <= frame.x1 + 0.5 and box.y1 <= frame.y1 + 0.5, (name, ax.get_ylabel(), box)
    rows = sorted(fig.axes, key=lambda ax: -ax.get_window_extent(r).y1)
    for upper, lower in zip(rows, rows[1:], strict=False):
        below = upper.xaxis.get_tightbbox(r)
        above = [lower.get_window_extent(r), lower.title.get_window_extent(r)]
        above += [t.get_window_extent(r) for t in lower.texts]
        assert not any(below is not None and _overlap(below, b) for b in above), name
    for ax, legend in legends:
        box = legend.get_window_extent(r)
        assert box.x0 >= ax.get_window_extent(r).x1 and box.x1 <= frame.x1 + 0.5, name
        for other in fig.axes:
            for part in _parts(other, r):
                assert not _overlap(box, part), (name, legend.get_texts()[0].get_text(), part)


def test_a_refused_map_is_reported(data, tmp_path):
    table = data[1]
    heights = table.column("height_m").astype(float).copy()
    heights[0] = -1.0  # a start apex below the ground: no map for it
    bad = dataclasses.replace(table, data=dict(table.data, height_m=heights))
    worker = PlotWorker()
    worker.draw([("map_plot", "plot_map", (bad, tmp_path / "map.png"), {})])
    ((key, value, refused),) = worker.results()
    assert (key, value) == ("map_plot", None) and refused
    assert not (tmp_path / "map.png").exists()
