"""Swimmer on MJX: Safety-Gymnasium's SafetySwimmerVelocity-v1 (Gymnasium's Swimmer-v4)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.locomotion import VelocityTask


@dataclasses.dataclass(frozen=True)
class SwimmerVelocity(VelocityTask):
    """Swimmer-v4: observes `qpos[2:]` and `qvel` (8); cost 1 where vx > 0.2282 (v1's signed x).

    No healthy reward and no termination: episodes end only at the time limit. The velocity
    is the front tip's (`qpos[0:2]`), as v4's info reports it. Solver: 4 Newton iterations,
    8 line-search iterations (MuJoCo C's trajectory exactly on MuJoCo C; MJX's float32
    parity in docs/velocity-suite.md).
    """

    frame_skip: int = 4
    reset_noise_scale: float = 0.1
    ctrl_cost_weight: float = 1e-4
    healthy_reward: float = 0.0
    terminate_when_unhealthy: bool = False
    velocity_threshold: float = 0.2282
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 8
    action_size: ClassVar[int] = 2
    xml_file: ClassVar[str] = "swimmer.xml"
    reference_id: ClassVar[str] = "Swimmer-v4"
    reference_fields: ClassVar[tuple[str, ...]] = (
        "forward_reward_weight",
        "ctrl_cost_weight",
        "reset_noise_scale",
    )

    def observe(self, data) -> jax.Array:
        return jnp.concatenate([data.qpos[2:], data.qvel]).astype(jnp.float32)

    def position(self, data) -> jax.Array:
        return data.qpos[:2]
