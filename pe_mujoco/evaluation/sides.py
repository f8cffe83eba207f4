"""Where the evaders spend their lives: how many of their sides a surround could take.

An evader's *takeable sides* at a step are its von Neumann neighbour cells that a pursuer
could stand on: inside the grid and not an obstacle (static or dynamic). With
``walls_count = false`` (DESIGN §2) a side off the grid or on an obstacle never counts
toward a ``k``-of-4 surround, so an evader with fewer than ``k`` takeable sides cannot be
captured where it stands. On an open floor the counts are 4 (the open), 3 (on a wall) and
2 (in a corner).

``evader_sides`` plays noise-free evaluation episodes (``evaluation.evaluate``) and counts
every live evader-step by its takeable sides: it measures how far a policy lets the evaders
reach the cells where its capture rule cannot catch them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import Scenario
from ..policies import Policy
from .episodes import evaluate

MOVES = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], np.int64)


def takeable_sides(evaders: np.ndarray, obstacles: np.ndarray, width: int,
                   height: int) -> np.ndarray:
    """(..., E) takeable sides (0-4) of evaders (..., E, 2) beside obstacles (..., O, 2)
    (static and dynamic together) on a ``width`` x ``height`` grid."""
    evaders = np.asarray(evaders, np.int64)
    obstacles = np.asarray(obstacles, np.int64)
    sides = evaders[..., :, None, :] + MOVES  # (..., E, 4, 2)
    inside = ((sides[..., 0] >= 0) & (sides[..., 0] < width)
              & (sides[..., 1] >= 0) & (sides[..., 1] < height))
    if obstacles.shape[-2]:
        on = (sides[..., :, :, None, :] == obstacles[..., None, None, :, :]).all(axis=-1)
        inside &= ~on.any(axis=-1)
    return inside.sum(axis=-1)


class SidesTally:
    """Live evader-step counts by takeable sides (index 0-4), from ``evaluate``'s watch."""

    def __init__(self, scenario: Scenario):
        self.width, self.height = scenario.width, scenario.height
        self.count = np.zeros(5, np.int64)

    def watch(self, obs: np.ndarray, live: np.ndarray, backend: Any) -> None:
        """``evaluation.StepWatch``: count the live evaders of the games still playing."""
        if not len(live):
            return
        game = getattr(backend, "game", backend)  # the MuJoCo backend's referee holds the cells
        obstacles = np.concatenate([game.static_obstacles[live],
                                    game.dynamic_obstacles[live]], axis=1)
        sides = takeable_sides(game.evaders[live], obstacles, self.width, self.height)
        self.count += np.bincount(sides[game.alive[live]], minlength=5)


def evader_sides(policy: Policy | str, scenario: Scenario,
                 episodes: int = 100, seeds: str = "evaluation", backend: str = "grid",
                 num_envs: int | None = None, reset_options: dict | None = None,
                 **backend_options: Any) -> dict[str, Any]:
    """Live evader-steps by takeable sides over ``episodes`` noise-free episodes of the
    ``seeds`` block (as ``evaluation.evaluate``, ``reset_options`` included).

    Returns ``{"policy", "scenario" (its fields), "backend", "seeds", "first_seed",
    "episodes", "success_rate", "evader_steps", "share_by_sides" (list of 5: the share of
    evader-steps with 0..4 takeable sides), "catchable_share"}``; ``catchable_share`` is
    the share with at least ``k`` takeable sides under ``capture = "surround"`` without
    ``walls_count`` (None otherwise: one pursuer on any side, or the walls, make up the
    rest)."""
    sc = scenario
    tally = SidesTally(sc)  # evaluate checks the episodes, seeds and policy
    result = evaluate(policy, sc, episodes=episodes, backend=backend, seeds=seeds,
                      num_envs=num_envs, reset_options=reset_options, watch=tally.watch,
                      **backend_options)
    total = int(tally.count.sum())
    share = (tally.count / max(total, 1)).tolist()
    catchable = (float(sum(share[sc.k:])) if sc.capture == "surround" and not sc.walls_count
                 else None)
    return {"policy": result.policy, "scenario": result.scenario, "backend": backend,
            "seeds": seeds, "first_seed": result.first_seed, "episodes": episodes,
            "success_rate": result.success_rate, "evader_steps": total,
            "share_by_sides": share, "catchable_share": catchable}
