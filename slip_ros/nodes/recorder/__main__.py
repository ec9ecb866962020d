"""``python -m slip_ros.nodes.recorder``: the recorder node's process."""

import sys

from .process import main

sys.exit(main())
