"""A PureJaxRL-style PPO on gymnax's CartPole-v1: the peer that CartPole throughput is compared to.

Written here in the PureJaxRL manner (one function, NamedTuple transitions, a tuple runner
state, one Adam over the joint actor-critic loss, linear lr annealing), with the same
network (separate 64x64 tanh actor and critic) and the same loop structure as rcpo_jax
(rollout scan, GAE scan, epochs x minibatches scan), but no cost, no multiplier, no
episode statistics beyond gymnax's own. `make_train(...)(key)` is one run; vmap it over
keys for several seeds.
"""

from __future__ import annotations

from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax


class ActorCritic(nn.Module):
    action_dim: int
    width: int = 64

    @nn.compact
    def __call__(self, x):
        ortho = nn.initializers.orthogonal
        a = nn.tanh(nn.Dense(self.width, kernel_init=ortho(np.sqrt(2)))(x))
        a = nn.tanh(nn.Dense(self.width, kernel_init=ortho(np.sqrt(2)))(a))
        logits = nn.Dense(self.action_dim, kernel_init=ortho(0.01))(a)
        v = nn.tanh(nn.Dense(self.width, kernel_init=ortho(np.sqrt(2)))(x))
        v = nn.tanh(nn.Dense(self.width, kernel_init=ortho(np.sqrt(2)))(v))
        return logits, nn.Dense(1, kernel_init=ortho(1.0))(v)[..., 0]


class Transition(NamedTuple):
    done: jax.Array
    action: jax.Array
    value: jax.Array
    reward: jax.Array
    log_prob: jax.Array
    obs: jax.Array


def make_train(
    num_envs=8,
    num_steps=128,
    total_timesteps=500_000,
    update_epochs=4,
    num_minibatches=4,
    lr=2.5e-4,
    gamma=0.99,
    gae_lambda=0.95,
    clip_eps=0.2,
    ent_coef=0.01,
    vf_coef=0.5,
    max_grad_norm=0.5,
):
    import gymnax

    env, env_params = gymnax.make("CartPole-v1")
    num_updates = total_timesteps // (num_envs * num_steps)
    minibatch = num_envs * num_steps // num_minibatches
    net = ActorCritic(env.action_space(env_params).n)

    def schedule(count):
        return lr * (1.0 - (count // (num_minibatches * update_epochs)) / num_updates)

    tx = optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(schedule, eps=1e-5))

    def train(key):
        key, init_key, reset_key = jax.random.split(key, 3)
        params = net.init(init_key, jnp.zeros(env.observation_space(env_params).shape))
        opt_state = tx.init(params)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(
            jax.random.split(reset_key, num_envs), env_params
        )

        def update(runner, _):
            def step(runner, _):
                params, opt_state, env_state, obs, key = runner
                key, act_key, step_key = jax.random.split(key, 3)
                logits, value = net.apply(params, obs)
                action = jax.random.categorical(act_key, logits)
                log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], 1)[:, 0]
                obs2, env_state, reward, terminated, truncated, _ = jax.vmap(
                    env.step, in_axes=(0, 0, 0, None)
                )(jax.random.split(step_key, num_envs), env_state, action, env_params)
                done = terminated | truncated
                return (params, opt_state, env_state, obs2, key), Transition(
                    done, action, value, reward, log_prob, obs
                )

            runner, traj = jax.lax.scan(step, runner, None, num_steps)
            params, opt_state, env_state, obs, key = runner
            _, last_value = net.apply(params, obs)

            def gae_step(carry, t):
                adv, next_value = carry
                delta = t.reward + gamma * next_value * (1 - t.done) - t.value
                adv = delta + gamma * gae_lambda * (1 - t.done) * adv
                return (adv, t.value), adv

            _, advantages = jax.lax.scan(
                gae_step, (jnp.zeros_like(last_value), last_value), traj, reverse=True
            )
            targets = advantages + traj.value

            def epoch(carry, _):
                params, opt_state, key = carry
                key, perm_key = jax.random.split(key)
                flat = jax.tree.map(
                    lambda x: x.reshape((-1,) + x.shape[2:]), (traj, advantages, targets)
                )
                order = jax.random.permutation(perm_key, num_envs * num_steps)
                batches = jax.tree.map(
                    lambda x: x[order].reshape((num_minibatches, minibatch) + x.shape[1:]), flat
                )

                def minibatch_step(carry, batch):
                    params, opt_state = carry
                    t, adv, target = batch

                    def loss_fn(params):
                        logits, value = net.apply(params, t.obs)
                        logp_all = jax.nn.log_softmax(logits)
                        logp = jnp.take_along_axis(logp_all, t.action[:, None], 1)[:, 0]
                        ratio = jnp.exp(logp - t.log_prob)
                        a = (adv - adv.mean()) / (adv.std() + 1e-8)
                        pg = -jnp.minimum(
                            ratio * a, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * a
                        ).mean()
                        entropy = -(jnp.exp(logp_all) * logp_all).sum(-1).mean()
                        v_loss = ((value - target) ** 2).mean()
                        return pg + vf_coef * v_loss - ent_coef * entropy

                    grads = jax.grad(loss_fn)(params)
                    updates, opt_state = tx.update(grads, opt_state)
                    return (optax.apply_updates(params, updates), opt_state), None

                (params, opt_state), _ = jax.lax.scan(minibatch_step, (params, opt_state), batches)
                return (params, opt_state, key), None

            (params, opt_state, key), _ = jax.lax.scan(
                epoch, (params, opt_state, key), None, update_epochs
            )
            return (params, opt_state, env_state, obs, key), traj.reward.sum() / jnp.maximum(
                traj.done.sum(), 1
            )

        runner = (params, opt_state, env_state, obs, key)
        return jax.lax.scan(update, runner, None, num_updates)

    return train
