"""``python -m slip_ros.nodes.sim``: the sim node's process."""

import sys

from .process import main

sys.exit(main())
