"""The on-policy family: FOCOPS, CUP and P3O against loop-by-loop transcriptions of OmniSafe's
losses, their lambda = 0 / kappa = 0 limits, ALGORITHMS and the CLI's --algo."""

import math
import subprocess
import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import compile_events

import rcpo_jax
from rcpo_jax import Config, acting, first_order, networks, ppo, updates
from rcpo_jax.algorithms import ALGORITHMS
from rcpo_jax.config import group_by_program
from rcpo_jax.envs import transforms
from rcpo_jax.envs.probe import BinaryBandit

# A small fixed batch: N samples of a 3-d observation, a 2-d Gaussian (or 3-way categorical)
# policy, the acting policy's log-probabilities from other parameters (ratios away from 1).
N = 8
OBS = 3


def _setup(discrete: bool):
    key = jax.random.PRNGKey(0)
    k_obs, k_new, k_old, k_act, k_adv, k_cadv = jax.random.split(key, 6)
    actor = networks.Actor((8,), "tanh", 3 if discrete else 2, discrete)
    obs = jax.random.normal(k_obs, (N, OBS))
    new = actor.init(k_new, obs[0])
    old = actor.init(k_old, obs[0])
    if not discrete:  # log-stds apart, so the KL has a variance term
        new["params"]["log_std"] = jnp.array([-0.3, 0.2])
        old["params"]["log_std"] = jnp.array([-0.1, -0.2])
    # Mix the two: a policy near the acting one, as after a few minibatch steps.
    new = jax.tree.map(lambda a, b: b + 0.5 * (a - b), new, old)
    old_out = actor.apply(old, obs)
    action = networks.sample(k_act, old_out, discrete)
    batch = ppo.Batch(
        obs=obs,
        action=action,
        log_prob=networks.log_prob(old_out, action, discrete),
        value=jnp.zeros(N),
        advantage=jnp.zeros(N),
        returns=jnp.zeros(N),
        reward_advantage=jax.random.normal(k_adv, (N,)),
        cost_advantage=jax.random.normal(k_cadv, (N,)),
        old_dist=networks.per_sample(old_out, discrete),
    )
    return actor, new, old, batch


def _hp(**changes):
    values = dict(
        clip_eps=0.2, ent_coef=0.01, focops_lam=1.5, focops_eta=0.02, p3o_kappa=20.0,
        gamma=0.99, gae_lambda=0.95, target_kl=0.01,
    )  # fmt: skip
    return types.SimpleNamespace(**{**values, **changes})


# ---- OmniSafe's losses, transcribed sample by sample (torch.distributions' formulas) ----


def _gaussian(actor, params, o):
    mean, log_std = actor.apply(params, o)
    return mean, jnp.exp(log_std)


def _ref_terms(actor, params, old_params, batch, i, discrete):
    """(log-prob of the action, KL(new || old), entropy) of sample i, as torch computes them."""
    o, a = batch.obs[i], batch.action[i]
    if discrete:
        p = jax.nn.softmax(actor.apply(params, o))
        q = jax.nn.softmax(actor.apply(old_params, o))
        logp = jnp.log(p[a])
        kl = sum(p[j] * (jnp.log(p[j]) - jnp.log(q[j])) for j in range(p.shape[0]))
        ent = -sum(p[j] * jnp.log(p[j]) for j in range(p.shape[0]))
        return logp, kl, ent
    mean, std = _gaussian(actor, params, o)
    old_mean, old_std = _gaussian(actor, old_params, o)
    logp, kl, ent = 0.0, 0.0, 0.0
    for j in range(mean.shape[0]):
        logp += -((a[j] - mean[j]) ** 2) / (2 * std[j] ** 2) - jnp.log(std[j])
        logp += -math.log(math.sqrt(2 * math.pi))
        var_ratio = (std[j] / old_std[j]) ** 2
        t1 = ((mean[j] - old_mean[j]) / old_std[j]) ** 2
        kl += 0.5 * (var_ratio + t1 - 1 - jnp.log(var_ratio))
        ent += 0.5 + 0.5 * math.log(2 * math.pi) + jnp.log(std[j])
    return logp, kl, ent


