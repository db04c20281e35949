"""The multiplier family: PID Lagrangian steps by hand and against OmniSafe's rule, RCPO as
its integral-only case (bitwise, over a run), several constraints, one compile per sweep."""

import collections
import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import compile_events
from hypothesis import given, settings
from hypothesis import strategies as st

import rcpo_jax
from rcpo_jax import Config, compiling, lagrange

SMALL = Config(total_timesteps=8 * 32 * 12, num_envs=8, num_steps=32)


@dataclasses.dataclass
class HP:
    cost_limit: float = 0.25
    lagrange_lr: float = 0.1
    lagrange_lr_final: float = 1.0
    lagrange_init: float = 0.5
    pid_kp: float = 0.0
    pid_kd: float = 0.0
    pid_delta_p_ema_alpha: float = 0.95
    pid_delta_d_ema_alpha: float = 0.95
    lagrange_max: float = float("inf")


def run_rule(hp: HP, estimates, d_delay: int = 1):
    """Multipliers after each estimate (None: no finished episode in that rollout)."""
    state = lagrange.init(hp, d_delay)
    out = []
    for c in estimates:
        has = c is not None
        state = lagrange.pid_step(state, jnp.float32(0.0 if c is None else c), jnp.bool_(has), hp)
        out.append(float(state.multiplier))
    return out


def test_hand_computed_pid_steps():
    hp = HP(lagrange_lr=0.1, lagrange_init=0.5, pid_kp=2.0, pid_kd=4.0,
            pid_delta_p_ema_alpha=0.5, pid_delta_d_ema_alpha=0.5, lagrange_max=1.2)  # fmt: skip
    # Step 1, C = 1.25: e = 1.0, I = 0.5 + 0.1 = 0.6; ema_p = 0.5 * 1.0 = 0.5, P = 1.0;
    #   ema_d = 0.5 * 1.25 = 0.625, oldest (delay 2) = 0, D = 4 * 0.625 = 2.5;
    #   lambda = clip(0.6 + 1.0 + 2.5, 0, 1.2) = 1.2 (the cap).
    # Step 2, no estimate: nothing moves.
    # Step 3, C = 0.25: e = 0, I = 0.6; ema_p = 0.25, P = 0.5; ema_d = 0.4375,
    #   oldest = 0 (history [0, 0.625] before this step), D = 4 * 0.4375 = 1.75: capped, 1.2.
    # Step 4, C = 0.05: e = -0.2, I = 0.58; ema_p = 0.025, P = 0.05; ema_d = 0.24375,
    #   oldest = 0.625 (two updates back): D = 4 * max(0, 0.24375 - 0.625) = 0;
    #   lambda = 0.58 + 0.05 = 0.63.
    got = run_rule(hp, [1.25, None, 0.25, 0.05], d_delay=2)
    np.testing.assert_allclose(got, [1.2, 1.2, 1.2, 0.63], rtol=1e-6)
    # Integral only is RCPO's projected ascent: 0.5 + 0.1 * (1.5 - 0.25) = 0.625, then 0.6
    np.testing.assert_allclose(run_rule(HP(), [1.5, 0.0]), [0.625, 0.6], rtol=1e-6)
    # The proportional term alone can pull lambda to 0, the projection keeps it there.
    assert run_rule(HP(lagrange_lr=0.0, lagrange_init=0.0, pid_kp=1.0), [-5.0]) == [0.0]


