"""Energy planning: (touchdown angle, thrust) per stride, checked on the scalar solve_ivp
stride map and against the closed-form energy change, the fewest-strides claim checked by
brute force, and the refusals with their reasons."""

import math

import numpy as np
import pytest

from slip_ros.model.batch import stride_batch
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride
from slip_ros.planning.energy import PlanError, plan_energy_stride, plan_transition
from slip_ros.planning.table import LookupTable
from slip_ros.resources import DEFAULT_TABLE, config_file

VS = PAPER_ROBOT.velocity_scale
L0 = PAPER_ROBOT.leg_length
R = PAPER_ROBOT.R
MGL = PAPER_ROBOT.mass * PAPER_ROBOT.gravity * L0
U_MAX = 0.05


@pytest.fixture(scope="module")
def table():
    return LookupTable.load(config_file(DEFAULT_TABLE))


def energy(speed, height):
    """Apex energy per unit m*g*l0 from SI speed and height."""
    return height / L0 + 0.5 * (speed / VS) ** 2


def scalar(speed, height, angle, thrust):
    """The scalar solve_ivp stride in SI: (next speed, next height, l_min in l0)."""
    s = stride(speed / VS, height / L0, angle, R, thrust=thrust)
    assert s.ok, s.outcome
    return s.apex_speed * VS, s.apex_height * L0, s.switch_length


def closed_form(thrust, l_min):
    """Energy a rest-length change 1 -> 1 + u at maximum compression adds (m*g*l0): the spring
    energy jumps from R/2 (1 - l)^2 to R/2 (1 + u - l)^2, all of it lost when 1 + u <= l."""
    return 0.5 * R * (max(0.0, 1.0 + thrust - l_min) ** 2 - (1.0 - l_min) ** 2)


def replay(plans, speed, height):
    """Run the plan stride by stride on the scalar map, from the apex each stride reaches.

    Checks per stride: |u| <= U_MAX, the energy matches the closed form, the plan's
    prediction matches the scalar map.  Returns the final apex."""
    for p in plans:
        assert abs(p.thrust) <= U_MAX
        v1, y1, l_min = scalar(speed, height, p.angle, p.thrust)
        if p.thrust != 0.0:
            assert energy(v1, y1) - energy(speed, height) == pytest.approx(
                closed_form(p.thrust, l_min), abs=1e-9
            )
        assert v1 == pytest.approx(p.next_speed, abs=1e-6) and y1 == pytest.approx(
            p.next_height, abs=1e-6
        )
        assert p.energy_change == pytest.approx(
            (energy(v1, y1) - energy(speed, height)) * MGL, abs=1e-6
        )
        assert p.friction_ok and p.ground_ok
        speed, height = v1, y1
    return speed, height


@pytest.mark.parametrize(
    "speed,height,target_speed,target_height",
    [
        (1.0, 0.35, 1.3, 0.35),  # speed up at the same height (pump)
        (1.0, 0.35, 0.8, 0.33),  # slow down and sink (dump)
        (1.0, 0.35, 1.0, 0.40),  # climb at the same speed
        (1.0, 0.35, -0.8, 0.36),  # reverse to another speed and height
        (-0.6, 0.33, -0.6, 0.30),  # backwards, lower
        (1.0, 0.35, 0.0, 0.42),  # jump higher than the energy allows: speed 0 at the top
        (1.0, 0.35, 1.0, 0.35),  # the run fixed point: no thrust needed
    ],
)
def test_one_stride_lands_on_the_target_on_the_scalar_map(
    table, speed, height, target_speed, target_height
):
    p = plan_energy_stride(table, speed, height, target_speed, target_height, U_MAX)
    assert p.strides == 1 and p.final
    v1, y1 = replay([p], speed, height)
    assert abs(v1 - target_speed) <= 1e-3 and abs(y1 - target_height) <= 1e-3
    assert p.speed_error <= 1e-3 and p.height_error <= 1e-3
    # the energy the target needs is what the stride adds
    assert p.energy_change == pytest.approx(
        (energy(target_speed, target_height) - energy(speed, height)) * MGL, abs=2e-3
    )


