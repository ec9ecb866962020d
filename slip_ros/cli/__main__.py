"""`python -m slip_ros.cli <command>`: the `slip-ros` command without its console script."""

import sys

from .dispatch import main

sys.exit(main())
