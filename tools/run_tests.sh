#!/usr/bin/env bash
# The test command (README, .ci/run): set up/build if needed, then pytest.
# DDS stays on the loopback; graph tests pick their own ROS_DOMAIN_IDs.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export MPLBACKEND=Agg
bash tools/setup.sh
set +u; source tools/env.sh; set -u
start=$(date +%s)
python -m pytest "$@"
echo "tests: $(( $(date +%s) - start )) s"