def focops_reference(actor, params, old_params, batch, lam, hp, discrete):
    """OmniSafe FOCOPS._loss_pi with _compute_adv_surrogate's (A_r - lam A_c) / (1 + lam)."""
    loss, entropy = 0.0, 0.0
    for i in range(N):
        logp, kl, ent = _ref_terms(actor, params, old_params, batch, i, discrete)
        ratio = jnp.exp(logp - batch.log_prob[i])
        adv = (batch.reward_advantage[i] - lam * batch.cost_advantage[i]) / (1 + lam)
        mask = jnp.where(jax.lax.stop_gradient(kl) <= hp.focops_eta, 1.0, 0.0)
        loss += (kl - (1 / hp.focops_lam) * ratio * adv) * mask
        entropy += ent
    return loss / N - hp.ent_coef * entropy / N


def cup_reference(actor, params, old_params, batch, lam, hp, discrete):
    """OmniSafe CUP._loss_pi_cost: mean of lam * coef * ratio * A_c + KL(new || old)."""
    coef = (1 - hp.gamma * hp.gae_lambda) / (1 - hp.gamma)
    loss = 0.0
    for i in range(N):
        logp, kl, _ = _ref_terms(actor, params, old_params, batch, i, discrete)
        ratio = jnp.exp(logp - batch.log_prob[i])
        loss += lam * coef * ratio * batch.cost_advantage[i] + kl
    return loss / N


def p3o_reference(actor, params, old_params, batch, jc, hp, discrete):
    """OmniSafe P3O: PPO._loss_pi on A_r plus kappa * relu(mean(ratio * A_c) + Jc)."""
    pg, entropy, surr_cadv = 0.0, 0.0, 0.0
    for i in range(N):
        logp, _, ent = _ref_terms(actor, params, old_params, batch, i, discrete)
        ratio = jnp.exp(logp - batch.log_prob[i])
        clipped = jnp.clip(ratio, 1 - hp.clip_eps, 1 + hp.clip_eps)
        adv = batch.reward_advantage[i]
        pg += jnp.minimum(ratio * adv, clipped * adv)
        entropy += ent
        surr_cadv += ratio * batch.cost_advantage[i]
    loss_reward = -pg / N - hp.ent_coef * entropy / N
    return loss_reward + hp.p3o_kappa * jax.nn.relu(surr_cadv / N + jc)


def _check(lib_loss, ref_loss, params):
    np.testing.assert_allclose(lib_loss(params), ref_loss(params), rtol=1e-5, atol=1e-6)
    got, want = jax.grad(lib_loss)(params), jax.grad(ref_loss)(params)
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-4, atol=1e-6)
    assert any(float(jnp.abs(g).max()) > 1e-4 for g in jax.tree.leaves(got))


@pytest.mark.parametrize("discrete", [False, True])
@pytest.mark.parametrize("lam", [0.0, 0.7])
def test_focops_loss_and_gradient_equal_omnisafes(discrete, lam):
    actor, params, old, batch = _setup(discrete)
    kl = networks.kl_divergence(actor.apply(params, batch.obs), batch.old_dist, discrete)
    hp = _hp(focops_eta=float(jnp.median(kl)))  # about half the samples leave the loss
    constraint = updates.Constraint(jnp.float32(lam), jnp.float32(0.0))

    def lib(p):
        dist = actor.apply(p, batch.obs)
        return first_order.focops_loss(dist, batch, hp, constraint, discrete)[0]

    _check(lib, lambda p: focops_reference(actor, p, old, batch, lam, hp, discrete), params)


@pytest.mark.parametrize("discrete", [False, True])
def test_cup_projection_loss_and_gradient_equal_omnisafes(discrete):
    actor, params, old, batch = _setup(discrete)
    hp, lam = _hp(), 0.4
    constraint = updates.Constraint(jnp.float32(lam), jnp.float32(0.0))

    def lib(p):
        dist = actor.apply(p, batch.obs)
        return first_order.cup_projection_loss(dist, batch, hp, constraint, discrete)

    _check(lib, lambda p: cup_reference(actor, p, old, batch, lam, hp, discrete), params)


