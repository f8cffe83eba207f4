#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: a venv in .venv with the CPU build of torch and the
# project (editable). `setup.sh` installs what the commands need; `setup.sh --dev` adds the dev
# extras the tests use (pytest, ruff, hypothesis, ray, stable-baselines3, ...). Safe to run
# again; it only installs what is missing. Each step is named as it starts; pip shows its own
# progress (PIP_QUIET=1 silences it). PE_MUJOCO_NO_APT=1 never calls apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
started=$SECONDS
step() { echo "== setup: $*"; }
extras=""
case "${1:-}" in
  --dev) extras="[dev]" ;;
  "") ;;
  *) echo "usage: scripts/setup.sh [--dev]" >&2; exit 2 ;;
esac

# OSMesa is the renderer's fallback when EGL cannot start (DESIGN §5); best effort, as root.
# apt-get runs beside pip (they share no files), so its time hides under pip's.
apt_pid=""
if [ -z "${PE_MUJOCO_NO_APT:-}" ] && ! ldconfig -p 2>/dev/null | grep -q libOSMesa \
    && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  step "installing libosmesa6 (the renderer's fallback) with apt-get, in the background"
  apt_log=$(mktemp)
  { apt-get install -y -q libosmesa6 \
      || { apt-get update -q && apt-get install -y -q libosmesa6; } \
      || echo "setup: could not install libosmesa6 (OSMesa fallback tests will skip)" >&2
  } > "$apt_log" 2>&1 &
  apt_pid=$!
fi
if [ ! -x .venv/bin/python ]; then
  step "creating .venv with $("$PY" --version 2>&1)"
  "$PY" -m venv .venv
fi
# The replay page's browser tests (--dev only) drive Debian's chromium and chromium-driver.
# That install takes longer than the Python one, so set-up does not wait for it: it runs on
# in the background while the marker file exists, and the browser tests wait for the marker
# to go (tests/test_replay.py).
browser_marker=.venv/.browser-installing
if [ -n "$extras" ] && [ -z "${PE_MUJOCO_NO_APT:-}" ] && ! command -v chromedriver >/dev/null \
    && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  step "installing chromium and chromium-driver (the replay tests) with apt-get, in the background"
  browser_log=$(mktemp)
  echo "$browser_log" > "$browser_marker"
  {
    # One apt-get at a time: the OSMesa install above holds the dpkg lock first.
    while [ -n "$apt_pid" ] && kill -0 "$apt_pid" 2>/dev/null; do sleep 1; done
    lock="-o DPkg::Lock::Timeout=120"
    apt-get $lock install -y -q chromium chromium-driver \
      || { apt-get $lock update -q && apt-get $lock install -y -q chromium chromium-driver; } \
      || echo "setup: could not install chromium (the replay browser tests will skip)" >&2
    rm -f "$browser_marker"
  } > "$browser_log" 2>&1 &
fi
. .venv/bin/activate
# uv resolves and unpacks in parallel, several times faster than pip on a fresh venv. It is
# used only where pip is told of a folder of local wheels (where the CPU build of torch lies;
# uv does not read pip's configuration, so it is handed over) and where uv installs; otherwise,
# or with PE_MUJOCO_PIP=1, pip does the same install.
uv_installer() {
  [ -z "${PE_MUJOCO_PIP:-}" ] || return 1
  links=${PIP_FIND_LINKS:-$(python -m pip config get global.find-links 2>/dev/null || true)}
  [ -n "$links" ] || return 1
  python -m uv --version >/dev/null 2>&1 \
    || python -m pip install -q --no-compile "uv>=0.13,<1" >/dev/null 2>&1
}
# The dev stamp says the dev extras are in too; a plain install is then up to date as well.
stamp=.venv/.pe-mujoco-installed${extras:+-dev}
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  # One resolver pass, torch pinned in it: an unpinned torch would pull a multi-GB CUDA build.
  # --no-compile: Python compiles the modules it imports on first use, not the tens of
  # thousands that pip would compile up front (most of them never imported).
  step "installing torch 2.13.0 and pe-mujoco (editable)${extras:+ with its dev extras}"
  if uv_installer; then
    python -m uv pip install --python "$(command -v python)" --find-links "$links" \
      "torch==2.13.0" -e ".$extras"
  else
    python -m pip install --no-compile "torch==2.13.0" -e ".$extras"
  fi
  touch .venv/.pe-mujoco-installed "$stamp"
else
  step ".venv is up to date (nothing changed in pyproject.toml since the last install)"
fi
if [ -n "$apt_pid" ]; then
  wait "$apt_pid" || true
  tail -n 3 "$apt_log" && rm -f "$apt_log"
fi
step "done in $((SECONDS - started)) s"
