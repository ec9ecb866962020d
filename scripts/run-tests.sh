#!/usr/bin/env bash
# Run the whole test suite (installs what the tests need first).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=$(bash scripts/setup-env.sh)
export AMENT_PREFIX_PATH="$PWD/$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export MPLBACKEND=Agg
exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider "$@"
