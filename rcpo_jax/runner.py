"""Host side: `train` and `sweep` run the compiled program chunk by chunk and return a Result.

The chunk loop is where everything that needs the host hooks in (progress, logs,
checkpoints, evaluation, divergence checks); the compiled chunk is the same for all of
them, so none of it changes the numbers or costs a second compilation.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import itertools
import os
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rcpo_jax import jsonio, policy_io, presets, suggest
from rcpo_jax import progress as progress_lib
from rcpo_jax.acting import make_env
from rcpo_jax.compiling import compiled, enable_compilation_cache, member_sharding, state_shapes
from rcpo_jax.config import (
    Config,
    EnvDefaultsWarning,
    UnreadFieldWarning,
    check_field_names,
    field_in_program,
    foreign_defaults_note,
    stack_hyperparams,
    static_field_names,
    traced_field_names,
    unread_fields_note,
)
from rcpo_jax.envs.base import take_members
from rcpo_jax.program import params_of
from rcpo_jax.result import Result
from rcpo_jax.rundir import RunDir, resolve, to_host

OnChunk = Callable[[int, dict[str, np.ndarray]], None]


class DivergenceError(FloatingPointError):
    """A member's loss or parameters became non-finite."""


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How a run is carried out (none of these change its numbers). See `sweep` for each."""

    chunk_updates: int | None = None
    progress: bool | str = False
    on_chunk: OnChunk | None = None
    run_dir: str | None = None
    resume: bool = False
    checkpoint_every: int = 1
    tensorboard: bool = False
    on_divergence: str = "raise"
    eval_every: int = 0
    eval_episodes: int = 10
    devices: Sequence[jax.Device] | None = None

    def validate(self, num_updates: int) -> None:
        """Raise ValueError naming the option for anything out of range (before compiling)."""
        chunk = self.chunk_updates
        if chunk is not None and (
            not isinstance(chunk, int) or isinstance(chunk, bool) or not 1 <= chunk <= num_updates
        ):
            raise ValueError(
                f"chunk_updates: must be an integer in [1, {num_updates}] (got {chunk!r})"
            )
        if self.on_divergence not in ("raise", "freeze"):
            raise ValueError(
                f"on_divergence: must be 'raise' or 'freeze' (got {self.on_divergence!r})"
                f"{suggest.hint(self.on_divergence, ('raise', 'freeze'))}"
            )
        if self.progress not in (False, True, None, *progress_lib.STYLES):
            raise ValueError(
                f"progress: must be False, True, 'table' or 'bar' (got {self.progress!r})"
                f"{suggest.hint(self.progress, progress_lib.STYLES)}"
            )
        for name in ("checkpoint_every", "eval_every", "eval_episodes"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name}: must be a non-negative integer (got {value!r})")
        if self.eval_every and self.eval_episodes == 0:
            raise ValueError("eval_episodes: must be positive when eval_every is set (got 0)")
        if (self.resume or self.checkpoint_every != 1 or self.tensorboard) and not self.run_dir:
            raise ValueError("run_dir: resume, checkpoint_every and tensorboard need a run_dir")
        if self.tensorboard and importlib.util.find_spec("tensorboardX") is None:
            raise ValueError("tensorboard: needs tensorboardX: pip install 'rcpo_jax[tensorboard]'")
        if self.devices is not None and not list(self.devices):
            raise ValueError("devices: must name at least one device")


def check_config(config: Any, caller: str) -> None:
    """TypeError naming what `train`/`sweep` take when `config` is not a Config."""
    if isinstance(config, Config):
        return
    from rcpo_jax.envs import names as env_names

    hint = "build one with rcpo_jax.Config(env=..., ...) or rcpo_jax.Config.preset(name)"
    if isinstance(config, str) and config in presets.PRESETS:
        hint = f"for the preset, pass rcpo_jax.Config.preset({config!r})"
    elif isinstance(config, str) and config in env_names():
        preset = presets.ENV_DEFAULTS.get(config)
        hint = (
            f"for this env, pass rcpo_jax.Config.preset({preset!r}) (its own defaults) "
            f"or rcpo_jax.Config(env={config!r}, ...)"
            if preset
            else f"for this env, pass rcpo_jax.Config(env={config!r}, ...)"
        )
    elif isinstance(config, dict):
        hint = "for a dict of fields, pass rcpo_jax.Config(**fields) (each field is checked)"
    raise TypeError(
        f"config: {caller} takes a rcpo_jax.Config (got {type(config).__name__} "
        f"{config!r:.60}); {hint}"
    )


def default_chunk_updates(num_updates: int, rows: int = 10) -> int:
    """Chunk size giving about `rows` progress rows."""
    return max(1, -(-num_updates // rows))


def check_axes(config: Config, axes: dict[str, Sequence[Any]]) -> list[Config]:
    """Validate zipped sweep axes and return each member's config."""
    if not axes:
        raise ValueError("sweep: give at least one axis, e.g. sweep(config, seed=[0, 1, 2])")
    lengths = {}
    check_field_names(axes, options=[f.name for f in dataclasses.fields(RunOptions)])
    for name, values in axes.items():
        if name in static_field_names():
            why = (
                "it shapes the program"
                if field_in_program(name)
                else "one value per run: every member trains as long"
            )
            raise ValueError(
                f"{name}: is a static field ({why}) and cannot be a sweep axis; "
                f"traced fields are {traced_field_names()}"
            )
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ValueError(f"{name}: a sweep axis must be a non-empty list (got {values!r})")
        lengths[name] = len(values)
    if len(set(lengths.values())) > 1:
        raise ValueError(f"sweep axes: must all have the same length (got {lengths})")
    size = next(iter(lengths.values()))
    first: dict[tuple, int] = {}  # each member's values -> the first position holding them
    for i in range(size):
        j = first.setdefault(tuple(_frozen(v[i]) for v in axes.values()), i)
        if j != i:
            label = ", ".join(f"{k}={v[i]!r}" for k, v in axes.items())
            raise ValueError(
                f"sweep axes: members {j} and {i} are the same ({label}): the run would train "
                "twice; give each member its own values"
            )
    return [config.member(axes, i) for i in range(size)]


