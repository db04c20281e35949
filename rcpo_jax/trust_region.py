"""The trust-region policy step that TRPO, TRPO-Lag, CPO and PCPO share.

One step per rollout, on the whole batch: the gradient `g` of the surrogate
`mean(ratio * A)`, the natural direction `x = F^-1 g` by conjugate gradient on
Fisher-vector products of the mean KL, a step scaled to the KL radius, and a
backtracking line search on the true surrogate and KL. The rules differ only in the
direction and the line search's checks:

- TRPO (Schulman et al. 2015): `sqrt(2 delta / x.Fx) x`; accept the first
  `backtrack_coeff ** j` that improves the surrogate within `target_kl`.
- CPO (Achiam et al. 2017): the analytic dual of the linearised problem
  `max g.d  s.t.  c + b.d <= 0, d.Fd / 2 <= delta`, with its recovery steps;
  the line search also bounds the cost surrogate's rise.
- PCPO (Yang et al. 2020): the TRPO step, then a projection onto the linearised
  constraint in the KL or the L2 metric.

TRPO-Lag is TRPO on the library's Lagrangian advantage (advantage='cost_critic').
The critics still regress on their targets by Adam over epochs and minibatches
(`ppo.make_critic_update`), after the policy step, as OmniSafe's TRPO does. Everything
follows OmniSafe's `natural_pg.py`, `trpo.py`, `cpo.py`, `pcpo.py` and
`utils/math.py` (the differences are named where they are made) and is the library's
own code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from jax.flatten_util import ravel_pytree

from rcpo_jax import networks, ppo

RULES = ("trpo", "cpo", "pcpo")
PROJECTIONS = ("kl", "l2")

# OmniSafe's small constants: 1e-8 in its step sizes and dual, 1e-6 / 1e-10 in its CG.
_EPS = 1e-8


def mean_kl(old: Any, new: Any, discrete: bool) -> jax.Array:
    """KL(old || new) of two policy outputs, averaged over states `[N]` (and action dims).

    The Gaussian's KL is averaged over action dimensions too, as OmniSafe's torch
    `Normal(...)` KL `.mean()` is, so `target_kl` means what it means there.
    """
    if discrete:
        logp_old, logp_new = jax.nn.log_softmax(old), jax.nn.log_softmax(new)
        return jnp.mean(jnp.sum(jnp.exp(logp_old) * (logp_old - logp_new), axis=-1))
    (mean_old, log_std_old), (mean_new, log_std_new) = old, new
    per_dim = (
        log_std_new
        - log_std_old
        + (jnp.exp(2 * log_std_old) + (mean_old - mean_new) ** 2) / (2 * jnp.exp(2 * log_std_new))
        - 0.5
    )
    return jnp.mean(per_dim)


def surrogate(
    dist: Any, action: jax.Array, old_log_prob: jax.Array, advantage: jax.Array, discrete
):
    """`mean(pi(a|s) / pi_old(a|s) * A)` over the batch `[N]`."""
    ratio = jnp.exp(networks.log_prob(dist, action, discrete) - old_log_prob)
    return jnp.mean(ratio * advantage)


def fisher_vector_product(
    kl_fn: Callable[[jax.Array], jax.Array], theta: jax.Array, damping: jax.Array
) -> Callable[[jax.Array], jax.Array]:
    """`v -> (H + damping I) v`, H the Hessian at `theta` of `kl_fn` (flat parameters `[P]`).

    With `kl_fn(t) = KL(pi_theta || pi_t)` (the old policy held fixed) H is the Fisher
    matrix at `theta`. Forward over reverse: one gradient's JVP per product.
    """
    grad_kl = jax.grad(kl_fn)

    def product(v: jax.Array) -> jax.Array:
        return jax.jvp(grad_kl, (theta,), (v,))[1] + damping * v

    return product


def conjugate_gradient(
    matvec: Callable[[jax.Array], jax.Array],
    b: jax.Array,
    iters: int,
    residual_tol: float = 1e-10,
    eps: float = 1e-6,
) -> jax.Array:
    """`x ~ A^-1 b` by `iters` conjugate-gradient steps from 0 (`A` symmetric positive definite).

    OmniSafe's `conjugate_gradients`: `eps` in both denominators, and once the residual's
    norm falls below `residual_tol` the iterate stops moving (its `break`, as a mask here
    because the loop count is fixed).
    """

    def body(_, carry):
        x, r, p, rdotr, done = carry
        z = matvec(p)
        alpha = rdotr / (jnp.dot(p, z) + eps)
        x_next, r_next = x + alpha * p, r - alpha * z
        new_rdotr = jnp.dot(r_next, r_next)
        p_next = r_next + new_rdotr / (rdotr + eps) * p
        stepped = (x_next, r_next, p_next, new_rdotr, jnp.sqrt(new_rdotr) < residual_tol)
        return jax.tree.map(lambda new, old: jnp.where(done, old, new), stepped, carry)

    start = (jnp.zeros_like(b), b, b, jnp.dot(b, b), jnp.bool_(False))
    return jax.lax.fori_loop(0, iters, body, start)[0]


def backtracking_line_search(
    accept: Callable[[jax.Array], tuple[jax.Array, jax.Array]],
    steps: int,
    decay: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The first fraction `decay ** j`, `j < steps`, that `accept(fraction)` takes.

    `accept` returns (ok, kl). Returns (fraction, j + 1, kl there), or (0, 0, 0) when no
    fraction is accepted (OmniSafe then keeps the old policy).
    """

    def cond(carry):
        j, ok, _ = carry
        return (j < steps) & ~ok

    def body(carry):
        j, _, _ = carry
        ok, kl = accept(decay**j)
        return jnp.where(ok, j, j + 1), ok, kl

    j, ok, kl = jax.lax.while_loop(cond, body, (jnp.int32(0), jnp.bool_(False), jnp.float32(0)))
    fraction = jnp.where(ok, decay**j, 0.0)
    return fraction, jnp.where(ok, j + 1, 0), jnp.where(ok, kl, 0.0)


