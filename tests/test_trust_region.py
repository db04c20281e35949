"""The trust-region step (TRPO, TRPO-Lag, CPO, PCPO): CG, the Fisher-vector product, the line
search, CPO's dual and PCPO's projection against numpy transcriptions, and training runs."""

import dataclasses
import functools
import math
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import compile_events
from jax.flatten_util import ravel_pytree

import rcpo_jax
from rcpo_jax import Config, envs, networks, trust_region
from rcpo_jax.algorithms import ALGORITHMS
from rcpo_jax.envs.cartpole import CartPole

TRUST_REGION = ("TRPO", "TRPOLag", "TRPOPID", "CPO", "PCPO")
TRUST_REGION_ALGORITHMS = {name: ALGORITHMS[name] for name in TRUST_REGION}

DELTA = 0.01


def _spd(n, seed=0):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n))
    return m @ m.T / n + 0.1 * np.eye(n)


def test_conjugate_gradient_matches_a_direct_solve():
    fisher = _spd(6)
    b = np.random.default_rng(1).normal(size=6)
    matvec = lambda v: jnp.asarray(fisher, jnp.float32) @ v  # noqa: E731
    b32 = jnp.asarray(b, jnp.float32)
    # Without OmniSafe's 1e-6 in the denominators, 12 steps solve a 6-dim system exactly.
    x = trust_region.conjugate_gradient(matvec, b32, iters=12, eps=0.0)
    np.testing.assert_allclose(x, np.linalg.solve(fisher, b), rtol=1e-5, atol=1e-5)
    # With it (the default) the answer is biased by about 1e-3 here, as OmniSafe's own is
    # (the next test compares the two iterate by iterate).
    x = trust_region.conjugate_gradient(matvec, b32, iters=12)
    np.testing.assert_allclose(x, np.linalg.solve(fisher, b), rtol=2e-3, atol=2e-3)
    # Fewer iterations than dimensions: a partial solve, not the answer (the test can fail).
    short = trust_region.conjugate_gradient(matvec, b32, iters=2)
    assert np.abs(short - np.linalg.solve(fisher, b)).max() > 1e-2


def _omnisafe_cg(matvec, b, num_steps, residual_tol=1e-10, eps=1e-6):
    """OmniSafe's utils/math.py conjugate_gradients, loop by loop, in numpy."""
    x = np.zeros_like(b)
    r = b - matvec(x)
    p = r.copy()
    rdotr = r @ r
    for _ in range(num_steps):
        z = matvec(p)
        alpha = rdotr / (p @ z + eps)
        x += alpha * p
        r -= alpha * z
        new_rdotr = r @ r
        if np.sqrt(new_rdotr) < residual_tol:
            break
        p = r + new_rdotr / (rdotr + eps) * p
        rdotr = new_rdotr
    return x


def test_conjugate_gradient_matches_omnisafe_iterate_by_iterate():
    fisher = _spd(8, seed=3)
    b = np.random.default_rng(4).normal(size=8)
    for iters in (1, 3, 15):
        ours = trust_region.conjugate_gradient(
            lambda v: jnp.asarray(fisher, jnp.float32) @ v, jnp.asarray(b, jnp.float32), iters
        )
        theirs = _omnisafe_cg(lambda v: fisher @ v, b.copy(), iters)
        np.testing.assert_allclose(ours, theirs, rtol=1e-3, atol=1e-4)


def _tiny_policy(discrete, seed=0):
    """A 3-obs actor with one hidden layer of 4, its flat parameters and a batch's dist_fn."""
    actor = networks.Actor((4,), "tanh", 2, discrete)
    key = jax.random.PRNGKey(seed)
    obs = jax.random.normal(key, (16, 3))
    params = actor.init(jax.random.PRNGKey(seed + 1), obs[0])
    # Larger output weights than the 0.01 init so the policy is not uniform.
    params = jax.tree.map(lambda x: x * 30.0 if x.ndim == 2 and x.shape[1] == 2 else x, params)
    if not discrete:
        params["params"]["log_std"] = jnp.array([-0.3, 0.2])
    theta, unravel = ravel_pytree(params)
    return theta, (lambda t: actor.apply(unravel(t), obs)), obs


