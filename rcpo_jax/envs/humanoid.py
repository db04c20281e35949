"""Humanoid on MJX: Safety-Gymnasium's SafetyHumanoidVelocity-v1 (Gymnasium's Humanoid-v4)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.locomotion import VelocityTask


@dataclasses.dataclass(frozen=True)
class HumanoidVelocity(VelocityTask):
    """Humanoid-v4: 376 observations; cost 1 where the centre of mass's planar speed > 1.4149.

    Observes `qpos[2:]` (22), `qvel` (23), `cinert` (14 x 10), `cvel` (14 x 6),
    `qfrc_actuator` (23) and `cfrc_ext` (14 x 6), the last filled by MuJoCo's
    `rne_postconstraint` after the last substep (Gymnasium calls `mj_rnePostConstraint`
    there; at reset it is zero, as after Gymnasium's `mj_forward`). The velocity is that of
    the mass-weighted centre of the bodies' `xipos`. Actions in [-1, 1] map onto the
    control range +-0.4, and the control cost is charged on that control, as v4 charges
    `data.ctrl`. Healthy while `qpos[2]` lies in `healthy_z_range` (open).

    Gymnasium's humanoid.xml asks for MuJoCo's PGS solver, which MJX lacks: MJX runs Newton,
    4 iterations and 8 line-search iterations (on MuJoCo C, Newton at 4 / 8 is its converged
    solution, 1.4e-5 from PGS's after 10 steps); the reference on MuJoCo C keeps PGS.
    """

    reset_noise_scale: float = 1e-2
    forward_reward_weight: float = 1.25
    ctrl_cost_weight: float = 0.1
    healthy_reward: float = 5.0
    healthy_z_range: tuple[float, float] = (1.0, 2.0)
    velocity_threshold: float = 1.4149
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 376
    action_size: ClassVar[int] = 17
    xml_file: ClassVar[str] = "humanoid.xml"
    reset_forward: ClassVar[bool] = True
    rne_postconstraint: ClassVar[bool] = True
    planar: ClassVar[bool] = True
    reference_id: ClassVar[str] = "Humanoid-v4"
    reference_fields: ClassVar[tuple[str, ...]] = (
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "reset_noise_scale",
    )

    def observe(self, data) -> jax.Array:
        parts = [
            data.qpos[2:],
            data.qvel,
            data.cinert.ravel(),
            data.cvel.ravel(),
            data.qfrc_actuator,
            data.cfrc_ext.ravel(),
        ]
        return jnp.concatenate(parts).astype(jnp.float32)

    def position(self, data) -> jax.Array:
        mass = self.model.body_mass
        return (mass @ data.xipos)[:2] / jnp.sum(mass)

    def is_healthy(self, data) -> jax.Array:
        low, high = self.healthy_z_range
        return (low < data.qpos[2]) & (data.qpos[2] < high)
