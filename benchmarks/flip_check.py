"""Why does a HalfCheetah policy's return vary between episodes? Per-episode return and posture.

    python -m benchmarks.flip_check benchmarks/results/<run>-policies [--episodes 20]

For every member of a saved sweep: `--episodes` deterministic episodes from fresh resets,
each episode's return, average torque, and the share of its steps spent upside down
(cos of the torso's pitch, qpos[2], below 0: the cheetah on its back). A bimodal return
with a large upside-down share says the policy sometimes flips and runs on its back.
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

import rcpo_jax
from benchmarks.common import table, write
from rcpo_jax import acting


def episodes(policy, num: int, seed: int) -> dict[str, np.ndarray]:
    env = policy.env
    apply = acting.policy_apply(policy.config, env)

    @jax.jit
    def run(params, key):
        reset_key, act_key = jax.random.split(key)
        timestep = jax.vmap(env.reset)(jax.random.split(reset_key, num))
        act = acting.acting_policy(apply, params, deterministic=True)
        flipped = lambda ts: jnp.cos(ts.env_state.qpos[:, 2]) < 0  # noqa: E731  ([B, nq])
        _, traj = acting.unroll(env, act, timestep, act_key, env.max_episode_steps, flipped)
        ret, cost, length = acting.first_episodes(traj)
        return ret, cost / length, traj.record.mean(axis=0)

    ret, torque, upside_down = (np.asarray(x) for x in run(policy.params, jax.random.PRNGKey(seed)))
    return {"return": ret, "torque": torque, "upside_down": upside_down}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--members", type=int, nargs="+", default=None, help="default: all")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    with open(os.path.join(args.policies, "policy.json")) as f:
        axes = json.load(f)["axes"]
    size = len(next(iter(axes.values())))
    rows, per_episode = [], []
    for i in args.members if args.members is not None else range(size):
        policy = rcpo_jax.load(args.policies, member=i)
        ep = episodes(policy, args.episodes, args.seed)
        flipped = ep["upside_down"] > 0.5
        upright_ret, flipped_ret = ep["return"][~flipped], ep["return"][flipped]
        rows.append(
            {
                **{k: v[i] for k, v in axes.items()},
                "return_mean": float(ep["return"].mean()),
                "return_std": float(ep["return"].std()),
                "return_min": float(ep["return"].min()),
                "torque": float(ep["torque"].mean()),
                "flipped_episodes": f"{int(flipped.sum())}/{args.episodes}",
                "return_upright": float(upright_ret.mean()) if len(upright_ret) else None,
                "return_flipped": float(flipped_ret.mean()) if len(flipped_ret) else None,
            }
        )
        per_episode.append({k: v.tolist() for k, v in ep.items()})
    path = write("flip_check", {"policies": args.policies, "rows": rows,
                                "episodes": per_episode}, args.out)  # fmt: skip
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