def omnisafe_reference(hp: HP, estimates, d_delay: int):
    """OmniSafe's PIDLagrangian.pid_update, transcribed (sum_norm/diff_norm off)."""
    pid_i, delta_p, cost_d = hp.lagrange_init, 0.0, 0.0
    cost_ds = collections.deque([0.0], maxlen=d_delay)
    out = []
    for c in estimates:
        delta = c - hp.cost_limit
        pid_i = max(0.0, pid_i + delta * hp.lagrange_lr)
        delta_p = hp.pid_delta_p_ema_alpha * delta_p + (1 - hp.pid_delta_p_ema_alpha) * delta
        cost_d = hp.pid_delta_d_ema_alpha * cost_d + (1 - hp.pid_delta_d_ema_alpha) * c
        pid_d = max(0.0, cost_d - cost_ds[0])
        penalty = max(0.0, hp.pid_kp * delta_p + pid_i + hp.pid_kd * pid_d)
        out.append(min(penalty, hp.lagrange_max))
        cost_ds.append(cost_d)
    return out


def test_matches_omnisafes_pid_lagrangian_over_a_long_sequence():
    rng = np.random.default_rng(0)
    estimates = list(0.25 + 0.2 * np.sin(np.arange(60) / 5) + 0.05 * rng.normal(size=60))
    hp = HP(lagrange_lr=0.05, lagrange_init=0.001, pid_kp=0.1, pid_kd=0.3, lagrange_max=100.0)
    for d_delay in (1, 3, 10):
        np.testing.assert_allclose(
            run_rule(hp, estimates, d_delay), omnisafe_reference(hp, estimates, d_delay),
            rtol=2e-5, atol=1e-6,
        )  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.one_of(st.none(), st.floats(-1e3, 1e3)), min_size=1, max_size=25),
    st.floats(0.0, 10.0),
    st.floats(0.0, 10.0),
    st.floats(0.0, 10.0),
    st.floats(0.01, 50.0),
    st.integers(1, 5),
)
def test_lambda_stays_in_zero_to_the_cap(estimates, ki, kp, kd, cap, d_delay):
    hp = HP(lagrange_lr=ki, pid_kp=kp, pid_kd=kd, lagrange_init=min(0.5, cap), lagrange_max=cap)
    for lam in run_rule(hp, estimates, d_delay):
        assert 0.0 <= lam <= np.float32(cap)


def run_adam(hp: HP, estimates):
    """Multipliers after each estimate under lagrange_optimizer='adam'."""
    state = lagrange.init(hp, 1)
    out = []
    for c in estimates:
        has = c is not None
        c = jnp.float32(0.0 if c is None else c)
        state = lagrange.pid_step(state, c, jnp.bool_(has), hp, "adam")
        out.append(float(state.multiplier))
    return out


def optax_reference(hp: HP, estimates):
    """OmniSafe's Lagrange with lambda_optimizer Adam, written with optax: the loss
    -lambda (C - alpha), one Adam step per estimate, the parameter clamped to [0, cap] after
    it (the moments are not); a rollout without an estimate is no step at all."""
    import optax

    opt = optax.adam(hp.lagrange_lr, b1=0.9, b2=0.999, eps=1e-8)
    lam = jnp.float32(hp.lagrange_init)
    opt_state = opt.init(lam)
    out = []
    for c in estimates:
        if c is not None:
            grad = jax.grad(lambda x, c=c: -x * (c - hp.cost_limit))(lam)
            step, opt_state = opt.update(grad, opt_state, lam)
            lam = jnp.clip(optax.apply_updates(lam, step), 0.0, hp.lagrange_max)
        out.append(float(lam))
    return out


def test_adam_multiplier_matches_optax_adam_with_omnisafes_clamp():
    rng = np.random.default_rng(1)
    estimates = list(0.02 + 0.03 * np.sin(np.arange(160) / 10) + 0.01 * rng.normal(size=160))
    estimates[5] = estimates[40] = None
    hp = HP(cost_limit=0.025, lagrange_lr=0.035, lagrange_init=0.001, lagrange_max=2.0)
    ours = run_adam(hp, estimates)
    np.testing.assert_allclose(ours, optax_reference(hp, estimates), rtol=1e-5, atol=1e-6)
    assert max(ours) > 0.1 and min(ours) == 0.0  # it both rose and hit the floor
    capped = HP(cost_limit=0.0, lagrange_lr=0.5, lagrange_init=0.001, lagrange_max=2.0)
    assert run_adam(capped, [1.0] * 8)[-1] == pytest.approx(2.0)  # clamped at the cap


