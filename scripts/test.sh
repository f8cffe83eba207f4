#!/usr/bin/env bash
# The whole test suite (after set-up): ruff, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MUJOCO_GL=${MUJOCO_GL:-egl}
ruff check .
python -m pytest "$@"
