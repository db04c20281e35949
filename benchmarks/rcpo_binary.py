"""Why RCPO with a small multiplier rate stalls on a binary cost, and the 1 + lambda fix.

    python -m benchmarks.rcpo_binary [--updates 150] [--seeds 2]

On `binary_bandit` with rewards 4 (arm 1, cost 1) and 2 (arm 0, cost 0), about HalfCheetah's
velocity reward scale, registered as `binary_bandit_x4` (limit 0.25 per step; the answer is
arm 1 with probability 0.25, held by a lambda near 2): RCPO's penalized critic
(`advantage='penalized'`) at lagrange_lr 0.05 and 0.5, with `normalize_penalty` off (GAE of
r - lambda c) and on (GAE of (r - lambda c) / (1 + lambda)), and PPO-Lag (`cost_critic`) at
0.05 beside them. Per member and update it records lambda, the rollout's cost, the critic's
explained variance, approx KL and the global gradient norm before the clip (max_grad_norm
0.5): the clip is global over actor and critic, so a critic whose targets grow with lambda
shrinks the actor's step by 0.5 / grad_norm. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse

import numpy as np

import rcpo_jax
from benchmarks.common import table, write
from rcpo_jax.envs.probe import BinaryBandit

ENV = "binary_bandit_x4"
if ENV not in rcpo_jax.envs.names():
    rcpo_jax.envs.register(ENV, BinaryBandit(fast_reward=4.0, slow_reward=2.0))

BASE = rcpo_jax.Config(
    env=ENV,
    num_envs=8,
    num_steps=50,
    total_timesteps=8 * 50 * 150,
    hidden_sizes=(16,),
    update_epochs=4,
    num_minibatches=4,
    actor_lr=3e-3,
    critic_lr=3e-3,
    anneal_lr=False,
    lagrange_init=0.001,
)

ROWS = {
    "RCPO lr 0.05": dict(advantage="penalized", normalize_penalty=False, lagrange_lr=0.05),
    "RCPO lr 0.5": dict(advantage="penalized", normalize_penalty=False, lagrange_lr=0.5),
    "RCPO lr 0.05, /(1+lambda)": dict(
        advantage="penalized", normalize_penalty=True, lagrange_lr=0.05
    ),
    "RCPO lr 0.5, /(1+lambda)": dict(
        advantage="penalized", normalize_penalty=True, lagrange_lr=0.5
    ),
    "PPO-Lag lr 0.05": dict(advantage="cost_critic", normalize_penalty=True, lagrange_lr=0.05),
}


def run(updates: int, seeds: int) -> tuple[list[dict], list[dict]]:
    """Every row, `seeds` seeds each; one sweep per static (advantage, normalize_penalty)."""
    config = BASE.replace(total_timesteps=BASE.batch_size * updates)
    groups: dict[tuple, list[str]] = {}
    for name, row in ROWS.items():
        groups.setdefault((row["advantage"], row["normalize_penalty"]), []).append(name)
    members, summary = [], []
    for (advantage, normalize), names in groups.items():
        lrs = [ROWS[n]["lagrange_lr"] for n in names for _ in range(seeds)]
        seed_axis = [s for _ in names for s in range(seeds)]
        result = rcpo_jax.sweep(
            config.replace(advantage=advantage, normalize_penalty=normalize),
            progress=False,
            seed=seed_axis,
            lagrange_lr=lrs,
        )
        m = result.metrics
        for i in range(result.num_members):
            name = names[i // seeds]
            tail = slice(-max(1, updates // 5), None)  # the last fifth of the run
            members.append(
                {
                    "row": name,
                    "seed": seed_axis[i],
                    "curves": {
                        k: np.asarray(m[k][i]).tolist()
                        for k in (
                            "lagrange_multiplier",
                            "rollout_cost",
                            "explained_variance",
                            "approx_kl",
                            "grad_norm",
                            "value_loss",
                            "rollout_reward",
                        )
                    },  # fmt: skip
                    "final_lambda": float(m["lagrange_multiplier"][i, -1]),
                    "max_lambda": float(np.max(m["lagrange_multiplier"][i])),
                    "cost_last_fifth": float(np.mean(m["rollout_cost"][i, tail])),
                    "reward_last_fifth": float(np.mean(m["rollout_reward"][i, tail])),
                    "ev_last_fifth": float(np.mean(m["explained_variance"][i, tail])),
                    "approx_kl_last_fifth": float(np.mean(m["approx_kl"][i, tail])),
                    "grad_norm_last_fifth": float(np.mean(m["grad_norm"][i, tail])),
                }
            )
    for name in ROWS:
        ms = [x for x in members if x["row"] == name]
        summary.append(
            {"row": name, **{k: float(np.mean([x[k] for x in ms])) for k in ms[0] if
                             k not in ("row", "seed", "curves")}}
        )  # fmt: skip
    return members, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=150)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    members, summary = run(args.updates, args.seeds)
    cols = ["row", "final_lambda", "max_lambda", "cost_last_fifth", "reward_last_fifth"]
    cols += ["ev_last_fifth", "approx_kl_last_fifth", "grad_norm_last_fifth"]
    print(table(summary, cols))
    payload = {
        "config": BASE.resolved().to_dict(),
        "updates": args.updates,
        "seeds": args.seeds,
        "rows": ROWS,
        "summary": summary,
        "members": members,
        "limit": float(BASE.effective_cost_limit),
    }
    print(f"wrote {write('rcpo_binary', payload, args.out)}")


if __name__ == "__main__":
    main()
