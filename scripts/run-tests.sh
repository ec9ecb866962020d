#!/usr/bin/env bash
# Run the whole test suite (installs what the tests need first).
#
# The ROS 2 command line (`ros2 run`, `ros2 launch`, ...; not on PyPI) comes from the
# ros2cli kit beside the project, ../shared/ros2cli, when it is there: installed into the
# venv (offline, idempotent) and sourced, so that test_ros2_cli.py and test_ros2_launch.py
# drive the package through it.  Without the kit those tests skip and say how to get
# the CLI; under CI=true they must run, so a missing kit is an error.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=$(bash scripts/setup-env.sh)
KIT=../shared/ros2cli
if [ -f "$KIT/install.sh" ]; then
  bash "$KIT/install.sh" --colcon "$VENV"
elif [ "${CI:-}" = true ]; then
  echo "run-tests.sh: error: the ros2cli kit $KIT/install.sh is missing; CI must run the ros2 CLI tests" >&2
  exit 1
fi
if [ -f "$VENV/bin/ros2-env.sh" ]; then
  # shellcheck disable=SC1091
  set +u; source "$VENV/bin/ros2-env.sh"; set -u
else
  export AMENT_PREFIX_PATH="$PWD/$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export MPLBACKEND=Agg
# the stance kernel compiled into the package's numba cache once, before any node starts,
# as `colcon build` does (test_planner_kernel.py compiles into caches of its own)
"$VENV/bin/python" -c "from slip_ros.model import stance_jit as k; k.warm_up()"
# two pytest-xdist workers, a test module each (its module fixtures stay in one worker);
# `-n 0` after it runs everything in this process
exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider -n "${SLIP_ROS_TEST_WORKERS:-2}" \
  --dist loadfile "$@"
