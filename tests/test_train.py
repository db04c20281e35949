"""The compiled program: plain-PPO equivalence, sweep == single run, no recompiles, learning."""

import dataclasses

import jax
import numpy as np
import pytest
from compiles import compile_events

import rcpo_jax
from rcpo_jax import Config, envs
from rcpo_jax.envs.cartpole import CartPole

SMALL = Config(total_timesteps=8 * 32 * 12, num_envs=8, num_steps=32)


def assert_trees_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@dataclasses.dataclass(frozen=True)
class LoudCostCartPole(CartPole):
    """CartPole whose cost is a thousand times larger: must not matter when lambda is 0."""

    def transition(self, env_state, action):
        state, obs, reward, cost, terminated = super().transition(env_state, action)
        return state, obs, reward, 1000.0 * cost + 5.0, terminated


envs.register("cartpole_loud_cost", LoudCostCartPole)


def test_zero_multiplier_is_plain_ppo():
    a = rcpo_jax.train(SMALL.replace(lagrange_init=0.0, lagrange_lr=0.0))
    b = rcpo_jax.train(SMALL.replace(env="cartpole_loud_cost", lagrange_init=0.0, lagrange_lr=0.0))
    assert_trees_equal(a.params, b.params)
    for name in ("episode_return", "policy_loss", "value_loss"):
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])
    assert not np.array_equal(a.metrics["rollout_cost"], b.metrics["rollout_cost"])


def test_penalty_changes_training():
    a = rcpo_jax.train(SMALL)
    b = rcpo_jax.train(SMALL.replace(lagrange_init=1.0))
    assert not np.array_equal(a.metrics["value_loss"], b.metrics["value_loss"])


def test_determinism():
    a = rcpo_jax.train(SMALL.replace(seed=3))
    b = rcpo_jax.train(SMALL.replace(seed=3))
    assert_trees_equal(a.params, b.params)
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])


def test_sweep_member_equals_single_run_and_compiles_once():
    config = SMALL.replace(lagrange_lr=0.01)
    axes = dict(seed=[0, 1, 2], lagrange_init=[0.0, 0.5, 2.0], lagrange_lr=[0.01, 0.0, 0.0])
    swept = rcpo_jax.sweep(config, **axes)
    # Exact over the whole run, where the kernel is the same: the same members in another
    # order (same member count, so the same batched program) are bitwise the same runs, every
    # metric of every update and the final parameters: a member's run depends on its own
    # hyperparameters alone, not on its neighbours nor on its place in the sweep.
    order = [2, 0, 1]
    permuted = rcpo_jax.sweep(config, **{k: [v[i] for i in order] for k, v in axes.items()})
    for j, i in enumerate(order):
        for name, values in swept.metrics.items():
            np.testing.assert_array_equal(permuted.metrics[name][j], values[i], err_msg=name)
        assert_trees_equal(permuted.member(j).params, swept.member(i).params)
    # The single run is the unbatched kernel, whose rounding differs from the batched one's in
    # the last bits; RL compounds such differences once episodes end at other steps, so the
    # two agree to rounding over the first updates only (measured: identical for 16 updates
    # on CartPole, then apart; DESIGN.md). Over the whole run they agree exactly in what
    # rounding cannot move: the steps counted, a fixed multiplier, finiteness.
    for i in range(3):
        single = rcpo_jax.train(swept.member_config(i))
        for name in ("episode_return", "episode_length", "policy_loss", "lagrange_multiplier"):
            np.testing.assert_allclose(
                swept.metrics[name][i, :4], single.metrics[name][:4], rtol=1e-5, atol=1e-6
            )
        for name in ("timesteps", "finite"):
            np.testing.assert_array_equal(swept.metrics[name][i], single.metrics[name])
        if axes["lagrange_lr"][i] == 0.0:
            np.testing.assert_array_equal(
                single.metrics["lagrange_multiplier"], swept.metrics["lagrange_multiplier"][i]
            )
    # A fixed multiplier is exact whatever the rounding: it never moves.
    np.testing.assert_array_equal(swept.metrics["lagrange_multiplier"][1], 0.5)
    np.testing.assert_array_equal(swept.metrics["lagrange_multiplier"][2], 2.0)

    with compile_events() as compiles:
        other = rcpo_jax.sweep(
            config, seed=[7, 8, 9], actor_lr=[1e-3, 3e-4, 1e-4], gamma=[0.9, 0.95, 0.99]
        )
    assert not compiles, compiles
    assert not np.array_equal(other.metrics["episode_return"], swept.metrics["episode_return"])
    # Positive control: a static change (the rollout length) does compile.
    with compile_events() as compiles:
        rcpo_jax.sweep(config.replace(num_steps=16), seed=[7, 8, 9])
    assert compiles


