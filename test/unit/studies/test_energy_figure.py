"""`slip-ros figures --only energy`: the strides the energy planner needs from (1.0 m/s, 0.35 m)
to each target apex, checked without the planner: every plan is re-run stride by stride
on the scalar stride map, the stride counts against a closed-form energy bound, the
targets on the start's energy curve against energy conservation."""

import csv
import math

import numpy as np
import pytest
from matplotlib.image import imread

from slip_ros.cli.figures import MAX_ENERGY_GRID, main
from slip_ros.model.robot import PAPER_ROBOT as ROBOT
from slip_ros.model.stride import stride
from slip_ros.planning.energy import HEIGHT_TOL, SPEED_TOL
from slip_ros.planning.table import LookupTable
from slip_ros.resources import DEFAULT_TABLE, config_file
from slip_ros.studies.figures import FIGURES, parse_only
from slip_ros.studies.figures.energy import (
    ENERGY_CSV_COLUMNS,
    ENERGY_HEIGHTS,
    ENERGY_SPEEDS,
    energy_examples,
    plan_targets,
)

START = (1.0, 0.35)  # m/s, m
GRID = 5


def read_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def floats(text):
    return [float(x) for x in text.split(";")] if text else []


def energy(speed, height):
    """Apex energy, non-dimensional (m g l0): y/l0 + (v/sqrt(g l0))^2 / 2."""
    return height / ROBOT.leg_length + 0.5 * (speed / ROBOT.velocity_scale) ** 2


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("energy")
    assert (
        main(["--out", str(d), "--only", "energy", "--energy-grid", str(GRID), "--no-progress"])
        == 0
    )
    return d


@pytest.fixture(scope="module")
def rows(out):
    return read_rows(out / "energy.csv")


def test_files_and_grid(out, rows):
    assert "energy" in FIGURES and parse_only("energy") == ["energy"]
    assert sorted(p.name for p in out.iterdir()) == ["energy.csv", "energy.png"]
    img = imread(out / "energy.png")
    assert img.ndim == 3 and img.shape[0] > 800 and img.shape[1] > 1500
    assert img[..., :3].std() > 0.05
    assert tuple(rows[0].keys()) == ENERGY_CSV_COLUMNS
    grid = [r for r in rows if r["kind"] == "grid"]
    assert len(grid) == GRID * GRID
    speeds = sorted({float(r["target_speed_mps"]) for r in grid})
    heights = sorted({float(r["target_height_m"]) for r in grid})
    np.testing.assert_allclose(speeds, np.linspace(*ENERGY_SPEEDS, GRID), atol=1e-12)
    np.testing.assert_allclose(heights, np.linspace(*ENERGY_HEIGHTS, GRID), atol=1e-12)
    examples = [
        (float(r["target_speed_mps"]), float(r["target_height_m"]))
        for r in rows
        if r["kind"] == "example"
    ]
    assert examples == [(v, y) for _, v, y in energy_examples(START[1])]
    for r in rows:  # energy change column: m g dy + m d(v^2)/2
        v, y = float(r["target_speed_mps"]), float(r["target_height_m"])
        expect = ROBOT.mass * ROBOT.gravity * (y - START[1]) + 0.5 * ROBOT.mass * (
            v * v - START[0] ** 2
        )
        assert float(r["energy_change_J"]) == pytest.approx(expect, abs=2e-6)
        assert (r["strides"] == "") == (r["reason"] != "")


def test_every_plan_lands_on_its_target_on_the_scalar_map(rows):
    """Each plan's (touchdown angle, thrust) per stride, re-run from the start apex on the
    scalar stride map, succeeds within the friction cone and ends within 1e-3 m/s and 1 mm
    of the target; the stride count is the number of strides listed."""
    reached = [r for r in rows if r["strides"]]
    assert len(reached) >= GRID * GRID  # with the paper's robot no grid target is refused
    for r in reached:
        thrusts, angles = floats(r["thrusts"]), floats(r["touchdown_angles_deg"])
        assert len(thrusts) == len(angles) == int(r["strides"])
        v, y = START[0] / ROBOT.velocity_scale, START[1] / ROBOT.leg_length
        for u, g in zip(thrusts, angles, strict=True):
            assert abs(u) <= ROBOT.max_thrust + 1e-12
            s = stride(v, y, math.radians(g), ROBOT.R, thrust=u)
            assert s.ok, (r, s.outcome)
            assert s.friction_ratio <= ROBOT.cof + 1e-9
            assert s.apex_height - math.cos(s.liftoff_angle) > 0  # room for the next touchdown
            v, y = s.apex_speed, s.apex_height
        assert abs(v * ROBOT.velocity_scale - float(r["target_speed_mps"])) <= SPEED_TOL, r
        assert abs(y * ROBOT.leg_length - float(r["target_height_m"])) <= HEIGHT_TOL, r


