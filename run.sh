#!/usr/bin/env bash
# rrbot-lab's one entry point on a fresh Debian machine (Python 3.11):
#   ./run.sh lab    run every assignment on the embedded MuJoCo robot, write lab-out/index.html
#   ./run.sh test   lint and run the test suite
# Installs what is missing on first use: Debian packages (ROS 1, offscreen GL,
# Chromium; only as root or with passwordless sudo), then .venv with pinned deps.
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3}
VENV=.venv

bash scripts/install-system-deps.sh
if [ ! -f "$VENV/.installed" ] || [ pyproject.toml -nt "$VENV/.installed" ]; then
  echo "run.sh: creating $VENV (first use; pinned dependencies)" >&2
  "$PYTHON" -m venv "$VENV"
  # (this machine's pip.conf may name local indexes that do not exist: hide that noise)
  "$VENV/bin/pip" install -q --upgrade pip 2>&1 | { grep -v "WARNING: Location" >&2 || true; }
  "$VENV/bin/pip" install -q -e '.[test]' 2>&1 | { grep -v "WARNING: Location" >&2 || true; }
  touch "$VENV/.installed"
fi
# (every time: Debian packages installed since the venv was made become visible)
bash scripts/link-system-ros.sh "$VENV"
export OPENBLAS_NUM_THREADS=1
cmd=${1:-lab}
shift || true
case "$cmd" in
  lab)  exec "$VENV/bin/rrbot" lab "$@" ;;
  test) "$VENV/bin/ruff" check src tests benchmarks examples
        exec "$VENV/bin/python" -m pytest -q "$@" ;;
  *)    echo "usage: ./run.sh lab|test [args]" >&2; exit 2 ;;
esac
