"""The batch stride map checked against the scalar one, stride by stride, field by field."""

import numpy as np

from slip_ros.model.outcome import Outcome

#: the fields a batch result holds beside each scalar stride's
FIELDS = (
    "t_touchdown",
    "stance_time",
    "t_rise",
    "foot_x",
    "liftoff_angle",
    "apex_speed",
    "apex_height",
    "apex_x",
    "friction_ratio",
    "min_normal_force",
    "max_compression",
    "fail_time",
)
#: and those of a stride with thrust
THRUST_FIELDS = (*FIELDS, "switch_time", "switch_length", "energy_change", "thrust")


def assert_same(a, b, what, tol) -> None:
    """A == B elementwise to TOL (absolute and relative) where either is finite, NaN at
    the same places."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    m = np.isfinite(a) | np.isfinite(b)
    np.testing.assert_allclose(a[m], b[m], rtol=tol, atol=tol, err_msg=what)


def assert_batch_is_scalar(batch, scalars, fields, tol) -> None:
    """The batch result BATCH (one lane per stride) equals the scalar strides SCALARS: the
    same outcomes, each of FIELDS and the liftoff state to TOL.  The friction ratio is left
    out where the stride falls: at ground contact the leg is horizontal, |F_G|/N_G = |px|/y
    with y = 0 only to rounding, a meaningless huge number."""
    np.testing.assert_array_equal(batch.outcome, [s.outcome for s in scalars])
    falls = batch.outcome == Outcome.FALL
    for key in fields:
        values, ours = np.array([getattr(s, key) for s in scalars]), getattr(batch, key)
        if key == "friction_ratio":
            values, ours = values[~falls], ours[~falls]
        assert_same(ours, values, key, tol)
    for i, key in enumerate(("lo_x", "lo_y", "lo_vx", "lo_vy")):
        assert_same(getattr(batch, key), [s.liftoff[i] for s in scalars], key, tol)