@pytest.mark.parametrize("discrete", [False, True])
@pytest.mark.parametrize("excess", [-0.3, 0.3])
def test_p3o_loss_and_gradient_equal_omnisafes(discrete, excess):
    actor, params, old, batch = _setup(discrete)
    hp = _hp()
    constraint = updates.Constraint(jnp.float32(0.0), jnp.float32(excess))
    # The library normalises A_r per minibatch (as its PPO); OmniSafe's loss takes it as given.
    r = np.asarray(batch.reward_advantage)
    ref_batch = batch.replace(reward_advantage=jnp.asarray((r - r.mean()) / (r.std() + 1e-8)))

    def lib(p):
        return first_order.p3o_loss(actor.apply(p, batch.obs), batch, hp, constraint, discrete)[0]

    _check(lib, lambda p: p3o_reference(actor, p, old, ref_batch, excess, hp, discrete), params)


def _ppo_reference(actor, params, batch, adv, hp, discrete):
    """OmniSafe PPO._loss_pi on `adv` as given (clipped surrogate minus the entropy bonus)."""
    pg, entropy = 0.0, 0.0
    for i in range(N):
        logp, _, ent = _ref_terms(actor, params, params, batch, i, discrete)
        ratio = jnp.exp(logp - batch.log_prob[i])
        clipped = jnp.clip(ratio, 1 - hp.clip_eps, 1 + hp.clip_eps)
        pg += jnp.minimum(ratio * adv[i], clipped * adv[i])
        entropy += ent
    return -pg / N - hp.ent_coef * entropy / N


def _reference_step(loss, params, opt_state, tx, max_grad_norm):
    """One optimizer step of `loss` after a global-norm clip (the optimizer is the library's)."""
    import optax

    grads = jax.grad(loss)(params)
    norm = optax.tree.norm(grads)
    grads = jax.tree.map(lambda g: g * jnp.minimum(1.0, max_grad_norm / (norm + 1e-6)), grads)
    updates, opt_state = tx.update(grads, opt_state)
    return optax.apply_updates(params, updates), opt_state


@pytest.mark.parametrize("kind", ["focops", "cup"])
def test_update_step_equals_the_transcription(kind):
    """One epoch of one minibatch of the library's update against OmniSafe's rule written out:
    rollout standardisation, the acting policy as pi_old, the critic's joint clip, and CUP's
    second step from the first step's policy."""
    discrete = False
    actor, _, acting_params, batch = _setup(discrete)
    critic = networks.Critic((8,), "tanh")
    critic_params = critic.init(jax.random.PRNGKey(5), batch.obs[0])
    cost_critic = networks.Critic((8,), "tanh")
    cost_params = cost_critic.init(jax.random.PRNGKey(6), batch.obs[0])
    tx = ppo.adam(1e-2)
    learner = ppo.LearnerState(
        acting_params, critic_params, tx.init(acting_params), tx.init(critic_params),
        cost_params, tx.init(cost_params),
    )  # fmt: skip
    returns = jnp.linspace(-1.0, 1.0, N)
    batch = batch.replace(returns=returns, cost_returns=returns[::-1], old_dist=None)
    hp = _hp(vf_coef=0.5, max_grad_norm=0.5, focops_eta=0.05)
    lam = 0.3
    constraint = updates.Constraint(jnp.float32(lam), jnp.float32(0.1))
    config = Config(policy_update=kind, advantage="cost_critic", update_epochs=1, num_minibatches=1)
    update = updates.make_update(
        config, actor.apply, critic.apply, cost_critic.apply, updates.Optimizers(tx, tx, tx), False
    )
    as_rollout = jax.tree.map(lambda x: x[:, None], batch)  # [T = N, B = 1]
    got, _ = update(learner, as_rollout, jax.random.PRNGKey(7), hp, constraint)

    def std(x):
        x = np.asarray(x)
        return jnp.asarray((x - x.mean()) / (x.std() + 1e-8))

    # OmniSafe's VectorOnPolicyBuffer.get(): adv_r standardised, adv_c only centred.
    cost = np.asarray(batch.cost_advantage)
    ref = batch.replace(
        reward_advantage=std(batch.reward_advantage), cost_advantage=jnp.asarray(cost - cost.mean())
    )

    def value_loss(p):
        return jnp.mean((returns - critic.apply(p, batch.obs)) ** 2)

    if kind == "focops":

        def actor_loss(p):
            return focops_reference(actor, p, acting_params, ref, lam, hp, discrete)

    else:

        def actor_loss(p):
            return _ppo_reference(actor, p, ref, ref.reward_advantage, hp, discrete)

    def joint(both):
        return actor_loss(both[0]) + hp.vf_coef * value_loss(both[1])

    (actor_params, critic_new), (actor_state, _) = _reference_step(
        joint,
        (acting_params, critic_params),
        (learner.actor_opt_state, learner.critic_opt_state),
        _Pair(tx),
        hp.max_grad_norm,
    )
    if kind == "cup":  # the second step: from the first step's policy, on the actor alone
        first = actor_params
        actor_params, _ = _reference_step(
            lambda p: cup_reference(actor, p, first, ref, lam, hp, discrete),
            first,
            actor_state,
            tx,
            hp.max_grad_norm,
        )
        moved = jnp.abs(actor_params["params"]["log_std"] - first["params"]["log_std"])
        assert float(moved.max()) > 0
    for g, w in zip(
        jax.tree.leaves((got.actor_params, got.critic_params)),
        jax.tree.leaves((actor_params, critic_new)),
        strict=True,
    ):
        np.testing.assert_allclose(g, w, rtol=1e-4, atol=1e-6)


