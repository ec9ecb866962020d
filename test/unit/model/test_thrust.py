"""Leg thrust: the rest length changes from l0 to l0*(1+u) at maximum compression.

Checked against an independent integration written here (polar coordinates about the
foot, scipy's solve_ivp at rtol 1e-12, the rest-length switch at the located minimum of
the leg length, liftoff at the new rest length), against the closed-form energy change
dE = k/2 [(l0(1+u) - l_min)^2 - (l0 - l_min)^2], and the batch map against the scalar
one on strides of every outcome.  Non-dimensional units unless SI is said (lengths l0,
time sqrt(l0/g), velocities sqrt(g*l0), energies m*g*l0); angles in rad from the
vertical, positive = foot ahead.
"""

from __future__ import annotations

import io
import json
import math
import sys
from contextlib import redirect_stdout

import numpy as np
import pytest
import scipy.optimize
from support.batch import THRUST_FIELDS, assert_batch_is_scalar
from support.polar import reference_stride

from slip_ros.cli import simulate as simulate_command
from slip_ros.model.batch import stride_batch
from slip_ros.model.dynamics import stance_energy
from slip_ros.model.hopper import STANCE, Hopper, fixed_point_angle
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import MAX_THRUST, PAPER_ROBOT, Robot
from slip_ros.model.simulate import simulate, simulate_si
from slip_ros.model.stride import stride
from slip_ros.planning.policies import mirror_policy

R_PAPER = PAPER_ROBOT.R
V_SCALE, L0 = PAPER_ROBOT.velocity_scale, PAPER_ROBOT.leg_length
TOL = 1e-9
THRUSTS = (-0.05, -0.02, 0.02, 0.05)

#: (speed, height, touchdown angle, R): running at the fixed point, fast, steep, slow,
#: backwards, a stiff and a soft leg.
APEXES = [
    (1.0 / V_SCALE, 0.35 / L0, math.radians(6.123), R_PAPER),
    (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER),
    (1.0 / V_SCALE, 0.35 / L0, math.radians(12.0), R_PAPER),
    (0.3, 1.2727, 0.35, R_PAPER),
    (-0.8, 1.4, -0.15, 40.0),
    (1.2, 1.6, 0.25, 140.0),
    (0.4, 1.5, 0.05, 15.0),
]
#: A shallow stride on a stiff leg: compressed less than 5 %, so with u = -0.05 the leg
#: is already longer than its new rest length at maximum compression and leaves at once.
SHALLOW = (0.6, 1.01, 0.12, 400.0)


# --- independent reference: support.polar ----------------------------------------------


def closed_form_energy_change(R, u, l_min):
    """k/2 [(l0(1+u) - l_min)^2 - (l0 - l_min)^2], non-dimensional (units m*g*l0)."""
    return 0.5 * R * ((1.0 + u - l_min) ** 2 - (1.0 - l_min) ** 2)


def _energy(speed, height):
    return height + 0.5 * speed * speed


_COMPARED = (
    "t_touchdown",
    "switch_time",
    "switch_length",
    "stance_time",
    "liftoff_angle",
    "apex_speed",
    "apex_height",
    "apex_x",
)


@pytest.mark.parametrize("u", THRUSTS)
@pytest.mark.parametrize("args", APEXES)
def test_stride_with_thrust_matches_an_independent_integration(args, u):
    ref = reference_stride(*args, u)
    assert not ref["immediate"]
    s = stride(*args, thrust=u)
    b = stride_batch(*args, thrust=u)
    assert s.outcome is Outcome.OK and int(b.outcome) == Outcome.OK
    for key in _COMPARED:
        assert getattr(s, key) == pytest.approx(ref[key], abs=TOL, rel=0), key
        assert float(getattr(b, key)) == pytest.approx(ref[key], abs=TOL, rel=0), key
    assert s.t_rise == pytest.approx(ref["lo_vy"], abs=TOL)
    # the energy change: closed form at the reference's l_min = the integrated apex energies
    de = closed_form_energy_change(args[3], u, ref["switch_length"])
    gained = _energy(s.apex_speed, s.apex_height) - _energy(args[0], args[1])
    assert gained == pytest.approx(de, abs=1e-11)
    assert s.energy_change == pytest.approx(de, abs=1e-11)
    assert float(b.energy_change) == pytest.approx(de, abs=1e-10)
    assert float(_energy(b.apex_speed, b.apex_height) - _energy(args[0], args[1])) == pytest.approx(
        de, abs=1e-10
    )
    assert (de > 0) == (u > 0)
    # liftoff at the new rest length
    lx, ly = s.liftoff[0] - s.foot_x, s.liftoff[1]
    assert math.hypot(lx, ly) == pytest.approx(1.0 + u, abs=1e-12)