def test_adams_first_step_is_its_learning_rate_whatever_the_error():
    # Bias-corrected Adam's first step is lr * g / (|g| + eps): 0.035 for an error of 1e-3
    # or of 1e3 (an episode's cost sum), the reason OmniSafe's lambda_lr carries over.
    hp = HP(cost_limit=0.0, lagrange_lr=0.035, lagrange_init=0.001)
    for error in (1e-3, 1.0, 1e3):
        assert run_adam(hp, [error]) == [pytest.approx(0.036, abs=2e-6)]
        assert run_adam(hp, [-error]) == [0.0]
    fixed = HP(lagrange_lr=0.0, lagrange_init=0.5)
    assert run_adam(fixed, [float("nan"), float("inf"), None]) == [0.5, 0.5, 0.5]


def test_the_rate_schedule_by_hand():
    # K_i = 0.1 (1 + (0.5 - 1) k / N): at progress 0, 0.5 and 1 the rates are 0.1, 0.075, 0.05.
    hp = HP(lagrange_lr=0.1, lagrange_lr_final=0.5, lagrange_init=0.5)
    state = lagrange.init(hp, 1)
    expected = 0.5
    for progress, rate in ((0.0, 0.1), (0.5, 0.075), (1.0, 0.05)):
        state = lagrange.pid_step(state, jnp.float32(1.25), jnp.bool_(True), hp, "sgd", progress)
        expected += rate * (1.25 - 0.25)
        assert float(state.multiplier) == pytest.approx(expected, rel=1e-6)
    # Adam's step is the scheduled rate too: its first step is the rate whatever the error.
    adam = HP(cost_limit=0.0, lagrange_lr=0.04, lagrange_lr_final=0.0, lagrange_init=0.001)
    state = lagrange.pid_step(lagrange.init(adam, 1), jnp.float32(3.0), jnp.bool_(True), adam,
                              "adam", 0.75)  # fmt: skip
    assert float(state.multiplier) == pytest.approx(0.001 + 0.04 * 0.25, abs=2e-6)


@pytest.mark.parametrize("final", [0.0, 3.0])
def test_the_rate_schedule_over_a_run_matches_a_loop_over_its_estimates(final):
    config = SMALL.replace(lagrange_lr=0.05, lagrange_lr_final=final, lagrange_init=0.2)

    def replayed(metrics, n):
        lam, alpha, expected = 0.2, config.effective_cost_limit, []
        for k, c in enumerate(metrics["constraint"]):
            if not np.isnan(c):  # an update without a finished episode leaves lambda
                lam = max(0.0, lam + 0.05 * (1 + (final - 1) * k / n) * (c - alpha))
            expected.append(lam)
        assert len(set(np.round(expected, 6))) > 5  # lambda moved
        return expected

    metrics = rcpo_jax.train(config).metrics  # 12 updates, chunks of 2
    expected = replayed(metrics, config.num_updates)
    np.testing.assert_allclose(metrics["lagrange_multiplier"], expected, rtol=1e-5, atol=1e-6)
    if final == 3.0:  # a run of another length shares the program and reads its own length
        longer = config.replace(total_timesteps=2 * config.total_timesteps)
        with compile_events() as compiles:
            result = rcpo_jax.train(longer, chunk_updates=2)
        assert not compiles, compiles
        assert result.compile_seconds == 0.0  # and says so
        long = result.metrics
        assert len(long["constraint"]) == 24
        expected = replayed(long, 24)
        np.testing.assert_allclose(long["lagrange_multiplier"], expected, rtol=1e-5, atol=1e-6)
    if final == 0.0:  # the schedule reads the run's update count, not the chunk's
        chunked = rcpo_jax.train(config, chunk_updates=5).metrics
        np.testing.assert_array_equal(
            chunked["lagrange_multiplier"], metrics["lagrange_multiplier"]
        )