def test_stride_counts_respect_the_energy_bound(rows):
    """One stride changes the energy by R/2 [(1 + u - l_min)^2 - (1 - l_min)^2] (rest length
    1 -> 1 + u at maximum compression l_min).  The spring there holds at most all of the
    energy, R/2 (1 - l_min)^2 <= E, so with |u| <= u_max and a = u_max sqrt(R/2) one stride
    gives E' <= (sqrt E + a)^2 and E' >= (sqrt E - a)^2 (sqrt E >= a): sqrt E moves by at most
    a per stride, and a target needs at least |sqrt E* - sqrt E0| / a strides."""
    a = ROBOT.max_thrust * math.sqrt(ROBOT.R / 2.0)
    e0 = math.sqrt(energy(*START))
    assert e0 > a
    needs_more = 0
    for r in rows:
        if not r["strides"]:
            continue
        gap = (
            abs(math.sqrt(energy(float(r["target_speed_mps"]), float(r["target_height_m"]))) - e0)
            / a
        )
        assert int(r["strides"]) >= math.ceil(gap - 1e-9), r
        needs_more += gap > 1.0
    assert needs_more >= 3  # the bound forbids one stride for several targets: not vacuous
    far = next(
        r
        for r in rows
        if r["kind"] == "grid"
        and float(r["target_speed_mps"]) == ENERGY_SPEEDS[1]
        and float(r["target_height_m"]) == ENERGY_HEIGHTS[1]
    )
    assert int(far["strides"]) >= 4  # (4 m/s, 0.55 m): gap 3.15 a


def test_targets_on_the_energy_curve_need_no_thrust(rows):
    """Targets with the start's energy y + v^2/2g: a one-stride plan there is a conservative
    stride (u = 0), and all of them are reached."""
    curve = [r for r in rows if r["kind"] == "curve"]
    e_height = START[1] + START[0] ** 2 / (2 * ROBOT.gravity)
    assert len(curve) >= 3
    assert any(float(r["target_speed_mps"]) == 0.0 for r in curve)  # the top: a vertical hop
    assert any(float(r["target_speed_mps"]) < 0 for r in curve)  # reversals
    for r in curve:
        v, y = float(r["target_speed_mps"]), float(r["target_height_m"])
        assert y + v * v / (2 * ROBOT.gravity) == pytest.approx(e_height, abs=1e-12)
        assert abs(float(r["energy_change_J"])) < 1e-6
        assert r["strides"], r
        if r["strides"] == "1":
            assert abs(floats(r["thrusts"])[0]) < 1e-9, r
    assert sum(r["strides"] == "1" for r in curve) >= 3


def test_without_thrust_every_energy_change_is_refused(tmp_path):
    """u_max = 0: a stride conserves the energy exactly, so no target off the start's energy
    curve can be reached: the grid cells are refused (actuator_limit) and drawn so."""
    d = tmp_path / "zero"
    assert (
        main(
            [
                "--out",
                str(d),
                "--only",
                "energy",
                "--energy-grid",
                "3",
                "--max-thrust",
                "0",
                "--no-progress",
            ]
        )
        == 0
    )
    rows = read_rows(d / "energy.csv")
    grid = [r for r in rows if r["kind"] == "grid"]
    assert len(grid) == 9
    for r in grid:
        assert abs(float(r["energy_change_J"])) > 0.1
        assert r["strides"] == "" and r["reason"] == "actuator_limit", r
    assert imread(d / "energy.png")[..., :3].std() > 0.05


def test_worker_processes_give_the_same_plans():
    table = LookupTable.load(config_file(DEFAULT_TABLE))
    targets = [(2.0, 0.35), (0.0, 0.5), (-1.5, 0.35), (0.5, 0.30), (1.0, 0.45)]
    calls = []
    serial = plan_targets(table, START, targets, 0.05, jobs=1)
    forked = plan_targets(
        table, START, targets, 0.05, jobs=2, pool_min=0, progress=lambda *a: calls.append(a)
    )
    assert calls[-1] == ("energy", len(targets), len(targets))

    def key(answer):
        plans, reason, _ = answer
        return [(p.angle, p.thrust, p.next_speed, p.next_height) for p in plans], reason

    assert [key(a) for a in forked] == [key(a) for a in serial]
    assert all(a[0] for a in serial)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--energy-grid", "2"], ["--energy-grid 2", f"3 to {MAX_ENERGY_GRID}"]),
        (["--energy-grid", str(MAX_ENERGY_GRID + 1)], [f"--energy-grid {MAX_ENERGY_GRID + 1}"]),
        (["--energy-grid", "x"], ["--energy-grid", "'x'"]),
        (["--jobs", "0"], ["--jobs 0"]),
        (["--table", "/nonexistent/t.npz"], ["--table /nonexistent/t.npz", "no such file"]),
        (["--height", "0.6"], ["0.6 m", "outside the lookup table"]),
    ],
)
def test_bad_options_give_one_line_errors(tmp_path, capsys, args, words):
    try:
        rc = main(["--out", str(tmp_path / "o"), "--only", "energy", *args])
    except SystemExit as exc:  # argparse's own errors (not an integer)
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "o").exists()


def test_a_table_for_another_robot_is_refused(tmp_path, capsys):
    table = LookupTable.load(config_file(DEFAULT_TABLE))
    table.meta["robot"] = {
        **table.meta["robot"],
        "mass": 8.0,
        "stiffness": 24000.0,
    }  # same R, other robot
    path = table.save(tmp_path / "other.npz")
    assert main(["--out", str(tmp_path / "o"), "--only", "energy", "--table", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        len(err.splitlines()) == 1 and "is for m=8 kg" in err and "slip-ros table build" in err
    ), err
    assert not (tmp_path / "o").exists()