def test_leg_longer_than_its_new_rest_length_leaves_at_maximum_compression():
    u = -0.05
    ref = reference_stride(*SHALLOW, u)
    assert ref["immediate"] and ref["switch_length"] > 1.0 + u
    s, b = stride(*SHALLOW, thrust=u), stride_batch(*SHALLOW, thrust=u)
    assert s.ok and bool(b.ok)
    for key in _COMPARED:
        assert getattr(s, key) == pytest.approx(ref[key], abs=TOL, rel=0), key
        assert float(getattr(b, key)) == pytest.approx(ref[key], abs=TOL, rel=0), key
    assert s.stance_time == s.switch_time
    # the spring's stored energy is lost: dE = -k/2 (l0 - l_min)^2
    lost = -0.5 * SHALLOW[3] * (1.0 - ref["switch_length"]) ** 2
    assert _energy(s.apex_speed, s.apex_height) - _energy(*SHALLOW[:2]) == pytest.approx(
        lost, abs=1e-11
    )
    assert s.energy_change == pytest.approx(lost, abs=1e-11)
    assert float(b.energy_change) == pytest.approx(lost, abs=1e-10)


def test_dense_stance_energy_is_constant_before_and_after_the_switch():
    for args in APEXES[:4]:
        for u in THRUSTS:
            s = stride(*args, thrust=u)
            e0 = _energy(*args[:2])
            t = np.linspace(0.0, s.stance_time, 801)
            rest = np.where(t > s.switch_time, 1.0 + u, 1.0)
            e = stance_energy(np.asarray(s.stance_solution(t)), args[3], rest)
            # (the dense interpolant between solver steps is good to a few 1e-11)
            np.testing.assert_allclose(e[t <= s.switch_time], e0, rtol=0, atol=1e-10)
            np.testing.assert_allclose(
                e[t > s.switch_time], e0 + s.energy_change, rtol=0, atol=1e-10
            )
            np.testing.assert_array_equal(s.rest_length(t), rest)


# --- zero thrust is the conservative stride ---------------------------------------------


def _random(n, seed, thrust_range=0.05):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-2.5, 2.5, n),
        rng.uniform(0.85, 2.5, n),
        rng.uniform(-1.0, 1.0, n),
        rng.uniform(4.0, 150.0, n),
        rng.choice([math.inf, 0.3, 0.8], n),
        rng.uniform(-thrust_range, thrust_range, n),
    )


def test_zero_thrust_is_the_stride_without_thrust_bit_for_bit():
    v, h, g, R, mu, u = _random(400, seed=5)
    u[::2] = 0.0
    plain = stride_batch(v, h, g, R, mu)
    mixed = stride_batch(v, h, g, R, mu, u)
    zero = u == 0.0
    for name in plain.__dataclass_fields__:
        a, b = getattr(plain, name)[zero], getattr(mixed, name)[zero]
        assert np.array_equal(a, b, equal_nan=True), name
    lifted = np.isfinite(plain.stance_time)
    assert np.all(plain.energy_change[lifted] == 0.0) and np.all(np.isnan(plain.switch_time))
    for i in np.flatnonzero(zero)[:20]:
        a, b = stride(v[i], h[i], g[i], R[i], mu[i]), stride(v[i], h[i], g[i], R[i], mu[i], 0.0)
        for key in (
            "apex_speed",
            "apex_height",
            "apex_x",
            "stance_time",
            "friction_ratio",
            "max_compression",
        ):
            assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
        assert a.outcome is b.outcome


# --- batch vs scalar -------------------------------------------------------------------