def trpo_direction(x: jax.Array, xfx: jax.Array, target_kl: jax.Array) -> jax.Array:
    """TRPO's full step `sqrt(2 delta / x.Fx) x`: the KL radius along `x = F^-1 g`."""
    return jnp.sqrt(2 * target_kl / (xfx + _EPS)) * x


@struct.dataclass
class CPOSolution:
    """CPO's step and its dual: `case` 0 to 4 as in OmniSafe (see `cpo_direction`)."""

    direction: jax.Array
    case: jax.Array
    lambda_star: jax.Array
    nu_star: jax.Array


def cpo_direction(
    x: jax.Array,
    p: jax.Array,
    q: jax.Array,
    r: jax.Array,
    s: jax.Array,
    c: jax.Array,
    b_norm_sq: jax.Array,
    target_kl: jax.Array,
) -> CPOSolution:
    """CPO's step from the dual of `max g.d  s.t.  c + b.d <= 0, d.Fd / 2 <= delta`.

    `x = F^-1 g`, `p = F^-1 b`, `q = g.x`, `r = g.p`, `s = b.p`, `c` the constraint gap
    (J_c - limit), `b_norm_sq = b.b`; `g` is the reward surrogate's gradient (ascent).
    Cases (Achiam et al. 2017, appendix; OmniSafe's `_determine_case`), with
    `A = q - r^2 / s`, `B = 2 delta - c^2 / s`: 4, a vanishing cost gradient at a feasible
    point, and 3, a feasible point whose whole trust region is feasible (`B < 0`): the
    TRPO step; 2, feasible with the boundary crossing the region, and 1, infeasible with a
    feasible part left: the dual `lambda*, nu*` and `d = (x - nu* p) / lambda*`; 0, no
    feasible point in the region: the recovery step `-sqrt(2 delta / s) p`, which only
    decreases the cost.

    The dual over `lambda > 0`, `nu = max(0, (r + lambda c) / s)`, is `-(A / lambda +
    B lambda) / 2 + r c / s` where `nu > 0` (`r + lambda c > 0`) and `-(q / lambda +
    2 delta lambda) / 2` elsewhere; each piece's maximiser is projected on its interval
    and the better one taken, a piece with an empty interval never. OmniSafe's
    `_step_direction` writes these formulas for `r` of the loss gradient (`-r` here, as
    safety-starter-agents, whose step subtracts) while its `r` is the reward gradient's,
    and takes a piece with an empty interval; this follows the derivation, and the tests
    check it against a QP solver and against OmniSafe's formulas with the sign restored.
    """
    a_coef = q - r**2 / (s + _EPS)
    b_coef = 2 * target_kl - c**2 / (s + _EPS)
    feasible = c < 0
    case = jnp.where(
        (b_norm_sq <= 1e-6) & feasible,
        4,
        jnp.where(
            feasible,
            jnp.where(b_coef < 0, 3, 2),
            jnp.where(b_coef >= 0, 1, 0),
        ),
    )
    # Cases 3 and 4: TRPO.
    alpha = jnp.sqrt(2 * target_kl / (q + _EPS))
    trpo = alpha * x
    # Cases 1 and 2: where nu* > 0 is lambda > bound if c > 0 and lambda < bound if c < 0.
    bound = -r / (c + _EPS)
    positive = jnp.maximum(bound, 0.0)
    lambda_a = jnp.sqrt(jnp.maximum(a_coef, 0.0) / jnp.maximum(b_coef, _EPS))
    lambda_b = jnp.sqrt(q / (2 * target_kl))
    lambda_a_star = jnp.where(
        feasible, jnp.clip(lambda_a, 0.0, positive), jnp.clip(lambda_a, positive, jnp.inf)
    )
    lambda_b_star = jnp.where(
        feasible, jnp.clip(lambda_b, positive, jnp.inf), jnp.clip(lambda_b, 0.0, positive)
    )
    empty = bound < 0  # the nu > 0 piece if feasible, the nu = 0 piece if not
    f_a = -0.5 * (a_coef / (lambda_a_star + _EPS) + b_coef * lambda_a_star) + r * c / (s + _EPS)
    f_b = -0.5 * (q / (lambda_b_star + _EPS) + 2 * target_kl * lambda_b_star)
    f_a = jnp.where(feasible & empty, -jnp.inf, f_a)
    f_b = jnp.where(~feasible & empty, -jnp.inf, f_b)
    lambda_dual = jnp.where(f_a >= f_b, lambda_a_star, lambda_b_star)
    nu_dual = jnp.maximum(lambda_dual * c + r, 0.0) / (s + _EPS)
    dual = (x - nu_dual * p) / (lambda_dual + _EPS)
    # Case 0: recovery.
    nu_recovery = jnp.sqrt(2 * target_kl / (s + _EPS))
    recovery = -nu_recovery * p

    is_trpo, is_dual = case >= 3, (case == 1) | (case == 2)
    direction = jnp.where(is_trpo, trpo, jnp.where(is_dual, dual, recovery))
    lambda_star = jnp.where(is_trpo, 1.0 / (alpha + _EPS), jnp.where(is_dual, lambda_dual, 0.0))
    nu_star = jnp.where(is_trpo, 0.0, jnp.where(is_dual, nu_dual, nu_recovery))
    return CPOSolution(direction, case.astype(jnp.int32), lambda_star, nu_star)


