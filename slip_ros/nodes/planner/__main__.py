"""``python -m slip_ros.nodes.planner``: the planner node's process."""

import sys

from ..entry import quiet_import

sys.exit(quiet_import("slip_ros.nodes.planner.process").main())