@pytest.mark.parametrize("seed,thrust_range", [(11, 0.05), (12, 0.3)])
def test_batch_matches_scalar_with_thrust_on_every_outcome(seed, thrust_range):
    v, h, g, R, mu, u = _random(300, seed, thrust_range)
    designed = np.array(
        [
            (1.0, 0.9, 0.1, R_PAPER, math.inf, 0.05),  # stumble
            (3.0, 1.0, -0.5, R_PAPER, math.inf, 0.05),  # unloaded touchdown
            (0.3, 2.0, 0.3, 5.0, math.inf, 0.05),  # fall
            (0.6, 1.27, 0.3, R_PAPER, 0.2, -0.05),  # slip at touchdown
            (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER, 0.15, 0.05),  # slip in stance
            SHALLOW + (math.inf, -0.05),
        ]
    ).T  # leaves at once
    v, h, g, R, mu, u = (
        np.concatenate((x, d)) for x, d in zip((v, h, g, R, mu, u), designed, strict=True)
    )
    b = stride_batch(v, h, g, R, mu, u)
    scalars = [stride(*a) for a in zip(v, h, g, R, mu, u, strict=True)]
    assert {s.outcome for s in scalars} >= set(Outcome) - {Outcome.NO_LIFTOFF}
    assert_batch_is_scalar(b, scalars, THRUST_FIELDS, TOL)
    # where a stride lifted off, its apex energy moved by exactly the closed form
    ok = b.ok
    np.testing.assert_allclose(
        _energy(b.apex_speed[ok], b.apex_height[ok]) - _energy(v[ok], h[ok]),
        closed_form_energy_change(R[ok], u[ok], b.switch_length[ok])
        * (b.switch_length[ok] < 1.0 + u[ok])
        - 0.5 * R[ok] * (1.0 - b.switch_length[ok]) ** 2 * (b.switch_length[ok] >= 1.0 + u[ok]),
        rtol=0,
        atol=TOL * np.max(_energy(v, h)),
    )


def test_batch_broadcasts_thrust():
    u = np.array(THRUSTS).reshape(4, 1)
    angles = np.radians([4.0, 6.0, 9.0])
    b = stride_batch(1.0 / V_SCALE, 0.35 / L0, angles, R_PAPER, thrust=u)
    assert b.shape == (4, 3) and b.thrust.shape == (4, 3)
    for i in range(4):
        for j in range(3):
            s = stride(1.0 / V_SCALE, 0.35 / L0, float(angles[j]), R_PAPER, thrust=float(u[i, 0]))
            assert b.apex_speed[i, j] == pytest.approx(s.apex_speed, abs=TOL)
            assert b.apex_height[i, j] == pytest.approx(s.apex_height, abs=TOL)
            assert b.thrust[i, j] == u[i, 0]


@pytest.mark.parametrize("u", THRUSTS)
def test_friction_ratio_is_the_largest_tan_gamma_over_the_whole_stance(u):
    args = APEXES[1]
    s = stride(*args, thrust=u)
    t = np.linspace(0.0, s.stance_time, 20001)
    rel = np.asarray(s.stance_solution(t))
    ratio = np.abs(rel[0]) / rel[1]
    assert s.friction_ratio == pytest.approx(ratio.max(), abs=1e-7)
    assert s.friction_ratio >= ratio.max() - 1e-12
    assert float(stride_batch(*args, thrust=u).friction_ratio) == pytest.approx(
        s.friction_ratio, abs=TOL
    )


def test_multi_stride_energy_is_the_sum_of_the_closed_form_changes():
    strides = simulate(
        1.0 / V_SCALE,
        0.35 / L0,
        math.radians(6.123),
        R_PAPER,
        policy=mirror_policy(math.radians(6.123)),
        strides=8,
        thrust=lambda i, v, h, prev: 0.02 if i % 2 == 0 else -0.01,
    )
    assert len(strides) == 8 and all(s.ok for s in strides)
    e = _energy(1.0 / V_SCALE, 0.35 / L0)
    for s in strides:
        e += s.energy_change
        assert _energy(s.apex_speed, s.apex_height) == pytest.approx(e, abs=1e-10)
    assert [s.thrust for s in strides] == [0.02, -0.01] * 4


# --- limits ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad,words",
    [
        (math.nan, "finite"),
        (math.inf, "finite"),
        (-math.inf, "finite"),
        (0.6, "0.6"),
        (-0.51, "-0.51"),
    ],
)
def test_maps_refuse_bad_thrust(bad, words):
    for fn in (stride, stride_batch):
        with pytest.raises(ValueError, match="thrust") as err:
            fn(1.0, 1.3, 0.1, R_PAPER, math.inf, bad)
        assert words in str(err.value)
    with pytest.raises(ValueError, match="thrust"):
        stride_batch(1.0, 1.3, 0.1, R_PAPER, thrust=np.array([0.0, bad]))
    assert MAX_THRUST == 0.5


