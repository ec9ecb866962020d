"""The paper's robot the tests use, and its 1st-order fixed point found here (brentq on
the non-dimensional stride map), not by the package's fixed_point_angle."""

from scipy.optimize import brentq

from slip_ros.model.robot import Robot
from slip_ros.model.stride import stride

#: the paper's robot: 4 kg, 12000 N/m, 0.275 m, g 9.81, CoF 0.7
ROBOT = Robot()


def fixed_point(speed=1.0, height=0.35, robot=ROBOT):
    """The touchdown angle (rad) whose stride from the apex (SPEED m/s, HEIGHT m) ends at
    the same speed (so at the same height: energy is conserved)."""
    v, h = speed / robot.velocity_scale, height / robot.leg_length
    return brentq(lambda a: stride(v, h, a, robot.R).apex_speed - v, 0.02, 0.3, xtol=1e-14)
