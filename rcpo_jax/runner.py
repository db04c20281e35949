"""Host side: `train` and `sweep` run the compiled program in chunks and return a Result."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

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
    evaluations: list = dataclasses.field(default_factory=list)

    @property
    def is_sweep(self) -> bool:
        return self.axes is not None

    @property
    def num_members(self) -> int:
        return len(next(iter(self.axes.values()))) if self.axes else 1

    def save(self, path: str, *, overwrite: bool = False) -> str:
        """Save config and parameters to the directory `path`; `rcpo_jax.load` reads it back."""
        from rcpo_jax.policy_io import save

        return save(self, path, overwrite=overwrite)

    def plot(self, path: str, *, overwrite: bool = False) -> str:
        """Return, cost and lambda against timesteps as a PNG (see rcpo_jax.plot)."""
        from rcpo_jax.plotting import plot

        return plot(self, path, overwrite=overwrite)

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
            evaluations=[{**e, "members": e["members"][index]} for e in self.evaluations],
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


def member_sharding(devices: Sequence[jax.Device]) -> NamedSharding | None:
    """The sharding that splits the leading (member) axis over `devices`; None for one device."""
    if len(devices) <= 1:
        return None
    return NamedSharding(Mesh(np.asarray(devices), ("members",)), PartitionSpec("members"))


def compiled(
    config: Config,
    chunk_updates: int,
    num_members: int,
    freeze_diverged: bool = False,
    devices: Sequence[jax.Device] | None = None,
):
    """(init, run, compile_seconds) compiled for `num_members` members, cached per static config.

    Traced fields are arguments, so any two configs with the same static fields share one
    compilation; the second call costs no compile time. With several `devices` the member
    axis is sharded over them (`num_members` must divide evenly: `run_members` pads).
    """
    devices = tuple(devices or jax.devices()[:1])
    key = (config.static_key(), chunk_updates, num_members, freeze_diverged, devices)
    if key not in _COMPILED:
        program = make_program(config, chunk_updates, freeze_diverged)
        hp = stack_hyperparams([config] * num_members)
        sharding = member_sharding(devices)
        jit_init = jax.vmap(program.init)
        jit_run = jax.vmap(program.run, in_axes=(0, 0, None))
        if sharding is None:
            init_fn, run_fn = jax.jit(jit_init), jax.jit(jit_run, donate_argnums=0)
        else:
            # Every leaf of the state and the hyperparameters leads with the member axis, so
            # one NamedSharding over that axis places each device's share of members on it.
            replicated = NamedSharding(sharding.mesh, PartitionSpec())
            init_fn = jax.jit(jit_init, in_shardings=sharding, out_shardings=sharding)
            run_fn = jax.jit(
                jit_run,
                in_shardings=(sharding, sharding, replicated),
                out_shardings=(sharding, sharding),
                donate_argnums=0,
            )
        start = time.perf_counter()
        init = init_fn.lower(hp).compile()
        state_shape = jax.eval_shape(jit_init, hp)
        run = run_fn.lower(state_shape, hp, jnp.int32(0)).compile()
        _COMPILED[key] = (init, run, time.perf_counter() - start)
    return _COMPILED[key]


def _to_host(tree: Any) -> Any:
    """Fetch a (possibly multi-host sharded) pytree to numpy on every process."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.tree.map(np.asarray, tree)


def _params(state: TrainState) -> dict[str, Any]:
    return {
        "actor": state.learner.actor_params,
        "critic": state.learner.critic_params,
        "obs_stats": state.obs_stats,
    }


class DivergenceError(FloatingPointError):
    """A member's loss or parameters became non-finite."""


