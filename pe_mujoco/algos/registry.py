"""The algorithm registry: a name -> ``(module, learner class, config class)``.

It sits below both the package's lazy names and the trainer, which resolves a name through
it, so neither imports the other. The modules are imported only when used (torch loads
slowly).
"""

from __future__ import annotations

ALGORITHMS: dict[str, tuple[str, str, str]] = {
    "mhddpg": ("pe_mujoco.algos.mhddpg", "MultiHeadDDPG", "MHDDPGConfig"),
    "ddpg": ("pe_mujoco.algos.ddpg", "DDPG", "DDPGConfig"),
    "ppo": ("pe_mujoco.algos.ppo", "PPO", "PPOConfig"),
    "dqn": ("pe_mujoco.algos.dqn", "DQN", "DQNConfig"),
}