def _no_one_stride_hit(speed, height, target_speed, target_height, u_max=U_MAX):
    """Brute force, independent of the planner: along a fine angle scan inside the friction cone,
    the thrust that gives the target energy (closed form, l_min of the conservative stride) and the
    next speed with it; True when no admissible, feasible angle crosses the target speed."""
    v, y = speed / VS, height / L0
    vt, yt = target_speed / VS, target_height / L0
    angles = np.radians(np.arange(-34.9, 34.91, 0.1))  # |tan| <= 0.7 = CoF
    b0 = stride_batch(v, y, angles, R)
    l_min = 1.0 - b0.max_compression
    rad = (1.0 - l_min) ** 2 + 2.0 * (yt + 0.5 * vt * vt - y - 0.5 * v * v) / R
    with np.errstate(invalid="ignore"):
        u = l_min - 1.0 + np.sqrt(rad)
        ok = b0.ok & (rad >= 0) & (np.abs(u) <= u_max)
    if not ok.any():
        return True
    b = stride_batch(v, y, angles[ok], R, thrust=u[ok])
    f = np.where(
        b.ok & (b.friction_ratio <= PAPER_ROBOT.cof) & (b.apex_height > np.cos(b.liftoff_angle)),
        b.apex_speed - vt,
        np.nan,
    )
    run = np.flatnonzero(ok)
    adjacent = np.diff(run) == 1
    with np.errstate(invalid="ignore"):
        cross = adjacent & np.isfinite(f[:-1]) & np.isfinite(f[1:]) & (f[:-1] * f[1:] <= 0)
    return not cross.any()


@pytest.mark.parametrize(
    "name,target_speed,target_height",
    [
        ("speed up 1.0 -> 2.0 m/s", 2.0, 0.35),
        ("climb to 0.50 m", 1.0, 0.50),
        ("reverse 1.0 -> -1.5 m/s", -1.5, 0.35),
    ],
)
def test_transitions_hit_their_targets_in_the_fewest_strides(
    table, name, target_speed, target_height
):
    speed, height = 1.0, 0.35
    plans = plan_transition(table, speed, height, target_speed, target_height, U_MAX)
    n = len(plans)
    assert (
        all(p.strides == n for p in plans)
        and plans[-1].final
        and not any(p.final for p in plans[:-1])
    )
    v1, y1 = replay(plans, speed, height)
    assert abs(v1 - target_speed) <= 1e-3 and abs(y1 - target_height) <= 1e-3, name
    # fewest: the planner refuses n - 1 strides, and (n = 2) a brute-force scan finds no single
    # stride
    assert n >= 2
    with pytest.raises(PlanError):
        plan_transition(table, speed, height, target_speed, target_height, U_MAX, max_strides=n - 1)
    if n == 2:
        assert _no_one_stride_hit(speed, height, target_speed, target_height)


def test_brute_force_agrees_with_a_plannable_stride(table):
    """The brute-force check finds the stride the planner finds (so its 'no hit' means
    something)."""
    assert not _no_one_stride_hit(1.0, 0.35, 1.3, 0.35)
    p = plan_energy_stride(table, 1.0, 0.35, 1.3, 0.35, U_MAX)
    assert p.strides == 1


def test_a_long_speed_up_takes_strides_at_the_actuator_limit(table):
    plans = plan_transition(table, 1.0, 0.35, 3.5, 0.35, U_MAX)
    assert len(plans) >= 3
    assert all(abs(p.thrust) == U_MAX for p in plans[:-1])
    v1, y1 = replay(plans, 1.0, 0.35)
    assert abs(v1 - 3.5) <= 1e-3 and abs(y1 - 0.35) <= 1e-3
    # energy lower bound: no stride adds more than the closed form at the deepest compression
    # in the table's angle range inside the cone along the way
    gained = sum(p.energy_change for p in plans)
    assert gained == pytest.approx((energy(3.5, 0.35) - energy(1.0, 0.35)) * MGL, abs=2e-3)


