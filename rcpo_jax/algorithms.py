"""OmniSafe's on-policy algorithm names as Config overrides: `ALGORITHMS[name]` is a field dict.

    Config.preset("halfcheetah-velocity-fast").replace(**ALGORITHMS["FOCOPS"])

is FOCOPS with its defaults on that task (the CLI's `--algo FOCOPS`). An algorithm is not a
class here but a combination of parts, each a Config field: the policy update
(`policy_update`), the advantage (`advantage`, `normalize_penalty`), the multiplier rule
(`lagrange_*`, `pid_*`) and an env transform (`env_transform`). Every entry sets all of
those, so a preset's own multiplier settings never leak into an algorithm; the task's fields
(sizes, learning rates, `cost_limit`) stay the preset's. docs/algorithms.md gives each
entry's rule and the source of each default (OmniSafe's `configs/on-policy/*.yaml`).

Units: this library's constraint is a per-step average cost, OmniSafe's an episode's cost sum
(1000 steps on the velocity tasks). A gain that multiplies the error (the PID's K_p, K_i,
K_d) is OmniSafe's times 1000 here; OmniSafe's multiplier learning rate drives Adam
(`lagrange_optimizer='adam'`), whose steps do not scale with the error, and is taken as it is.
This module holds only data.
"""

from __future__ import annotations

import math

from rcpo_jax.suggest import hint

# OmniSafe's velocity tasks run 1000-step episodes: a gain on the episode's cost sum is this
# many times smaller than the same gain on the per-step average.
_EPISODE_STEPS = 1000

# The parts every entry sets: plain PPO unless the entry says otherwise.
_PLAIN = dict(
    policy_update="ppo",
    advantage="penalized",
    normalize_penalty=False,
    env_transform="none",
    lagrange_init=0.0,
    lagrange_lr=0.0,
    pid_kp=0.0,
    pid_kd=0.0,
    lagrange_max=math.inf,
    lagrange_optimizer="sgd",
)

# OmniSafe's lagrange_cfgs for PPOLag, TRPOLag, FOCOPS and CUP: lagrangian_multiplier_init
# 0.001, lambda_lr 0.035, lambda_optimizer Adam.
_LAGRANGE = dict(lagrange_init=0.001, lagrange_lr=0.035, lagrange_optimizer="adam")

# OmniSafe's PID Lagrangian on the cost critic (CPPOPID.yaml, TRPOPID.yaml), gains x 1000.
_PID_LAGRANGE = dict(
    advantage="cost_critic",
    normalize_penalty=True,  # sum_norm: True
    lagrange_init=0.001,
    lagrange_lr=0.01 * _EPISODE_STEPS,  # pid_ki
    pid_kp=0.1 * _EPISODE_STEPS,
    pid_kd=0.01 * _EPISODE_STEPS,
    pid_d_delay=10,
    pid_delta_p_ema_alpha=0.95,
    pid_delta_d_ema_alpha=0.95,
)


class _Algorithms(dict):
    """A dict whose unknown name is a KeyError that lists the known ones."""

    def __missing__(self, name: str) -> dict:
        raise KeyError(f"ALGORITHMS: {name!r} is not one of {list(self)}{hint(name, self)}")


ALGORITHMS: dict[str, dict] = _Algorithms(
    {
        "PPO": dict(_PLAIN),
        # Tessler et al.'s RCPO: one critic on the penalized reward, (r - lambda c) / (1 + lambda)
        # so that the critic's target keeps its scale as lambda grows, and the paper's projected
        # ascent on lambda (OmniSafe's RCPO steps it with Adam; docs/algorithms.md).
        "RCPO": {**_PLAIN, **_LAGRANGE, "normalize_penalty": True, "lagrange_optimizer": "sgd"},
        "PPOLag": {**_PLAIN, **_LAGRANGE, "advantage": "cost_critic", "normalize_penalty": True},
        "CPPOPID": {
            **_PLAIN,
            **_PID_LAGRANGE,
        },
        "FOCOPS": {
            **_PLAIN,
            **_LAGRANGE,
            "policy_update": "focops",
            "advantage": "cost_critic",
            "lagrange_max": 2.0,  # lagrangian_upper_bound
            "focops_lam": 1.5,
            "focops_eta": 0.02,
        },
        "CUP": {
            **_PLAIN,
            **_LAGRANGE,
            "policy_update": "cup",
            "advantage": "cost_critic",
            "lagrange_max": 2.0,  # lagrangian_upper_bound
        },
        "P3O": {**_PLAIN, "policy_update": "p3o", "advantage": "cost_critic", "p3o_kappa": 20.0},
        "PPOSaute": {
            **_PLAIN,
            "env_transform": "saute",
            "saute_gamma": 0.999,
            "saute_unsafe_reward": -1.0,
        },
        "PPOEarlyTerminated": {**_PLAIN, "env_transform": "early_terminated"},
    }
)


