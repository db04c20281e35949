"""`constraint_policy='deployed'`: C measured on the deterministic policy's own envs.

The reference is a step-by-step Python loop over the env with the actor's mean action (the
argmax on CartPole), from the deployed envs' reset state, written here without `unroll`.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config, acting, networks
from rcpo_jax.program import make_program

SMALL = Config(
    total_timesteps=8 * 32 * 6, num_envs=8, num_steps=32, lagrange_lr=0.05, cost_limit=-0.5
)
DEPLOYED = SMALL.replace(constraint_policy="deployed")


def deterministic_loop_cost(config, state):
    """(mean step cost, mean over finished episodes of cost / length) of `num_steps` steps of
    the mean action from `state.deployed.timestep`, one Python step at a time."""
    env = acting.make_env(config)
    actor, _ = acting.make_networks(config, env)
    step = jax.jit(jax.vmap(env.step))
    timestep, costs, per_episode = state.deployed.timestep, [], []
    for _ in range(config.num_steps):
        logits = actor.apply(state.learner.actor_params, timestep.obs)
        timestep = step(timestep, networks.mode(logits, env.discrete))
        costs.append(np.asarray(timestep.cost, np.float64))
        for b in np.flatnonzero(np.asarray(timestep.done)):
            f = timestep.finished
            per_episode.append(float(f.episode_cost[b]) / float(f.episode_length[b]))
    return float(np.mean(costs)), float(np.mean(per_episode))


@pytest.mark.timeout(300)
@pytest.mark.parametrize("estimate", ["rollout", "episodes"])
def test_first_update_reads_the_deterministic_policys_cost_and_trains_as_the_default(estimate):
    deployed = DEPLOYED.replace(constraint_estimate=estimate)
    hp = deployed.hyperparams()
    program = make_program(deployed, chunk_updates=1)
    state = program.init(hp)
    rollout_cost, episodes_cost = deterministic_loop_cost(deployed, state)
    expected = rollout_cost if estimate == "rollout" else episodes_cost
    _, metrics = jax.jit(program.run)(state, hp, jnp.int32(1))
    np.testing.assert_allclose(float(metrics.constraint[0]), expected, rtol=1e-5, atol=1e-7)
    # lambda_1 = max(0, lambda_0 + lr (C_1 - alpha)), lambda_0 = 0.
    np.testing.assert_allclose(
        float(metrics.lagrange_multiplier[0]), max(0.0, 0.05 * (expected + 0.5)), rtol=1e-5
    )
    # The training rollout and the update are the default's: only C and lambda differ.
    trained = SMALL.replace(constraint_estimate=estimate)
    base = make_program(trained, chunk_updates=1)
    _, base_metrics = jax.jit(base.run)(base.init(trained.hyperparams()), hp, jnp.int32(1))
    for name in ("rollout_reward", "rollout_cost", "episode_return", "episode_cost",
                 "episodes_completed", "policy_loss", "value_loss", "entropy"):  # fmt: skip
        np.testing.assert_array_equal(getattr(metrics, name), getattr(base_metrics, name), name)
    assert float(metrics.constraint[0]) != float(base_metrics.constraint[0])


@pytest.mark.timeout(300)
def test_multiplier_follows_the_deployed_cost_over_a_run_and_chunks_carry_it():
    whole = rcpo_jax.train(DEPLOYED)
    c = np.asarray(whole.metrics["constraint"], np.float64)
    lam, expected = 0.0, []
    for c_k in c:  # hand-computed projected ascent, skipped without an estimate
        lam = lam if np.isnan(c_k) else max(0.0, lam + 0.05 * (c_k + 0.5))
        expected.append(lam)
    np.testing.assert_allclose(whole.metrics["lagrange_multiplier"], expected, rtol=1e-5)
    trained = rcpo_jax.train(SMALL)
    assert not np.array_equal(c, trained.metrics["constraint"], equal_nan=True)
    chunked = rcpo_jax.train(DEPLOYED, chunk_updates=4)  # 6 updates: 4 + 2 (partial)
    for name in whole.metrics:
        np.testing.assert_array_equal(whole.metrics[name], chunked.metrics[name], name)
    # The default's state has no deployed envs: its checkpoints keep their leaves.
    assert jax.tree.leaves(trained.state.deployed) == []
    extra = len(jax.tree.leaves(whole.state)) - len(jax.tree.leaves(trained.state))
    assert extra == len(jax.tree.leaves(whole.state.deployed)) > 0


@pytest.mark.timeout(300)
def test_a_fixed_lambda_trains_bitwise_as_the_default_over_a_run():
    """The deployed rollout only measures: with lambda fixed nothing else changes."""
    fixed = SMALL.replace(lagrange_lr=0.0, lagrange_init=0.5)
    a = rcpo_jax.train(fixed)
    b = rcpo_jax.train(fixed.replace(constraint_policy="deployed"))
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    for name in ("episode_return", "rollout_cost", "policy_loss", "value_loss"):
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name], name)


def test_bad_constraint_policy_is_refused_by_name():
    with pytest.raises(ValueError, match=r"constraint_policy.*'trained'.*'deployed'"):
        Config(constraint_policy="deterministic")


def test_the_cli_says_when_nothing_reads_the_deployed_cost(capsys):
    """A fixed lambda with a PPO-style update: the second rollout only measures; the CLI says
    so before the run. A learned multiplier, or CPO's own gap, reads it: no note."""
    from rcpo_jax.cli import _deployed_c_unread, main

    deployed = Config(constraint_policy="deployed")
    assert _deployed_c_unread(deployed)
    assert not _deployed_c_unread(deployed.replace(lagrange_lr=0.1))
    assert not _deployed_c_unread(deployed.replace(pid_kp=0.1))
    assert not _deployed_c_unread(deployed.replace(policy_update="cpo", advantage="cost_critic"))
    assert not _deployed_c_unread(Config())  # the trained policy's rollout is the training one
    size = ["--total-timesteps", "256", "--num-envs", "4", "--num-steps", "32", "--quiet"]
    assert main(["train", "--constraint-policy", "deployed", *size]) == 0
    assert "nothing reads the deployed policy's C" in capsys.readouterr().err
