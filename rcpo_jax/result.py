"""What a run returns: `Result`, with its members, saving and plotting."""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import numpy as np

from rcpo_jax import rundir
from rcpo_jax.config import Config
from rcpo_jax.envs.base import take_members
from rcpo_jax.program import params_of


@dataclasses.dataclass(repr=False)
class Result:
    """What a run returns. Sweep arrays have a leading member axis; `train`'s do not.

    `metrics[name]` is `[num_updates]` (train) or `[members, num_updates]` (sweep);
    `params` holds the actor and critic parameters and the observation statistics;
    `state` the whole final TrainState (for `load_run`'s, its newest checkpoint's, or None);
    `compile_seconds` what this call spent compiling (0.0 when its program was compiled
    already in this process, e.g. by an earlier run of the same static fields);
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
        timing = f"compile {self.compile_seconds:.1f} s, run {self.run_seconds:.1f} s"
        if np.isnan(self.compile_seconds) and "timesteps" in self.metrics:  # load_run's
            logged = np.shape(self.metrics["timesteps"])[-1]
            timing = f"read from a run directory, {logged} of {updates} updates logged"
        return (
            f"Result({kind}, env={self.config.env!r}, {updates} updates x "
            f"{self.config.batch_size} steps{axes}, metrics={sorted(self.metrics)}, {timing})"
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
        pick = functools.partial(take_members, index=index)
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


def load_run(path: str, *, params: bool = True) -> Result:
    """A Result from run directory `path`, finished or not: its config, its log's metrics
    and, with `params` (skip it to only plot or read the metrics), the parameters and whole
    state of its newest checkpoint, so that `evaluate`, `save` and `member` work on a run
    that was interrupted (`result.state.update` says after how many updates; the log can
    be up to one chunk ahead of it). A run with no checkpoint yet has `params == {}`."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"run_dir: {path} does not exist")
    if not os.path.exists(os.path.join(path, rundir.CONFIG_FILE)):
        raise FileNotFoundError(
            f"run_dir: {path} holds no {rundir.CONFIG_FILE} (not a run directory)"
        )
    if params:
        config, axes, update, state = rundir.read_newest_state(path)
        if state is not None and update < config.num_updates:
            rundir.warn_unfinished(path, update, config.num_updates, "the parameters", 3)
    else:
        saved = rundir.read_saved(path)
        config, axes, state = Config.from_dict(saved["config"]), saved["axes"], None
    metrics = rundir.read_log(path)
    return Result(
        config=config,
        metrics=metrics if axes else {k: v[0] for k, v in metrics.items()},
        params={} if state is None else params_of(state),
        axes=axes,
        compile_seconds=float("nan"),
        run_seconds=float("nan"),
        state=state,
    )
