"""Walker2d on MJX: Safety-Gymnasium's SafetyWalker2dVelocity-v1 (Gymnasium's Walker2d-v4)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from rcpo_jax.envs.hopper import PlanarVelocityTask


@dataclasses.dataclass(frozen=True)
class Walker2dVelocity(PlanarVelocityTask):
    """Walker2d-v4: 17 observations, 6 actions; cost 1 where the x-velocity exceeds 2.3415.

    The model is Gymnasium's `walker2d.xml` (v4's; v5 has a file of its own). Solver: 4
    Newton iterations, 8 line-search iterations; on MuJoCo C they give the XML solver's
    trajectory exactly, where 2 / 4 is 2.0 off after 10 steps; MJX's float32 parity is in
    docs/velocity-suite.md.
    """

    healthy_z_range: tuple[float, float] = (0.8, 2.0)
    healthy_angle_range: tuple[float, float] = (-1.0, 1.0)
    velocity_threshold: float = 2.3415
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 17
    action_size: ClassVar[int] = 6
    xml_file: ClassVar[str] = "walker2d.xml"
    reference_id: ClassVar[str] = "Walker2d-v4"