class _Pair:
    """Two networks' optimizers, each the same transformation on its own state."""

    def __init__(self, tx):
        self.tx = tx

    def update(self, grads, states):
        (ua, sa), (ub, sb) = (self.tx.update(g, s) for g, s in zip(grads, states, strict=True))
        return (ua, ub), (sa, sb)


def test_kl_divergence_is_zero_at_equal_policies_and_positive_apart():
    for discrete in (False, True):
        actor, params, old, batch = _setup(discrete)
        same = networks.kl_divergence(batch.old_dist, batch.old_dist, discrete)
        np.testing.assert_allclose(same, 0.0, atol=1e-6)
        apart = networks.kl_divergence(actor.apply(params, batch.obs), batch.old_dist, discrete)
        assert bool(jnp.all(apart > 0))


def test_standardize_and_center_are_per_constraint_over_the_rollout():
    x = jax.random.normal(jax.random.PRNGKey(1), (5, 4, 2)) * jnp.array([1.0, 10.0]) + 3.0
    s = np.asarray(first_order.standardize(x))
    np.testing.assert_allclose(s.mean(axis=(0, 1)), 0.0, atol=1e-5)
    np.testing.assert_allclose(s.std(axis=(0, 1)), 1.0, atol=1e-4)
    c = np.asarray(first_order.center(x))
    np.testing.assert_allclose(c.mean(axis=(0, 1)), 0.0, atol=1e-5)
    np.testing.assert_allclose(c.std(axis=(0, 1)), np.asarray(x).std(axis=(0, 1)), rtol=1e-5)


# ---- The whole programs: limits, one compile per sweep ----

TINY = Config(
    env="binary_bandit",
    num_envs=4,
    num_steps=50,
    total_timesteps=4 * 50 * 6,
    hidden_sizes=(8,),
    update_epochs=2,
    num_minibatches=2,
)


def assert_trees_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.timeout(600)
def test_p3o_with_kappa_zero_is_plain_ppo():
    """kappa = 0 leaves PPO's loss on A_r: the same training, to float rounding (the two
    programs' graphs differ, so XLA may sum in another order)."""
    ppo_run = rcpo_jax.train(TINY, progress=False)
    p3o_run = rcpo_jax.train(
        TINY.replace(**{**ALGORITHMS["P3O"], "p3o_kappa": 0.0}), progress=False
    )
    for a, b in zip(
        jax.tree.leaves(ppo_run.params["actor"]),
        jax.tree.leaves(p3o_run.params["actor"]),
        strict=True,
    ):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    for name in ("episode_return", "value_loss", "approx_kl", "policy_loss"):
        np.testing.assert_allclose(
            ppo_run.metrics[name], p3o_run.metrics[name], rtol=1e-4, atol=1e-6
        )
    kappa = rcpo_jax.train(TINY.replace(**ALGORITHMS["P3O"]), progress=False)  # the penalty acts
    assert not np.allclose(kappa.metrics["policy_loss"], ppo_run.metrics["policy_loss"])


