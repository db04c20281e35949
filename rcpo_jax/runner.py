"""Host side: `train` and `sweep` run the compiled program in chunks and return a Result."""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rcpo_jax.config import Config, HyperParams, field_names, static_field_names
from rcpo_jax.train import TrainState, default_chunk_updates, make_program

OnChunk = Callable[[int, dict[str, np.ndarray]], None]


@dataclasses.dataclass
class Result:
    """What a run returns. Sweep arrays have a leading member axis; `train`'s do not.

    `metrics[name]` is `[num_updates]` (train) or `[members, num_updates]` (sweep);
    `params` holds the actor and critic parameters and the observation statistics.
    """

    config: Config
    metrics: dict[str, np.ndarray]
    params: dict[str, Any]
    axes: dict[str, list] | None
    compile_seconds: float
    run_seconds: float
    state: TrainState | None = None

    @property
    def is_sweep(self) -> bool:
        return self.axes is not None

    @property
    def num_members(self) -> int:
        return len(next(iter(self.axes.values()))) if self.axes else 1

    def member_config(self, index: int) -> Config:
        """The config of sweep member `index`."""
        if not self.axes:
            return self.config
        return self.config.replace(**{k: v[index] for k, v in self.axes.items()})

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
        )


def check_axes(config: Config, axes: dict[str, Sequence[Any]]) -> list[Config]:
    """Validate sweep axes and return each member's config."""
    if not axes:
        raise ValueError("sweep: give at least one axis, e.g. sweep(config, seed=[0, 1, 2])")
    lengths = {}
    for name, values in axes.items():
        if name not in field_names():
            raise ValueError(f"{name}: not a Config field; fields are {field_names()}")
        if name in static_field_names():
            raise ValueError(
                f"{name}: is a static field (it shapes the program) and cannot be a sweep axis; "
                f"traced fields are {[n for n in field_names() if n not in static_field_names()]}"
            )
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ValueError(f"{name}: a sweep axis must be a non-empty list (got {values!r})")
        lengths[name] = len(values)
    if len(set(lengths.values())) > 1:
        raise ValueError(f"sweep axes: must all have the same length (got {lengths})")
    size = next(iter(lengths.values()))
    return [config.replace(**{k: v[i] for k, v in axes.items()}) for i in range(size)]