def test_refusals_name_their_reason(table):
    # beyond the actuator within the strides allowed
    with pytest.raises(PlanError, match="within 2 strides") as e:
        plan_transition(table, 1.0, 0.35, 3.5, 0.35, U_MAX, max_strides=2)
    assert e.value.reason == "actuator_limit"
    with pytest.raises(PlanError, match="u_max 0.05") as e:
        plan_energy_stride(table, 1.0, 0.35, 2.0, 0.35, U_MAX)
    assert e.value.reason == "actuator_limit"
    with pytest.raises(PlanError) as e:
        plan_transition(table, 1.0, 0.35, 1.2, 0.35, 0.0)
    assert e.value.reason == "actuator_limit"
    # friction: reversing to -1.5 m/s in one stride needs about 33 deg, CoF 0.72 > 0.7
    with pytest.raises(PlanError, match="CoF") as e:
        plan_energy_stride(table, 1.0, 0.35, -1.5, 0.35, U_MAX)
    assert e.value.reason == "friction_cone"
    # outside the table: the apex and the target
    for args in ((6.0, 0.35, 1.0, 0.35), (1.0, 0.35, 1.0, 0.70)):
        with pytest.raises(PlanError, match="outside the table") as e:
            plan_transition(table, *args, U_MAX)
        assert e.value.reason == "outside_table"
    for bad in (
        (math.nan, 0.35, 1.0, 0.35, U_MAX),
        (1.0, 0.35, 1.0, 0.35, 0.9),
        (1.0, 0.35, 1.0, -0.1, U_MAX),
    ):
        with pytest.raises(PlanError) as e:
            plan_energy_stride(table, *bad)
        assert e.value.reason == "invalid_request"


def test_thrust_never_exceeds_u_max(table):
    for u_max in (0.02, 0.035):
        plans = plan_transition(table, 1.0, 0.35, 1.8, 0.35, u_max)
        assert all(abs(p.thrust) <= u_max for p in plans) and len(plans) >= 2
        with pytest.raises(PlanError):
            plan_transition(table, 1.0, 0.35, 1.8, 0.35, u_max, max_strides=len(plans) - 1)


# --- the table's l_min grid (format version 2) -------------------------------------------


def test_table_min_length_is_the_leg_length_at_maximum_compression(table):
    """At grid points, min_length equals the scalar map's switch length under a thrust (l_min does
    not depend on u) and 1 - max compression of the conservative stride."""
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(12):
        i, k, j = (
            rng.integers(table.speeds.size),
            rng.integers(table.heights.size),
            rng.integers(table.angles.size),
        )
        l_min = table.maps["min_length"][i, k, j]
        if not np.isfinite(l_min):
            continue
        v, y, g = table.speeds[i], table.heights[k], table.angles[j]
        for u in (0.03, -0.02):
            s = stride(v, y, g, R, thrust=u)
            if math.isfinite(s.switch_length):
                assert s.switch_length == pytest.approx(l_min, abs=1e-6)  # stored as float32
        assert 1.0 - stride(v, y, g, R).max_compression == pytest.approx(l_min, abs=1e-6)
        for a, u in enumerate(table.thrusts):  # the thrust axis: next speed with that thrust
            s = stride(v, y, g, R, thrust=u)
            stored = table.maps["thrust_next_speed"][i, k, j, a]
            assert (s.apex_speed == pytest.approx(stored, abs=1e-5)) if s.ok else np.isnan(stored)
        checked += 1
    assert checked >= 4


def test_version_1_tables_are_refused_with_the_reason(table, tmp_path):
    import json

    path = table.save(tmp_path / "t.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["metadata"]))
    meta["version"] = 1
    arrays["metadata"] = np.array(json.dumps(meta))
    del arrays["min_length"]
    old = tmp_path / "v1.npz"
    with open(old, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    with pytest.raises(
        ValueError, match="version 1 not supported: it lacks the leg length at maximum compression"
    ):
        LookupTable.load(old)
    # a version-2 file without min_length, or with a value outside (0, 1], is refused too
    meta["version"] = 2
    arrays["metadata"] = np.array(json.dumps(meta))
    with open(old, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    with pytest.raises(ValueError, match="missing field 'min_length'"):
        LookupTable.load(old)
    lm = table.maps["min_length"].astype(np.float32).copy()
    lm[np.unravel_index(np.flatnonzero(np.isfinite(lm))[0], lm.shape)] = 1.5
    arrays["min_length"] = lm
    with open(old, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    with pytest.raises(ValueError, match=r"'min_length' must lie in \(0, 1\]"):
        LookupTable.load(old)
    arrays["min_length"] = table.maps["min_length"].astype(np.float32)
    arrays["thrust_next_speed"] = arrays["thrust_next_speed"][..., :1]
    with open(old, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    with pytest.raises(ValueError, match="'thrust_next_speed' has shape"):
        LookupTable.load(old)
