"""`slip-ros figures`: every file written and readable; the plotted paths are the strides."""

import csv
import math

import numpy as np
import pytest
from matplotlib.image import imread

from slip_ros.cli.figures import main
from slip_ros.model.analytic import TABLE_II_PAPER, TABLE_II_ROWS
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.simulate import simulate
from slip_ros.model.stride import stride
from slip_ros.planning.policies import mirror_policy
from slip_ros.studies.figures import FIGURES, parse_only
from slip_ros.studies.figures.behavior_plot import trace_lines
from slip_ros.studies.figures.responses import response_path, stride_path

PNGS = [f"{name}.png" for name in FIGURES if name.startswith("fig")]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("figures")
    assert main(["--out", str(d), "--grid", "30", "--energy-grid", "3", "--no-progress"]) == 0
    return d


@pytest.mark.slow
def test_every_png_written_and_readable(out):
    assert len(PNGS) == 9
    assert (out / "energy.png").is_file() and (
        out / "energy.csv"
    ).is_file()  # test_energy_figure.py
    for name in PNGS:
        path = out / name
        assert path.is_file() and path.stat().st_size > 20000, name
        img = imread(path)
        assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 600, (name, img.shape)
        assert img[..., :3].std() > 0.05, f"{name} looks blank"


def test_table_ii_files(out):
    with open(out / "table2.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(TABLE_II_PAPER) * len(TABLE_II_ROWS)
    for column, values in TABLE_II_PAPER.items():
        mine = [r for r in rows if r["column"] == column]
        assert [float(r["paper"]) for r in mine] == values
        assert [(r["apex"], r["variable"], r["unit"]) for r in mine] == list(TABLE_II_ROWS)
        numeric = [float(r["numeric"]) for r in mine]
        # the numerical map brings the mirror-rule run back to its start (Apex3 = Apex1)
        np.testing.assert_allclose(numeric[14:19], numeric[0:5], rtol=1e-6, atol=1e-9)
        for key in ("analytic", "analytic_energy"):
            assert all(math.isfinite(float(r[key])) for r in mine)
    md = (out / "table2.md").read_text()
    assert "| Apex1 | xdot (m/s) | 1.000 |" in md and "## Point 2" in md


def test_only_subset_and_bad_options(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "a"), "--only", "3,table2"]) == 0
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [
        "fig3.png",
        "table2.csv",
        "table2.md",
    ]
    assert main(["--out", str(tmp_path / "b"), "--only", "fig11"]) == 2
    assert "unknown figure 'fig11'" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "c"), "--grid", "3"]) == 2
    assert main(["--out", str(tmp_path / "d"), "--height", "0.2"]) == 2  # below the leg length
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()
    assert parse_only("2, fig7,TABLE2") == ["fig2", "fig7", "table2"]


def test_stride_path_passes_through_the_stride_events():
    v0, y0 = 1.0 / PAPER_ROBOT.velocity_scale, 0.35 / PAPER_ROBOT.leg_length
    s = stride(v0, y0, math.radians(12.0), PAPER_ROBOT.R)
    t, x, y = stride_path(s)
    assert (x[0], y[0]) == (0.0, y0)
    k = np.argmin(np.abs(t - s.t_touchdown))
    assert (x[k], y[k]) == pytest.approx(s.touchdown[:2], abs=1e-12)
    assert (x[-1], y[-1]) == pytest.approx((s.apex_x, s.apex_height), abs=1e-12)
    assert np.all(np.diff(t) >= 0)
    step = np.hypot(np.diff(x), np.diff(y))
    assert step.max() < 0.02  # continuous: no jump between phases
    # in stance the leg is compressed (body within l0 of the foot)
    stance = (t > s.t_touchdown) & (t < s.t_touchdown + s.stance_time)
    assert np.all(np.hypot(x[stance] - s.foot_x, y[stance]) < 1.0)


def test_response_path_joins_strides_and_returns_for_the_area_1_point():
    strides = simulate(
        1.0 / PAPER_ROBOT.velocity_scale,
        0.35 / PAPER_ROBOT.leg_length,
        math.radians(32.0),
        PAPER_ROBOT.R,
        mirror_policy(math.radians(32.0)),
        2,
        PAPER_ROBOT.cof,
    )
    p = response_path(strides, PAPER_ROBOT)
    assert p["apex_speed"] == pytest.approx([1.0, p["apex_speed"][1], 1.0], abs=1e-8)
    assert p["apex_speed"][1] < -1.0  # Area 1: backwards, faster
    assert p["apex_height"][[0, 2]] == pytest.approx([0.35, 0.35], abs=1e-8)
    seg1, seg2 = p["segments"]
    assert seg1[-1] == pytest.approx(
        seg2[0], abs=1e-12
    )  # the second stride starts where the first ended
    assert len(p["feet"]) == 2 and p["feet"][1] < p["feet"][0]


def test_trace_lines_links_rows_and_splits_branches():
    v = np.repeat(np.arange(5.0), 2)
    g = np.array([0.0, 10.0, 0.1, 10.2, 0.2, 10.1, 0.3, 9.9, 0.4, 10.0])
    tracks = trace_lines(np.column_stack((v, g)), max_jump=1.0)
    assert len(tracks) == 2
    assert [len(t) for t in tracks] == [5, 5]
    assert np.allclose(tracks[0][:, 1], [0.0, 0.1, 0.2, 0.3, 0.4])
    assert len(trace_lines(np.column_stack((v, g)), max_jump=0.05)) == 10
