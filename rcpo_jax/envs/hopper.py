"""Hopper on MJX: Safety-Gymnasium's SafetyHopperVelocity-v1 (Gymnasium's Hopper-v4).

Also what Hopper and Walker2d share (`PlanarVelocityTask`): robots in the x-z plane whose
root joints are (x, z, angle), observed without x and with velocities clipped to +-10.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.locomotion import VelocityTask


def within(x: jax.Array, bounds: tuple[float, float]) -> jax.Array:
    """`low < x < high`, elementwise (Gymnasium's open health intervals)."""
    return (bounds[0] < x) & (x < bounds[1])


@dataclasses.dataclass(frozen=True)
class PlanarVelocityTask(VelocityTask):
    """A planar robot (root x, z, angle): observes `qpos[1:]` and `clip(qvel, -10, 10)`.

    Its velocity is the root's along x; healthy while the torso's height `qpos[1]` lies in
    `healthy_z_range` and its angle `qpos[2]` in `healthy_angle_range` (open intervals).
    """

    frame_skip: int = 4
    reset_noise_scale: float = 5e-3
    ctrl_cost_weight: float = 1e-3
    healthy_reward: float = 1.0
    healthy_z_range: tuple[float, float] = (0.7, float("inf"))  # Hopper's
    healthy_angle_range: tuple[float, float] = (-0.2, 0.2)

    reference_fields: ClassVar[tuple[str, ...]] = (
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "healthy_angle_range",
        "reset_noise_scale",
    )

    def observe(self, data) -> jax.Array:
        velocity = jnp.clip(data.qvel, -10.0, 10.0)
        return jnp.concatenate([data.qpos[1:], velocity]).astype(jnp.float32)

    def position(self, data) -> jax.Array:
        return data.qpos[:1]

    def is_healthy(self, data) -> jax.Array:
        z, angle = data.qpos[1], data.qpos[2]
        return within(z, self.healthy_z_range) & within(angle, self.healthy_angle_range)


@dataclasses.dataclass(frozen=True)
class HopperVelocity(PlanarVelocityTask):
    """Hopper-v4: 11 observations, 3 actions; cost 1 where the x-velocity exceeds 0.7402.

    Healthy also needs every entry of `(qpos, qvel)[2:]` inside `healthy_state_range`
    (open, as v4). Solver: 4 Newton iterations, 8 line-search iterations; on MuJoCo C they
    give the XML solver's trajectory exactly (1 / 4 is 9e-5 off after 10 steps); MJX's
    float32 parity is in docs/velocity-suite.md.
    """

    healthy_state_range: tuple[float, float] = (-100.0, 100.0)
    velocity_threshold: float = 0.7402
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 11
    action_size: ClassVar[int] = 3
    xml_file: ClassVar[str] = "hopper.xml"
    reference_id: ClassVar[str] = "Hopper-v4"
    reference_fields: ClassVar[tuple[str, ...]] = (
        *PlanarVelocityTask.reference_fields,
        "healthy_state_range",
    )

    def is_healthy(self, data) -> jax.Array:
        state = jnp.concatenate([data.qpos, data.qvel])[2:]
        return super().is_healthy(data) & within(state, self.healthy_state_range).all()
