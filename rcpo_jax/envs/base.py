"""The environment interface: a static env object, a Timestep pytree, auto-reset and episode stats.

An environment implements two pure functions on its own state:

    init(key) -> (env_state, obs)
    transition(env_state, action) -> (env_state, obs, reward, cost, terminated)

and `Env` supplies everything else in one place: `reset(key) -> Timestep` and
`step(timestep, action) -> Timestep`, with truncation at `max_episode_steps`, episode
statistics and auto-reset. The RNG key for resets travels inside the Timestep, so
`step` takes no key. The cost is a named field of every Timestep, beside the reward.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EpisodeStats:
    """Totals of one episode: return, cost sum and length."""

    episode_return: jax.Array
    episode_cost: jax.Array
    episode_length: jax.Array

    @classmethod
    def zeros(cls, cost_shape: tuple[int, ...] = ()) -> EpisodeStats:
        return cls(jnp.float32(0.0), jnp.zeros(cost_shape, jnp.float32), jnp.int32(0))


@struct.dataclass
class Timestep:
    """What one env step returns; everything is traced.

    `obs` is the observation to act on next (after an auto-reset when the episode ended);
    `final_obs` is the observation the transition produced, before any reset, which is what
    a truncated episode bootstraps from. `episode` holds the running totals of the current
    episode (zero right after a reset); `finished` holds the totals of the episode that
    ended at this step and is meaningful only where `done`.
    """

    env_state: Any
    obs: jax.Array
    reward: jax.Array
    cost: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    final_obs: jax.Array
    episode: EpisodeStats
    finished: EpisodeStats
    key: jax.Array

    @property
    def done(self) -> jax.Array:
        return jnp.logical_or(self.terminated, self.truncated)


def _shared_buffers(node: Any) -> bool:
    """MuJoCo Warp's own part of an mjx.Data (`Data._impl` with impl='warp'): buffers that
    MuJoCo Warp shares among all the worlds of a call and refills on every step."""
    return type(node).__name__ == "DataWarp"


def take_members(tree: Any, index: Any) -> Any:
    """`x[index]` of every leaf of a member-stacked tree (a sweep's TrainState): one member
    (an int) or several (a slice). MuJoCo Warp's shared buffers come out of a vmap without
    the member axis (one buffer for every world of the call) and are kept whole; they hold
    nothing between steps (`tree_select`)."""
    return jax.tree.map(
        lambda x: x if _shared_buffers(x) else x[index], tree, is_leaf=_shared_buffers
    )


def tree_select(pred: jax.Array, on_true: Any, on_false: Any) -> Any:
    """Elementwise `where` over two pytrees of the same structure, with a scalar predicate.

    MuJoCo Warp's shared buffers are not one world's to select: `on_false`'s are kept
    (selecting them per world under a vmap would give each world a copy of the buffer).
    Every step recomputes them from the state (qpos, qvel, ctrl, ...), which is selected.
    """
    return jax.tree.map(
        lambda a, b: b if _shared_buffers(a) else jnp.where(pred, a, b),
        on_true,
        on_false,
        is_leaf=_shared_buffers,
    )


@dataclasses.dataclass(frozen=True)
class Env:
    """Base class of every environment. Subclasses are frozen dataclasses of static parameters."""

    max_episode_steps: int = 1000

    observation_size: ClassVar[int] = 0
    action_size: ClassVar[int] = 0
    discrete: ClassVar[bool] = False
    # Several constraints: `transition` returns a cost vector [num_costs] and the default
    # limit is a tuple of that length; with one, the cost is a scalar.
    num_costs: ClassVar[int] = 1
    default_cost_limit: ClassVar[float | tuple[float, ...]] = 0.0
    # What steps the dynamics (reported by evaluation): "jax" for envs written in plain JAX,
    # "mjx" for MuJoCo MJX ones, "brax-<backend>" for Brax pipelines.
    simulator: ClassVar[str] = "jax"

    @property
    def cost_shape(self) -> tuple[int, ...]:
        """The shape of one step's cost: () for one constraint, (num_costs,) for several."""
        return () if self.num_costs == 1 else (self.num_costs,)

    def init(self, key: jax.Array) -> tuple[Any, jax.Array]:
        """A fresh env state and its observation."""
        raise NotImplementedError

    @property
    def frame_seconds(self) -> float:
        """Simulated seconds per step (a rendered episode plays at this rate)."""
        raise NotImplementedError(f"{type(self).__name__} does not say its frame time")

    def render_state(self, timestep: Timestep) -> Any:
        """What a frame of this step needs, taken from the Timestep after it (traced)."""
        raise NotImplementedError(f"{type(self).__name__} cannot render")

    def render_frames(self, states: Any, width: int, height: int) -> list:
        """PIL images, one per recorded `render_state` (`[T, ...]`, numpy)."""
        raise NotImplementedError(f"{type(self).__name__} cannot render")

    def check_render(self, width: int, height: int) -> None:
        """Raise now if `render_frames` could not draw (no OpenGL context): before a rollout."""

    def reference(self) -> tuple[str, dict[str, Any]]:
        """The same task on a reference simulator: a Gymnasium id and its `make` keywords.

        `evaluate(..., simulator="mujoco")` runs trained policies there (see
        `rcpo_jax.reference`); an env without one cannot be evaluated that way.
        """
        raise NotImplementedError(f"{type(self).__name__} has no reference simulator")

    def reference_action(self, action: jax.Array) -> jax.Array:
        """What the reference simulator is sent for `action`: clipped to [-1, 1] by default."""
        return jnp.clip(action, -1.0, 1.0)

    def reference_cost(self, action: jax.Array, info: dict[str, Any]) -> jax.Array:
        """This env's cost of one reference step, from the action sent and Gymnasium's `info`."""
        raise NotImplementedError(f"{type(self).__name__} has no reference simulator")

    def reference_reset(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(The env's own running state, the policy's observation) at the start of a reference
        episode whose simulator observed `obs`: none and `obs` itself, unless a transform
        (`rcpo_jax.envs.transforms`) adds a budget to them."""
        return jnp.zeros(self.cost_shape, jnp.float32), obs

    def reference_transition(
        self, budget: jax.Array, obs: jax.Array, reward: jax.Array, cost: jax.Array
    ) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
        """After a reference step that observed `obs`, `reward`, `cost`: (running state, the
        policy's observation, the reward counted, whether the env ends the episode), as
        `transition` does on the JAX side; unchanged unless a transform adds a budget."""
        return budget, obs, reward, jnp.bool_(False)

    def transition(self, env_state: Any, action: jax.Array) -> tuple[Any, jax.Array, ...]:
        """One step: (env_state, obs, reward, cost, terminated)."""
        raise NotImplementedError

    def reset(self, key: jax.Array) -> Timestep:
        """The first Timestep of an episode."""
        key, init_key = jax.random.split(key)
        env_state, obs = self.init(init_key)
        false = jnp.bool_(False)
        return Timestep(
            env_state=env_state,
            obs=obs,
            reward=jnp.float32(0.0),
            cost=jnp.zeros(self.cost_shape, jnp.float32),
            terminated=false,
            truncated=false,
            final_obs=obs,
            episode=EpisodeStats.zeros(self.cost_shape),
            finished=EpisodeStats.zeros(self.cost_shape),
            key=key,
        )

    def step(self, timestep: Timestep, action: jax.Array) -> Timestep:
        """Advance one step; a finished episode is auto-reset, its totals kept in `finished`."""
        env_state, obs, reward, cost, terminated = self.transition(timestep.env_state, action)
        reward = jnp.asarray(reward, jnp.float32)
        cost = jnp.asarray(cost, jnp.float32).reshape(self.cost_shape)
        episode = EpisodeStats(
            episode_return=timestep.episode.episode_return + reward,
            episode_cost=timestep.episode.episode_cost + cost,
            episode_length=timestep.episode.episode_length + 1,
        )
        truncated = episode.episode_length >= self.max_episode_steps
        done = jnp.logical_or(terminated, truncated)
        key, reset_key = jax.random.split(timestep.key)
        reset_state, reset_obs = self.init(reset_key)
        return Timestep(
            env_state=tree_select(done, reset_state, env_state),
            obs=jnp.where(done, reset_obs, obs),
            reward=reward,
            cost=cost,
            terminated=jnp.asarray(terminated, jnp.bool_),
            truncated=truncated,
            final_obs=obs,
            episode=tree_select(done, EpisodeStats.zeros(self.cost_shape), episode),
            finished=episode,
            key=key,
        )
