"""An apex-to-apex stride, with or without leg thrust, written independently of
slip_ros.model: the stance in polar coordinates about the foot (scipy's solve_ivp, DOP853,
rtol 1e-12), the rest length switched from 1 to 1 + u at the located maximum compression.
Non-dimensional units (lengths l0, time sqrt(l0/g), speeds sqrt(g l0)); angles in rad
from the vertical."""

import math

import numpy as np
from scipy.integrate import solve_ivp


def polar_rhs(t, z, R, rest):
    """Stance in polar coordinates about the foot (phi from +x), spring rest length ``rest``."""
    r, phi, rdot, phidot = z
    return (
        rdot,
        phidot,
        r * phidot**2 - math.sin(phi) + R * (rest - r),
        (-2.0 * rdot * phidot - math.cos(phi)) / r,
    )


def reference_stride(speed, height, angle, R, u=0.0):
    """Apex -> next apex with thrust u (0: the conservative stride).  A dict of the
    touchdown, switch (maximum compression) and liftoff times and values, the next apex,
    and ``stance(t)``: (r, phi, rdot, phidot) at stance times t (from the touchdown)."""
    t_td = math.sqrt(2.0 * (height - math.cos(angle)))
    vx, vy = speed, -t_td
    phi0 = 0.5 * math.pi + angle
    z0 = (
        1.0,
        phi0,
        math.cos(phi0) * vx + math.sin(phi0) * vy,
        -math.sin(phi0) * vx + math.cos(phi0) * vy,
    )
    opts = dict(method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)

    def bottom(t, z, R, rest):
        return z[2]  # dr/dt crosses 0 upwards: maximum compression

    bottom.terminal, bottom.direction = True, 1.0

    first = solve_ivp(polar_rhs, (0.0, 50.0), z0, events=(bottom,), args=(R, 1.0), **opts)
    assert first.t_events[0].size == 1, "no maximum compression"
    t_sw, z_sw = float(first.t_events[0][0]), first.y_events[0][0]
    rest = 1.0 + u
    r_min = float(z_sw[0])
    if r_min >= rest:  # already longer than the new rest length
        t_lo, z_lo, second = t_sw, z_sw, None
    else:

        def lift(t, z, R, rest):
            return z[0] - rest

        lift.terminal, lift.direction = True, 1.0
        second = solve_ivp(polar_rhs, (t_sw, 50.0), z_sw, events=(lift,), args=(R, rest), **opts)
        assert second.t_events[0].size == 1, "reference stance did not end in liftoff"
        t_lo, z_lo = float(second.t_events[0][0]), second.y_events[0][0]

    def stance(t):
        t = np.asarray(t, dtype=float)
        if second is None:
            return first.sol(t)
        return np.where(t <= t_sw, first.sol(np.minimum(t, t_sw)), second.sol(np.maximum(t, t_sw)))

    r, phi, rdot, phidot = z_lo
    lo_vx = rdot * math.cos(phi) - r * phidot * math.sin(phi)
    lo_vy = rdot * math.sin(phi) + r * phidot * math.cos(phi)
    return dict(
        t_touchdown=t_td,
        switch_time=t_sw,
        switch_length=r_min,
        stance_time=t_lo,
        liftoff_angle=phi - 0.5 * math.pi,
        lo_vy=lo_vy,
        apex_speed=lo_vx,
        apex_height=r * math.sin(phi) + 0.5 * lo_vy**2,
        apex_x=speed * t_td + math.sin(angle) + r * math.cos(phi) + lo_vx * lo_vy,
        immediate=second is None,
        stance=stance,
    )