def stack_hyperparams(configs: Sequence[Config]) -> HyperParams:
    """Stack member hyperparameters along a leading axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *[c.hyperparams() for c in configs])


_COMPILED: dict[tuple, tuple[Any, Any, float]] = {}


def compiled(config: Config, chunk_updates: int, num_members: int):
    """(init, run, compile_seconds) compiled for `num_members` members, cached per static config.

    Traced fields are arguments, so any two configs with the same static fields share one
    compilation; the second call costs no compile time.
    """
    key = (config.static_key(), chunk_updates, num_members)
    if key not in _COMPILED:
        program = make_program(config, chunk_updates)
        hp = stack_hyperparams([config] * num_members)
        start = time.perf_counter()
        init = jax.jit(jax.vmap(program.init)).lower(hp).compile()
        state_shape = jax.eval_shape(jax.vmap(program.init), hp)
        run = (
            jax.jit(jax.vmap(program.run, in_axes=(0, 0, None)), donate_argnums=0)
            .lower(state_shape, hp, jnp.int32(0))
            .compile()
        )
        _COMPILED[key] = (init, run, time.perf_counter() - start)
    return _COMPILED[key]


def _params(state: TrainState) -> dict[str, Any]:
    return {
        "actor": state.learner.actor_params,
        "critic": state.learner.critic_params,
        "obs_stats": state.obs_stats,
    }


def _format_range(values: np.ndarray, fmt: str) -> str:
    lo, hi = np.nanmin(values), np.nanmax(values)
    if not np.isfinite(lo):
        return "-"
    return format(lo, fmt) if lo == hi else f"{format(lo, fmt)}..{format(hi, fmt)}"


class ProgressTable:
    """One printed row per chunk: steps, steps/s, and the latest return, cost and multiplier."""

    def __init__(self, total: int, members: int, stream=None):
        self.stream = stream or sys.stdout
        self.total = total
        head = f"{'steps':>12} {'%':>4} {'steps/s':>9} {'return':>17} {'cost':>19} {'lambda':>19}"
        if members > 1:
            head += f"   ({members} members: min..max)"
        print(head, file=self.stream, flush=True)

    def row(self, timesteps: int, steps_per_second: float, last: dict[str, np.ndarray]) -> None:
        print(
            f"{timesteps:>12,} {100 * timesteps / self.total:>4.0f} {steps_per_second:>9,.0f} "
            f"{_format_range(last['episode_return'], '.1f'):>17} "
            f"{_format_range(last['episode_cost'], '.3f'):>19} "
            f"{_format_range(last['lagrange_multiplier'], '.4g'):>19}",
            file=self.stream,
            flush=True,
        )


def run_members(
    config: Config,
    configs: Sequence[Config],
    *,
    chunk_updates: int | None = None,
    progress: bool = False,
    on_chunk: OnChunk | None = None,
) -> tuple[TrainState, dict[str, np.ndarray], float, float]:
    """Run stacked members chunk by chunk; returns (state, metrics [M, U], compile s, run s)."""
    num_updates = config.num_updates
    chunk = chunk_updates or default_chunk_updates(num_updates)
    if not 1 <= chunk <= num_updates:
        raise ValueError(f"chunk_updates: must be in [1, {num_updates}] (got {chunk})")
    init, run, compile_seconds = compiled(config, chunk, len(configs))
    hp = stack_hyperparams(configs)
    table = ProgressTable(config.total_timesteps, len(configs)) if progress else None
    start = time.perf_counter()
    state = init(hp)
    pieces: list[dict[str, np.ndarray]] = []
    done = 0
    while done < num_updates:
        active = min(chunk, num_updates - done)
        state, metrics = run(state, hp, jnp.int32(active))
        metrics = {k: np.asarray(v)[:, :active] for k, v in metrics.items()}
        pieces.append(metrics)
        done += active
        last = {k: v[:, -1] for k, v in metrics.items()}
        if table:
            table.row(
                done * config.batch_size,
                done * config.batch_size * len(configs) / (time.perf_counter() - start),
                last,
            )
        if on_chunk:
            on_chunk(done * config.batch_size, metrics)
    jax.block_until_ready(state)
    run_seconds = time.perf_counter() - start
    merged = {k: np.concatenate([p[k] for p in pieces], axis=1) for k in pieces[0]}
    return state, merged, compile_seconds, run_seconds


def train(
    config: Config,
    *,
    chunk_updates: int | None = None,
    progress: bool = False,
    on_chunk: OnChunk | None = None,
) -> Result:
    """Train one agent; metrics are `[num_updates]` arrays."""
    state, metrics, compile_s, run_s = run_members(
        config, [config], chunk_updates=chunk_updates, progress=progress, on_chunk=on_chunk
    )
    single = functools.partial(jax.tree.map, lambda x: x[0])
    return Result(
        config=config,
        metrics={k: v[0] for k, v in metrics.items()},
        params=single(_params(state)),
        axes=None,
        compile_seconds=compile_s,
        run_seconds=run_s,
        state=single(state),
    )


def sweep(
    config: Config,
    *,
    chunk_updates: int | None = None,
    progress: bool = False,
    on_chunk: OnChunk | None = None,
    **axes: Sequence[Any],
) -> Result:
    """Train one member per position of the axes (zipped), as one vmapped compiled program."""
    configs = check_axes(config, axes)
    state, metrics, compile_s, run_s = run_members(
        config, configs, chunk_updates=chunk_updates, progress=progress, on_chunk=on_chunk
    )
    return Result(
        config=config,
        metrics=metrics,
        params=_params(state),
        axes={k: list(v) for k, v in axes.items()},
        compile_seconds=compile_s,
        run_seconds=run_s,
        state=state,
    )