def test_robot_actuator_limit_refuses_never_clips():
    r = Robot()
    assert r.max_thrust == 0.05
    r.check_thrust(0.05)
    r.check_thrust(-0.05)
    with pytest.raises(ValueError) as err:
        r.check_thrust(0.0500001)
    assert "0.0500001" in str(err.value) and "max_thrust = 0.05" in str(err.value)
    for bad in (-0.01, 0.51, math.nan, math.inf):
        with pytest.raises(ValueError, match="max_thrust"):
            Robot(max_thrust=bad)
    assert Robot(max_thrust=0.1).max_thrust == 0.1 and Robot(max_thrust=0.0).max_thrust == 0.0
    with pytest.raises(ValueError, match="actuator limit"):
        Robot(max_thrust=0.0).check_thrust(0.01)
    with pytest.raises(ValueError, match="actuator limit"):
        simulate_si(r, 1.0, 0.35, 6.123, thrust=0.06)
    with pytest.raises(ValueError, match="actuator limit"):
        simulate_si(r, 1.0, 0.35, 6.123, strides=3, thrust=lambda i, v, h, p: 0.02 * (i + 1))
    h = Hopper(r, 1.0, 0.35, 0.1)
    for bad in (0.06, -0.2, math.nan, math.inf):
        for call in (lambda bad=bad: h.preview(0.1, bad), lambda bad=bad: h.step(0.1, thrust=bad)):
            with pytest.raises(ValueError, match="thrust"):
                call()
    assert (h.index, h.speed, h.height, h.failure) == (0, 1.0, 0.35, None)  # nothing changed
    wide = Hopper(Robot(max_thrust=0.1), 1.0, 0.35, 0.1)
    assert wide.step(0.107, thrust=0.08).ok


# --- the SI hopper ----------------------------------------------------------------------

M, K, G = PAPER_ROBOT.mass, PAPER_ROBOT.stiffness, PAPER_ROBOT.gravity


@pytest.mark.parametrize("u", THRUSTS)
def test_hopper_samples_follow_the_changed_rest_length(u):
    angle = fixed_point_angle(PAPER_ROBOT, 1.0, 0.35)
    h = Hopper(PAPER_ROBOT, 1.0, 0.35, angle)
    tl = h.preview(angle, thrust=u)
    assert tl.thrust == u
    assert h.step(angle, tl, thrust=u) is tl  # a matching preview is reused
    assert tl.ok and h.last_thrust == u
    s = tl.stride
    t_sw = tl.touchdown.time + s.switch_time * PAPER_ROBOT.time_scale
    t = np.linspace(tl.t_start, tl.t_end, 6001)
    smp = tl.sample(t)
    rest = np.where(t > t_sw, L0 * (1.0 + u), L0)
    st = smp.phase == STANCE
    # spring force k (rest - l) with the rest length in force; ground force along the leg
    np.testing.assert_allclose(
        smp.spring_force[st], K * (rest[st] - smp.leg_length[st]), rtol=1e-9, atol=1e-9
    )
    np.testing.assert_allclose(
        np.hypot(smp.ground_force_x[st], smp.ground_force_z[st]),
        np.abs(smp.spring_force[st]),
        rtol=1e-9,
        atol=1e-9,
    )
    np.testing.assert_allclose(
        smp.ground_force_z[st],
        smp.spring_force[st] * np.cos(smp.leg_angle[st]),
        rtol=1e-9,
        atol=1e-9,
    )
    # energy with the rest length in force: E0 before the switch, E0 + dE after
    energy = (
        M * G * smp.z
        + 0.5 * M * (smp.vx**2 + smp.vz**2)
        + np.where(st, 0.5 * K * (rest - smp.leg_length) ** 2, 0.0)
    )
    e0 = M * G * 0.35 + 0.5 * M * 1.0**2
    np.testing.assert_allclose(energy[t <= t_sw], e0, rtol=1e-9)
    np.testing.assert_allclose(energy[t > t_sw], e0 + tl.energy_change, rtol=1e-9)
    # the energy change in J: the closed form with l_min in metres
    l_min = s.switch_length * L0
    assert tl.energy_change == pytest.approx(
        0.5 * K * ((L0 * (1 + u) - l_min) ** 2 - (L0 - l_min) ** 2), rel=1e-9
    )
    apex = tl.apex
    assert M * G * apex.z + 0.5 * M * apex.vx**2 - e0 == pytest.approx(
        tl.energy_change, abs=1e-9 * e0
    )
    # state continuous at the switch; liftoff at l0 (1 + u), the leg held there until the apex
    near = tl.sample([t_sw - 1e-7, t_sw + 1e-7])
    assert np.allclose(near.x[0], near.x[1], atol=1e-6) and np.allclose(
        near.z[0], near.z[1], atol=1e-6
    )
    assert np.allclose(near.vx[0], near.vx[1], atol=1e-4) and np.allclose(
        near.vz[0], near.vz[1], atol=1e-4
    )
    assert tl.liftoff.z == pytest.approx(L0 * (1 + u) * math.cos(tl.liftoff.leg_angle), rel=1e-9)
    rise = t > tl.liftoff.time
    np.testing.assert_allclose(smp.leg_length[rise], L0 * (1 + u), rtol=1e-9)
    assert np.all(smp.spring_force[~st] == 0) and np.all(smp.ground_force_z[~st] == 0)
    # the next stride touches down at l0 again
    nxt = h.step(0.25)  # steep enough to reach the ground from the lower apex of u < 0
    assert nxt.sample([nxt.touchdown.time]).leg_length[0] == pytest.approx(L0, rel=1e-12)
    assert nxt.touchdown.z == pytest.approx(L0 * math.cos(0.25), rel=1e-12)
    assert nxt.energy_change == 0.0