def pcpo_direction(
    x: jax.Array,
    p: jax.Array,
    b: jax.Array,
    q: jax.Array,
    r: jax.Array,
    s: jax.Array,
    c: jax.Array,
    target_kl: jax.Array,
    projection: str,
) -> jax.Array:
    """PCPO's step: the TRPO step, then its projection onto `c + b.d <= 0` (Yang et al. 2020).

    `projection` 'kl' projects in the Fisher metric (`- max(0, (scale r + c) / s) p`,
    `p = F^-1 b`), 'l2' in the Euclidean one (`- max(0, (scale b.x + c) / b.b) b`), with
    `scale = sqrt(2 delta / q)`. OmniSafe's `pcpo.py` (KL only) takes its first term along
    `F x` (about `g`) rather than `x = F^-1 g`; this takes the paper's `x`.
    """
    scale = jnp.sqrt(2 * target_kl / (q + _EPS))
    if projection == "kl":
        nu = jnp.maximum((scale * r + c) / (s + _EPS), 0.0)
        return scale * x - nu * p
    if projection == "l2":
        nu = jnp.maximum((scale * jnp.dot(b, x) + c) / (jnp.dot(b, b) + _EPS), 0.0)
        return scale * x - nu * b
    raise ValueError(f"pcpo_projection: must be one of {PROJECTIONS} (got {projection!r})")


