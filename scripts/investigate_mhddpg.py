"""Why does Multi-Head DDPG trail pursuit-only on `paper`? Diagnostics on trained runs.

    python scripts/investigate_mhddpg.py runs/mhddpg-paper-s0 runs/mhddpg-paper-s1 ...

For each run: evaluation seeds (1000 episodes) of best.pt and final.pt, and of two execution
variants of best.pt that change nothing learned:
  gated  - the learned mixture only where an evader is within r_s (F_goal != 0), else stay
           (what pursuit-only does there); isolates the no-evader states;
  stay02 - Eq. 19 with stay_norm 0.2 instead of 1e-8 (short mixtures stay).
"""
import sys

import numpy as np
import torch

from pe_mujoco.algos import load_run_policy
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation import evaluate
from pe_mujoco.forces import angular_action
from pe_mujoco.observe import OBS_LAYOUT

torch.set_num_threads(1)
SC = make_scenario("paper")


class Gated:
    def __init__(self, inner):
        self.inner, self.name = inner, inner.name + "+gated"

    def act(self, obs, state=None):
        moves = self.inner.act(obs)
        no_evader = ~np.any(obs[:, OBS_LAYOUT["f_goal"]] != 0, axis=1)
        return np.where(no_evader, 4, moves)

    def explain(self, obs):
        return None


class StayNorm:
    def __init__(self, inner, norm):
        self.inner, self.norm, self.name = inner, norm, inner.name + f"+stay{norm}"

    def act(self, obs, state=None):
        return angular_action(self.inner.control(obs), self.norm)

    def explain(self, obs):
        return None


def row(res):
    return (f"{res.policy:<42} success {100 * res.success_rate:5.1f}%  steps "
            f"{res.steps_to_capture_mean:5.1f}  avg reward {res.avg_reward_mean:6.3f}  "
            f"invalid {100 * res.invalid_move_rate:5.2f}%")


for run in sys.argv[1:]:
    best = load_run_policy(run, SC, which="best")
    final = load_run_policy(run, SC, which="final")
    for pol in (best, final, Gated(best), StayNorm(best, 0.2)):
        print(row(evaluate(pol, SC, episodes=1000, seeds="evaluation")), flush=True)