# ---- Env transforms, by hand on the bandit (arm 1: reward 1, cost 1; arm 0: reward 0.5) ----


def _play(env, actions):
    timestep = env.reset(jax.random.PRNGKey(0))
    out = [timestep]
    for a in actions:
        timestep = env.step(timestep, jnp.int32(a))
        out.append(timestep)
    return out


def test_saute_budget_state_and_reward_by_hand():
    # Budget 0.5 per step over 4 steps, saute_gamma 1: B = 2, z <- z - c / 2.
    env = transforms.wrap(BinaryBandit(max_episode_steps=4), "saute", 0.5, 1.0, -1.0)
    assert env.observation_size == 2
    steps = _play(env, [1, 1, 0, 1, 1])
    np.testing.assert_allclose(steps[0].obs, [1.0, 1.0])  # [time left, z]
    z = [float(t.final_obs[1]) for t in steps[1:]]
    np.testing.assert_allclose(z, [0.5, 0.0, 0.0, -0.5, 0.5])
    # Safe while z > 0 after the step; then the unsafe reward, whatever the arm.
    np.testing.assert_allclose([float(t.reward) for t in steps[1:]], [1.0, -1.0, -1.0, -1.0, 1.0])
    # The 4th step truncates: the next observation starts a fresh budget, and the episode's
    # totals are the task's reward (1 + 1 + 0.5 + 1) and cost.
    assert bool(steps[4].truncated)
    np.testing.assert_allclose(steps[4].obs, [1.0, 1.0])
    np.testing.assert_allclose(steps[4].final_obs, [0.0, -0.5])
    assert float(steps[4].finished.episode_return) == 3.5
    assert float(steps[4].finished.episode_cost) == 3.0


def test_saute_discounts_the_budget_by_hand():
    # saute_gamma 0.5, L = 4: B = 0.5 (1 - 0.5^4) / (1 - 0.5) = 0.9375; z <- (z - c / B) / 0.5.
    env = transforms.wrap(BinaryBandit(max_episode_steps=4), "saute", 0.5, 0.5, -0.2)
    np.testing.assert_allclose(env.episode_budget(), 0.9375)
    steps = _play(env, [0, 1, 1])
    z1 = (1.0 - 0.0) / 0.5
    z2 = (z1 - 1.0 / 0.9375) / 0.5
    z3 = (z2 - 1.0 / 0.9375) / 0.5
    np.testing.assert_allclose([float(t.obs[1]) for t in steps[1:]], [z1, z2, z3], rtol=1e-6)
    assert z3 > 0
    np.testing.assert_allclose([float(t.reward) for t in steps[1:]], [0.5, 1.0, 1.0])


def test_early_termination_by_hand():
    # Budget 0.5 per step over 4 steps: the episode ends when its cost sum passes 2.
    env = transforms.wrap(BinaryBandit(max_episode_steps=4), "early_terminated", 0.5, 1.0, -1.0)
    steps = _play(env, [1, 1, 1, 1])
    assert [bool(t.terminated) for t in steps[1:]] == [False, False, True, False]
    np.testing.assert_allclose([float(t.reward) for t in steps[1:]], [1.0, 1.0, 0.0, 1.0])
    assert int(steps[3].finished.episode_length) == 3
    assert float(steps[3].finished.episode_return) == 2.0
    np.testing.assert_allclose(steps[3].obs, [1.0])  # reset: a fresh episode and budget
    assert float(steps[3].env_state.budget) == 0.0


def test_the_config_binds_the_transform_and_its_numbers():
    config = Config(env="binary_bandit", env_transform="saute", cost_limit=0.1, saute_gamma=0.9)
    env = acting.make_env(config)
    assert isinstance(env, transforms.Saute) and env.max_episode_steps == 50
    np.testing.assert_allclose(env.episode_budget(), 0.1 * (1 - 0.9**50) / (1 - 0.9), rtol=1e-6)
    assert acting.make_env(config.replace(env_transform="none")) == BinaryBandit()


# ---- Each algorithm holds the bandit's limit (0.25 per step; unconstrained: 1) ----