@struct.dataclass
class StepInfo:
    """Diagnostics of one trust-region step."""

    loss_before: jax.Array  # -surrogate of the advantage the step climbs
    loss_after: jax.Array
    kl: jax.Array  # mean KL of the accepted step (0 if none)
    accepted_step: jax.Array  # j + 1 of the accepted fraction backtrack_coeff ** j; 0: none
    grad_norm: jax.Array  # |g|
    case: jax.Array  # CPO's case (0 to 4); -1 for TRPO and PCPO


def policy_step(
    dist_fn: Callable[[jax.Array], Any],
    theta: jax.Array,
    action: jax.Array,
    old_log_prob: jax.Array,
    advantage: jax.Array,
    cost_advantage: jax.Array | None,
    constraint_gap: jax.Array,
    target_kl: jax.Array,
    cg_damping: jax.Array,
    backtrack_coeff: jax.Array,
    *,
    discrete: bool,
    rule: str,
    cg_iters: int,
    line_search_steps: int,
    projection: str = "kl",
) -> tuple[jax.Array, StepInfo]:
    """One trust-region step of the flat policy parameters `theta` `[P]` on a batch `[N]`.

    `dist_fn(theta)` is the policy's output on the batch's observations. `advantage` is
    the one the step climbs (the caller standardises it); `cost_advantage` and
    `constraint_gap` (c = J_c - limit) are CPO's and PCPO's (`rule` 'trpo' ignores them).
    Returns the new parameters and the step's diagnostics.
    """
    old = jax.lax.stop_gradient(dist_fn(theta))

    def reward_surrogate(t):
        return surrogate(dist_fn(t), action, old_log_prob, advantage, discrete)

    def cost_surrogate(t):
        return surrogate(dist_fn(t), action, old_log_prob, cost_advantage, discrete)

    def kl_at(t):
        return mean_kl(old, dist_fn(t), discrete)

    fvp = fisher_vector_product(kl_at, theta, cg_damping)
    reward_before, g = jax.value_and_grad(reward_surrogate)(theta)
    x = conjugate_gradient(fvp, g, cg_iters)
    q = jnp.dot(x, fvp(x))
    check_reward, case = jnp.bool_(True), jnp.int32(-1)
    cost_before = jnp.float32(0.0)
    if rule == "trpo":
        direction = trpo_direction(x, q, target_kl)
    elif rule in ("cpo", "pcpo"):
        cost_before, b = jax.value_and_grad(cost_surrogate)(theta)
        p = conjugate_gradient(fvp, b, cg_iters)
        r, s = jnp.dot(g, p), jnp.dot(b, p)
        if rule == "cpo":
            solution = cpo_direction(x, p, q, r, s, constraint_gap, jnp.dot(b, b), target_kl)
            direction, case = solution.direction, solution.case
            check_reward = case > 1  # OmniSafe's CPO checks the reward only when feasible
        else:
            direction = pcpo_direction(x, p, b, q, r, s, constraint_gap, target_kl, projection)
            check_reward = jnp.bool_(False)
    else:
        raise ValueError(f"policy_update: must be one of {RULES} (got {rule!r})")

    def accept(fraction):
        t = theta + fraction * direction
        dist = dist_fn(t)
        reward = surrogate(dist, action, old_log_prob, advantage, discrete)
        kl = mean_kl(old, dist, discrete)
        ok = jnp.isfinite(reward) & jnp.isfinite(kl) & (kl <= target_kl)
        ok &= ~check_reward | (reward >= reward_before)
        if rule != "trpo":
            cost = surrogate(dist, action, old_log_prob, cost_advantage, discrete)
            # The cost surrogate may rise by at most the slack -c (none when infeasible).
            ok &= jnp.isfinite(cost) & (cost - cost_before <= jnp.maximum(-constraint_gap, 0.0))
        return ok, kl

    fraction, accepted, kl = backtracking_line_search(accept, line_search_steps, backtrack_coeff)
    new_theta = theta + fraction * direction
    info = StepInfo(
        loss_before=-reward_before,
        loss_after=-reward_surrogate(new_theta),
        kl=kl,
        accepted_step=accepted,
        grad_norm=jnp.linalg.norm(g),
        case=case,
    )
    return new_theta, info


