"""Policies from trained parameters, and evaluation episodes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from rcpo_jax import acting, suggest
from rcpo_jax.config import Config
from rcpo_jax.envs.base import Env


def make_policy(config: Config, params: dict[str, Any], env: Env | None = None) -> Callable:
    """`policy(obs, key=None) -> action` for one set of trained parameters."""
    apply = acting.policy_apply(config, env or acting.make_env(config))
    return functools.partial(apply, params)


@functools.lru_cache(maxsize=32)
def _episodes_fn(config: Config, num_episodes: int, deterministic: bool, members: int | None):
    """A jitted `fn(params, key) -> (return, cost, length)`, cached per static shape."""
    env = acting.make_env(config, worlds=num_episodes * (members or 1))
    apply = acting.policy_apply(config, env)

    def episodes(params, key):
        return run_episodes(
            env, acting.acting_policy(apply, params, deterministic), num_episodes, key
        )

    if members is None:
        return jax.jit(episodes)
    return jax.jit(jax.vmap(episodes, in_axes=(0, None)))


def member_label(axes: dict[str, list] | None, index: int | None) -> dict[str, Any]:
    """`{"member": index, "sweep": {axis: value}}` of a sweep member; {} for a single run."""
    if not axes or index is None:
        return {}
    return {"member": int(index), "sweep": {k: v[index] for k, v in axes.items()}}


def _source(thing: Any, config: Config | None) -> tuple[Config, Any, dict | None, list[dict]]:
    """(config, params, axes of a sweep Result or None, labels) of what `evaluate` was given."""
    from rcpo_jax.policy_io import Policy
    from rcpo_jax.result import Result

    if isinstance(thing, Result):
        if not thing.params:  # load_run(params=False), or a run with no checkpoint yet
            raise ValueError(
                "evaluate: this Result holds a run directory's metrics and no parameters "
                "(rcpo_jax.load_run with params=False, or a run with no checkpoint yet); "
                "rcpo_jax.load_run(run_dir) reads its newest checkpoint's"
            )
        if thing.is_sweep:
            labels = [member_label(thing.axes, i) for i in range(thing.num_members)]
            return config or thing.config, thing.params, thing.axes, labels
        return config or thing.config, thing.params, None, [{}]
    if isinstance(thing, Policy):  # a loaded policy is one member (load picks it)
        return config or thing.config, thing.params, None, [member_label(thing.axes, thing.member)]
    if config is None:
        raise ValueError(
            "config: evaluate(params, ...) needs the Config the params came from; or pass a "
            f"Result or a Policy (rcpo_jax.load) (got {type(thing).__name__} alone)"
        )
    return config, thing, None, [{}]


def evaluate(
    result_or_params: Any,
    config: Config | None = None,
    num_episodes: int = 10,
    deterministic: bool = True,
    seed: int = 0,
    simulator: str | None = None,
) -> dict[str, Any] | list[dict[str, Any]]:
    """Run `num_episodes` fresh episodes in parallel: mean/std of return and cost.

    Pass a Result, a Policy (what `rcpo_jax.load` returns) or params with their config. For a
    sweep Result every member is evaluated in one vmapped program and a list comes back, one
    dict per member, labelled with its index (`"member"`) and its swept values (`"sweep"`,
    e.g. `{"lagrange_init": 0.1}`); a Policy loaded from a sweep carries the same labels. The
    cost is reported as the episode's cost sum and as its per-step average (what the
    constraint limits). `simulator`: None (default) runs the env as trained, on its own
    simulator; "mujoco" runs the episodes on MuJoCo's C simulator through Gymnasium instead
    (HalfCheetah envs; see `rcpo_jax.reference`). Each dict's `"simulator"` says what
    simulated the episodes: "jax" (CartPole and other pure-JAX envs), "mjx", "brax-<backend>"
    or "mujoco", and its `"actions"` how the policy acted: "mode" (its most likely action, the
    default) or "sampled" (`deterministic=False`, as in training).

    Each dict also holds `episodes`, `return_mean`, `return_std`, `cost_mean` (the mean of each
    episode's cost sum, Safety-Gymnasium's episode cost), `cost_per_step_mean` and
    `cost_per_step_std` (each episode's per-step average: the seed's C), `length_mean`,
    `cost_limit` (the member's per-step limit) and `within_limit` (whether
    `cost_per_step_mean` is within it; None where the limit is infinite). With several
    constraints the cost statistics and the limit are lists, one entry per constraint, and
    `within_limit` asks every one.
    """
    from rcpo_jax import reference

    config, params, axes, labels = _source(result_or_params, config)
    own = acting.make_env(config).simulator
    if simulator not in (None, own, *reference.SIMULATORS):
        raise ValueError(
            f"simulator: must be {own!r} (what {config.env!r} trained on; None or leaving it out "
            f"picks it too) or 'mujoco' (got {simulator!r})"
            f"{suggest.hint(simulator, (own, 'mujoco'))}"
        )
    if simulator == "mjx" and own != "mjx":
        raise ValueError(
            f"simulator: {config.env!r} is simulated in {own!r}, not MJX; leave simulator "
            "out (None) to run it as trained"
        )
    if not isinstance(num_episodes, int) or isinstance(num_episodes, bool) or num_episodes <= 0:
        raise ValueError(f"num_episodes: must be a positive integer (got {num_episodes!r})")
    members = len(labels) if axes else None
    if simulator == "mujoco":
        reference.reference_spec(config)  # fails here, clearly, for other envs
        if members is not None:
            params = jax.tree.map(lambda x: x[:members], params)
        stats = reference.run_episodes(config, params, num_episodes, members, deterministic, seed)
        rows = [stats] if members is None else [[x[i] for x in stats] for i in range(members)]
        rows = [summarize(r) for r in rows]
    elif members is not None:
        rows = evaluate_members(config, params, members, num_episodes, deterministic, seed)
    else:
        fn = _episodes_fn(acting.acting_only(config), num_episodes, bool(deterministic), None)
        rows = [summarize(fn(params, jax.random.PRNGKey(seed)))]
    where = "mujoco" if simulator == "mujoco" else own
    actions = "mode" if deterministic else "sampled"
    rows = [
        {
            **label,
            "simulator": where,
            "actions": actions,
            **row,
            **_against_limit(row, config, axes, label),
        }
        for label, row in zip(labels, rows, strict=True)
    ]
    return rows if members is not None else rows[0]


def _against_limit(row: dict, config: Config, axes: dict | None, label: dict) -> dict[str, Any]:
    """The member's `cost_limit` (per step; its own where the limit was swept) and whether
    the evaluation's per-step cost is within it (None where the limit is infinite)."""
    member = config.member(axes, label["member"]) if axes and "member" in label else config
    limit = member.effective_cost_limit
    verdict = limit_verdict(row["cost_per_step_mean"], limit)
    return {"cost_limit": limit, "within_limit": None if verdict == "-" else verdict == "met"}


