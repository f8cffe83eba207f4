#!/usr/bin/env bash
# The test suite (after set-up with the dev extras): ruff, then pytest.
#   bash scripts/test.sh            the fast tier: every test not marked `slow`
#   bash scripts/test.sh --all      every test, the slow tier included
# pytest runs on two pytest-xdist workers (`-n 2 --dist loadgroup`), which keep the tests of
# one shared sweep on one worker (tests/conftest.py); PE_TEST_WORKERS sets the count (0: one
# process). Other arguments go to pytest after these, so they win (e.g. `bash scripts/test.sh
# tests/test_rules.py -x`, or `-n 0`). Every run ends with the 15 slowest tests (--durations).
set -euo pipefail
cd "$(dirname "$0")/.."
tier=(-m "not slow")
if [ "${1:-}" = "--all" ]; then
  tier=()
  shift
fi
workers=(-n "${PE_TEST_WORKERS:-2}" --dist loadgroup)
bash scripts/setup.sh --dev
. .venv/bin/activate
export MUJOCO_GL=${MUJOCO_GL:-egl}
# The suite starts dozens of Python processes (xdist workers, sweep pools, CLI runs);
# with PYTHONDONTWRITEBYTECODE set, each would compile torch, scipy and the project from
# source again. The first import writes the bytecode; every later process reads it.
unset PYTHONDONTWRITEBYTECODE
ruff check .
python -m pytest "${tier[@]}" "${workers[@]}" "$@"