def _frozen(value: Any) -> Any:
    """A sweep value comparable and hashable by value: numbers, per-constraint lists, tuples and
    arrays as tuples of floats; anything else (a name) as it is."""
    if isinstance(value, (str, bytes)):
        return value
    try:
        return tuple(np.ravel(np.asarray(value, np.float64)).tolist())
    except (TypeError, ValueError):
        return value


def _divergence_message(metrics, axes, member: int, index: int) -> str:
    """`index` is the 0-based update (within the run) at which `member` became non-finite."""
    label = ", ".join(f"{k}={v[member]}" for k, v in (axes or {}).items()) or "the run"
    names = ("episode_return", "episode_cost", "lagrange_multiplier", "policy_loss", "value_loss")
    last = {k: float(metrics[k][member, index - 1]) for k in names} if index > 0 else {}
    return (
        f"member {member} ({label}) became non-finite at update {index + 1}; "
        f"last finite metrics (update {index}): {last or 'none'}"
    )


def _concat(pieces: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Chunks' `[members, updates]` metrics joined along the update axis."""
    return {k: np.concatenate([p[k] for p in pieces], axis=1) for k in pieces[0]}


def grid(**axes: Sequence[Any]) -> dict[str, list]:
    """The product of axes, as zipped axes for `sweep`: one member per combination.

    `sweep(config, **grid(lagrange_init=[0, 1, 10], seed=[0, 1, 2]))` runs 9 members (the
    last axis varies fastest); `sweep(config, lagrange_init=[...], seed=[...])` zips instead.
    """
    for name, values in axes.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ValueError(f"{name}: a grid axis must be a non-empty list (got {values!r})")
        repeated = [v for i, v in enumerate(values) if v in values[:i]]
        if repeated:
            raise ValueError(
                f"{name}: a grid axis repeats {repeated[0]!r} (got {list(values)!r}): every "
                "combination with it would train twice; give each value once"
            )
    rows = list(itertools.product(*axes.values()))
    return {name: [row[i] for row in rows] for i, name in enumerate(axes)}


def _evaluate(config, state, members, num_episodes, done) -> dict[str, Any]:
    from rcpo_jax.evaluation import evaluate_members

    rows = evaluate_members(config, params_of(state), members, num_episodes, seed=done)
    return {"update": done, "timesteps": done * config.batch_size, "members": rows}


@dataclasses.dataclass
class Members:
    """What `run_members` returns, all `[members, ...]`."""

    state: Any
    metrics: dict[str, np.ndarray]
    compile_seconds: float
    run_seconds: float
    trained_updates: int
    evaluations: list


def run_members(
    config: Config,
    configs: Sequence[Config],
    axes: dict[str, list] | None,
    options: RunOptions,
) -> Members:
    """Run stacked members chunk by chunk (the loop behind `train` and `sweep`)."""
    num_updates = config.num_updates
    options.validate(num_updates)
    make_env(config)  # a missing extra (MuJoCo for HalfCheetah) fails here, before compiling
    note = foreign_defaults_note(config)
    if note:
        warnings.warn(note, EnvDefaultsWarning, stacklevel=3)
    note = unread_fields_note(configs)
    if note:
        warnings.warn(note, UnreadFieldWarning, stacklevel=3)
    chunk = options.chunk_updates or default_chunk_updates(num_updates)
    directory = (
        RunDir(
            options.run_dir, config, axes, resume=options.resume, tensorboard=options.tensorboard
        )
        if options.run_dir
        else None
    )
    enable_compilation_cache()
    devices = list(jax.devices() if options.devices is None else options.devices)
    members = len(configs)
    # Pad the member count to a multiple of the device count with copies of the last member;
    # the copies are dropped from everything returned.
    padded = -(-members // len(devices)) * len(devices)
    configs = list(configs) + [configs[-1]] * (padded - members)
    hp = stack_hyperparams(configs)
    sharding = member_sharding(devices)
    if sharding is not None:
        hp = jax.device_put(hp, sharding)
    pieces: list[dict[str, np.ndarray]] = []
    done, state, compile_seconds = 0, None, 0.0
    if directory and options.resume:
        restored = directory.restore(state_shapes(config, padded, devices))
        if restored:
            done, state, metrics = restored
            pieces.append(metrics)
    if directory:
        directory.truncate_log(done)
    if done < num_updates:  # a finished run that is resumed compiles nothing
        init, run, compile_seconds = compiled(
            config, chunk, padded, options.on_divergence == "freeze", tuple(devices)
        )
        state = init(hp) if state is None else state
    start_update = done
    style = "table" if options.progress is True else options.progress
    meter = (
        progress_lib.make(style, num_updates * config.batch_size, members, done * config.batch_size)
        if style and done < num_updates
        else None
    )
    evaluations: list[dict[str, Any]] = []
    frozen: set[int] = set()
    chunks = 0
    eval_seconds = 0.0  # periodic evaluations (and their compilation) are not training time
    start = time.perf_counter()
    try:
        while done < num_updates:
            active = min(chunk, num_updates - done)
            state, metrics = run(state, hp, jnp.int32(active))
            metrics = {k: v[:members, :active] for k, v in to_host(metrics.to_dict()).items()}
            bad = np.argwhere(~metrics["finite"])
            if len(bad):
                member, update = min(map(tuple, bad), key=lambda mu: (mu[1], mu[0]))
                message = _divergence_message(
                    _concat([*pieces, metrics]), axes, int(member), done + int(update)
                )
                if options.on_divergence == "raise":
                    if directory and directory.checkpoints():
                        message += (
                            f"; the last good checkpoint (update {directory.checkpoints()[-1]}) "
                            f"in {directory.checkpoint_dir} is intact"
                        )
                    raise DivergenceError(message)
                for m in {int(m) for m, _ in bad} - frozen:
                    warnings.warn(message + "; the member is frozen, the rest go on", stacklevel=2)
                    frozen.add(m)
            pieces.append(metrics)
            done += active
            chunks += 1
            if directory:
                directory.log(metrics)
                every = options.checkpoint_every
                if every and (chunks % every == 0 or done == num_updates):
                    directory.save(done, state, _concat(pieces))
            if options.eval_every and (chunks % options.eval_every == 0 or done == num_updates):
                eval_start = time.perf_counter()
                evaluations.append(_evaluate(config, state, members, options.eval_episodes, done))
                eval_seconds += time.perf_counter() - eval_start
                if directory:
                    with open(os.path.join(directory.path, "eval.jsonl"), "a") as f:
                        f.write(jsonio.dumps(evaluations[-1]) + "\n")
            steps = done * config.batch_size
            last = {k: v[:, -1] for k, v in metrics.items()}
            if meter:
                trained = (done - start_update) * config.batch_size * members
                meter.update(steps, trained / (time.perf_counter() - start - eval_seconds), last)
            if options.on_chunk:
                options.on_chunk(steps, metrics)
    finally:
        if meter:
            meter.close()
        if directory:
            directory.close()
    jax.block_until_ready(state)
    run_seconds = time.perf_counter() - start - eval_seconds
    if padded != members:
        state = take_members(state, slice(0, members))
    return Members(
        state=state,
        metrics=_concat(pieces),
        compile_seconds=compile_seconds,
        run_seconds=run_seconds,
        trained_updates=done - start_update,
        evaluations=evaluations,
    )


def _result(config, axes, ran: Members, options: RunOptions) -> Result:
    single = axes is None
    pick = functools.partial(take_members, index=0) if single else (lambda tree: tree)
    result = Result(
        config=config,
        metrics={k: v[0] for k, v in ran.metrics.items()} if single else ran.metrics,
        params=pick(params_of(ran.state)),
        axes=axes,
        compile_seconds=ran.compile_seconds,
        run_seconds=ran.run_seconds,
        state=pick(ran.state),
        evaluations=[{**e, "members": e["members"][0]} for e in ran.evaluations]
        if single
        else ran.evaluations,
        trained_updates=ran.trained_updates,
    )
    if options.run_dir:  # a finished run keeps its final policy in run_dir/policy
        result.save(os.path.join(options.run_dir, policy_io.RUN_POLICY), overwrite=True)
    return result


def train(
    config: Config,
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
) -> Result:
    """Train one agent with `config` and return its Result (metrics are `[num_updates]`).

    `config` is a `Config` (e.g. `Config.preset("cartpole-seed")` or
    `Config(env="cartpole", lagrange_lr=0.05)`); anything else (an env name, a dict) is a
    TypeError that says how to build one. The run has
    `config.num_updates` updates: `total_timesteps` rounded up to whole rollouts of
    `num_envs * num_steps` steps. The keyword options are `sweep`'s and change how the run
    is carried out, never its numbers.

    Raises:
        ValueError: a Config field or an option out of range (named, with what is allowed),
            before anything is compiled.
        FileExistsError: `run_dir` holds files that are not a run of this library.
        rcpo_jax.rundir.ConfigMismatchError: `resume` on a run directory of another config
            (every differing field named).
        rcpo_jax.rundir.CheckpointError: no checkpoint of the run directory can be read.
        DivergenceError: the run became non-finite (with `on_divergence="raise"`).
    """
    check_config(config, "train")
    config = resolve(config, run_dir, resume)  # mjx_impl "auto" decided, and recorded
    options = RunOptions(
        chunk_updates, progress, on_chunk, run_dir, resume, checkpoint_every, tensorboard,
        on_divergence, eval_every, eval_episodes, devices,
    )  # fmt: skip
    return _result(config, None, run_members(config, [config], None, options), options)


def sweep(
    config: Config,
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
    **axes: Sequence[Any],
) -> Result:
    """Train one member per position of the axes (zipped), as one vmapped compiled program.

    `sweep(config, seed=[0, 1, 2], lagrange_lr=[0.0, 0.0, 0.05])` trains 3 members: every
    keyword that is not an option below is an axis over a traced Config field, and member i
    takes the i-th value of every axis (all axes have one length). `grid(...)` turns axes
    into their product. The compiled program is the same for any number of members and any
    values of the axes.

    Args:
        config: the Config every member starts from.
        chunk_updates: updates per chunk, one progress row each (default: about a tenth of
            the run); one compiled chunk, the next power of two long and at least 8,
            serves every chunk.
        progress: False (quiet), True or 'table' (a row per chunk), 'bar' (tqdm).
        on_chunk: `callback(steps, metrics)` after every chunk, with the chunk's metrics.
        run_dir: directory for the config, `metrics.jsonl`, checkpoints and the final policy.
        resume: continue the run in `run_dir` from its newest readable checkpoint (a
            `run_dir` without a run starts one, so a script may pass `resume=True` on every
            launch).
        checkpoint_every: chunks between checkpoints (0: only at the end).
        tensorboard: also write TensorBoard events to `run_dir` (the `tensorboard` extra).
        on_divergence: 'raise' (DivergenceError) or 'freeze' (the non-finite member keeps
            its last finite state and the others go on).
        eval_every: evaluate every N chunks (0: never), on `eval_episodes` fresh episodes.
        eval_episodes: episodes per periodic evaluation.
        devices: devices to shard the member axis over (default: all devices; the member
            count is padded to a multiple of theirs and the padding dropped).
        **axes: the sweep axes, one list per traced Config field.

    Returns:
        A Result whose arrays have a leading member axis; `Result.member(i)` is one member.

    Raises:
        ValueError: a static field as an axis, axes of different lengths, a value out of
            range (named), before anything is compiled; and `train`'s errors.
    """
    check_config(config, "sweep")
    config = resolve(config, run_dir, resume)
    options = RunOptions(
        chunk_updates, progress, on_chunk, run_dir, resume, checkpoint_every, tensorboard,
        on_divergence, eval_every, eval_episodes, devices,
    )  # fmt: skip
    configs = check_axes(config, axes)
    axes = {k: list(v) for k, v in axes.items()}
    return _result(config, axes, run_members(config, configs, axes, options), options)