def test_violated_constraint_raises_only_its_own_multiplier():
    hp = HP(cost_limit=jnp.array([0.25, 0.025]), lagrange_lr=jnp.array([0.1, 0.1]),
            lagrange_init=jnp.array([1.0, 1.0]))  # fmt: skip
    state = lagrange.init(hp, 1)
    state = lagrange.pid_step(state, jnp.array([0.5, 0.0]), jnp.bool_(True), hp)
    np.testing.assert_allclose(state.multiplier, [1.025, 0.9975], rtol=1e-6)
    cost = jnp.array([[[2.0, 3.0]]])  # [T, B, num_costs]
    np.testing.assert_allclose(lagrange.penalty(state, cost), [[1.025 * 2 + 0.9975 * 3]], rtol=1e-6)


def rcpo_only(state, constraint, has_estimate, hp, optimizer="sgd", progress=0.0):
    """The rule before the PID family: projected ascent on lambda (the seed's)."""
    lam = lagrange.multiplier_step(
        state.multiplier, constraint, hp.cost_limit, hp.lagrange_lr, has_estimate
    )
    return state.replace(multiplier=lam, integral=lam)


def test_pid_with_zero_p_and_d_gains_is_rcpo_bitwise_over_a_run(monkeypatch):
    config = SMALL.replace(lagrange_lr=0.05, lagrange_init=0.2)
    monkeypatch.setattr(compiling, "_COMPILED", {})
    pid = rcpo_jax.train(config)
    monkeypatch.setattr(compiling, "_COMPILED", {})
    monkeypatch.setattr(lagrange, "pid_step", rcpo_only)
    rcpo = rcpo_jax.train(config)
    assert len(set(pid.metrics["lagrange_multiplier"].tolist())) > 5  # lambda moved
    for name in pid.metrics:
        np.testing.assert_array_equal(pid.metrics[name], rcpo.metrics[name])
    for a, b in zip(jax.tree.leaves(pid.params), jax.tree.leaves(rcpo.params), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_second_constraint_held_at_zero_changes_nothing():
    one = rcpo_jax.train(SMALL.replace(lagrange_lr=0.05))
    two = rcpo_jax.train(
        SMALL.replace(
            env="cartpole_position_angle", lagrange_lr=(0.05, 0.0), cost_limit=(-2.0, 0.05)
        )
    )
    assert two.metrics["lagrange_multiplier"].shape == (SMALL.num_updates, 2)
    np.testing.assert_array_equal(two.metrics["lagrange_multiplier"][:, 1], 0.0)
    np.testing.assert_array_equal(two.metrics["lagrange_multiplier"][:, 0],
                                  one.metrics["lagrange_multiplier"])  # fmt: skip
    for a, b in zip(jax.tree.leaves(one.params), jax.tree.leaves(two.params), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(two.metrics["episode_cost"][:, 0], one.metrics["episode_cost"])
    np.testing.assert_array_equal(two.metrics["episode_return"], one.metrics["episode_return"])


def test_two_constraints_each_multiplier_follows_its_own_violation():
    # Limits far apart: x <= 10 always holds, |theta| <= 0 never does.
    config = SMALL.replace(env="cartpole_position_angle", lagrange_lr=0.5,
                           lagrange_init=(1.0, 0.0), cost_limit=(10.0, 0.0))  # fmt: skip
    lam = rcpo_jax.train(config).metrics["lagrange_multiplier"]
    assert lam[-1, 0] < 1.0 and lam[-1, 1] > lam[0, 1] > 0  # lambda_1 from 1.0 down, lambda_2 up


def test_a_sweep_over_gains_and_limits_compiles_once():
    config = SMALL.replace(env="cartpole_position_angle", lagrange_lr=0.05)
    rcpo_jax.sweep(config, pid_kp=[0.0, 0.1], cost_limit=[(-2.0, 0.05), (-1.0, 0.1)])
    with compile_events() as compiles:
        rcpo_jax.sweep(
            config,
            pid_kp=[0.5, 1.0],
            pid_kd=[0.0, 0.2],
            pid_delta_p_ema_alpha=[0.9, 0.5],
            lagrange_lr_final=[0.0, 2.0],
            cost_limit=[(-1.5, 0.02), (0.0, 0.2)],
            lagrange_max=[5.0, float("inf")],
        )
    assert not compiles, compiles
    with compile_events() as compiles:
        rcpo_jax.sweep(config.replace(pid_d_delay=3, pid_kd=0.1), pid_kp=[0.5, 1.0])  # static
    assert compiles


@pytest.mark.parametrize(
    "changes, message",
    [
        (
            dict(env="cartpole_position_angle", cost_limit=(1.0, 2.0, 3.0)),
            "cost_limit: must be one number or 2",
        ),
        (dict(lagrange_lr=(0.1, 0.2)), "lagrange_lr: must be one number ('cartpole' has one"),
        (dict(pid_kp=-1.0), "pid_kp: must be >= 0"),
        (dict(lagrange_lr_final=-0.5), "lagrange_lr_final: must be >= 0"),
        (dict(pid_delta_p_ema_alpha=1.0), "pid_delta_p_ema_alpha: must be in [0, 1)"),
        (dict(lagrange_max=0.0), "lagrange_max: must be > 0"),
        (dict(pid_d_delay=0), "pid_d_delay: must be a positive integer"),
        (dict(lagrange_optimizer="Adam"), "lagrange_optimizer: must be one of ('sgd', 'adam')"),
    ],
)
def test_bad_multiplier_fields_are_named(changes, message):
    with pytest.raises(ValueError) as err:
        Config(**changes)
    assert message in str(err.value)


def test_lambda_profile_is_one_sweep_of_fixed_and_learned_members(tmp_path):
    config = SMALL.replace(lagrange_lr=0.05, cost_limit=-1.0)
    prof = rcpo_jax.profile(config, [0.0, 1.0], seeds=2, eval_episodes=2)
    assert prof.kinds == ["fixed"] * 4 + ["learned"] * 2
    assert prof.result.num_members == 6 and prof.result.metrics["episode_return"].shape[0] == 6
    fixed = prof.result.metrics["lagrange_multiplier"][:4]
    np.testing.assert_array_equal(fixed[:2], 0.0)
    np.testing.assert_array_equal(fixed[2:], 1.0)
    assert np.all(prof.result.metrics["lagrange_multiplier"][4:, -1] > 0)  # learned, moved
    means = prof.means()
    assert [m["kind"] for m in means] == ["fixed", "fixed", "learned"]
    assert all(np.isfinite([m["return"], m["train_cost"], m["eval_cost"]]).all() for m in means)
    path = prof.plot(str(tmp_path / "profile.png"))
    assert os.path.getsize(path) > 10_000
    with pytest.raises(ValueError, match="env: profile draws one constraint"):
        rcpo_jax.profile(SMALL.replace(env="cartpole_position_angle"), [0.0])
    with pytest.raises(ValueError, match="lambdas: must be"):
        rcpo_jax.profile(SMALL, [-1.0])


def test_profile_cli(tmp_path, capsys):
    from rcpo_jax.cli import main

    out = tmp_path / "p.png"
    flags = ["--total-timesteps", str(8 * 32 * 4), "--num-envs", "8", "--num-steps", "32"]
    argv = ["profile", *flags, "--lagrange-lr", "0.05", "--lambdas", "0,1", "--seeds", "1",
            "--eval-episodes", "1", "--quiet", "--out", str(out),
            "--json", str(tmp_path / "p.json")]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "fixed lambda=1" in text and "learned" in text and out.exists()
