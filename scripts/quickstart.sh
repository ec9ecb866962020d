#!/usr/bin/env bash
# Quick start: set everything up, then run the main job on the built-in defaults
# (the paper's robot): the scripted behaviour demo over ROS 2, recorded to MCAP.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=$(bash scripts/setup-env.sh)
export AMENT_PREFIX_PATH="$PWD/$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
exec "$VENV/bin/slip-ros" demo "$@"
