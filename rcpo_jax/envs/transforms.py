"""Env transforms any env gets: Saute's safety-budget state, and early termination on a budget.

Both wrap an `Env` in another `Env` (its own state is the inner state plus the budget's), so
auto-reset, truncation and episode totals stay in `Env.step`. The budget is `cost_limit`
per step, `cost_limit * max_episode_steps` over an episode (OmniSafe's 25 of 1000 steps on
the velocity tasks is the default 0.025 per step here); the numbers may be traced.

- `Saute` (Sootla et al., ICML 2022, as OmniSafe's SauteAdapter): the observation gets the
  normalised remaining budget `z` (1 at reset, one entry per constraint),
  `z <- (z - c / B) / saute_gamma` with `B = cost_limit (1 - g^L) / (1 - g)` (L the episode
  limit), and the reward becomes `saute_unsafe_reward` on a step after which some `z <= 0`.
  The episode totals keep the task's reward, so returns stay comparable.
- `EarlyTerminated` (Sun et al. 2021, as OmniSafe's EarlyTerminatedAdapter): the episode
  terminates, with reward 0 for the step, once its cost sum exceeds the episode budget.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from rcpo_jax.envs.base import Env, Timestep

TRANSFORMS = ("none", "saute", "early_terminated")


@struct.dataclass
class BudgetState:
    """The inner env's state and the budget's running quantity (per constraint)."""

    inner: Any
    budget: jax.Array  # Saute: the remaining budget z; early termination: the cost sum


@dataclasses.dataclass(frozen=True)
class _Wrapper(Env):
    """An env around `inner`, with its sizes, episode limit, rendering, cost shape and
    reference simulator; a subclass says how a step spends the budget (`start`, `spend`)
    and what the policy observes of it (`observe`), once for both simulators."""

    inner: Env = None
    cost_limit: Any = 0.0  # per step; scalar or `[num_costs]`

    @property
    def observation_size(self) -> int:
        return self.inner.observation_size

    @property
    def action_size(self) -> int:
        return self.inner.action_size

    @property
    def discrete(self) -> bool:
        return self.inner.discrete

    @property
    def num_costs(self) -> int:
        return self.inner.num_costs

    @property
    def simulator(self) -> str:
        return self.inner.simulator

    @property
    def frame_seconds(self) -> float:
        return self.inner.frame_seconds

    def _limit(self) -> jax.Array:
        return jnp.broadcast_to(jnp.asarray(self.cost_limit, jnp.float32), self.cost_shape)

    def start(self) -> jax.Array:
        """The budget's quantity at an episode's start."""
        raise NotImplementedError

    def observe(self, obs: jax.Array, budget: jax.Array) -> jax.Array:
        """The policy's observation of the inner env's `obs` under `budget`."""
        return obs

    def spend(self, budget: jax.Array, cost: jax.Array, reward: jax.Array):
        """(budget after a step of `cost`, the reward the step counts, whether it ends)."""
        raise NotImplementedError

    def init(self, key: jax.Array):
        state, obs = self.inner.init(key)
        budget, obs = self.reference_reset(obs)
        return BudgetState(state, budget), obs

    def transition(self, env_state: BudgetState, action: jax.Array):
        """The inner step, then the budget's (`reference_transition`, as on MuJoCo C)."""
        state, obs, reward, cost, terminated = self.inner.transition(env_state.inner, action)
        cost = jnp.asarray(cost, jnp.float32).reshape(self.cost_shape)
        budget, obs, reward, ends = self.reference_transition(env_state.budget, obs, reward, cost)
        return BudgetState(state, budget), obs, reward, cost, terminated | ends

    def reference(self) -> tuple[str, dict[str, Any]]:
        return self.inner.reference()

    def reference_action(self, action: jax.Array) -> jax.Array:
        return self.inner.reference_action(action)

    def reference_cost(self, action: jax.Array, info: dict[str, Any]) -> jax.Array:
        return self.inner.reference_cost(action, info)

    def reference_reset(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        budget = self.start()
        return budget, self.observe(obs, budget)

    def reference_transition(self, budget, obs, reward, cost):
        cost = jnp.asarray(cost, jnp.float32).reshape(self.cost_shape)
        budget, reward, ends = self.spend(budget, cost, reward)
        return budget, self.observe(obs, budget), reward, ends

    def inner_timestep(self, timestep: Timestep) -> Timestep:
        """The inner env's view of a Timestep (its own state and observations)."""
        size = self.inner.observation_size
        return timestep.replace(
            env_state=timestep.env_state.inner,
            obs=timestep.obs[..., :size],
            final_obs=timestep.final_obs[..., :size],
        )

    def render_state(self, timestep: Timestep) -> Any:
        return self.inner.render_state(self.inner_timestep(timestep))

    def render_frames(self, states: Any, width: int, height: int) -> list:
        return self.inner.render_frames(states, width, height)

    def check_render(self, width: int, height: int) -> None:
        self.inner.check_render(width, height)


@dataclasses.dataclass(frozen=True)
class Saute(_Wrapper):
    """Saute RL's budget-augmented env (see the module docstring)."""

    saute_gamma: Any = 0.999
    unsafe_reward: Any = -1.0

    @property
    def observation_size(self) -> int:
        return self.inner.observation_size + self.inner.num_costs

    def episode_budget(self) -> jax.Array:
        """`B = cost_limit * (1 - g^L) / (1 - g)`, the discounted budget (`cost_limit * L` at 1)."""
        g = jnp.asarray(self.saute_gamma, jnp.float32)
        steps = self.max_episode_steps
        safe_g = jnp.where(g < 1.0, g, 0.5)
        discounted = jnp.where(g < 1.0, (1.0 - safe_g**steps) / (1.0 - safe_g), float(steps))
        return self._limit() * discounted

    def start(self) -> jax.Array:
        return jnp.ones(self.cost_shape, jnp.float32)  # z: the whole budget left

    def observe(self, obs: jax.Array, budget: jax.Array) -> jax.Array:
        return jnp.concatenate([obs, jnp.reshape(budget, (-1,))], axis=-1)

    def spend(self, budget, cost, reward):
        """z <- (z - c / B) / saute_gamma; the task's reward (reshaped in `step` only)."""
        return (budget - cost / self.episode_budget()) / self.saute_gamma, reward, jnp.bool_(False)

    def step(self, timestep: Timestep, action: jax.Array) -> Timestep:
        """`Env.step` (episode totals of the task's reward), then the reshaped reward."""
        next_timestep = super().step(timestep, action)
        z = next_timestep.final_obs[self.inner.observation_size :]  # after this step, pre-reset
        safe = jnp.all(z > 0)
        reward = jnp.where(safe, next_timestep.reward, jnp.float32(self.unsafe_reward))
        return next_timestep.replace(reward=reward.astype(jnp.float32))


@dataclasses.dataclass(frozen=True)
class EarlyTerminated(_Wrapper):
    """The episode ends once its cost sum exceeds `cost_limit * max_episode_steps`."""

    def start(self) -> jax.Array:
        return jnp.zeros(self.cost_shape, jnp.float32)  # the cost spent so far

    def inner_timestep(self, timestep: Timestep) -> Timestep:
        return timestep.replace(env_state=timestep.env_state.inner)

    def spend(self, budget, cost, reward):
        """The cost sum; past the episode budget the step's reward is 0 and the episode ends."""
        spent = budget + cost
        exhausted = jnp.any(spent > self._limit() * self.max_episode_steps)
        return spent, jnp.where(exhausted, 0.0, reward), exhausted


def wrap(env: Env, transform: str, cost_limit: Any, saute_gamma: Any, unsafe_reward: Any) -> Env:
    """`env` under `transform` (one of TRANSFORMS), with its numbers (floats or traced)."""
    common = dict(inner=env, max_episode_steps=env.max_episode_steps, cost_limit=cost_limit)
    if transform == "none":
        return env
    if transform == "saute":
        return Saute(**common, saute_gamma=saute_gamma, unsafe_reward=unsafe_reward)
    if transform == "early_terminated":
        return EarlyTerminated(**common)
    raise ValueError(f"env_transform: must be one of {TRANSFORMS} (got {transform!r})")
