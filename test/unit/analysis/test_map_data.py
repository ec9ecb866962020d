"""The strides' map computed apart from its drawing (slip_ros.analysis.map_data, where
`analyze` has the stance kernel): the figure drawn from it is the figure that computes its
map, pixel for pixel; the grid holds every stride; a start apex below the ground is
refused with a ValueError, before any drawing; computing it imports no matplotlib."""

import subprocess
import sys

import numpy as np
import pytest

from slip_ros.analysis.map_data import map_data
from slip_ros.analysis.map_plot import map_figure
from slip_ros.analysis.stride_table import StrideTable
from slip_ros.model.robot import Robot


def _table(heights=(0.35, 0.35, 0.36), speeds=(1.0, -1.2, 3.4)) -> StrideTable:
    """Three strides: at the map's height, backwards, and faster and higher (a hollow
    point beyond the default grid)."""
    n = len(speeds)
    return StrideTable(
        robot=Robot(),
        data={
            "stride": np.arange(n),
            "speed_mps": np.array(speeds),
            "height_m": np.array(heights),
            "touchdown_deg": np.array([6.1, np.nan, 64.0]),
            "command_deg": np.array([6.1, 8.0, 64.0]),
            "thrust": np.array([0.0, 0.0, 0.02]),
            "behavior": ["run", "reverse", "speed"],
        },
    )


def _pixels(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_the_figure_from_computed_data_is_the_one_that_computes_it():
    table = _table()
    data = map_data(table, grid=30, obstacle_height=0.12)
    here = _pixels(map_figure(table, grid=30, obstacle_height=0.12))
    given = _pixels(map_figure(table, grid=999, obstacle_height=0.5, data=data))
    assert here.shape == given.shape and np.array_equal(here, given)


def test_the_grid_holds_every_stride():
    data = map_data(_table(), grid=30)
    assert data.vmax == pytest.approx(1.1 * 3.4)  # beyond the 3 m/s of the default grid
    assert data.angles[0] == -20.0 and data.angles[-1] == pytest.approx(64.0 + 5)
    assert data.m.speeds.shape == (30,) and data.m.angles.shape == (30,)
    assert data.m.height == pytest.approx(0.35 / Robot().leg_length)
    assert set(data.lines) == set(data.m.lines)
    for name, points in data.lines.items():  # the drawn lines: a subset of the map's
        assert points.shape[0] <= data.m.lines[name].shape[0]


def test_a_start_apex_below_the_ground_is_refused():
    with pytest.raises(ValueError, match="height"):
        map_data(_table(heights=(-1.0, 0.35, 0.35)), grid=20)


def test_the_data_imports_no_matplotlib():
    code = "import sys, slip_ros.analysis.map_data; print('matplotlib' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["False"]
