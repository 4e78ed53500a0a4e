#!/usr/bin/env bash
# Set up everything (scripts/setup.sh), then run the main job: the twin on the bundled
# default gearbox (`planetary-twin demo`). Arguments go to `planetary-twin demo`.
#
#   ./scripts/demo.sh [ARGS...]
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${PLANETARY_TWIN_VENV:-$ROOT/.venv}"
case "$VENV" in
    /*) ;;
    *) VENV="$PWD/$VENV" ;;
esac

bash "$ROOT/scripts/setup.sh"
# `python -m` rather than the console script: `pip install -e .` honours setup.cfg's
# [develop] script_dir (for colcon), which puts `planetary-twin` in
# .venv/lib/planetary_twin/ instead of .venv/bin/.
exec "$VENV/bin/python" -m planetary_twin.cli demo "$@"
