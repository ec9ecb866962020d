"""``python -m slip_ros.nodes.planner``: the planner node's process."""

import sys

from .process import main

sys.exit(main())