def evaluate_members(
    config: Config,
    params: dict[str, Any],
    members: int,
    num_episodes: int,
    deterministic: bool = True,
    seed: int = 0,
) -> list[dict[str, float]]:
    """Evaluate parameters stacked along a leading member axis in one vmapped program.

    Only the first `members` rows are summarised (a sharded sweep may carry padding).
    """
    fn = _episodes_fn(acting.acting_only(config), num_episodes, bool(deterministic), members)
    stats = fn(params, jax.random.PRNGKey(seed))
    return [summarize([x[i] for x in stats]) for i in range(members)]


def limit_verdict(c: Any, limit: Any) -> str:
    """'met' where every constraint's C is within its limit, 'over' where one is not, '-'
    where there is no estimate or no limit (an infinite one)."""
    c, limit = np.broadcast_arrays(np.ravel(np.asarray(c, np.float64)), np.ravel(limit))
    if not np.isfinite(c).all() or not np.isfinite(limit.astype(np.float64)).all():
        return "-"
    return "met" if (c <= limit).all() else "over"


def summarize(stats) -> dict[str, Any]:
    """Mean and spread of (return, cost sum, length) arrays over episodes (axis 0); the cost's
    statistics are a number, or a list of one per constraint where the cost sum is
    `[episodes, num_costs]`."""
    ret, cost, length = (np.asarray(x, np.float64) for x in stats)
    per_step = cost / np.maximum(length, 1).reshape(length.shape + (1,) * (cost.ndim - 1))

    def costs(x):
        return float(x) if x.ndim == 0 else [float(v) for v in x]

    return {
        "episodes": int(ret.shape[0]),
        "return_mean": float(ret.mean()),
        "return_std": float(ret.std()),
        "cost_mean": costs(cost.mean(axis=0)),
        "cost_per_step_mean": costs(per_step.mean(axis=0)),
        "cost_per_step_std": costs(per_step.std(axis=0)),
        "length_mean": float(length.mean()),
    }


def run_episodes(env: Env, policy: acting.PolicyFn, num_episodes: int, key: jax.Array):
    """Episode return, cost sum and length `[num_episodes]`: the first episode of each env."""
    reset_key, act_key = jax.random.split(key)
    timestep = jax.vmap(env.reset)(jax.random.split(reset_key, num_episodes))
    _, traj = acting.unroll(env, policy, timestep, act_key, env.max_episode_steps)
    return acting.first_episodes(traj)