HOLD = Config(
    env="binary_bandit",
    num_envs=4,
    num_steps=50,
    total_timesteps=4 * 50 * 160,
    hidden_sizes=(16,),
    update_epochs=4,
    num_minibatches=2,
    actor_lr=3e-3,
    critic_lr=3e-3,
    cost_critic_lr=3e-3,
    anneal_lr=False,
)
HOLDING = ["RCPO", "PPOLag", "CPPOPID", "FOCOPS", "CUP", "P3O", "PPOSaute", "PPOEarlyTerminated"]


@pytest.fixture(scope="module")
def held():
    """Every entry on HOLD: one sweep per static configuration (the compiled programs shared)."""
    names = ["PPO", *HOLDING]
    metrics = {}
    for first, axes, indices in group_by_program([HOLD.replace(**ALGORITHMS[n]) for n in names]):
        if not axes:  # configs alike: one run serves them all
            one = rcpo_jax.train(first, progress=False).metrics
            metrics.update({names[i]: one for i in indices})
            continue
        result = rcpo_jax.sweep(first, progress=False, **axes)
        metrics.update({names[i]: result.member(j).metrics for j, i in enumerate(indices)})
    return metrics


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", HOLDING)
def test_each_algorithm_holds_a_binary_limit(held, name):
    m = held[name]
    for key, values in m.items():
        if key not in ("cost_value_loss", "cost_explained_variance", "constraint"):
            assert np.all(np.isfinite(values)), (name, key)
    # The second half's mean: a Lagrangian multiplier holds the limit on average, and the Adam
    # entries' lambda (OmniSafe's) swings round it with a period of some 80 updates here.
    cost = float(np.mean(m["rollout_cost"][80:]))
    assert cost <= 0.25 + 0.15, (name, cost)
    assert float(np.mean(m["rollout_reward"][80:])) > 0.5  # arm 0's 0.5: it still pulls arm 1
    # Unconstrained PPO on the same program sizes does not: the test can fail.
    assert float(np.mean(held["PPO"]["rollout_cost"][80:])) > 0.8


@pytest.mark.timeout(600)
def test_a_sweep_over_focops_hyperparameters_compiles_once():
    config = TINY.replace(**ALGORITHMS["FOCOPS"])
    rcpo_jax.sweep(config, progress=False, seed=[0, 1], focops_lam=[1.5, 3.0])
    with compile_events() as compiles:
        other = rcpo_jax.sweep(
            config,
            progress=False,
            focops_lam=[0.5, 2.0],
            focops_eta=[0.01, 0.05],
            lagrange_lr=[0.0, 0.1],
        )
    assert not compiles, compiles
    assert np.all(np.isfinite(other.metrics["policy_loss"]))


# ---- ALGORITHMS and the CLI ----

NAMES = ["PPO", "RCPO", "PPOLag", "CPPOPID", "FOCOPS", "CUP", "P3O", "PPOSaute"]


def test_algorithms_hold_omnisafes_names_and_build_valid_configs():
    assert set(NAMES) <= set(rcpo_jax.ALGORITHMS)
    base = Config(env="binary_bandit", lagrange_lr=0.5, pid_kp=1.0)
    for name, fields in ALGORITHMS.items():
        config = Config.preset("halfcheetah-velocity-fast").replace(**fields)
        for key, value in fields.items():
            assert getattr(config, key) == value, (name, key)
        # Every entry sets the multiplier itself: a preset's lagrange_lr never leaks in.
        assert base.replace(**fields).lagrange_lr == fields["lagrange_lr"]
        assert base.replace(**fields).pid_kp == fields["pid_kp"]
    assert ALGORITHMS["PPO"]["lagrange_lr"] == 0.0 and ALGORITHMS["PPO"]["lagrange_init"] == 0.0


def test_cli_algo_applies_the_entry_and_flags_win():
    from rcpo_jax.cli import build_parser, config_from_args

    args = build_parser().parse_args(["train", "--algo", "FOCOPS", "--focops-lam", "2.5"])
    config = config_from_args(args)
    assert config.policy_update == "focops" and config.advantage == "cost_critic"
    assert config.focops_lam == 2.5 and config.lagrange_max == 2.0