def test_hopper_step_without_thrust_is_unchanged_and_recomputes_a_stale_preview():
    a = Hopper(PAPER_ROBOT, 1.0, 0.35, 0.1)
    b = Hopper(PAPER_ROBOT, 1.0, 0.35, 0.1)
    ta = a.step(0.1)
    tb = b.step(0.1, b.preview(0.1))
    assert ta.apex == tb.apex and ta.thrust == 0.0 and ta.energy_change == 0.0
    c = Hopper(PAPER_ROBOT, 1.0, 0.35, 0.1)
    stale = c.preview(0.1)  # no thrust
    tc = c.step(0.1, stale, thrust=0.03)  # recomputed with the thrust
    assert tc is not stale and tc.thrust == 0.03 and tc.energy_change > 0


def test_hopper_errors_in_si():
    with pytest.raises(ValueError, match=r"m/s.*164.2 m/s"):
        Hopper(PAPER_ROBOT, 200.0, 0.35, 0.1)
    with pytest.raises(ValueError, match=r"164.2 m/s"):
        fixed_point_angle(PAPER_ROBOT, 200.0, 0.35)


def test_fixed_point_refinement_failure_is_one_line(monkeypatch):
    real = scipy.optimize.brentq

    def no_convergence(*args, **kwargs):
        if sys._getframe(1).f_code.co_name != "fixed_point_angle":  # solve_ivp's events
            return real(*args, **kwargs)
        raise RuntimeError("Failed to converge after 100 iterations, value is 0.1")

    monkeypatch.setattr(scipy.optimize, "brentq", no_convergence)  # imported at the call
    with pytest.raises(ValueError) as err:
        fixed_point_angle(PAPER_ROBOT, 1.0, 0.35)
    text = str(err.value)
    assert "\n" not in text and "1 m/s" in text and "0.35 m" in text and "converge" in text


# --- slip-ros simulate --thrust ----------------------------------------------------------


def _run(argv):
    out = io.StringIO()
    with redirect_stdout(out):
        rc = simulate_command.main(argv)
    return rc, out.getvalue()


def test_simulate_command_thrust_json_and_table(capsys):
    rc, text = _run(["--thrust", "0.03", "--strides", "3", "--json"])
    assert rc == 0
    doc = json.loads(text)
    assert doc["thrust"] == 0.03 and doc["robot"]["max_thrust"] == 0.05
    e = M * G * 0.35 + 0.5 * M * 1.0
    for rec in doc["strides"]:
        assert rec["thrust"] == 0.03 and rec["energy_change"] > 0
        e += rec["energy_change"]
        assert M * G * rec["apex_height"] + 0.5 * M * rec["apex_speed"] ** 2 == pytest.approx(
            e, rel=1e-9
        )
    rc, text = _run(["--thrust", "-0.02", "--strides", "2"])
    assert rc == 0 and "dE J" in text and "thrust" in text and "-0.0200" in text
    rc, text = _run(["--thrust", "0.06"])
    err = capsys.readouterr().err
    assert rc == 2 and "0.06" in err and "max_thrust = 0.05" in err and err.count("\n") == 1
    rc, _ = _run(["--thrust", "nan"])
    assert rc == 2 and "finite" in capsys.readouterr().err
    rc, text = _run(["--max-thrust", "0.1", "--thrust", "0.08", "--strides", "1", "--json"])
    assert rc == 0 and json.loads(text)["strides"][0]["thrust"] == 0.08
    rc, _ = _run(["--max-thrust", "0.7"])
    assert rc == 2 and "max_thrust" in capsys.readouterr().err
