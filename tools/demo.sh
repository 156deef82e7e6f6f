#!/usr/bin/env bash
# The main job: the full node graph on the simulated plant (rigid_body: one
# body on three motor-driven wheels, config/sim.yaml) runs the paper's
# robot ellipse (Fig. 8), recorded into a rosbag2 (MCAP) bag, then the bag
# becomes metrics and figures; the offline simulator runs the same scenario
# beside it for comparison. About a minute. Output: out/demo/.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
# The demo keeps DDS on this machine unless you say otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-73}"
export MPLBACKEND=Agg
SCENARIO="${SCENARIO:-ellipse-robot}"
DURATION="${DURATION:-40}"
bash tools/setup.sh
set +u; source tools/env.sh; set -u
OUT=out/demo
rm -rf "$OUT"; mkdir -p "$OUT"
echo "demo: graph on the simulated plant, $SCENARIO for $DURATION s, recording $OUT/bag"
bringup --sim --record "$OUT/bag" --duration "$DURATION" --status-period 5 \
  -p "trajectory_node:scenario:=$SCENARIO"
echo "demo: bag -> figures"
bag_report "$OUT/bag" --out "$OUT/graph"
# The offline run uses the law and preset the graph ran: controller_node's table defaults,
# then what config/sim.yaml sets for it.
read -r LAW PRESET < <(python -c 'import yaml
from omni_polar_control.nodes.controller_params import FIXED
p = {r.name: r.default for r in FIXED}
p.update((yaml.safe_load(open("config/sim.yaml")).get("controller_node") or {}).get("ros__parameters", {}))
print(p["controller"], p["preset"])')
echo "demo: the same scenario in the offline simulator ($LAW, $PRESET)"
sim --scenario "$SCENARIO" --controller "$LAW" --preset "$PRESET" --real-encoders \
  --plant rigid_body --duration "$DURATION" --out "$OUT/offline"
echo "demo: done. Figures: $OUT/graph/*.png (recorded graph), $OUT/offline/*.png (offline)"
