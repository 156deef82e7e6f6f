# Source this to use the built workspace: venv, ROS, install space.
# It does not touch ROS_DOMAIN_ID / ROS_AUTOMATIC_DISCOVERY_RANGE: the
# callers (tests, demo) set those; on the robot the user's own apply.
_OP_REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -f /opt/ros/jazzy/setup.bash ]; then
  source /opt/ros/jazzy/setup.bash
fi
source "$_OP_REPO/.venv/bin/activate"
if [ ! -f /opt/ros/jazzy/setup.bash ]; then
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
source "$_OP_REPO/install/setup.bash"
export OMNI_POLAR_INSTALL="$_OP_REPO/install"
# No ros2 CLI from the wheels: put what `ros2 run omni_polar X` would run on PATH.
export PATH="$_OP_REPO/install/omni_polar/lib/omni_polar:$PATH"
unset _OP_REPO
