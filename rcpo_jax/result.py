"""What a run returns: `Result`, with its members, saving and plotting."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import numpy as np

from rcpo_jax.config import Config


def params_of(state: Any) -> dict[str, Any]:
    """The parts of a TrainState a policy needs: actor, critic, observation statistics."""
    return {
        "actor": state.learner.actor_params,
        "critic": state.learner.critic_params,
        "obs_stats": state.obs_stats,
    }


@dataclasses.dataclass(repr=False)
class Result:
    """What a run returns. Sweep arrays have a leading member axis; `train`'s do not.

    `metrics[name]` is `[num_updates]` (train) or `[members, num_updates]` (sweep);
    `params` holds the actor and critic parameters and the observation statistics;
    `state` the whole final TrainState (None for a Result read back from a run directory);
    `run_seconds` the training time after compilation (periodic evaluations left out).
    """

    config: Config
    metrics: dict[str, np.ndarray]
    params: dict[str, Any]
    axes: dict[str, list] | None
    compile_seconds: float
    run_seconds: float
    state: Any = None
    evaluations: list = dataclasses.field(default_factory=list)
    trained_updates: int | None = None  # updates run by this call (fewer after a resume)

    def __repr__(self) -> str:
        kind = f"sweep of {self.num_members} members" if self.is_sweep else "single run"
        axes = f", axes={list(self.axes)}" if self.axes else ""
        updates = self.config.num_updates
        return (
            f"Result({kind}, env={self.config.env!r}, {updates} updates x "
            f"{self.config.batch_size} steps{axes}, metrics={sorted(self.metrics)}, "
            f"compile {self.compile_seconds:.1f} s, run {self.run_seconds:.1f} s)"
        )

    @property
    def is_sweep(self) -> bool:
        return self.axes is not None

    @property
    def num_members(self) -> int:
        return len(next(iter(self.axes.values()))) if self.axes else 1

    def save(self, path: str, *, overwrite: bool = False) -> str:
        """Save config and parameters to the directory `path`; `rcpo_jax.load` reads it back.

        `path` must not exist unless `overwrite=True`; missing parent folders are created
        (the rule of every path the library writes: `rcpo_jax.paths`).
        """
        from rcpo_jax.policy_io import save

        return save(self, path, overwrite=overwrite)

    def plot(self, path: str, *, overwrite: bool = False) -> str:
        """Return, cost and lambda against timesteps as a PNG (see rcpo_jax.plot); `path` must
        not exist unless `overwrite=True`, missing parent folders are created."""
        from rcpo_jax.plotting import plot

        return plot(self, path, overwrite=overwrite)

    def member_config(self, index: int) -> Config:
        """The config of sweep member `index`."""
        return self.config.member(self.axes, index)

    def member(self, index: int) -> Result:
        """Sweep member `index` as a single-run Result."""
        if not self.is_sweep:
            raise ValueError("member: this Result is a single run, not a sweep")
        if not 0 <= index < self.num_members:
            raise ValueError(f"member: index must be in [0, {self.num_members}) (got {index})")
        pick = functools.partial(jax.tree.map, lambda x: x[index])
        return Result(
            config=self.member_config(index),
            metrics={k: v[index] for k, v in self.metrics.items()},
            params=pick(self.params),
            axes=None,
            compile_seconds=self.compile_seconds,
            run_seconds=self.run_seconds,
            state=None if self.state is None else pick(self.state),
            evaluations=[{**e, "members": e["members"][index]} for e in self.evaluations],
            trained_updates=self.trained_updates,
        )