@pytest.mark.parametrize("discrete", [True, False])
def test_fisher_vector_product_is_the_hessian_of_the_mean_kl(discrete):
    theta, dist_fn, _ = _tiny_policy(discrete)
    old = jax.lax.stop_gradient(dist_fn(theta))

    def kl(t):
        return trust_region.mean_kl(old, dist_fn(t), discrete)

    hessian = jax.hessian(kl)(theta)
    fvp = trust_region.fisher_vector_product(kl, theta, 0.1)
    v = jax.random.normal(jax.random.PRNGKey(7), theta.shape)
    np.testing.assert_allclose(fvp(v), hessian @ v + 0.1 * v, rtol=1e-4, atol=1e-6)
    assert np.abs(hessian @ v).max() > 1e-3  # a Fisher matrix that is not ~0
    assert float(kl(theta)) == pytest.approx(0.0, abs=1e-7)


def test_mean_kl_by_hand():
    # Categorical: p = (0.5, 0.5), q = (0.25, 0.75).
    old = jnp.log(jnp.array([[0.5, 0.5]]))
    new = jnp.log(jnp.array([[0.25, 0.75]]))
    expected = 0.5 * math.log(0.5 / 0.25) + 0.5 * math.log(0.5 / 0.75)
    assert float(trust_region.mean_kl(old, new, True)) == pytest.approx(expected, rel=1e-5)
    # Gaussian, per dimension: log(s1/s0) + (s0^2 + (m0 - m1)^2) / (2 s1^2) - 1/2, averaged
    # over the two dimensions (OmniSafe's Normal KL .mean()).
    old = (jnp.array([[0.0, 1.0]]), jnp.log(jnp.array([1.0, 0.5])))
    new = (jnp.array([[0.5, 1.0]]), jnp.log(jnp.array([2.0, 0.5])))
    d0 = math.log(2.0) + (1.0 + 0.25) / 8.0 - 0.5
    d1 = 0.0
    assert float(trust_region.mean_kl(old, new, False)) == pytest.approx((d0 + d1) / 2, rel=1e-5)


def test_line_search_backtracks_to_the_first_acceptable_fraction():
    # A hand-made quadratic: improvement a - 2 a^2 (>= 0 for a <= 0.5) and KL 0.02 a^2
    # (<= 0.01 for a <= 0.707). Fractions 1, 0.8, 0.64, 0.512, 0.4096: the fifth is taken.
    def accept(a):
        kl = 0.02 * a**2
        return (a - 2 * a**2 >= 0) & (kl <= DELTA), kl

    fraction, step, kl = trust_region.backtracking_line_search(accept, 15, jnp.float32(0.8))
    assert float(fraction) == pytest.approx(0.8**4, rel=1e-6)
    assert int(step) == 5
    assert float(kl) == pytest.approx(0.02 * 0.8**8, rel=1e-5)
    # KL alone binds when the improvement always holds: a <= 0.707 first at 0.64 (step 3).
    fraction, step, _ = trust_region.backtracking_line_search(
        lambda a: (0.02 * a**2 <= DELTA, 0.02 * a**2), 15, jnp.float32(0.8)
    )
    assert (float(fraction), int(step)) == (pytest.approx(0.64, rel=1e-6), 3)
    # Only four fractions allowed (down to 0.512 > 0.5): none accepted, the step is zero.
    fraction, step, kl = trust_region.backtracking_line_search(accept, 4, jnp.float32(0.8))
    assert (float(fraction), int(step), float(kl)) == (0.0, 0, 0.0)


