"""A push in flight: the apex of the new ballistic arc, where the stride restarts.

A push (dvx, dvz) changes the body's velocity in a flight phase; the body then flies the
ballistic arc through the pushed state.  The stride restarts from that arc's apex (in the
past when the push leaves the body falling) with the touchdown angle and thrust it had:
model.simulate, the hopper (model.hopper) and the robustness study all take pushes so.
After a push whose arc's apex is in the past, the ground before the push is not on the
body's path: the hopper walks the terrain from the foot at the push on (``start`` of
model.terrain.descend), model.simulate from the arc's apex (the whole terrain).

Units: non-dimensional (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), g = 1).
"""

from __future__ import annotations

__all__ = ["push_arc"]


def push_arc(x, y, vx, vy, dvx=0.0, dvz=0.0):
    """The apex of the arc a push (dvx, dvz) starts from the flight state (x, y, vx, vy):
    (x, y, horizontal speed, time from the push to that apex; negative when it lies in
    the past).  Scalars or arrays (broadcast); dv 0: the apex of the arc through the state."""
    vx, vy = vx + dvx, vy + dvz
    return x + vx * vy, y + 0.5 * vy * vy, vx, vy