def test_chunked_equals_single_chunk():
    whole = rcpo_jax.train(SMALL, chunk_updates=SMALL.num_updates)
    chunked = rcpo_jax.train(SMALL, chunk_updates=5)  # 12 updates: 5 + 5 + 2 (partial)
    for name in whole.metrics:
        np.testing.assert_array_equal(whole.metrics[name], chunked.metrics[name])
    assert_trees_equal(whole.params, chunked.params)


def test_metrics_shapes_and_episode_stats_across_rollouts():
    config = SMALL.replace(num_steps=4, total_timesteps=8 * 4 * 40)  # episodes span rollouts
    result = rcpo_jax.train(config)
    m = result.metrics
    assert all(v.shape == (config.num_updates,) for v in m.values())
    done = m["episodes_completed"] > 0
    assert done.sum() > 5
    # CartPole pays 1 per step, so an exact return equals an exact length.
    np.testing.assert_array_equal(m["episode_return"][done], m["episode_length"][done])
    assert m["episode_length"][done].max() > config.num_steps
    first = np.argmax(done)
    assert np.isnan(m["episode_return"][:first]).all()
    # An update without finished episodes repeats the last value.
    for i in range(first + 1, len(done)):
        if not done[i]:
            assert m["episode_return"][i] == m["episode_return"][i - 1]
    np.testing.assert_array_equal(m["timesteps"], np.arange(1, config.num_updates + 1) * 32)


@pytest.mark.run_heavy
@pytest.mark.timeout(300)
def test_plain_ppo_learns_cartpole():
    result = rcpo_jax.train(Config(total_timesteps=500_000))
    final = result.metrics["episode_return"][-10:].mean()
    assert final >= 450, final


@pytest.mark.run_heavy
@pytest.mark.timeout(300)
def test_rcpo_moves_the_cart_left():
    config = Config.preset("cartpole-seed")
    result = rcpo_jax.sweep(config, seed=[0, 1, 0, 1], lagrange_lr=[0.05, 0.05, 0.0, 0.0])
    m = result.metrics
    lam = m["lagrange_multiplier"]
    constraint = m["constraint"]
    # While C > alpha the multiplier rises, every update that has an estimate.
    for i in (0, 1):
        rising = np.diff(lam[i]) > 0
        above = constraint[i, 1:] > config.effective_cost_limit
        np.testing.assert_array_equal(rising[above], True)
        assert lam[i, -1] > 1.0
    np.testing.assert_array_equal(lam[2:], 0.0)
    # The constrained cart sits left of the unconstrained one.
    late = slice(-20, None)
    constrained = m["episode_cost"][:2, late].mean()
    unconstrained = m["episode_cost"][2:, late].mean()
    assert constrained < unconstrained - 0.5, (constrained, unconstrained)


def test_learning_rate_anneals_once_per_update_however_many_steps_it_takes():
    # CUP steps the actor's Adam twice per update and a KL stop takes fewer steps: the rate
    # must follow the update index k (1 - k / num_updates), never the optimizer's step count,
    # which ran past the schedule's end, where a linear decay is negative (CUP climbed its loss).
    import jax.numpy as jnp

    from rcpo_jax import program

    config = SMALL  # anneal_lr=True, 12 updates
    hp = config.hyperparams()
    params = {"w": jnp.zeros(3)}
    grad = {"w": jnp.ones(3)}
    for k, prior_steps in [(0, 0), (5, 0), (5, 400), (11, 3 * 12 * 32)]:
        tx, *_ = program._optimizers(config, hp, jnp.int32(k))
        state = tx.init(params)
        for _ in range(prior_steps):
            _, state = tx.update(grad, state, params)
        step, _ = tx.update(grad, state, params)
        expected = -float(hp.actor_lr) * (1.0 - k / config.num_updates)
        np.testing.assert_allclose(step["w"], expected, rtol=1e-3)
    fixed, *_ = program._optimizers(SMALL.replace(anneal_lr=False), hp, jnp.int32(11))
    step, _ = fixed.update(grad, fixed.init(params), params)
    np.testing.assert_allclose(step["w"], -float(hp.actor_lr), rtol=1e-3)
