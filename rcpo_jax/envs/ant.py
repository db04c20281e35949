"""Ant on MJX: Safety-Gymnasium's SafetyAntVelocity-v1 (Gymnasium's Ant-v4)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.locomotion import VelocityTask


@dataclasses.dataclass(frozen=True)
class AntVelocity(VelocityTask):
    """Ant-v4 without contact forces: observes `qpos[2:]` and `qvel` (27); planar speed cost.

    Cost 1 where sqrt(vx^2 + vy^2) > 2.6222, the velocity being the torso body's position
    (`xpos`, as MuJoCo leaves it after the last substep) over the step. Healthy while the
    state is finite and the torso's height `qpos[2]` lies in `healthy_z_range` (closed, as
    v4). Reset velocities are `reset_noise_scale` x standard normal. Ant-v4's forward reward
    is the x-velocity itself (it has no `forward_reward_weight`). Solver: 8 Newton
    iterations, 8 line-search iterations.
    """

    reset_noise_scale: float = 0.1
    ctrl_cost_weight: float = 0.5
    healthy_reward: float = 1.0
    healthy_z_range: tuple[float, float] = (0.2, 1.0)
    velocity_threshold: float = 2.6222
    # MuJoCo C itself needs 8 Newton iterations to reach its converged solution here (4 / 8
    # leaves 1.5e-3 after 5 steps, 2.75 after 30: docs/velocity-suite.md).
    solver_iterations: int = 8
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 27
    action_size: ClassVar[int] = 8
    xml_file: ClassVar[str] = "ant.xml"
    velocity_noise: ClassVar[str] = "normal"
    reset_forward: ClassVar[bool] = True
    planar: ClassVar[bool] = True
    reference_id: ClassVar[str] = "Ant-v4"
    reference_fields: ClassVar[tuple[str, ...]] = (
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "reset_noise_scale",
    )
    torso: ClassVar[int] = 1  # body id of "torso" in ant.xml

    def __post_init__(self) -> None:
        if self.forward_reward_weight != 1.0:
            raise ValueError(
                "forward_reward_weight: Ant-v4's forward reward is the x-velocity itself; "
                f"must be 1.0 (got {self.forward_reward_weight!r})"
            )
        super().__post_init__()

    def observe(self, data) -> jax.Array:
        return jnp.concatenate([data.qpos[2:], data.qvel]).astype(jnp.float32)

    def position(self, data) -> jax.Array:
        return data.xpos[self.torso, :2]

    def is_healthy(self, data) -> jax.Array:
        finite = jnp.isfinite(data.qpos).all() & jnp.isfinite(data.qvel).all()
        z = data.qpos[2]
        low, high = self.healthy_z_range
        return finite & (low <= z) & (z <= high)
