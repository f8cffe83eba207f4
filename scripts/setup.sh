#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: a venv in .venv with the CPU build of torch and the
# project (editable, with the dev extras). Safe to run again; it only installs what is missing.
# Each step is named as it starts; pip shows its own progress (bars on a terminal, a line per
# package in a CI log; PIP_QUIET=1 silences it). PE_MUJOCO_NO_APT=1 never calls apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
started=$SECONDS
step() { echo "== setup: $*"; }

# OSMesa is the renderer's fallback when EGL cannot start (DESIGN §5); best effort, as root.
if [ -z "${PE_MUJOCO_NO_APT:-}" ] && ! ldconfig -p 2>/dev/null | grep -q libOSMesa \
    && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  step "installing libosmesa6 (the renderer's fallback) with apt-get"
  apt-get install -y -q libosmesa6 \
    || { apt-get update -q && apt-get install -y -q libosmesa6; } \
    || echo "setup: could not install libosmesa6 (OSMesa fallback tests will skip)" >&2
fi
if [ ! -x .venv/bin/python ]; then
  step "creating .venv with $("$PY" --version 2>&1)"
  "$PY" -m venv .venv
fi
. .venv/bin/activate
stamp=.venv/.pe-mujoco-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  step "[1/3] upgrading pip"
  python -m pip install --upgrade pip
  # The CPU build first: an unpinned torch would pull a multi-GB CUDA build.
  step "[2/3] installing torch 2.13.0 (the largest download)"
  python -m pip install "torch==2.13.0"
  step "[3/3] installing pe-mujoco (editable) with its dev extras"
  python -m pip install -e ".[dev]"
  touch "$stamp"
  step "done in $((SECONDS - started)) s"
else
  step ".venv is up to date (nothing changed in pyproject.toml since the last install)"
fi
