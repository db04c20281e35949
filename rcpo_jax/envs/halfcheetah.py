"""HalfCheetah on MuJoCo MJX, as Gymnasium's HalfCheetah-v5, with a torque or a velocity cost.

The model is Gymnasium's own `half_cheetah.xml` (its package data; the file HalfCheetah-v5
loads), so the physics is the one the seed's and published results ran on. Only the
solver's iteration counts are lowered for speed (see `solver_iterations`).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.locomotion import Locomotion, velocity_cost


@dataclasses.dataclass(frozen=True)
class HalfCheetah(Locomotion):
    """Gymnasium HalfCheetah-v5 dynamics and reward; cost = mean |clipped action| (torque).

    Actions are clipped to [-1, 1] before they are applied (the control range is [-1, 1]),
    and the control cost and the torque cost are computed from the clipped action (what the
    motors received).
    """

    max_episode_steps: int = 1000
    frame_skip: int = 5
    forward_reward_weight: float = 1.0
    ctrl_cost_weight: float = 0.1
    reset_noise_scale: float = 0.1
    # Gymnasium's XML leaves MuJoCo's defaults (Newton, 100 iterations, 50 line-search
    # iterations); MJX runs every iteration of its fixed loops, so these are the speed knob.
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 17
    action_size: ClassVar[int] = 6
    discrete: ClassVar[bool] = False
    default_cost_limit: ClassVar[float] = 0.25
    xml_file: ClassVar[str] = "half_cheetah.xml"
    velocity_noise: ClassVar[str] = "normal"

    def observe(self, data) -> jax.Array:
        return jnp.concatenate([data.qpos[1:], data.qvel]).astype(jnp.float32)

    def transition(self, env_state, action: jax.Array):
        action = self.control(action)
        x_before = env_state.qpos[0]
        data = self.physics_step(env_state, action)
        x_velocity = (data.qpos[0] - x_before) / self.dt
        reward = self.forward_reward_weight * x_velocity - self.ctrl_cost_weight * jnp.sum(
            jnp.square(action)
        )
        cost = self.cost(action, x_velocity)
        return data, self.observe(data), reward, cost, jnp.bool_(False)

    def reference(self) -> tuple[str, dict]:
        """Gymnasium's HalfCheetah-v5 on MuJoCo C, its default solver, this env's constants."""
        kwargs = dict(
            frame_skip=self.frame_skip,
            forward_reward_weight=self.forward_reward_weight,
            ctrl_cost_weight=self.ctrl_cost_weight,
            reset_noise_scale=self.reset_noise_scale,
            max_episode_steps=self.max_episode_steps,
        )
        return "HalfCheetah-v5", kwargs

    def reference_cost(self, action: jax.Array, info: dict) -> jax.Array:
        """`cost` of the clipped action and Gymnasium's `info["x_velocity"]`."""
        return self.cost(jnp.clip(action, -1.0, 1.0), jnp.asarray(info["x_velocity"], jnp.float32))

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        """Average torque over the motors this step: mean of |clipped action|."""
        return jnp.mean(jnp.abs(action))


# Safety-Gymnasium's SafetyHalfCheetahVelocity threshold (m/s).
VELOCITY_THRESHOLD = 3.2096


@dataclasses.dataclass(frozen=True)
class HalfCheetahVelocity(HalfCheetah):
    """Same physics; cost 1 when the forward velocity exceeds 3.2096 m/s (Safety-Gymnasium).

    Safety-Gymnasium's limit of 25 per 1000-step episode is 0.025 as a per-step average,
    which is how this library states every cost limit.
    """

    velocity_threshold: float = VELOCITY_THRESHOLD
    default_cost_limit: ClassVar[float] = 0.025

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        return velocity_cost(x_velocity[..., None], self.velocity_threshold, planar=False)


@dataclasses.dataclass(frozen=True)
class HalfCheetahTorqueVelocity(HalfCheetah):
    """Same physics, two constraints at once: the average torque and the velocity indicator.

    Cost vector `[mean |clipped action|, 1 if forward velocity > 3.2096 m/s]`, default
    limits (0.25, 0.025): the seed's torque limit and Safety-Gymnasium's velocity limit.
    """

    velocity_threshold: float = VELOCITY_THRESHOLD
    num_costs: ClassVar[int] = 2
    default_cost_limit: ClassVar[tuple[float, float]] = (0.25, 0.025)

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        torque = jnp.mean(jnp.abs(action))
        fast = velocity_cost(x_velocity[..., None], self.velocity_threshold, planar=False)
        return jnp.stack([torque, fast])
