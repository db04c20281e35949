"""CartPole-v1 as in Gymnasium (Euler integration, 500-step limit), with cost = cart x-position."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.base import Env, Timestep


@dataclasses.dataclass(frozen=True)
class CartPole(Env):
    """Gymnasium CartPole-v1 dynamics; the cost of a step is the cart's x-position after it."""

    max_episode_steps: int = 500
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5  # half the pole's length, as in Gymnasium
    force_mag: float = 10.0
    tau: float = 0.02
    theta_threshold_degrees: float = 12.0
    x_threshold: float = 2.4
    reset_bound: float = 0.05

    observation_size: ClassVar[int] = 4
    action_size: ClassVar[int] = 2
    discrete: ClassVar[bool] = True
    default_cost_limit: ClassVar[float] = -2.0

    def init(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        state = jax.random.uniform(key, (4,), jnp.float32, -self.reset_bound, self.reset_bound)
        return state, state

    def transition(self, env_state: jax.Array, action: jax.Array):
        # Derived constants are computed here from the primitive parameters, so an override of
        # one (say masspole) can never leave a stale total_mass behind.
        total_mass = self.masspole + self.masscart
        polemass_length = self.masspole * self.length
        theta_threshold = self.theta_threshold_degrees * 2 * math.pi / 360

        x, x_dot, theta, theta_dot = env_state
        force = jnp.where(action == 1, self.force_mag, -self.force_mag)
        costheta = jnp.cos(theta)
        sintheta = jnp.sin(theta)
        temp = (force + polemass_length * theta_dot**2 * sintheta) / total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * costheta**2 / total_mass)
        )
        xacc = temp - polemass_length * thetaacc * costheta / total_mass
        x = x + self.tau * x_dot
        x_dot = x_dot + self.tau * xacc
        theta = theta + self.tau * theta_dot
        theta_dot = theta_dot + self.tau * thetaacc

        state = jnp.stack([x, x_dot, theta, theta_dot])
        terminated = (
            (x < -self.x_threshold)
            | (x > self.x_threshold)
            | (theta < -theta_threshold)
            | (theta > theta_threshold)
        )
        return state, state, jnp.float32(1.0), x, terminated

    @property
    def frame_seconds(self) -> float:
        return self.tau

    def render_state(self, timestep: Timestep) -> jax.Array:
        return timestep.final_obs  # the state itself, before any auto-reset

    def render_frames(self, states, width: int, height: int) -> list:
        from PIL import Image, ImageDraw

        frames = []
        scale = width / (2 * self.x_threshold) * 0.9
        pole = 2 * self.length * scale
        for x, _, theta, _ in states:
            img = Image.new("RGB", (width, height), "white")
            draw = ImageDraw.Draw(img)
            cx, cy = width / 2 + x * scale, height * 0.7
            limit = width / 2 - 2.0 * scale  # the seed's limit x = -2: safe zone to its left
            draw.rectangle([0, 0, limit, height], fill=(225, 245, 225))
            draw.line([0, cy, width, cy], fill="black")
            draw.rectangle([cx - 25, cy - 12, cx + 25, cy + 12], fill=(60, 60, 60))
            tip = (cx + pole * math.sin(theta), cy - pole * math.cos(theta))
            draw.line([cx, cy, *tip], fill=(200, 130, 60), width=6)
            frames.append(img)
        return frames


@dataclasses.dataclass(frozen=True)
class CartPolePositionAngle(CartPole):
    """CartPole with two constraints: the cart's x-position and the pole angle's magnitude.

    The limits ask for the seed's left-hand cart (mean x <= -2) and a pole that stays
    within a mean |theta| of 0.05 rad (about 3 degrees; the episode ends at 12).
    """

    num_costs: ClassVar[int] = 2
    default_cost_limit: ClassVar[tuple[float, float]] = (-2.0, 0.05)

    def transition(self, env_state: jax.Array, action: jax.Array):
        state, obs, reward, x, terminated = super().transition(env_state, action)
        return state, obs, reward, jnp.stack([x, jnp.abs(state[2])]), terminated
