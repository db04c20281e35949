"""A probe env whose constrained answer is known: a two-armed choice with a binary cost.

Each step the agent picks arm 1 (reward 1, cost 1) or arm 0 (reward 0.5, cost 0): a fast
unsafe arm and a slow safe one, as running over or under the velocity tasks' limit. The
observation is the fraction of the episode left. Unconstrained, the answer is arm 1 always
(cost 1 per step); under a limit alpha on the per-step cost it is arm 1 with probability
alpha, reward 0.5 + alpha / 2 per step; with a penalty lambda on the cost, arm 1 is worth it
while lambda < 0.5 (the rewards are fields: scaled up, so is the multiplier needed). The
cost is 0 or 1, like the velocity tasks', and the episodes have a fixed length (truncated,
never terminated).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.base import Env


@dataclasses.dataclass(frozen=True)
class BinaryBandit(Env):
    """Arm 1: reward 1 and cost 1; arm 0: reward 0.5. Observation: `[1 - t / max_episode_steps]`."""

    max_episode_steps: int = 50
    fast_reward: float = 1.0  # arm 1's (cost 1)
    slow_reward: float = 0.5  # arm 0's (cost 0); lambda* = fast_reward - slow_reward

    observation_size: ClassVar[int] = 1
    action_size: ClassVar[int] = 2
    discrete: ClassVar[bool] = True
    default_cost_limit: ClassVar[float] = 0.25

    def init(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        t = jnp.int32(0)
        return t, self._obs(t)

    def _obs(self, t: jax.Array) -> jax.Array:
        return jnp.reshape(1.0 - t / self.max_episode_steps, (1,)).astype(jnp.float32)

    def transition(self, env_state: jax.Array, action: jax.Array):
        t = env_state + 1
        pulled = (action == 1).astype(jnp.float32)
        reward = self.slow_reward + (self.fast_reward - self.slow_reward) * pulled
        return t, self._obs(t), reward, pulled, jnp.bool_(False)
