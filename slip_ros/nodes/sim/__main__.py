"""``python -m slip_ros.nodes.sim``: the sim node's process."""

import sys

from ..entry import quiet_import

sys.exit(quiet_import("slip_ros.nodes.sim.process").main())
