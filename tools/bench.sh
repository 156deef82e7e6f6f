#!/usr/bin/env bash
# Every benchmark script; each prints its own figures.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-74}"
bash tools/setup.sh >/dev/null
set +u; source tools/env.sh; set -u
for b in benchmarks/bench_*.py; do
  echo "== $b"
  python "$b"
done
