"""``python -m slip_ros.nodes.recorder``: the recorder node's process."""

import sys

from ..entry import quiet_import

sys.exit(quiet_import("slip_ros.nodes.recorder.process").main())
