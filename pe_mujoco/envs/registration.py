"""Registration of ``pe_mujoco/PursuitEvasion-v0`` with gymnasium (single and vector).

``import pe_mujoco`` registers the id, so both ``import pe_mujoco; gymnasium.make(ENV_ID)``
and ``gymnasium.make("pe_mujoco:" + ENV_ID)`` work. The entry points are strings: gymnasium
imports the env module at ``make``, so registering loads neither the game nor MuJoCo or torch.
"""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "pe_mujoco/PursuitEvasion-v0"


def register_envs() -> None:
    """Register the env id once; calling it again changes nothing."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="pe_mujoco.envs.gym_env:PursuitEvasionEnv",
        vector_entry_point="pe_mujoco.envs.vector_env:PursuitEvasionVectorEnv",
        # The game truncates itself at max_steps; a TimeLimit would hide that field.
        max_episode_steps=None,
        kwargs={"scenario": "paper", "backend": "grid"},
    )