# OmniSafe's CPO dual (second_order/cpo.py: _determine_case and _step_direction), transcribed
# line by line in numpy floats.
def _omnisafe_cpo(x, p, q, r, s, ep_costs, b_grads, target_kl):
    if b_grads @ b_grads <= 1e-6 and ep_costs < 0:
        A = 0.0
        B = 0.0
        optim_case = 4
    else:
        A = q - r**2 / (s + 1e-8)
        B = 2 * target_kl - ep_costs**2 / (s + 1e-8)
        if ep_costs < 0 and B < 0:
            optim_case = 3
        elif ep_costs < 0 <= B:
            optim_case = 2
        elif ep_costs >= 0 and B >= 0:
            optim_case = 1
        else:
            optim_case = 0
    if optim_case in (3, 4):
        alpha = np.sqrt(2 * target_kl / (q + 1e-8))
        nu_star = 0.0
        lambda_star = 1 / (alpha + 1e-8)
        step_direction = alpha * x
    elif optim_case in (1, 2):
        lambda_a = np.sqrt(A / B)
        lambda_b = np.sqrt(q / (2 * target_kl))
        eps_cost = ep_costs + 1e-8
        if ep_costs < 0:
            lambda_a_star = np.clip(lambda_a, 0.0, r / eps_cost)
            lambda_b_star = np.clip(lambda_b, r / eps_cost, np.inf)
        else:
            lambda_a_star = np.clip(lambda_a, r / eps_cost, np.inf)
            lambda_b_star = np.clip(lambda_b, 0.0, r / eps_cost)

        def f_a(lam):
            return -0.5 * (A / (lam + 1e-8) + B * lam) - r * ep_costs / (s + 1e-8)

        def f_b(lam):
            return -0.5 * (q / (lam + 1e-8) + 2 * target_kl * lam)

        lambda_star = lambda_a_star if f_a(lambda_a_star) >= f_b(lambda_b_star) else lambda_b_star
        nu_star = max(lambda_star * ep_costs - r, 0.0) / (s + 1e-8)
        step_direction = 1.0 / (lambda_star + 1e-8) * (x - nu_star * p)
    else:
        lambda_star = 0.0
        nu_star = np.sqrt(2 * target_kl / (s + 1e-8))
        step_direction = -nu_star * p
    return optim_case, step_direction, lambda_star, nu_star


def _quadratic_problem(seed=0, n=5, b_scale=1.0):
    """A Fisher matrix, reward and cost gradients, and CPO's x, p, q, r, s from them."""
    rng = np.random.default_rng(seed)
    fisher = _spd(n, seed)
    g, b = rng.normal(size=n), b_scale * rng.normal(size=n)
    x, p = np.linalg.solve(fisher, g), np.linalg.solve(fisher, b)
    return fisher, g, b, x, p, g @ x, g @ p, b @ p


def _check_linearised_problem(fisher, b, c, d, case):
    """The step keeps the KL model within delta and, where feasible, the linearised cost."""
    assert 0.5 * d @ fisher @ d <= DELTA * (1 + 1e-3)
    if case != 0:  # case 0 has no feasible point: it only decreases the cost
        assert c + b @ d <= 1e-4 * max(1.0, abs(c))
    else:
        assert b @ d < 0


def _qp_solution(fisher, g, b, c):
    """max g.d  s.t.  c + b.d <= 0, d.F.d / 2 <= delta, by SLSQP (scipy comes with jax)."""
    from scipy.optimize import minimize

    constraints = [
        dict(type="ineq", fun=lambda d: -(c + b @ d), jac=lambda d: -b),
        dict(type="ineq", fun=lambda d: DELTA - 0.5 * d @ fisher @ d, jac=lambda d: -fisher @ d),
    ]
    result = minimize(
        lambda d: -g @ d,
        np.zeros_like(g),
        jac=lambda d: -g,
        constraints=constraints,
        method="SLSQP",
        options=dict(ftol=1e-14, maxiter=1000),
    )
    assert result.success, result.message
    return result.x


