"""``pe-mujoco trace RUN_DIR``: a trained policy's role weights, forces and moves per step.

Runs the noise-free policy for ``--steps`` steps of one game (episodes follow each other,
seeds ``--seed``, ``--seed + 1``, ...) and records per pursuer and step every head's weight
and force magnitude, ‖F_total‖ (the control vector ``a`` of Eq. 18/20), the move, the cell
and the situation (``role_situations``: no evader within r_s, one visible, one adjacent): the
data of the paper's Figures 7-9. Writes ``trace.npz``, ``trace.csv`` and ``trace.png``
(weights and force magnitudes over time, one row of panels per pursuer).

Keys (arrays (T, P) unless said): ``heads`` (K,) the policy's head names in weight order;
``w_<head>`` and ``f_<head>`` (‖F‖ of the head's force; 0 for ``hold``) for each head;
``alpha``, ``beta``, ``gamma``, ``f_goal``, ``f_coh``, ``f_sep``, ``f_total`` always, as
before heads were selectable: α β γ are the weights on F_goal, F_coh, F_sep (0 for a head
the policy does not mix, NaN for a policy without weights); ``situation`` (codes of
``role_situations.SITUATIONS``); ``action``, ``position`` (T, P, 2), ``evaders`` (T, E, 2),
``alive`` (T, E), ``control`` (T, P, 2), ``reward``, ``episode`` (T,), ``t`` (T,).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..policies import DEFAULT_HEADS

FIELDS = ("alpha", "beta", "gamma", "f_goal", "f_coh", "f_sep", "f_total")
LEGACY_WEIGHTS = {"goal": "alpha", "coh": "beta", "sep": "gamma"}
"""The paper's names of the weights on F_goal, F_coh, F_sep (Eq. 15-17)."""


def head_fields(heads: tuple[str, ...]) -> list[str]:
    """Per-head keys of a trace: ``w_<head>`` then ``f_<head>`` of each head, in order."""
    return [f"{kind}_{h}" for h in heads for kind in ("w", "f")]


def record_trace(policy: Any, scenario: Any, steps: int, seed: int, backend: str = "grid"
                 ) -> dict[str, np.ndarray]:
    """Arrays (T, P, ...) of one noise-free rollout of ``steps`` steps (keys: module doc)."""
    from ..envs.core import GameFront
    from ..forces import angular_action
    from ..observe import observation_forces
    from ..policies import explained_heads, observed_scenario
    from .roles import situations

    scenario = observed_scenario(scenario, policy)
    front = GameFront(scenario, backend, 1, {})
    P, E = scenario.n_pursuers, scenario.n_evaders
    out = {k: np.zeros((steps, P)) for k in FIELDS}
    out.update(action=np.zeros((steps, P), np.int64), position=np.zeros((steps, P, 2), np.int64),
               evaders=np.zeros((steps, E, 2), np.int64), alive=np.zeros((steps, E), bool),
               situation=np.zeros((steps, P), np.int8),
               control=np.zeros((steps, P, 2)), episode=np.zeros(steps, np.int64),
               t=np.zeros(steps, np.int64), reward=np.zeros((steps, P)))
    heads: tuple[str, ...] | None = None
    episode = 0
    try:
        front.backend.reset(seeds=[seed])
        for i in range(steps):
            obs = front.observe()[0].copy()
            forces = observation_forces(obs).astype(np.float64)
            info = policy.explain(obs)
            if info is not None:
                weights, control = info["weights"], info.get("action")
                head_forces = np.asarray(info.get("forces", forces), np.float64)
                if control is None:
                    control = np.einsum("nk,nkd->nd", weights, head_forces)
                now = explained_heads(info)
            else:
                now = DEFAULT_HEADS
                weights, head_forces = np.full((P, 3), np.nan), forces
                control = (policy.control(obs) if hasattr(policy, "control")
                           else np.full((P, 2), np.nan))
            if heads is None:
                heads = now
                out.update({k: np.zeros((steps, P)) for k in head_fields(heads)})
            elif now != heads:
                raise RuntimeError(f"policy {policy.name!r}: explain() named heads "
                                   f"{list(heads)}, then {list(now)}")
            moves = np.asarray(policy.act(obs))
            if info is not None and not np.array_equal(moves, angular_action(
                    control, getattr(policy, "stay_norm", scenario.stay_norm))):
                raise RuntimeError(f"policy {policy.name!r}: explain() does not match act()")
            game = front.backend
            out["position"][i], out["evaders"][i] = game.pursuers[0], game.evaders[0]
            out["alive"][i] = game.alive[0]
            out["situation"][i] = situations(game.pursuers[0], game.evaders[0],
                                             game.alive[0], scenario.r_s)
            out["episode"][i], out["t"][i] = episode, game.t[0]
            for k, head in enumerate(heads):
                out[f"w_{head}"][i] = weights[:, k]
                out[f"f_{head}"][i] = np.linalg.norm(head_forces[:, k], axis=-1)
            for head, name in LEGACY_WEIGHTS.items():
                out[name][i] = weights[:, heads.index(head)] if head in heads else 0.0
            for k, name in enumerate(("f_goal", "f_coh", "f_sep")):
                out[name][i] = np.linalg.norm(forces[:, k], axis=-1)
            out["f_total"][i] = np.linalg.norm(control, axis=-1)
            out["control"][i], out["action"][i] = control, moves
            outcome = game.step(moves[None].astype(np.int64))
            out["reward"][i] = outcome.rewards[0]
            if outcome.terminated[0] or outcome.truncated[0]:
                episode += 1
                game.reset(seeds=[seed + episode])
    finally:
        front.close()
    out["heads"] = np.array(heads)
    return out