@pytest.mark.timeout(120)
def test_cli_unknown_algo_lists_the_names():
    proc = subprocess.run(
        [sys.executable, "-m", "rcpo_jax", "train", "--algo", "NOPE"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    for name in NAMES:
        assert name in proc.stderr, proc.stderr


def test_invalid_algorithm_fields_are_named():
    with pytest.raises(ValueError, match="policy_update: must be one of"):
        Config(policy_update="sac")
    with pytest.raises(ValueError, match="advantage: policy_update='focops'"):
        Config(policy_update="focops")
    with pytest.raises(ValueError, match="env_transform: must be one of"):
        Config(env_transform="clip")
    with pytest.raises(ValueError, match="cost_limit: env_transform='saute'"):
        Config(env_transform="saute")  # CartPole's default limit, -2, is no budget
    with pytest.raises(ValueError, match="gamma: must be < 1 with policy_update='cup'"):
        Config(policy_update="cup", advantage="cost_critic", gamma=1.0)
    with pytest.raises(ValueError, match="focops_eta"):
        Config(focops_eta=0.0)


def test_an_unknown_algorithm_name_lists_the_known_ones():
    with pytest.raises(KeyError, match=r"'foo' is not one of \['PPO', 'RCPO', 'PPOLag'"):
        ALGORITHMS["foo"]
    assert ALGORITHMS.get("foo") is None and "CPO" in ALGORITHMS


def test_kl_stopped_epochs_stop_after_the_epoch_that_passes_target_kl():
    """OmniSafe's kl_early_stop: epochs after the first whose end is beyond target_kl are
    skipped, the learner (and its optimizer state) kept as it was."""

    def step(total, minibatch):  # each epoch adds the batch's sum: 4
        return total + minibatch.sum(), minibatch.sum()

    def run(target_kl, epochs=3):
        return ppo.kl_stopped_epochs(
            step, jnp.float32(0.0), jnp.ones(4), jax.random.PRNGKey(0), epochs, 2,
            lambda total: total, jnp.float32(target_kl),
        )  # fmt: skip

    total, outs, kls, ran = run(5.0)
    assert float(total) == 8.0 and kls.tolist() == [4.0, 8.0, 8.0]
    assert outs.shape == (3, 2) and ran.tolist() == [True, True, False]
    assert float(run(math.inf)[0]) == 12.0 and float(run(0.0)[0]) == 4.0


@pytest.mark.parametrize("target_kl, same_as_epochs", [(0.0, 1), (math.inf, 3)])
def test_cups_first_step_is_ppo_with_omnisafes_kl_stop(target_kl, same_as_epochs):
    """CUP.yaml's kl_early_stop on PPO's step (actor and critics): with target_kl 0 only the
    first of 3 epochs runs, with an infinite one all 3, each equal to plain PPO's epochs
    (one full-batch minibatch, so the shuffle order changes only float rounding)."""
    actor, _, acting_params, batch = _setup(False)
    critic = networks.Critic((8,), "tanh")
    critic_params = critic.init(jax.random.PRNGKey(5), batch.obs[0])
    tx = ppo.adam(1e-2)
    learner = ppo.LearnerState(
        acting_params, critic_params, tx.init(acting_params), tx.init(critic_params), None, None
    )
    batch = batch.replace(returns=jnp.linspace(-1.0, 1.0, N), old_dist=None,
                          advantage=batch.reward_advantage)  # fmt: skip
    as_rollout = jax.tree.map(lambda x: x[:, None], batch)
    hp = _hp(target_kl=target_kl, vf_coef=0.5, max_grad_norm=0.5)

    def run(epochs, kl_stop):
        update = ppo.make_update(actor.apply, critic.apply, tx, tx, False, epochs, 1,
                                 kl_stop=kl_stop)  # fmt: skip
        return update(learner, as_rollout, jax.random.PRNGKey(7), hp, None)

    stopped, info = run(3, True)
    plain, plain_info = run(same_as_epochs, False)
    for got, want in zip(jax.tree.leaves(stopped), jax.tree.leaves(plain), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(info.approx_kl, plain_info.approx_kl, rtol=1e-4, atol=1e-8)