# The gap c in units of sqrt(2 delta s), the distance at which the boundary leaves the region.
CPO_CASES = [(-2.0, 1.0, 3), (-0.5, 1.0, 2), (0.5, 1.0, 1), (2.0, 1.0, 0), (-0.5, 1e-4, 4)]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize(("gap", "b_scale", "case"), CPO_CASES)
def test_cpo_dual_matches_omnisafe_and_a_qp_solver_in_each_case(gap, b_scale, case, seed):
    fisher, g, b, x, p, q, r, s = _quadratic_problem(seed, b_scale=b_scale)
    c = gap * math.sqrt(2 * DELTA * s) if case != 4 else -0.1
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    got = trust_region.cpo_direction(
        f32(x), f32(p), f32(q), f32(r), f32(s), f32(c), f32(b @ b), f32(DELTA)
    )
    assert int(got.case) == case
    if case in (0, 3, 4):  # TRPO and recovery steps: OmniSafe's, as transcribed
        expected_case, direction, lam, nu = _omnisafe_cpo(x, p, q, r, s, c, b, DELTA)
        assert expected_case == case
        np.testing.assert_allclose(got.lambda_star, lam, rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(got.nu_star, nu, rtol=2e-4, atol=1e-6)
    else:
        # OmniSafe's dual formulas hold for r of the loss gradient (-r); with that sign
        # restored they agree wherever both of the dual's pieces have a non-empty interval.
        expected_case, direction, lam, nu = _omnisafe_cpo(x, p, q, -r, s, c, b, DELTA)
        assert expected_case == case
        if -r / c >= 0:
            np.testing.assert_allclose(got.direction, direction, rtol=2e-4, atol=1e-6)
            np.testing.assert_allclose(got.lambda_star, lam, rtol=2e-4, atol=1e-6)
            np.testing.assert_allclose(got.nu_star, nu, rtol=2e-4, atol=1e-6)
        # Either way the step is the QP's solution.
        direction = _qp_solution(fisher, g, b, c)
    np.testing.assert_allclose(got.direction, direction, rtol=1e-3, atol=1e-5)
    _check_linearised_problem(fisher, b, c, np.asarray(got.direction, np.float64), case)


def test_omnisafe_cpo_dual_as_written_misses_the_qp_solution():
    """A record of why `cpo_direction` departs from OmniSafe's `_step_direction` (and a
    positive control for the QP comparison): with OmniSafe's sign of r, case 2's step here
    is not the QP's solution and leaves the KL model's radius by a factor of 3,000."""
    fisher, g, b, x, p, q, r, s = _quadratic_problem(1)
    c = -0.5 * math.sqrt(2 * DELTA * s)
    case, direction, _, _ = _omnisafe_cpo(x, p, q, r, s, c, b, DELTA)
    assert case == 2
    assert 0.5 * direction @ fisher @ direction > 1000 * DELTA
    assert np.abs(direction - _qp_solution(fisher, g, b, c)).max() > 1.0


def test_cpo_active_constraint_lies_on_both_boundaries():
    # Case 2 with the constraint active (nu* > 0): the step is on both boundaries.
    fisher, g, b, x, p, q, r, s = _quadratic_problem(0)
    c = -0.5 * math.sqrt(2 * DELTA * s)
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    got = trust_region.cpo_direction(
        f32(x), f32(p), f32(q), f32(r), f32(s), f32(c), f32(b @ b), f32(DELTA)
    )
    d = np.asarray(got.direction, np.float64)
    assert int(got.case) == 2 and float(got.nu_star) > 0
    assert c + b @ d == pytest.approx(0.0, abs=1e-5)
    assert 0.5 * d @ fisher @ d == pytest.approx(DELTA, rel=1e-3)


def _pcpo_paper(x, p, b, q, r, s, c, target_kl, projection):
    """Yang et al. 2020, eq. (KL and L2 projections), with L = F or I; transcribed."""
    scale = np.sqrt(2 * target_kl / q)
    if projection == "kl":
        return scale * x - max(0.0, (scale * r + c) / s) * p
    return scale * x - max(0.0, (scale * (b @ x) + c) / (b @ b)) * b


@pytest.mark.parametrize("projection", ["kl", "l2"])
@pytest.mark.parametrize("gap", [-2.0, -0.1, 0.3, 2.0])
def test_pcpo_projection_matches_the_paper(projection, gap):
    fisher, g, b, x, p, q, r, s = _quadratic_problem(1)
    c = gap * math.sqrt(2 * DELTA * s)
    expected = _pcpo_paper(x, p, b, q, r, s, c, DELTA, projection)
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    got = trust_region.pcpo_direction(
        f32(x), f32(p), f32(b), f32(q), f32(r), f32(s), f32(c), f32(DELTA), projection
    )
    np.testing.assert_allclose(got, expected, rtol=2e-4, atol=1e-6)
    # After the projection the linearised constraint holds (on the boundary if it moved).
    assert c + b @ expected <= 1e-5 * max(1.0, abs(c))
    trpo = np.sqrt(2 * DELTA / q) * x
    if c + b @ trpo > 0:
        assert not np.allclose(expected, trpo)


def _fixed_batch(discrete, seed=0):
    theta, dist_fn, obs = _tiny_policy(discrete, seed)
    key = jax.random.PRNGKey(seed + 10)
    k1, k2, k3 = jax.random.split(key, 3)
    dist = dist_fn(theta)
    action = networks.sample(k1, dist, discrete)
    log_prob = networks.log_prob(dist, action, discrete)
    adv = trust_region.standardize(jax.random.normal(k2, (obs.shape[0],)))
    cost_adv = jax.random.normal(k3, (obs.shape[0],)) + obs[:, 0]
    return theta, dist_fn, action, log_prob, adv, cost_adv - cost_adv.mean()


@pytest.mark.parametrize("discrete", [True, False])
@pytest.mark.parametrize("gap", [-0.5, -0.01, 0.01, 0.5])
def test_cpo_step_on_a_fixed_batch_keeps_its_constraints(discrete, gap):
    theta, dist_fn, action, log_prob, adv, cost_adv = _fixed_batch(discrete)
    kwargs = dict(discrete=discrete, cg_iters=60, line_search_steps=20)
    args = (dist_fn, theta, action, log_prob, adv, cost_adv, jnp.float32(gap))
    hp = (jnp.float32(DELTA), jnp.float32(0.1), jnp.float32(0.8))
    new_theta, info = trust_region.policy_step(*args, *hp, rule="cpo", **kwargs)
    old = dist_fn(theta)
    kl = float(trust_region.mean_kl(old, dist_fn(new_theta), discrete))
    assert kl <= DELTA
    assert float(info.kl) == pytest.approx(kl, rel=1e-4, abs=1e-9)

    # The full step (before backtracking) solves the linearised problem with the damped
    # Fisher matrix the step was computed with.
    def kl_at(t):
        return trust_region.mean_kl(jax.lax.stop_gradient(old), dist_fn(t), discrete)

    fisher = np.asarray(jax.hessian(kl_at)(theta), np.float64) + 0.1 * np.eye(theta.size)
    g = np.asarray(
        jax.grad(lambda t: trust_region.surrogate(dist_fn(t), action, log_prob, adv, discrete))(
            theta
        ),
        np.float64,
    )
    b = np.asarray(
        jax.grad(
            lambda t: trust_region.surrogate(dist_fn(t), action, log_prob, cost_adv, discrete)
        )(theta),
        np.float64,
    )
    x, p = np.linalg.solve(fisher, g), np.linalg.solve(fisher, b)
    case, reference, _, _ = _omnisafe_cpo(x, p, g @ x, g @ p, b @ p, gap, b, DELTA)
    assert int(info.case) == case
    if case in (1, 2):
        reference = _qp_solution(fisher, g, b, gap)
    assert int(info.accepted_step) > 0  # these small problems take a step
    fraction = 0.8 ** (int(info.accepted_step) - 1)
    step = np.asarray(new_theta - theta, np.float64) / fraction
    # Within CG's precision (15 x 1e-6 in its denominators) of the exact solution.
    assert np.linalg.norm(step - reference) <= 1e-2 * np.linalg.norm(reference)
    _check_linearised_problem(fisher, b, gap, step, case)


@pytest.mark.parametrize("discrete", [True, False])
def test_trpo_step_improves_the_surrogate_within_the_kl_radius(discrete):
    theta, dist_fn, action, log_prob, adv, _ = _fixed_batch(discrete, seed=2)
    new_theta, info = trust_region.policy_step(
        dist_fn, theta, action, log_prob, adv, None, jnp.float32(0.0),
        jnp.float32(DELTA), jnp.float32(0.1), jnp.float32(0.8),
        discrete=discrete, rule="trpo", cg_iters=15, line_search_steps=15,
    )  # fmt: skip
    assert int(info.accepted_step) >= 1
    assert float(info.loss_after) < float(info.loss_before)
    kl = float(trust_region.mean_kl(dist_fn(theta), dist_fn(new_theta), discrete))
    assert 0 < kl <= DELTA
    # A radius 100 times larger moves the policy further.
    wide_theta, _ = trust_region.policy_step(
        dist_fn, theta, action, log_prob, adv, None, jnp.float32(0.0),
        jnp.float32(100 * DELTA), jnp.float32(0.1), jnp.float32(0.8),
        discrete=discrete, rule="trpo", cg_iters=15, line_search_steps=15,
    )  # fmt: skip
    assert float(trust_region.mean_kl(dist_fn(theta), dist_fn(wide_theta), discrete)) > kl


def test_constraint_gap_in_episode_units():
    # 1000-step episodes at 0.03 per step against 0.025: OmniSafe's EpCost 30 - 25 = 5.
    gap = trust_region.constraint_gap(jnp.float32(0.03), jnp.float32(1000.0), jnp.float32(0.025))
    assert float(gap) == pytest.approx(5.0, rel=1e-5)
    # No finished episode yet (NaN means): on the boundary.
    assert float(trust_region.constraint_gap(jnp.nan, jnp.nan, jnp.float32(0.025))) == 0.0


@pytest.mark.timeout(600)
def test_cpo_reads_the_rollouts_cost_with_the_rollout_estimate():
    """With `constraint_estimate='rollout'` CPO's c is this rollout's, `max_episode_steps *
    (C - alpha)`, not the last finished episodes' (none yet here: 4 updates of 10 steps into
    50-step episodes, so c is 0, on the boundary). Violating from the start (arm 1, cost 1,
    about half the time, against 0.1), it recovers at once; reading the episodes it does not."""
    base = Config(
        env="binary_bandit", num_envs=8, num_steps=10, total_timesteps=8 * 10 * 4,
        hidden_sizes=(16,), cost_limit=0.1, critic_lr=3e-3, cost_critic_lr=3e-3,
        anneal_lr=False,
    ).replace(**ALGORITHMS["CPO"])  # fmt: skip
    cost = {
        est: np.asarray(
            rcpo_jax.train(base.replace(constraint_estimate=est)).metrics["rollout_cost"]
        )
        for est in ("rollout", "episodes")
    }
    assert cost["rollout"][-1] < cost["rollout"][0] - 0.05, cost
    assert cost["episodes"][-1] > cost["rollout"][-1] + 0.1, cost


# --- Training: the trust-region rules inside the compiled program. -------------------------


@dataclasses.dataclass(frozen=True)
class _RightPushCost(CartPole):
    """CartPole with a binary cost: 1 for each push to the right.

    Balancing pushes both ways about equally, so plain TRPO pays about half its steps,
    whatever side the cart drifts to; a limit of 0.3 binds (fewer right pushes drive the
    cart off to the left: a real trade against the reward) and is checkable in seconds."""

    default_cost_limit: ClassVar[float] = 0.3

    def transition(self, env_state, action):
        state, obs, reward, _, terminated = super().transition(env_state, action)
        return state, obs, reward, (action == 1).astype(jnp.float32), terminated


if "test_right_push_cost" not in envs.names():
    envs.register("test_right_push_cost", _RightPushCost)

LIMIT = 0.3
TINY = dict(
    env="test_right_push_cost",
    total_timesteps=8 * 64 * 30,
    num_envs=8,
    num_steps=64,
    num_minibatches=2,
    update_epochs=2,
    cost_limit=LIMIT,
)


def _config(name, **changes):
    return Config().replace(**TRUST_REGION_ALGORITHMS[name]).replace(**{**TINY, **changes})


@functools.cache
def _run(name, **changes):
    return rcpo_jax.train(_config(name, **changes))


def test_config_validates_the_trust_region_fields():
    with pytest.raises(
        ValueError, match=r"policy_update: must be one of \('ppo', .*'trpo', 'cpo', 'pcpo'\)"
    ):
        Config(policy_update="npg")
    with pytest.raises(
        ValueError,
        match="advantage: policy_update='cpo' reads a cost critic's advantage, so advantage "
        "must be 'cost_critic'",
    ):
        Config(policy_update="cpo")
    with pytest.raises(ValueError, match="policy_update: 'pcpo' handles one constraint"):
        Config(env="cartpole_position_angle", policy_update="pcpo", advantage="cost_critic")
    with pytest.raises(ValueError, match=r"target_kl: must be > 0 \(got 0.0\)"):
        Config(target_kl=0.0)
    with pytest.raises(ValueError, match=r"backtrack_coeff: must be in \(0, 1\)"):
        Config(backtrack_coeff=1.0)
    with pytest.raises(ValueError, match="cg_iters: must be a positive integer"):
        Config(cg_iters=0)
    with pytest.raises(ValueError, match=r"pcpo_projection: must be one of \('kl', 'l2'\)"):
        Config(pcpo_projection="l1")
    for name, overrides in TRUST_REGION_ALGORITHMS.items():
        assert Config().replace(**overrides).policy_update in ("trpo", "cpo", "pcpo"), name


@pytest.mark.timeout(600)
def test_trpo_lag_with_zero_lambda_is_plain_trpo():
    plain = _run("TRPO")
    lag = _run("TRPOLag", lagrange_init=0.0, lagrange_lr=0.0)
    assert lag.state.learner.cost_critic_params is not None
    assert plain.state.learner.cost_critic_params is None
    # The same step up to rounding: the two programs differ (a cost critic), and XLA's
    # reductions in them round differently (measured: 1e-5 in the actor after one update,
    # the critic bitwise), which RL compounds later; so the start is compared, as a sweep
    # member is with its single run.
    for name in ("policy_loss", "approx_kl", "grad_norm", "entropy"):
        np.testing.assert_allclose(lag.metrics[name][:3], plain.metrics[name][:3], rtol=1e-4)
    np.testing.assert_array_equal(lag.metrics["value_loss"][:1], plain.metrics["value_loss"][:1])
    # The trust region held: every step within target_kl, and the policy learned.
    assert np.all(plain.metrics["approx_kl"] <= 0.01)
    assert np.all(plain.metrics["approx_kl"] > 0)
    assert plain.metrics["episode_return"][-1] > 2 * plain.metrics["episode_return"][0]
    # Positive control: a learned multiplier changes the policy's step.
    moved = _run("TRPOLag", lagrange_lr=1.0)
    assert moved.metrics["lagrange_multiplier"].max() > 0.1
    assert not np.allclose(moved.metrics["policy_loss"][:3], plain.metrics["policy_loss"][:3])


def _late_constraint(result):
    """The mean constraint estimate over the last third of training."""
    c = result.metrics["constraint"]
    return float(np.nanmean(c[-len(c) // 3 :]))


# TRPO-Lag's and TRPO-PID's OmniSafe rates move lambda by about 0.01 per update here; the
# test's 30 updates need a faster multiplier (the rule is the same).
CONSTRAINED = {
    "TRPOLag": dict(lagrange_lr=1.0),
    "TRPOPID": dict(lagrange_lr=1.0, pid_kp=1.0, pid_kd=0.0),
    "CPO": {},
    "PCPO": {},
}


@pytest.mark.timeout(900)
def test_each_trust_region_algorithm_trains_finite_and_holds_a_binary_limit():
    unconstrained = _run("TRPO")
    assert _late_constraint(unconstrained) > LIMIT + 0.1  # the limit binds
    for name, changes in CONSTRAINED.items():
        result = _run(name, **changes)
        for field, values in result.metrics.items():
            if field not in ("episode_return", "episode_cost", "episode_length", "constraint"):
                assert np.all(np.isfinite(values)), (name, field)
        assert np.all(result.metrics["finite"])
        assert np.all(result.metrics["approx_kl"] <= 0.01), name
        assert _late_constraint(result) <= LIMIT + 0.05, (name, result.metrics["constraint"])


@pytest.mark.timeout(600)
def test_a_sweep_over_trust_region_hyperparameters_compiles_once():
    config = _config("CPO", total_timesteps=8 * 64 * 4)
    first = rcpo_jax.sweep(config, seed=[0, 1], target_kl=[0.01, 0.02])
    with compile_events() as compiles:
        other = rcpo_jax.sweep(
            config,
            seed=[0, 1],
            target_kl=[0.003, 0.05],
            cg_damping=[0.01, 0.5],
            backtrack_coeff=[0.5, 0.9],
        )
    assert not compiles, compiles
    assert not np.array_equal(first.metrics["approx_kl"], other.metrics["approx_kl"])
    assert np.all(other.metrics["approx_kl"][0] <= 0.003)


@pytest.mark.timeout(600)
def test_trpo_on_the_transformed_envs_saute_and_early_terminated():
    # The parts are tested apart (the transforms by hand in test_algorithms.py, TRPO here):
    # this checks the two entries bind them. A budget of 0.01 x 500 = 5 right pushes.
    plain = _run("TRPO", cost_limit=0.01)
    small = {**TINY, "cost_limit": 0.01}
    cut = rcpo_jax.train(Config(**{**ALGORITHMS["TRPOEarlyTerminated"], **small}))
    saute = rcpo_jax.train(Config(**{**ALGORITHMS["TRPOSaute"], **small}))
    for result in (cut, saute):
        assert np.all(result.metrics["finite"])
        assert np.all(result.metrics["approx_kl"] <= 0.01)
    # Early termination ends the episodes once 5 right pushes are spent; plain TRPO's go on.
    assert np.nanmean(cut.metrics["episode_length"]) < 0.7 * np.nanmean(
        plain.metrics["episode_length"]
    )
    # Saute's policy sees the budget: one more input than CartPole's four.
    assert saute.params["actor"]["params"]["MLP_0"]["Dense_0"]["kernel"].shape[0] == 5
