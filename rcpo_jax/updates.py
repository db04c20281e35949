"""The policy update stage: `make_update(config, ...)` picks the rule `config.policy_update` names.

Every rule has one signature, so `program.py` makes one call whatever the algorithm:

    update(learner, batch, key, hp, constraint) -> (learner, LossInfo)

`batch` is a rollout `[T, B, ...]` (`ppo.Batch`, with the cost critic's advantages apart
when there is one), `hp` the run's HyperParams and `constraint` a `Constraint`: the
multiplier the policy is penalised with, this rollout's excess cost `C - alpha` and the
constraint gap `J_c - d` in episode units. 'ppo' is PPO's clipped epochs (`rcpo_jax.ppo`);
'focops', 'cup' and 'p3o' are the first-order constrained rules of `rcpo_jax.first_order`;
'trpo', 'cpo' and 'pcpo' the trust-region step of `rcpo_jax.trust_region`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
from flax import struct

from rcpo_jax import first_order, ppo, trust_region
from rcpo_jax.config import POLICY_UPDATES


@struct.dataclass
class Constraint:
    """What a policy update knows of the constraint (per constraint: `[num_costs]` if several)."""

    multiplier: jax.Array  # lambda, the Lagrange multiplier of this update
    excess: jax.Array  # C - alpha of this rollout's estimate (0 when it has none)
    # CPO's and PCPO's J_c - d in OmniSafe's episode units: the last finished episodes' cost
    # minus its budget (`trust_region.constraint_gap`; 0 before any episode ended), or with
    # constraint_estimate='rollout' the rollout's (`trust_region.rollout_constraint_gap`).
    gap: Any = 0.0


@struct.dataclass
class Optimizers:
    """The three Adam optimizers (their learning rates traced)."""

    actor: Any
    critic: Any
    cost_critic: Any


def make_update(
    config: Any,
    actor_apply: Callable,
    critic_apply: Callable,
    cost_critic_apply: Callable | None,
    optimizers: Optimizers,
    discrete: bool,
) -> Callable:
    """The update function of `config.policy_update` (only static fields are read)."""
    kind = config.policy_update
    common = dict(
        actor_apply=actor_apply,
        critic_apply=critic_apply,
        actor_tx=optimizers.actor,
        critic_tx=optimizers.critic,
        discrete=discrete,
        update_epochs=config.update_epochs,
        num_minibatches=config.num_minibatches,
        cost_critic_apply=cost_critic_apply,
        cost_critic_tx=optimizers.cost_critic,
    )
    if kind == "ppo":
        return ppo.make_update(**common)
    if kind in first_order.RULES:
        return first_order.make_update(kind, **common)
    if kind in trust_region.RULES:
        step = trust_region.make_update(
            config, actor_apply, critic_apply, cost_critic_apply, optimizers.critic,
            optimizers.cost_critic, discrete,
        )  # fmt: skip
        return lambda learner, batch, key, hp, constraint: step(
            learner, batch, key, hp, constraint.gap
        )
    raise ValueError(f"policy_update: must be one of {POLICY_UPDATES} (got {kind!r})")
