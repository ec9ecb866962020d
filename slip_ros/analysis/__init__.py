"""Offline analysis of recorded slip_ros bags, without ROS at run time.

- :mod:`.events`: the topics the analysis uses, read from a bag (``slip_ros.bag.BagReader``
  batches, :mod:`.decode` / :mod:`.cdr`: the fields straight from the CDR bytes) into
  time-ordered arrays of the sim's events, samples and diagnostics, run by run where
  the sim was restarted during the recording;
- :mod:`.strides`: the per-stride table (apex -> touchdown -> liftoff -> apex), the
  behaviour of each stride, the switches, and the stride map's residuals (the table's
  columns in :mod:`.stride_table`, the command that applied in :mod:`.applied_commands`);
- :mod:`.robot`: the robot parameters the recorded motion implies (a mismatch check);
- :mod:`.classify`: periodicity of each stretch of strides and the Fig. 7 areas;
- :mod:`.targets`: energy per behaviour and each behaviour segment's steady state and
  whether its final apex is on it (the behaviours' targets);
- :mod:`.plots`: PNG figures (matplotlib Agg canvas; :mod:`.path_plot`, :mod:`.map_plot`
  with its strides computed in :mod:`.map_data`, their layout in :mod:`.plot_style`),
  drawn by :mod:`.plot_worker` in worker processes beside the rest of the analysis (the
  worker reads the bag first);
- :mod:`.report`: CSV, JSON and the summary.

Units are SI (s, m, m/s, N); angles in the table are degrees from the vertical,
positive = foot ahead in +x.

The names below are imported when first used, so that `analyze`'s worker process reads
the bag with the reading modules alone while the rest import in the caller.
"""

from __future__ import annotations

from ..lazy import lazy_exports

__all__ = [
    "BagEvents",
    "read_events",
    "StrideTable",
    "reconstruct",
    "Stretch",
    "stretches",
    "periodicity",
    "fig7_area",
    "implied_robot",
]

#: each name of __all__ -> the module of this package holding it
_LAZY = {
    "BagEvents": "events",
    "read_events": "events",
    "StrideTable": "stride_table",
    "reconstruct": "strides",
    "Stretch": "classify",
    "stretches": "classify",
    "periodicity": "classify",
    "fig7_area": "classify",
    "implied_robot": "robot",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
