"""A PureJaxRL-style PPO on gymnax's CartPole-v1: the peer that CartPole throughput is compared to.

Written here in the PureJaxRL manner (one function, NamedTuple transitions, a tuple runner
state, one Adam over the joint actor-critic loss, linear lr annealing), with the same
network (separate 64x64 tanh actor and critic) and the same loop structure as rcpo_jax
(rollout scan, GAE scan, epochs x minibatches scan), but no cost, no multiplier, no
episode statistics beyond gymnax's own. `make_train(...)(key)` is one run; vmap it over
keys for several seeds.

`extras` adds, one by one, the work rcpo_jax does per update that the bare peer does not
(issue 28's "CartPole at equal work"; each name in `EXTRAS`):
- `final_obs`: bootstrap every step from the critic's value of the observation the step
  reached (`info["final_observation"]`, before any auto-reset), a second critic pass over
  the whole rollout, instead of the next step's value;
- `two_masks`: GAE bootstraps through `1 - terminated` and cuts its recursion at
  `1 - done`, so that a truncated episode's last value counts;
- `cost`: the cart's x-position as a cost per step, the penalized reward `r - lambda * c`
  (lambda traced, 0 here), the mean step cost as the constraint's estimate and RCPO's
  multiplier step `max(0, lambda + lr * (C - alpha))`;
- `metrics`: finished episodes' return and length, the critic's explained variance, the
  policy's approx KL, clip fraction, entropy and gradient norm, returned every update;
- `two_trees`: actor and critic as two parameter trees with two Adams and two gradients
  (rcpo_jax's learner) instead of one tree and one joint loss.
With all of them the peer does the work rcpo_jax does on CartPole at lambda 0.
"""

from __future__ import annotations

from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

EXTRAS = ("final_obs", "two_masks", "cost", "metrics", "two_trees")


def _mlp(x, width, out, scale):
    ortho = nn.initializers.orthogonal
    x = nn.tanh(nn.Dense(width, kernel_init=ortho(np.sqrt(2)))(x))
    x = nn.tanh(nn.Dense(width, kernel_init=ortho(np.sqrt(2)))(x))
    return nn.Dense(out, kernel_init=ortho(scale))(x)


class ActorCritic(nn.Module):
    action_dim: int
    width: int = 64

    @nn.compact
    def __call__(self, x):
        return _mlp(x, self.width, self.action_dim, 0.01), _mlp(x, self.width, 1, 1.0)[..., 0]


class Actor(nn.Module):
    action_dim: int
    width: int = 64

    @nn.compact
    def __call__(self, x):
        return _mlp(x, self.width, self.action_dim, 0.01)


class Critic(nn.Module):
    width: int = 64

    @nn.compact
    def __call__(self, x):
        return _mlp(x, self.width, 1, 1.0)[..., 0]


