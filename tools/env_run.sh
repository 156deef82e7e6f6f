#!/usr/bin/env bash
# Run one command inside the built workspace (venv + ROS + install space),
# DDS on the loopback unless the caller chose otherwise.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND=Agg
bash tools/setup.sh >/dev/null
set +u; source tools/env.sh; set -u
exec "$@"