def _format_range(values: np.ndarray, fmt: str) -> str:
    values = np.asarray(values, np.float64)
    if not np.isfinite(values).any():
        return "-"
    lo, hi = np.nanmin(values), np.nanmax(values)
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

    def update(self, timesteps: int, steps_per_second: float, last: dict[str, np.ndarray]):
        print(
            f"{timesteps:>12,} {100 * timesteps / self.total:>4.0f} {steps_per_second:>9,.0f} "
            f"{_format_range(last['episode_return'], '.1f'):>17} "
            f"{_format_range(last['episode_cost'], '.3f'):>19} "
            f"{_format_range(last['lagrange_multiplier'], '.4g'):>19}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        pass


class ProgressBar:
    """A tqdm bar over environment steps, with the latest return, cost and lambda (ranges)."""

    def __init__(self, total: int, members: int, initial: int = 0):
        from tqdm.auto import tqdm

        self.bar = tqdm(
            total=total, initial=initial, unit="step", unit_scale=True, dynamic_ncols=True
        )
        self.done = initial

    def update(self, timesteps: int, steps_per_second: float, last: dict[str, np.ndarray]):
        self.bar.update(timesteps - self.done)
        self.done = timesteps
        self.bar.set_postfix_str(
            f"return {_format_range(last['episode_return'], '.1f')} "
            f"cost {_format_range(last['episode_cost'], '.3f')} "
            f"lambda {_format_range(last['lagrange_multiplier'], '.3g')}"
        )

    def close(self) -> None:
        self.bar.close()


PROGRESS = {"table": ProgressTable, "bar": ProgressBar}


def _divergence_message(metrics, configs, axes, first_bad, done_before):
    member, update = first_bad
    index = done_before + update  # 0-based update index within the run
    label = ", ".join(f"{k}={v[member]}" for k, v in (axes or {}).items()) or "the run"
    finite_rows = np.flatnonzero(metrics["finite"][member])
    last = (
        {
            k: float(metrics[k][member, index - 1])
            for k in (
                "episode_return",
                "episode_cost",
                "lagrange_multiplier",
                "policy_loss",
                "value_loss",
            )
        }
        if index > 0 and len(finite_rows)
        else {}
    )
    return (
        f"member {member} ({label}) became non-finite at update {index + 1}; "
        f"last finite metrics (update {index}): {last or 'none'}"
    )


def run_members(
    config: Config,
    configs: Sequence[Config],
    axes: dict[str, list] | None = None,
    *,
    chunk_updates: int | None = None,
    progress: bool | str = False,
    on_chunk: OnChunk | None = None,
    run_dir: str | None = None,
    resume: bool = False,
    checkpoint_every: int = 1,
    tensorboard: bool = False,
    on_divergence: str = "raise",
    eval_every: int = 0,
    eval_episodes: int = 10,
    devices: Sequence[jax.Device] | None = None,
) -> tuple[TrainState, dict[str, np.ndarray], float, float, list]:
    """Run stacked members chunk by chunk: (state, metrics [M, U], compile s, run s, evals)."""
    from rcpo_jax.rundir import RunDir, abstract

    num_updates = config.num_updates
    chunk = default_chunk_updates(num_updates) if chunk_updates is None else chunk_updates
    if not isinstance(chunk, int) or not 1 <= chunk <= num_updates:
        raise ValueError(f"chunk_updates: must be an integer in [1, {num_updates}] (got {chunk})")
    if on_divergence not in ("raise", "freeze"):
        raise ValueError(f"on_divergence: must be 'raise' or 'freeze' (got {on_divergence!r})")
    if progress not in (False, True, None, "table", "bar"):
        raise ValueError(f"progress: must be False, True, 'table' or 'bar' (got {progress!r})")
    for name, value in (("checkpoint_every", checkpoint_every), ("eval_every", eval_every)):
        if not isinstance(value, int) or value < 0:
            raise ValueError(f"{name}: must be a non-negative integer of chunks (got {value!r})")
    if (resume or checkpoint_every != 1 or tensorboard) and run_dir is None:
        raise ValueError("run_dir: resume, checkpoint_every and tensorboard need a run_dir")
    directory = (
        RunDir(run_dir, config, axes, resume=resume, tensorboard=tensorboard) if run_dir else None
    )
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices: must name at least one device")
    members = len(configs)
    # Pad the member count to a multiple of the device count with copies of the last member;
    # the copies are dropped from everything returned.
    padded = -(-members // len(devices)) * len(devices)
    configs = list(configs) + [configs[-1]] * (padded - members)
    init, run, compile_seconds = compiled(
        config, chunk, padded, on_divergence == "freeze", tuple(devices)
    )
    hp = stack_hyperparams(configs)
    sharding = member_sharding(devices)
    if sharding is not None:
        hp = jax.device_put(hp, sharding)
    start = time.perf_counter()
    state = init(hp)
    pieces: list[dict[str, np.ndarray]] = []
    done = 0
    restored = directory.restore(abstract(state)) if directory and resume else None
    if restored:
        done, state, metrics = restored
        pieces.append(metrics)
        directory.truncate_log(done)
    elif directory:
        directory.truncate_log(0)
    style = "table" if progress is True else progress
    meter = (
        PROGRESS[style](config.total_timesteps, members, done * config.batch_size)
        if style
        else None
    )
    evaluations: list[dict[str, Any]] = []
    frozen: set[int] = set()
    chunks = 0
    try:
        while done < num_updates:
            active = min(chunk, num_updates - done)
            state, metrics = run(state, hp, jnp.int32(active))
            metrics = {k: v[:members, :active] for k, v in _to_host(metrics).items()}
            bad = np.argwhere(~metrics["finite"])
            if len(bad):
                member, update = min(map(tuple, bad), key=lambda mu: (mu[1], mu[0]))
                message = _divergence_message(
                    _concat([*pieces, metrics]),
                    configs,
                    axes,
                    (member, update),
                    done,
                )
                if on_divergence == "raise":
                    if directory and directory.checkpoints():
                        message += (
                            f"; the last good checkpoint (update {directory.checkpoints()[-1]}) "
                            f"in {directory.checkpoint_dir} is intact"
                        )
                    raise DivergenceError(message)
                for member in {int(m) for m, _ in bad} - frozen:
                    warnings.warn(message + "; the member is frozen, the rest go on", stacklevel=2)
                    frozen.add(member)
            pieces.append(metrics)
            done += active
            chunks += 1
            if directory:
                directory.log(metrics)
                if checkpoint_every and (chunks % checkpoint_every == 0 or done == num_updates):
                    directory.save(done, state, _concat(pieces))
            if eval_every and (chunks % eval_every == 0 or done == num_updates):
                evaluations.append(_evaluate_members(config, state, members, eval_episodes, done))
                if directory:
                    with open(os.path.join(directory.path, "eval.jsonl"), "a") as f:
                        f.write(json.dumps(evaluations[-1]) + "\n")
            steps = done * config.batch_size
            last = {k: v[:, -1] for k, v in metrics.items()}
            if meter:
                meter.update(steps, steps * members / (time.perf_counter() - start), last)
            if on_chunk:
                on_chunk(steps, metrics)
    finally:
        if meter:
            meter.close()
        if directory:
            directory.close()
    jax.block_until_ready(state)
    run_seconds = time.perf_counter() - start
    merged = _concat(pieces)
    if padded != members:
        state = jax.tree.map(lambda x: x[:members], state)
    return state, merged, compile_seconds, run_seconds, evaluations


def _concat(pieces: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Chunks' `[members, updates]` metrics joined along the update axis."""
    return {k: np.concatenate([p[k] for p in pieces], axis=1) for k in pieces[0]}


def _evaluate_members(config, state, members, num_episodes, done) -> dict[str, Any]:
    from rcpo_jax.evaluate import evaluate_members

    rows = evaluate_members(config, _params(state), members, num_episodes, seed=done)
    return {"update": done, "timesteps": done * config.batch_size, "members": rows}


def train(config: Config, **options: Any) -> Result:
    """Train one agent; metrics are `[num_updates]` arrays. Options as `sweep`."""
    state, metrics, compile_s, run_s, evals = run_members(config, [config], None, **options)
    single = functools.partial(jax.tree.map, lambda x: x[0])
    result = Result(
        config=config,
        metrics={k: v[0] for k, v in metrics.items()},
        params=single(_params(state)),
        axes=None,
        compile_seconds=compile_s,
        run_seconds=run_s,
        state=single(state),
        evaluations=[{**e, "members": e["members"][0]} for e in evals],
    )
    return _save_policy(result, options.get("run_dir"))


def _save_policy(result: Result, run_dir: str | None) -> Result:
    """A finished run with a run directory keeps its final policy in run_dir/policy."""
    if run_dir:
        result.save(os.path.join(run_dir, "policy"), overwrite=True)
    return result


def sweep(
    config: Config, *, options: dict[str, Any] | None = None, **axes: Sequence[Any]
) -> Result:
    """Train one member per position of the axes (zipped), as one vmapped compiled program.

    `sweep(config, seed=[0, 1, 2], lagrange_lr=[0.0, 0.0, 0.05])`. Keyword options (also
    accepted by `train`), passed as `options={...}` or directly by name:
    chunk_updates (updates per compiled chunk, default about a tenth of the run),
    progress (False, True/'table', 'bar'), on_chunk (callback(step, metrics)),
    run_dir, resume, checkpoint_every (chunks; 0 = only at the end), tensorboard,
    on_divergence ('raise' or 'freeze'), eval_every (chunks), eval_episodes,
    devices (default all local devices: the member axis is sharded over them, padded to a
    multiple of their count; the padding is dropped from the results).
    """
    options = dict(options or {})
    for name in list(axes):
        if name in RUN_OPTIONS:
            options[name] = axes.pop(name)
    configs = check_axes(config, axes)
    axes = {k: list(v) for k, v in axes.items()}
    state, metrics, compile_s, run_s, evals = run_members(config, configs, axes, **options)
    result = Result(
        config=config,
        metrics=metrics,
        params=_params(state),
        axes=axes,
        compile_seconds=compile_s,
        run_seconds=run_s,
        state=state,
        evaluations=evals,
    )
    return _save_policy(result, options.get("run_dir"))


RUN_OPTIONS = (
    "chunk_updates",
    "progress",
    "on_chunk",
    "run_dir",
    "resume",
    "checkpoint_every",
    "tensorboard",
    "on_divergence",
    "eval_every",
    "eval_episodes",
    "devices",
)
