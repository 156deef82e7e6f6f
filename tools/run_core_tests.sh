#!/usr/bin/env bash
# The pure core and the hardware backends on another Python, without ROS:
# Python 3.12 by default (the robot PC's; these machines run ROS on 3.11).
# A venv .venv-core<ver>/ with requirements/core.txt only, then pytest on every
# test that needs no ROS (test/conftest.py: ROS_TEST_FILES, marker `ros`).
#   bash tools/run_core_tests.sh [VERSION] [pytest args...]
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
VER="${1:-3.12}"
shift || true

PY=""
for cand in "python$VER" "/usr/bin/python$VER" \
            "$(pyenv root 2>/dev/null || echo /nonexistent)"/versions/"$VER"*/bin/python"$VER"; do
  # A pyenv shim exists for every version it knows, installed or not: run it to see.
  if out=$("$cand" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null) \
      && [ "$out" = "$VER" ]; then
    PY="$cand"
    break
  fi
done
if [ -z "$PY" ]; then
  echo "core tests: no Python $VER on this machine; this check did not run."
  exit 0
fi

VENV="$REPO/.venv-core${VER//./}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "core tests: creating $VENV ($("$PY" --version))"
  "$PY" -m venv "$VENV"
fi
touch "$VENV/COLCON_IGNORE"  # colcon must not crawl it
STAMP="$VENV/.setup-stamp"
WANT="$(sha256sum requirements/core.txt | cut -c1-16)"
if [ "$(cat "$STAMP" 2>/dev/null || true)" != "$WANT" ]; then
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements/core.txt 2>&1 \
    | { grep -v "^WARNING: Location .* is ignored" || true; }
  echo "$WANT" > "$STAMP"
fi

export MPLBACKEND=Agg OMNI_POLAR_CORE_ONLY=1
export PYTHONPATH="$REPO:$REPO/test"
# Nothing of ROS may be importable here: the run proves the core needs none of it.
if "$VENV/bin/python" -c "import rclpy" 2>/dev/null; then
  echo "core tests: rclpy is importable from $VENV; refusing (this check must run without ROS)"
  exit 1
fi
start=$(date +%s)
"$VENV/bin/python" -m pytest -p no:cacheprovider -m "not graph and not ros" "$@"
echo "core tests on $("$VENV/bin/python" --version): $(( $(date +%s) - start )) s"