def standardize(advantage: jax.Array) -> jax.Array:
    """`(A - mean) / (std + 1e-8)` over the batch (OmniSafe's standardized_rew_adv)."""
    return (advantage - advantage.mean()) / (advantage.std() + _EPS)


def constraint_gap(
    episode_cost: jax.Array, episode_length: jax.Array, cost_limit: jax.Array
) -> jax.Array:
    """CPO's and PCPO's `c = J_c - d` in OmniSafe's units: episode cost minus its budget.

    `episode_cost` is the mean per-step cost of the last finished episodes (this library's
    C) and `episode_length` their mean length, so `length * (C - alpha)` is OmniSafe's
    `EpCost - cost_limit` for fixed-length episodes (1000 * (C - 0.025) = EpCost - 25 on the
    velocity tasks). Before any episode has finished it is 0: on the boundary.
    """
    gap = episode_length * (episode_cost - cost_limit)
    return jnp.where(jnp.isfinite(gap), gap, 0.0)


def rollout_constraint_gap(excess: jax.Array, max_episode_steps: int) -> jax.Array:
    """`c` from the rollout's own estimate (`constraint_estimate='rollout'`): the episode
    budget's units, `max_episode_steps * (C - alpha)` with C the rollout's mean per-step cost.

    The finished-episode measure above is as old as the last episode to end: with short
    rollouts over many envs (256 x 16 steps, 1000-step episodes) it stays the same for 62
    updates, and CPO keeps recovering from a violation long gone. This one is fresh each
    update, as OmniSafe's is with its 20,000-step epochs of 1000-step episodes.
    """
    return max_episode_steps * excess


def make_update(
    config: Any,
    actor_apply: Callable,
    critic_apply: Callable,
    cost_critic_apply: Callable | None,
    critic_tx: Any,
    cost_critic_tx: Any,
    discrete: bool,
) -> Callable:
    """Build `update(learner, batch, key, hp, gap) -> (learner, ppo.LossInfo)` for a config.

    Reads the static fields `policy_update` (the rule), `cg_iters`, `line_search_steps`,
    `pcpo_projection`, `update_epochs` and `num_minibatches`. The policy takes one
    `policy_step` on the whole rollout (`batch` `[T, B, ...]`, its advantage standardised
    over the batch, the cost advantage centred, as OmniSafe's buffer does); then the critics
    regress on their targets (`ppo.make_critic_update`). `hp` is the run's HyperParams,
    `gap` the constraint gap (`constraint_gap`).
    """
    critic_update = ppo.make_critic_update(
        critic_apply,
        critic_tx,
        config.update_epochs,
        config.num_minibatches,
        cost_critic_apply=cost_critic_apply,
        cost_critic_tx=cost_critic_tx,
    )
    rule, projection = config.policy_update, config.pcpo_projection
    cg_iters, line_search_steps = config.cg_iters, config.line_search_steps

    def update(learner: ppo.LearnerState, batch: ppo.Batch, key: jax.Array, hp, gap):
        flat = ppo.flatten(batch)
        theta, unravel = ravel_pytree(learner.actor_params)

        def dist_fn(t):
            return actor_apply(unravel(t), flat.obs)

        cost_advantage = None
        if flat.cost_advantage is not None:
            cost_advantage = flat.cost_advantage - flat.cost_advantage.mean()
        new_theta, step = policy_step(
            dist_fn,
            theta,
            flat.action,
            flat.log_prob,
            standardize(flat.advantage),
            cost_advantage,
            gap,
            hp.target_kl,
            hp.cg_damping,
            hp.backtrack_coeff,
            discrete=discrete,
            rule=rule,
            cg_iters=cg_iters,
            line_search_steps=line_search_steps,
            projection=projection,
        )
        entropy = networks.entropy(dist_fn(theta), discrete).mean()
        learner = learner.replace(actor_params=unravel(new_theta))
        learner, value_loss, cost_value_loss = critic_update(
            learner, batch, key, hp.vf_coef, hp.max_grad_norm
        )
        info = ppo.LossInfo(
            policy_loss=step.loss_after,
            value_loss=value_loss,
            entropy=entropy,
            approx_kl=step.kl,
            clip_fraction=jnp.float32(0.0),  # nothing is clipped in a trust-region step
            grad_norm=step.grad_norm,
            cost_value_loss=cost_value_loss,
        )
        return learner, info

    return update
