"""Interleaved A/B of rcpo_jax against the PureJaxRL-style peer on CartPole, one member.

    python -m benchmarks.cartpole_ab [--repeats 5] [--updates 50]

Both programs are compiled first, then run alternately `--repeats` times; medians are
reported, which keeps a busy machine's drift out of the ratio. With 1 and 4 PPO epochs, the
difference splits into a per-epoch part and a rollout-plus-GAE part. Also timed: the rollout
alone (this library's CartPole and actor-critic networks in a 128-step scan over 8 envs,
sampling actions; no GAE, no update), to see what share of an update it is.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import rcpo_jax
from benchmarks import peer_ppo
from benchmarks.common import table, write
from rcpo_jax import networks
from rcpo_jax.acting import make_env, make_networks
from rcpo_jax.compiling import compiled
from rcpo_jax.config import stack_hyperparams


def rollout_only(config: rcpo_jax.Config, updates: int):
    env = make_env(config)
    actor, critic = make_networks(config, env)
    obs0 = jnp.zeros((env.observation_size,))
    pa, pc = actor.init(jax.random.PRNGKey(0), obs0), critic.init(jax.random.PRNGKey(1), obs0)

    @jax.jit
    def run(key):
        ts = jax.vmap(env.reset)(jax.random.split(key, config.num_envs))

        def step(ts, k):
            dist = actor.apply(pa, ts.obs)
            action = networks.sample(k, dist, True)
            value = critic.apply(pc, ts.obs)
            return jax.vmap(env.step)(ts, action), (value, networks.log_prob(dist, action, True))

        keys = jax.random.split(key, updates * config.num_steps)
        return jax.lax.scan(step, ts, keys)[1]

    return run.lower(jax.random.PRNGKey(2)).compile(), jax.random.PRNGKey(2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    u = args.updates
    rows = []
    for epochs in (1, 4):
        config = rcpo_jax.Config(total_timesteps=8 * 128 * u, update_epochs=epochs)
        init, run, _ = compiled(config, u, 1)
        hp = stack_hyperparams([config])
        state = jax.block_until_ready(init(hp))
        peer = jax.jit(
            jax.vmap(peer_ppo.make_train(total_timesteps=u * 1024, update_epochs=epochs))
        )
        keys = jax.random.split(jax.random.PRNGKey(0), 1)
        peer_c = peer.lower(keys).compile()

        def ours(run=run, state=state, hp=hp):
            return run(jax.tree.map(jnp.copy, state), hp, jnp.int32(u))

        def theirs(fn=peer_c, keys=keys):
            return fn(keys)

        fns = {"rcpo_jax": ours, "peer": theirs}
        times = {name: [] for name in fns}
        for fn in fns.values():
            jax.block_until_ready(fn())
        for _ in range(args.repeats):
            for name, fn in fns.items():
                start = time.perf_counter()
                jax.block_until_ready(fn())
                times[name].append(time.perf_counter() - start)
        ms = {name: 1e3 * float(np.median(t)) / u for name, t in times.items()}
        rows.append(
            {
                "epochs": epochs,
                "rcpo_jax_ms_per_update": ms["rcpo_jax"],
                "peer_ms_per_update": ms["peer"],
                "ratio_sps": ms["peer"] / ms["rcpo_jax"],
            }
        )
    roll, key = rollout_only(rcpo_jax.Config(), u)
    jax.block_until_ready(roll(key))
    t = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        jax.block_until_ready(roll(key))
        t.append(time.perf_counter() - start)
    rollout_ms = 1e3 * float(np.median(t)) / u
    rows.append({"epochs": "rollout only", "rcpo_jax_ms_per_update": rollout_ms})
    path = write("cartpole_ab", {"updates": u, "repeats": args.repeats, "rows": rows}, args.out)
    print(table(rows, ["epochs", "rcpo_jax_ms_per_update", "peer_ms_per_update", "ratio_sps"]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
