"""Save a trained policy (config + parameters) and load it back as a callable."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import shutil
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from rcpo_jax import acting, jsonio, rundir
from rcpo_jax.config import Config
from rcpo_jax.normalize import RunningStats
from rcpo_jax.paths import prepare_new_path
from rcpo_jax.program import params_of
from rcpo_jax.rundir import UnfinishedRunWarning  # noqa: F401  (load's warning, re-exported)

FORMAT = "rcpo_jax-policy-1"


@dataclasses.dataclass(repr=False)
class Policy:
    """A trained policy: `policy(obs, key=None) -> action` (the mode without a key)."""

    config: Config
    params: dict[str, Any]
    axes: dict[str, list] | None = None
    member: int | None = None

    def __post_init__(self) -> None:
        self.env = acting.make_env(self.config)
        self._apply = jax.jit(acting.policy_apply(self.config, self.env))

    def __repr__(self) -> str:
        member = "" if self.member is None else f", member={self.member}"
        return f"Policy(env={self.config.env!r}{member}, hidden_sizes={self.config.hidden_sizes})"

    def __call__(self, obs: Any, key: jax.Array | None = None) -> jax.Array:
        return self._apply(self.params, jnp.asarray(obs, jnp.float32), key)


def save(result: Any, path: str, *, overwrite: bool = False) -> str:
    """Write the config, sweep axes and parameters of a Result to the directory `path`.

    `path` must not exist unless `overwrite=True` (then it is replaced); missing parent
    folders are created (the rule of every path the library writes: `rcpo_jax.paths`).
    """
    path = prepare_new_path("path", path, overwrite=overwrite)
    if os.path.exists(path):
        shutil.rmtree(path)
    os.makedirs(path)
    meta = {"format": FORMAT, "config": result.config.to_dict(), "axes": result.axes}
    with open(os.path.join(path, "policy.json"), "w") as f:
        jsonio.dump(meta, f, indent=1)
    state = serialization.to_state_dict(jax.tree.map(np.asarray, result.params))
    with open(os.path.join(path, "params.msgpack"), "wb") as f:
        f.write(serialization.msgpack_serialize(state))
    return path


# Where a run directory keeps the policy its finished run saved.
RUN_POLICY = "policy"


def _newest_checkpoint(path: str) -> tuple[Config, dict | None, dict[str, Any]]:
    """(config, axes, params) of the newest checkpoint of a run directory without a saved
    policy (a sweep's params with their member axis, padding dropped), with a warning when
    its run has not finished; FileNotFoundError when it has no checkpoint yet."""
    try:
        config, axes, update, state = rundir.read_newest_state(path)
    except rundir.CheckpointError as error:  # a garbled config.json, no readable checkpoint
        raise FileNotFoundError(
            f"path: {path} holds no saved policy (no policy.json), and its run cannot be "
            f"read: {error}"
        ) from None
    if state is None:
        raise FileNotFoundError(
            f"path: {path} holds no saved policy (no policy.json) and no checkpoint yet: a run "
            "directory's policy is saved when its run ends, and a checkpoint after each chunk "
            "(resume the run to go on)"
        )
    if update < config.num_updates:  # a finished run whose policy folder went missing: not
        rundir.warn_unfinished(path, update, config.num_updates, "the policy", stacklevel=4)
    return config, axes, params_of(state)


def load(path: str, member: int | None = None) -> Policy:
    """The Policy saved at `path` (by `Result.save`, or a run directory's, which keeps it in
    its `policy` folder); for a saved sweep, `member` picks one (required). A run directory
    whose run has not finished (interrupted, or still running) gives the policy of its
    newest checkpoint, with an `UnfinishedRunWarning` saying after how many updates."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"path: {path} does not exist")
    meta_path = os.path.join(path, "policy.json")
    if not os.path.exists(meta_path) and os.path.exists(
        os.path.join(path, RUN_POLICY, "policy.json")
    ):
        return load(os.path.join(path, RUN_POLICY), member)
    if not os.path.exists(meta_path):
        if not os.path.exists(os.path.join(path, rundir.CONFIG_FILE)):
            raise FileNotFoundError(f"path: {path} holds no saved policy (no policy.json)")
        config, axes, params = _newest_checkpoint(path)
    else:
        try:
            with open(meta_path) as f:
                meta = jsonio.load(f)
        except ValueError as error:  # truncated or garbled
            raise ValueError(f"path: {meta_path} is not valid JSON ({error})") from None
        if meta.get("format") != FORMAT:
            raise ValueError(f"path: {path} is format {meta.get('format')!r}, expected {FORMAT!r}")
        with open(os.path.join(path, "params.msgpack"), "rb") as f:
            state = serialization.msgpack_restore(f.read())
        stats = state["obs_stats"]
        params = {
            "actor": state["actor"],
            "critic": state["critic"],
            "obs_stats": RunningStats(stats["count"], stats["mean"], stats["m2"]),
        }
        config = Config.from_dict(meta["config"])
        axes = meta["axes"]
    if axes:
        size = len(next(iter(axes.values())))
        if member is None or not 0 <= member < size:
            raise ValueError(
                f"member: {path} holds a sweep of {size} members; pass member (CLI --member) "
                f"in [0, {size}) (got {member})"
            )
        params = jax.tree.map(lambda x: x[member], params)
        config = config.member(axes, member)
    elif member is not None:
        raise ValueError(f"member: {path} holds a single run; leave member (--member) out")
    params = jax.tree.map(jnp.asarray, params)
    return Policy(config=_runnable_here(config, path), params=params, axes=axes, member=member)


def _runnable_here(config: Config, path: str) -> Config:
    """`config`, on MJX's JAX implementation where it trained on Warp and warp-lang is not
    installed here (a policy trained on a GPU, loaded on a laptop): the same physics within
    float32 (`tests/test_warp.py`), said in a warning."""
    if config.mjx_impl != "warp" or importlib.util.find_spec("warp") is not None:
        return config
    warnings.warn(
        f"load: {path} was trained with mjx_impl='warp' and warp-lang is not installed here; "
        "its env steps on MJX's JAX implementation instead (the same physics within float32)",
        stacklevel=3,
    )
    return config.replace(mjx_impl="jax")