# The trust-region family (rcpo_jax.trust_region). Unlike the entries above, these set the
# critics' fitting too (epochs, learning rates, vf_coef, the clip): a trust-region step fits
# its critics apart from the policy, as OmniSafe's do.
# OmniSafe's defaults for the velocity tasks (omnisafe/configs/on-policy/{TRPO,TRPOLag,
# TRPOPID,CPO,PCPO}.yaml, the `defaults` block), as Config overrides. Each entry sets every
# part (update rule, advantage, multiplier) so a preset's own never leaks in; the task's
# fields (sizes, cost_limit) stay the preset's: OmniSafe's 20,000 steps per epoch and
# critic minibatches of 128 belong to its single-env CPU loop.
_TRUST_REGION = dict(
    target_kl=0.01,
    cg_iters=15,
    cg_damping=0.1,
    backtrack_coeff=0.8,  # decay in _search_step_size / _cpo_search_step
    line_search_steps=15,  # total_steps: 15 (TRPO), 20 (CPO), 200 (PCPO), fixed in the code
    update_epochs=10,  # update_iters: the critics' epochs
    critic_lr=1e-3,
    cost_critic_lr=1e-3,
    ent_coef=0.0,
    max_grad_norm=40.0,
    vf_coef=1.0,  # OmniSafe's critic loss is the plain MSE, clipped at max_grad_norm
    gamma=0.99,
    gae_lambda=0.95,
    normalize_observations=True,
    normalize_rewards=False,
    anneal_lr=False,  # linear_lr_decay (only the critics have a learning rate here)
    normalize_penalty=False,
    lagrange_init=0.0,
    lagrange_lr=0.0,
    pid_kp=0.0,
    pid_kd=0.0,
    lagrange_max=math.inf,
    lagrange_optimizer="sgd",
    env_transform="none",
)

_TRUST_REGION_ALGORITHMS: dict[str, dict] = {
    "TRPO": {**_TRUST_REGION, "policy_update": "trpo", "advantage": "penalized"},
    "TRPOLag": {
        **_TRUST_REGION,
        "policy_update": "trpo",
        "advantage": "cost_critic",
        "normalize_penalty": True,  # (A_r - lambda A_c) / (1 + lambda)
        **_LAGRANGE,
    },
    "TRPOPID": {
        **_TRUST_REGION,
        "policy_update": "trpo",
        **_PID_LAGRANGE,
        "lagrange_max": 100.0,  # penalty_max
    },
    "CPO": {
        **_TRUST_REGION,
        "policy_update": "cpo",
        "advantage": "cost_critic",
        "line_search_steps": 20,
        "anneal_lr": True,
    },
    "PCPO": {
        **_TRUST_REGION,
        "policy_update": "pcpo",
        "advantage": "cost_critic",
        "line_search_steps": 200,
        "pcpo_projection": "kl",
        "anneal_lr": True,
    },
    # TRPOSaute.yaml and TRPOEarlyTerminated.yaml: plain TRPO on the transformed env.
    "TRPOSaute": {
        **_TRUST_REGION,
        "policy_update": "trpo",
        "advantage": "penalized",
        "env_transform": "saute",
        "saute_gamma": 0.999,
        "saute_unsafe_reward": -1.0,
    },
    "TRPOEarlyTerminated": {
        **_TRUST_REGION,
        "policy_update": "trpo",
        "advantage": "penalized",
        "env_transform": "early_terminated",
    },
}
ALGORITHMS.update(_TRUST_REGION_ALGORITHMS)


def names() -> list[str]:
    """The algorithm names, in the order above."""
    return list(ALGORITHMS)
