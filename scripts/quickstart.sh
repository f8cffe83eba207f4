#!/usr/bin/env bash
# The main job, from a fresh machine: set up, train Multi-Head DDPG on the `paper` game with a
# short budget (train/quick.toml, about a minute here), evaluate it beside the heuristics on the
# 1,000 evaluation seeds, and render a video of it on the MuJoCo arena with its forces drawn.
# Run again: a finished run is reused, an interrupted one resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MUJOCO_GL=${MUJOCO_GL:-egl}
RUN=${RUN:-runs/quickstart-mhddpg}

if [ -f "$RUN/final.pt" ]; then
  echo "== reusing the finished run $RUN"
elif [ -f "$RUN/checkpoint.pt" ]; then
  echo "== resuming $RUN"
  pe-mujoco train --config train/quick.toml --out "$RUN" --resume
else
  echo "== training Multi-Head DDPG on paper -> $RUN"
  pe-mujoco train --config train/quick.toml --out "$RUN"
fi

echo "== evaluating beside the heuristics (1,000 episodes, seeds 10000+i)"
pe-mujoco evaluate "$RUN" --policy pursuit-only --policy equal-weights --scenario paper \
  --episodes 1000 --json "$RUN/evaluation.json"

echo "== rendering an episode it wins on the MuJoCo arena (the first such evaluation seed)"
pe-mujoco render "$RUN" --scenario paper --backend mujoco --camera perspective \
  --seed first-success --out videos/quickstart_mhddpg.mp4