class Transition(NamedTuple):
    done: jax.Array
    terminated: jax.Array
    action: jax.Array
    value: jax.Array
    reward: jax.Array
    cost: jax.Array
    log_prob: jax.Array
    obs: jax.Array
    final_obs: jax.Array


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
    extras=(),
    cost_limit=-2.0,
    lagrange_lr=0.01,
):
    import gymnax

    unknown = set(extras) - set(EXTRAS)
    if unknown:
        raise ValueError(f"extras: unknown {sorted(unknown)}; allowed: {list(EXTRAS)}")
    final_obs_on, two_masks, cost_on, metrics_on, two_trees = (e in extras for e in EXTRAS)
    env, env_params = gymnax.make("CartPole-v1")
    num_updates = total_timesteps // (num_envs * num_steps)
    minibatch = num_envs * num_steps // num_minibatches
    num_actions = env.action_space(env_params).n
    obs_shape = env.observation_space(env_params).shape

    def schedule(count):
        return lr * (1.0 - (count // (num_minibatches * update_epochs)) / num_updates)

    # one transformation; with two trees each tree gets its own state of it
    tx = optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(schedule, eps=1e-5))
    if two_trees:
        actor, critic = Actor(num_actions), Critic()

        def apply(params, obs):
            return actor.apply(params[0], obs), critic.apply(params[1], obs)

        def value_of(params, obs):
            return critic.apply(params[1], obs)

        def init_params(key):
            k1, k2 = jax.random.split(key)
            dummy = jnp.zeros(obs_shape)
            return (actor.init(k1, dummy), critic.init(k2, dummy))

        def init_opt(params):
            return (tx.init(params[0]), tx.init(params[1]))
    else:
        net = ActorCritic(num_actions)
        apply = net.apply

        def value_of(params, obs):
            return net.apply(params, obs)[1]

        def init_params(key):
            return net.init(key, jnp.zeros(obs_shape))

        init_opt = tx.init

    def losses(params, t, adv, target):
        logits, value = apply(params, t.obs)
        logp_all = jax.nn.log_softmax(logits)
        logp = jnp.take_along_axis(logp_all, t.action[:, None], 1)[:, 0]
        log_ratio = logp - t.log_prob
        ratio = jnp.exp(log_ratio)
        a = (adv - adv.mean()) / (adv.std() + 1e-8)
        pg = -jnp.minimum(ratio * a, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * a).mean()
        entropy = -(jnp.exp(logp_all) * logp_all).sum(-1).mean()
        v_loss = ((value - target) ** 2).mean()
        info = (
            entropy,
            ((ratio - 1) - log_ratio).mean(),
            (jnp.abs(ratio - 1) > clip_eps).mean(),
        )
        return pg - ent_coef * entropy, vf_coef * v_loss, info

    def apply_grads(params, opt_state, t, adv, target):
        if two_trees:
            (policy_grads, info) = jax.grad(
                lambda p: losses((p, params[1]), t, adv, target)[::2], has_aux=True
            )(params[0])
            value_grads = jax.grad(lambda p: losses((params[0], p), t, adv, target)[1])(params[1])
            grads = (policy_grads, value_grads)
            u0, s0 = tx.update(policy_grads, opt_state[0])
            u1, s1 = tx.update(value_grads, opt_state[1])
            updates, opt_state = (u0, u1), (s0, s1)
        else:

            def joint(p):
                pg, v, info = losses(p, t, adv, target)
                return pg + v, info

            grads, info = jax.grad(joint, has_aux=True)(params)
            updates, opt_state = tx.update(grads, opt_state)
        return optax.apply_updates(params, updates), opt_state, (*info, optax.tree.norm(grads))

    def train(key):
        key, init_key, reset_key = jax.random.split(key, 3)
        params = init_params(init_key)
        opt_state = init_opt(params)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(
            jax.random.split(reset_key, num_envs), env_params
        )
        zeros = jnp.zeros(num_envs)
        # lambda, episode return and length so far, last finished means (return, length)
        book = (jnp.float32(0.0), zeros, zeros, jnp.float32(jnp.nan), jnp.float32(jnp.nan))

        def update(runner, _):
            def step(runner, _):
                params, opt_state, env_state, obs, key, book = runner
                key, act_key, step_key = jax.random.split(key, 3)
                logits, value = apply(params, obs)
                action = jax.random.categorical(act_key, logits)
                log_prob = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], 1)[:, 0]
                obs2, env_state, reward, terminated, truncated, info = jax.vmap(
                    env.step, in_axes=(0, 0, 0, None)
                )(jax.random.split(step_key, num_envs), env_state, action, env_params)
                done = terminated | truncated
                final = info["final_observation"]
                cost = final[:, 0] if cost_on else jnp.zeros_like(reward)
                if metrics_on:
                    lam, ep_ret, ep_len, last_ret, last_len = book
                    ep_ret, ep_len = ep_ret + reward, ep_len + 1
                    n = done.sum()
                    last_ret = jnp.where(n > 0, (ep_ret * done).sum() / jnp.maximum(n, 1), last_ret)
                    last_len = jnp.where(n > 0, (ep_len * done).sum() / jnp.maximum(n, 1), last_len)
                    book = (lam, ep_ret * (1 - done), ep_len * (1 - done), last_ret, last_len)
                return (params, opt_state, env_state, obs2, key, book), Transition(
                    done, terminated, action, value, reward, cost, log_prob, obs, final
                )

            runner, traj = jax.lax.scan(step, runner, None, num_steps)
            params, opt_state, env_state, obs, key, book = runner
            lam = book[0]
            last_value = value_of(params, obs)
            if final_obs_on:
                next_values = value_of(params, traj.final_obs)
            else:
                next_values = jnp.concatenate([traj.value[1:], last_value[None]])
            reward = traj.reward - lam * traj.cost if cost_on else traj.reward
            bootstrap = traj.terminated if two_masks else traj.done

            def gae_step(adv, t):
                reward, value, next_value, bootstrap, done = t
                delta = reward + gamma * next_value * (1 - bootstrap) - value
                adv = delta + gamma * gae_lambda * (1 - done) * adv
                return adv, adv

            _, advantages = jax.lax.scan(
                gae_step,
                jnp.zeros_like(last_value),
                (reward, traj.value, next_values, bootstrap, traj.done),
                reverse=True,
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
                    params, opt_state, info = apply_grads(params, opt_state, *batch)
                    return (params, opt_state), info

                (params, opt_state), info = jax.lax.scan(
                    minibatch_step, (params, opt_state), batches
                )
                return (params, opt_state, key), info

            (params, opt_state, key), info = jax.lax.scan(
                epoch, (params, opt_state, key), None, update_epochs
            )
            out = traj.reward.sum() / jnp.maximum(traj.done.sum(), 1)
            if cost_on:
                lam = jnp.maximum(0.0, lam + lagrange_lr * (traj.cost.mean() - cost_limit))
                book = (lam, *book[1:])
            if metrics_on:
                residual = jnp.var(targets - traj.value) / jnp.maximum(jnp.var(targets), 1e-8)
                out = (out, book[3], book[4], lam, 1 - residual, *(x[-1].mean() for x in info))
            return (params, opt_state, env_state, obs, key, book), out

        runner = (params, opt_state, env_state, obs, key, book)
        return jax.lax.scan(update, runner, None, num_updates)

    return train
