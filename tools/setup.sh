#!/usr/bin/env bash
# One-command setup: venv in .venv/, ROS 2 Jazzy (system or PyPI wheels),
# test tools, then `colcon build` of omni_polar and omni_polar_msgs.
# Re-running with nothing changed only re-runs the (incremental) colcon build.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
VENV="$REPO/.venv"

if [ -f /opt/ros/jazzy/setup.bash ]; then
  MODE=system
  # System ROS: its Python (3.12 on Ubuntu 24.04) and its site-packages.
  set +u; source /opt/ros/jazzy/setup.bash; set -u
  PY=/usr/bin/python3
  VENV_ARGS=(--system-site-packages)
  REQS=(requirements/base.txt)
else
  MODE=wheels
  PY="${PYTHON:-python3}"
  VENV_ARGS=()
  REQS=(requirements/ros-wheels.txt requirements/base.txt)
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV ($MODE ROS)"
  "$PY" -m venv "${VENV_ARGS[@]}" "$VENV"
fi
# colcon must not crawl the venv (it holds packages of its own).
touch "$VENV/COLCON_IGNORE"

STAMP="$VENV/.setup-stamp"
WANT="$MODE $(cat "${REQS[@]}" requirements/core.txt tools/setup.sh | sha256sum | cut -c1-16)"
if [ "$(cat "$STAMP" 2>/dev/null || true)" != "$WANT" ]; then
  echo "setup: installing Python packages (${REQS[*]})"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip 2>&1 \
    | { grep -v "^WARNING: Location .* is ignored" || true; }
  for r in "${REQS[@]}"; do
    # (this machine's pip config names local indexes that may be absent: hush those lines)
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$r" 2>&1 \
      | { grep -v "^WARNING: Location .* is ignored" || true; }
    [ "${PIPESTATUS[0]}" -eq 0 ] || { echo "setup: pip install -r $r failed"; exit 1; }
  done
  if [ "$MODE" = wheels ]; then
    # The wheels' exported CMake targets hard-code the wheel build machine's
    # /opt/python/cp311-cp311 include paths, and CMake refuses targets whose include
    # directories do not exist: point them at this venv's Python and numpy headers.
    PYINC=$("$VENV/bin/python" -c "import sysconfig;print(sysconfig.get_paths()['include'])")
    NPINC=$("$VENV/bin/python" -c "import numpy;print(numpy.get_include())")
    { grep -rlI '/opt/python/cp311-cp311' "$VENV/share" --include='*.cmake' || true; } | xargs -r sed -i \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$NPINC#g" \
      -e "s#/opt/python/cp311-cp311/include/python3.11#$PYINC#g"
  fi
  echo "$WANT" > "$STAMP"
fi

set +u; source "$VENV/bin/activate"; set -u
if [ "$MODE" = wheels ]; then
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
# colcon does not descend into a folder that is itself a package: name both.
colcon --log-base log build --base-paths "$REPO" "$REPO/omni_polar_msgs" \
  --build-base build --install-base install \
  --event-handlers console_direct- console_cohesion- summary+ \
  --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" 2>&1 \
  | grep -v '^$' || { echo "setup: colcon build failed (see log/latest_build)"; exit 1; }
test -f install/setup.bash
echo "setup: ready ($MODE ROS). Environment: source tools/env.sh"
